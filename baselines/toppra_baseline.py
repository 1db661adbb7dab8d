"""TOPP-RA (reachability analysis) on a joint path, with the shared model's motor torques: two engines.

:func:`solve_toppra` (method ``toppra``): the closed-form passes of :mod:`baselines.reachability` on the rows of
:func:`~baselines.topp_common.path_dynamics` (three batched inverse-dynamics calls over all check points).
:func:`solve_toppra_library` (solver ``toppra_library``, the cross-check): the ``toppra`` library on the same
rows, through :class:`SampledJointTorqueConstraint` (a :class:`~toppra.constraint.JointTorqueConstraint` whose
coefficients come from the same batched call, torque rows at ``n_sub + 1`` points of every interval, left-hand
derivatives at knots where they jump), :class:`RestConstraint` and toppra's
:class:`~toppra.constraint.JointVelocityConstraint` under ``torque+speed``. See :mod:`baselines.topp_common` for
the discretisation and the reconstruction.
"""

from __future__ import annotations

import importlib.metadata
import time

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
from toppra.algorithm.algorithm import ParameterizationReturnCode
from toppra.constraint import DiscretizationType, JointTorqueConstraint, LinearConstraint
from toppra.interpolator import AbstractGeometricPath

from trajopt.core.errors import InfeasibleError, SolverError, TrajoptError
from trajopt.core.result import ConstraintSet, Result, Status

from .path import JointPath
from .reachability import toppra_profile
from .topp_common import (
    DEFAULT_N_SUB,
    MAX_SQUARED_PATH_SPEED,
    ToppDiagnostics,
    check_points,
    check_statically_feasible,
    grid_gravity,
    one_sided_knots,
    path_dynamics,
    profile_duration_s,
    reconstruct,
    rest_mask,
    speed_bounds,
    stage_rows,
    torque_coefficients,
    torque_limits,
    uses_speed,
)

try:
    TOPPRA_VERSION = importlib.metadata.version("toppra")
except importlib.metadata.PackageNotFoundError:  # pragma: no cover - toppra imported from a source tree
    TOPPRA_VERSION = "unknown"
TOPPRA_SOLVER_WRAPPER = "seidel"  # toppra's exact 2-variable LP solver (no external QP library)
REST_X_BOUND = 1e-9  # x_r bound at interior rest points: 0 up to round-off (an exact 0 meets a 1e-15 lower bound)
TOPPRA_PARAMETER_SCALE = 0.05  # toppra works in r = 0.05 s (see ToppraPath)


class ToppraPath(AbstractGeometricPath):
    """A :class:`JointPath` seen through toppra's geometric-path interface, with parameter r = scale * s.

    Toppra bounds the path acceleration internally (|u| <= 1e4, ``toppra.constants.MAXU``); next to a rest point
    with q' = q'' = 0 (a trajectory at rest with zero acceleration) the optimal d^2 s / dt^2 in s in [0, 1]
    exceeds that on the refined grid. In r, u_r = scale * u_s and x_r = scale^2 x_s.
    """

    def __init__(self, path: JointPath, scale: float = 1.0):
        self.joint_path = path
        self.scale = float(scale)

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        """Q (order 0), dq/dr (1) or d2q/dr2 (2) at r (right-hand values at knots); (n,) for a scalar r."""
        out = self.joint_path.evaluate(np.asarray(path_positions) / self.scale, order) / self.scale ** order
        return out[0] if np.ndim(path_positions) == 0 else out

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.joint_path.dof

    @property
    def path_interval(self) -> np.ndarray:
        """Start and end of r."""
        return np.array([0.0, self.scale])


