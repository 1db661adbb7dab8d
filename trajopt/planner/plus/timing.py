"""The exact final timing of ``ap_plus``: the time-optimal parameterisation of its own path (TOPP-RA).

The thesis's step 6 scales a segment's speed and acceleration *bounds* until the sampled motor torques fit, to
its 5 % tolerance, and the planner's segment time follows from them. ``ap_plus`` keeps the path its steps build
(a joint path ``q(s)`` in a nominal time ``s``, :mod:`.path`) and gives it the fastest timing ``s(t)`` that the
limits of the constraint set admit along it: TOPP-RA (Pham and Pham 2018, the ``toppra`` package, its exact
two-variable LP solver ``seidel``) on a grid of the nominal time holding every knot of the path, with the motor
torques ``tau = m(s) s_ddot + c(s) s_dot^2 + g(s)``, ``m = M q'``, ``c = M q'' + C(q, q') q'`` from the robot's
batched inverse dynamics, checked at both ends of every grid interval (toppra's *interpolation* scheme; with
``ApPlusOptions.timing_midpoints``, at its midpoint too), and, under ``torque+speed``, ``|q' s_dot| <= q_dot_max``.

The trajectory is the exact composition ``q(s(t))``: on a grid interval ``s_dot^2`` is linear in ``s`` (constant
``s_ddot``), so ``s(t)`` is a quadratic in time and the quintic path piece becomes a polynomial of degree 10 in
time (q and q_dot continuous, q_ddot jumps where s_ddot does: ``continuity_order = 1``). Between grid points the
torques are not constrained; the limits are tightened by ``torque_margin`` during the solve, and
:func:`time_optimal` checks the result on dense sampling and, if a limit is over the validator's tolerance,
solves again on a finer grid (never a uniform time scaling).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import toppra
import toppra.algorithm
from toppra.algorithm.algorithm import ParameterizationReturnCode
from toppra.constraint import DiscretizationType, LinearConstraint
from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate
from toppra.interpolator import AbstractGeometricPath

from ...core.errors import ConvergenceError, InfeasibleError, SolverError
from ...core.result import ConstraintSet
from ...core.trajectory import DEFAULT_SAMPLE_STEP_S, Trajectory, compose_path_profile
from ...core.validation import dense_peak_ratios

TOPPRA_SOLVER_WRAPPER = "seidel"  # toppra's exact two-variable LP solver
REST_X_BOUND = 1e-12  # upper bound of s_dot^2 at a knot where the path is at rest (q' = 0)
REST_SPEED_TOLERANCE = 1e-12  # |q'| below this at a knot marks the path at rest there
MAX_REFINEMENTS = 3  # finer grids tried when the dense check finds a limit over the tolerance
MARGIN_TARGET_RATIO = 0.998  # a refinement aims the dense peak of a joint over its limit here (its margin follows)
MAX_MARGIN = 0.5  # largest tightening of a limit by the refinements
POWER_DEGREE = 5  # degree of the path pieces in s
# [s] a timed path longer than this has a near-stop (the limits admit almost no path speed somewhere: seen on a
# 5 cm-bounded IRB-6 task, 17,777 s, whose 1 ms check sampling then needed 8.7 GiB): refused before sampling
MAX_TIMED_DURATION_S = 600.0


class _PathView(AbstractGeometricPath):
    """A nominal-time path (a :class:`Trajectory` in s) through toppra's geometric-path interface."""

    def __init__(self, path: Trajectory):
        self.path = path

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        out = self.path.evaluate(np.atleast_1d(path_positions), order)
        return out[0] if np.ndim(path_positions) == 0 else out

    @property
    def dof(self) -> int:
        return self.path.n_joints

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self.path.breakpoints_s[0], self.path.breakpoints_s[-1]])