class SampledJointTorqueConstraint(JointTorqueConstraint):
    """JointTorqueConstraint whose stage-i rows check the torque at ``n_sub + 1`` points of [s_i, s_{i+1}].

    With x linear in s on an interval, the torque at s_i + theta h_i is m u_i + c (x_i + 2 theta h_i u_i) + g,
    linear in the stage variables (u_i, x_i); toppra takes such rows as they are. Rows at theta = 1 use the
    left-hand path derivatives at a knot where they jump. The coefficients (m, c, g) come from three calls of
    the robot's batched motor inverse dynamics over all check points (:func:`~baselines.topp_common.
    torque_coefficients`), not from a loop over samples. With ``n_sub = 1`` on a path with continuous q', q''
    the rows are exactly toppra's interpolation rows (tested).
    """

    def __init__(self, robot, tau_lim, fs_coef, n_sub: int = 1):
        super().__init__(robot.inverse_dynamics, tau_lim, fs_coef,
                         discretization_scheme=DiscretizationType.Interpolation)
        self.robot = robot
        self.n_sub = int(n_sub)

    def compute_constraint_params(self, path, gridpoints):
        """Toppra's linear-constraint parameters (a, b, c, F, g, None, None), F and g identical on the grid."""
        lam = path.scale
        gridpoints = np.asarray(gridpoints) / lam  # rows in s, then in r = lam s: u_s = u_r / lam, x_s = x_r / lam^2
        pts = check_points(path.joint_path, gridpoints, self.n_sub)
        m, c, g0 = torque_coefficients(self.robot, pts.q, pts.dq, pts.ddq)
        g0 = g0 + self.fs_coef[None, :] * np.sign(pts.dq)
        A, B, C = stage_rows(pts, gridpoints, m, c, g0)
        rows = [r.reshape(len(gridpoints) - 1, -1) for r in (A / lam, B / lam ** 2, C)]
        a_, b_, c_ = (np.vstack([r, np.zeros((1, r.shape[1]))]) for r in rows)  # stage N: no interval, no row
        dof, R = pts.q.shape[1], len(pts.theta)
        F = np.kron(np.eye(R), np.vstack([np.eye(dof), -np.eye(dof)]))  # per check point: tau <= hi, -tau <= -lo
        g = np.tile(np.concatenate([self.tau_lim[:, 1], -self.tau_lim[:, 0]]), R)
        return a_, b_, c_, F, g, None, None


class RestConstraint(LinearConstraint):
    """x = s_dot^2 = 0 at the grid points of :func:`~baselines.topp_common.rest_mask` (a bound on x only)."""

    def __init__(self, dof: int):
        super().__init__()
        self.dof = int(dof)

    def compute_constraint_params(self, path, gridpoints):
        """Toppra's parameters: only xbound, (N + 1, 2)."""
        xbound = np.column_stack([np.zeros(len(gridpoints)), np.full(len(gridpoints), MAX_SQUARED_PATH_SPEED)])
        xbound[rest_mask(path.joint_path, np.asarray(gridpoints) / path.scale), 1] = REST_X_BOUND
        return None, None, None, None, None, None, xbound


def toppra_constraints(robot, *, constraint_set, n_sub: int, torque_margin: float, speed_margin: float) -> list:
    """The toppra constraint objects: motor torques (stock or one-sided) and, under torque+speed, joint speeds."""
    tau = torque_limits(robot, torque_margin)
    tau_lim = np.column_stack([-tau, tau])
    fs = np.zeros(robot.nq)
    constraints = [SampledJointTorqueConstraint(robot, tau_lim, fs, n_sub=n_sub),
                   RestConstraint(robot.nq)]
    if uses_speed(constraint_set):
        vmax = np.asarray(robot.limits.qd_max_rad_s, dtype=float) * (1.0 - speed_margin)
        constraints.append(toppra.constraint.JointVelocityConstraint(np.column_stack([-vmax, vmax])))
    return constraints


def solve_toppra_library(robot, path: JointPath, grid: np.ndarray, *, constraint_set: ConstraintSet | str,
                         n_sub: int = DEFAULT_N_SUB, torque_margin: float = 0.0,
                         speed_margin: float = 0.0) -> Result:
    """Time-optimal rest-to-rest parameterisation of ``path`` on ``grid`` with the ``toppra`` library.

    Args:
        robot: a :class:`~trajopt.core.robots.SerialRobot`.
        path: the geometric path.
        grid: s values containing every knot and via parameter of the path (see :meth:`JointPath.grid`).
        constraint_set: ``torque`` or ``torque+speed``.
        n_sub: torque check sub-intervals per grid interval (rows at n_sub + 1 points, both ends included).
        torque_margin: fraction by which the torque limits are tightened during the solve.
        speed_margin: fraction by which the speed limits are tightened during the solve.

    Raises:
        InfeasibleError: the limits admit no motion along the path (toppra: ``FailUncontrollable``).
        SolverError: toppra failed otherwise (its return code in the message).
    """
    constraint_set = ConstraintSet(constraint_set)
    grid = np.asarray(grid, dtype=float)
    t0 = time.perf_counter()
    try:
        constraints = toppra_constraints(robot, constraint_set=constraint_set, n_sub=n_sub,
                                         torque_margin=torque_margin, speed_margin=speed_margin)
        instance = toppra.algorithm.TOPPRA(constraints, ToppraPath(path, TOPPRA_PARAMETER_SCALE),
                                           gridpoints=grid * TOPPRA_PARAMETER_SCALE,
                                           solver_wrapper=TOPPRA_SOLVER_WRAPPER)
        t1 = time.perf_counter()
        _, sd, _ = instance.compute_parameterization(0.0, 0.0)
    except TrajoptError:
        raise
    except Exception as exc:  # toppra raises ValueError/AssertionError/its own errors on bad data
        raise SolverError(f"toppra failed on {path.name} ({type(exc).__name__}: {exc})", "exception") from exc
    t2 = time.perf_counter()
    code = instance.problem_data.return_code
    if code is ParameterizationReturnCode.FailUncontrollable:
        K = instance.problem_data.K
        where = ""
        if K is not None and np.isnan(K).any():
            i = int(np.flatnonzero(np.isnan(K).any(axis=1)).max())
            where = f" (controllable set empty at s = {grid[i]:.4f})"
        raise InfeasibleError(f"toppra: {path.name} is not controllable under the {constraint_set.value} limits"
                              f"{where}: no rest-to-rest motion along it respects them [{code.name}]; raise the "
                              "limits or change the path")
    if code is not ParameterizationReturnCode.Ok or sd is None or not np.all(np.isfinite(sd)):
        raise SolverError(f"toppra could not parameterise {path.name}", code.name)
    x = (np.asarray(sd, dtype=float) / TOPPRA_PARAMETER_SCALE) ** 2
    x[0] = x[-1] = 0.0
    trajectory = reconstruct(path, grid, x)
    t3 = time.perf_counter()
    return Result("toppra", trajectory, constraint_set, status=Status.OK, build_time_s=t1 - t0,
                  solve_time_s=t3 - t1,
                      visits_via_points=True,
                      diagnostics=ToppDiagnostics(
                          solver=f"toppra {TOPPRA_VERSION} TOPPRA/{TOPPRA_SOLVER_WRAPPER}", status=code.name,
                          path=path.name, n_intervals=len(grid) - 1, n_sub=n_sub, torque_margin=torque_margin,
                          speed_margin=speed_margin, profile_duration_s=profile_duration_s(grid, x),
                          coefficients_time_s=t1 - t0, parameterisation_time_s=t2 - t1,
                          reconstruct_time_s=t3 - t2, grid=grid, x=x,
                          one_sided_knots=int(np.sum(one_sided_knots(path, grid)))))


def solve_toppra(robot, path: JointPath, grid: np.ndarray, *, constraint_set: ConstraintSet | str,
                 n_sub: int = DEFAULT_N_SUB, torque_margin: float = 0.0, speed_margin: float = 0.0) -> Result:
    """Time-optimal rest-to-rest parameterisation of ``path`` on ``grid`` with TOPP-RA in closed form.

    The same rows as :func:`solve_toppra_library` (batched coefficients, :func:`~baselines.topp_common.
    path_dynamics`), solved by :func:`~baselines.reachability.toppra_profile`. Arguments as there.

    Raises:
        InfeasibleError: the limits admit no motion along the path (a controllable set is empty).
    """
    constraint_set = ConstraintSet(constraint_set)
    grid = np.asarray(grid, dtype=float)
    t0 = time.perf_counter()
    dyn = path_dynamics(robot, path, grid, n_sub)
    check_statically_feasible(robot, path, grid, torque_limits(robot, torque_margin), grid_gravity(dyn))
    x_max = np.full(len(grid), MAX_SQUARED_PATH_SPEED)
    if uses_speed(constraint_set):
        x_max = np.minimum(x_max, speed_bounds(robot, dyn.dq, speed_margin))
    x_max[rest_mask(path, grid)] = 0.0
    t1 = time.perf_counter()
    x = toppra_profile(dyn, torque_limits(robot, torque_margin), x_max, name=path.name)
    t2 = time.perf_counter()
    trajectory = reconstruct(path, grid, x)
    t3 = time.perf_counter()
    diag = ToppDiagnostics(solver="TOPP-RA closed form (baselines.reachability)", status=Status.OK, path=path.name,
                           n_intervals=len(grid) - 1, n_sub=n_sub, torque_margin=torque_margin,
                           speed_margin=speed_margin, profile_duration_s=profile_duration_s(grid, x),
                           coefficients_time_s=t1 - t0, parameterisation_time_s=t2 - t1,
                           reconstruct_time_s=t3 - t2, grid=grid, x=x)
    return Result("toppra", trajectory, constraint_set, status=Status.OK, build_time_s=t1 - t0, solve_time_s=t3 - t1,
                  visits_via_points=True, diagnostics=diag)