class _MotorTorqueConstraint(LinearConstraint):
    """|m(s) u + c(s) x + g(s)| <= tau_max, coefficients from the robot's batched inverse dynamics.

    The rows of stage i hold at both ends of the grid interval (toppra's interpolation scheme) and, with
    ``midpoints``, at its midpoint too, where x = x_i + h_i u_i (the rows the baselines' TOPP-RA checks, ``n_sub = 2``).
    """

    def __init__(self, robot, tau_max_nm: np.ndarray, speed_max_rad_s: np.ndarray | None, midpoints: bool = False):
        super().__init__()
        self.robot = robot
        self.tau = np.asarray(tau_max_nm, dtype=float)
        self.vmax = None if speed_max_rad_s is None else np.asarray(speed_max_rad_s, dtype=float)
        self.midpoints = bool(midpoints)
        self.discretization_type = DiscretizationType.Interpolation
        self.identical = True
        self.dof = len(self.tau)

    def _coefficients(self, path, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(m, c, g, q') at the path parameters s, each (len(s), n): tau = m u + c x + g."""
        q, dq, ddq = (path.path.evaluate(s, k) for k in range(3))
        a, b, g = self.robot.path_torque_coefficients_batch(q, dq, ddq)
        return a, b, g, dq

    def compute_constraint_params(self, path, gridpoints):
        """Toppra's canonical rows (a, b, c, F, g) and the x bounds (rest knots, speed limits)."""
        s = np.asarray(gridpoints, dtype=float)
        dh = np.diff(s)[:, None]
        # the midpoints' coefficients in the same batched calls as the grid points' (each sample is independent)
        k = len(s)
        a, b, g, dq = self._coefficients(path, np.concatenate([s, s[:-1] + 0.5 * dh[:, 0]]) if self.midpoints else s)
        am, bm, gm = a[k:], b[k:], g[k:]  # the midpoints' (empty without them)
        a, b, g, dq = a[:k], b[:k], g[:k], dq[:k]
        n = self.dof
        F = np.vstack([np.eye(n), -np.eye(n)])
        h = np.concatenate([self.tau, self.tau])
        xbound = np.column_stack([np.zeros(len(s)), np.full(len(s), toppra.constants.MAXX)])
        speed = np.max(np.abs(dq), axis=1)
        xbound[speed < REST_SPEED_TOLERANCE, 1] = REST_X_BOUND
        if self.vmax is not None:
            ratio = np.max(np.abs(dq) / self.vmax, axis=1)
            moving = ratio > 0
            xbound[moving, 1] = np.minimum(xbound[moving, 1], 1.0 / ratio[moving] ** 2)
        if not self.midpoints:
            a, b, c, F, h = canlinear_colloc_to_interpolate(a, b, g, F, h, None, None, s, identical=True)[:5]
            return a, b, c, F, h, None, xbound
        # stage i: the rows at s_i (u, x), at the midpoint (x + h u) and at s_(i+1) (x + 2 h u); the last grid point's
        # stage has no interval, its three blocks are its own rows
        A, B, C = (np.tile(x, (1, 3)) for x in (a, b, g))
        A[:-1, n:2 * n], B[:-1, n:2 * n], C[:-1, n:2 * n] = am + dh * bm, bm, gm
        A[:-1, 2 * n:], B[:-1, 2 * n:], C[:-1, 2 * n:] = a[1:] + 2.0 * dh * b[1:], b[1:], g[1:]
        return A, B, C, np.kron(np.eye(3), F), np.tile(h, 3), None, xbound


def time_grid(path: Trajectory, n_grid: int) -> np.ndarray:
    """Grid of the nominal time: every knot, each piece cut into intervals of about duration / n_grid."""
    knots = path.breakpoints_s
    step = (knots[-1] - knots[0]) / n_grid
    parts = [np.linspace(a, b, max(1, int(np.ceil((b - a) / step))) + 1)[:-1] for a, b in zip(knots[:-1], knots[1:],
                                                                                          strict=True)]
    return np.concatenate(parts + [knots[-1:]])


def reconstruct(path: Trajectory, grid: np.ndarray, x: np.ndarray) -> Trajectory:
    """The trajectory q(s(t)) of a squared path speed x on the grid (exact composition, see the module)."""
    return compose_path_profile(path.breakpoints_s, path.coefficients, grid, x, path.via_times_s, name="ap_plus")


@dataclass(frozen=True)
class TimingInfo:
    """What the timing did: grid size, margin, return code, peak ratios on the dense check, solve time."""

    n_intervals: int
    torque_margin: float
    refinements: int
    peak_torque_ratio: float
    peak_speed_ratio: float
    profile_duration_s: float


def topp_profile(robot, path: Trajectory, grid: np.ndarray, constraint_set: ConstraintSet,
                 torque_margin: float | np.ndarray, midpoints: bool = False) -> np.ndarray:
    """s_dot^2 at the grid points of the time-optimal rest-to-rest timing of ``path`` (TOPP-RA).

    ``torque_margin``: fraction by which the torque and speed limits are tightened, one for all or one per joint.
    ``midpoints``: the torque rows at every grid interval's midpoint too (:class:`_MotorTorqueConstraint`).

    Raises:
        InfeasibleError: the limits admit no motion along the path.
        SolverError: toppra failed otherwise.
    """
    tau = np.asarray(robot.limits.tau_max_nm, dtype=float) * (1.0 - torque_margin)
    vmax = (np.asarray(robot.limits.qd_max_rad_s, dtype=float) * (1.0 - torque_margin)
            if ConstraintSet(constraint_set).checks_speed else None)
    constraint = _MotorTorqueConstraint(robot, tau, vmax, midpoints)
    try:
        inst = toppra.algorithm.TOPPRA([constraint], _PathView(path), gridpoints=grid,
                                       solver_wrapper=TOPPRA_SOLVER_WRAPPER)
        _, sd, _ = inst.compute_parameterization(0.0, 0.0)
    except Exception as exc:  # toppra raises ValueError / AssertionError on bad data
        raise SolverError(f"ap_plus: toppra failed ({type(exc).__name__}: {exc})", "exception") from exc
    code = inst.problem_data.return_code
    if code is ParameterizationReturnCode.FailUncontrollable:
        raise InfeasibleError(f"ap_plus: the path is not controllable under the {ConstraintSet(constraint_set).value}"
                              " limits (no rest-to-rest timing along it keeps them); raise the limits or move the "
                              "via points")
    if code is not ParameterizationReturnCode.Ok or sd is None or not np.all(np.isfinite(sd)):
        raise SolverError(f"ap_plus: toppra could not time the path ({code.name})", code.name)
    x = np.asarray(sd, dtype=float) ** 2
    x[0] = x[-1] = 0.0
    return x


def profile_duration_s(grid: np.ndarray, x: np.ndarray) -> float:
    """Duration [s] of a squared-path-speed profile (constant s_ddot per interval)."""
    sd = np.sqrt(np.clip(x, 0.0, None))
    sums = sd[:-1] + sd[1:]
    with np.errstate(divide="ignore"):
        return float(np.sum(np.where(sums > 0, 2.0 * np.diff(grid) / np.where(sums > 0, sums, 1.0), np.inf)))


def peak_ratios(robot, traj: Trajectory, step_s: float = DEFAULT_SAMPLE_STEP_S) -> tuple[np.ndarray, np.ndarray]:
    """Peak motor torque and joint speed ratios (nq,) each, on the validator's dense sampling."""
    return dense_peak_ratios(traj, robot, step_s)


def time_optimal(robot, path: Trajectory, constraint_set: ConstraintSet, *, n_grid: int, torque_margin: float,
                 target_ratio: float, midpoints: bool = False) -> tuple[Trajectory, TimingInfo]:
    """The time-optimal timing of ``path`` whose dense-sampled peak ratios are at most ``target_ratio``.

    Solves on a grid of about ``n_grid`` intervals; if the dense check (the validator's sampling) finds a torque
    (or, under ``torque+speed``, speed) ratio above ``target_ratio``, solves again on a grid twice as fine, with
    the margin of every joint over the target raised by its measured excess (aiming its peak at
    ``MARGIN_TARGET_RATIO``) and the others' kept (raising them too left every motor 1.3 % short of its limit on
    the thesis task's 3 cm path of step 6), up to MAX_REFINEMENTS times. Near a point where
    the path speed falls to zero the excess between grid points shrinks only linearly with the grid (seen on
    UR5 paths with a 5 cm bound: 2.2, 1.43, 1.12, 1.036 x a wrist limit on 400 to 3200 intervals with the uniform
    margin alone), so the margin follows the measurement.

    Raises:
        InfeasibleError, SolverError: from :func:`topp_profile`; InfeasibleError also when the timing takes over
            MAX_TIMED_DURATION_S.
        ConvergenceError: the MAX_REFINEMENTS refinements do not bring the peak ratios within ``target_ratio``.
    """
    cs = ConstraintSet(constraint_set)
    margins = np.full(robot.nq, float(torque_margin))
    for refinement in range(MAX_REFINEMENTS + 1):
        grid = time_grid(path, n_grid * 2 ** refinement)
        x = topp_profile(robot, path, grid, cs, margins, midpoints)
        traj = reconstruct(path, grid, x)
        if not traj.duration_s <= MAX_TIMED_DURATION_S:
            raise InfeasibleError(f"ap_plus: the time-optimal timing of the path takes {traj.duration_s:.4g} s (more "
                                  f"than {MAX_TIMED_DURATION_S:g} s): somewhere on it the limits admit almost no "
                                  "speed; move the via points or loosen the deviation bound")
        torque, speed = peak_ratios(robot, traj)
        joint_peak = np.maximum(torque, speed) if cs.checks_speed else torque
        peak = float(joint_peak.max())
        if peak <= target_ratio:
            return traj, TimingInfo(len(grid) - 1, float(margins.max()), refinement, float(torque.max()),
                                    float(speed.max()), traj.duration_s)
        over = joint_peak > target_ratio
        margins = np.where(over, 1.0 - (1.0 - margins) * MARGIN_TARGET_RATIO / joint_peak, margins)
        margins = np.minimum(margins, MAX_MARGIN)
    # the refinements' cap, not the limits: a numerical non-convergence (status not_converged), not a bad input
    raise ConvergenceError(f"ap_plus: the time-optimal timing exceeds the limits between grid points (peak ratio "
                           f"{peak:.4f} > {target_ratio:g}) after {MAX_REFINEMENTS} refinements; raise n_grid")
