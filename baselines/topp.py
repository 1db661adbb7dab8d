"""Time-optimal path parameterisation entry points: re-time a trajectory's path, or spline + TOPP-RA.

The solvers (:func:`~baselines.toppra_baseline.solve_toppra`, closed-form TOPP-RA; ``toppra_library``, the
``toppra`` package on the same rows; :func:`~baselines.convex_topp.solve_convex_topp`) solve the same discrete
problem on the same grid (:mod:`baselines.topp_common`): torque rows at both ends and
the midpoint of every interval (``n_sub = 2``), s_dot = 0 at the ends and at stationary points of the path.
Measured (``tests/test_topp.py``): the closed form and the convex optimum agree within 2e-9 relative on the
thesis spline and 1e-5 on stop-and-go paths (the conic solver's tolerance near the graded stops); the ``toppra``
library is up to 1e-4 above them (its rest bound is 1e-9 rather than 0). The two TOPP-RA engines are greedy: where
the torque grows with the path speed faster than a stop within one interval relieves it (near the stationary
points of AP's paths on the URDF arms), going slower at one stage lets the next go faster, and the convex optimum
is shorter (profiles on AP's paths of the suites: UR5 median 3e-4, up to 1.4 %; IRB-6 median 3e-5, up to 0.23 %;
2026-12-24).

Grid (``DEFAULT_N_GRID`` and :meth:`JointPath.grid`): about 400 intervals, every path knot and via parameter
included, shared between spans by the mean of their shares of joint-space length, of s and of tangent turning
(at least 2 per span), graded near stationary points (rest ends of a trajectory's path, stops). No limit
tightening is used. Measured peak ratios on dense 1 ms sampling of the exact reconstruction: torque 1.0000
(spline), 1.0065 (AP case A), 1.0039 (AP case B), 1.0001 (ILA); speed (torque+speed) at most 1.004. All within
the validator's 1.01. ``torque_margin`` and ``speed_margin`` tighten the limits during the solve if a path needs it.
"""

from __future__ import annotations

from trajopt.core.errors import InvalidInputError
from trajopt.core.option_types import describe_value, plain_value
from trajopt.core.result import ConstraintSet, Result
from trajopt.core.trajectory import Trajectory

from .convex_topp import solve_convex_topp
from .path import BC_TYPES, JointPath
from .topp_common import DEFAULT_N_SUB, check_statically_feasible, torque_limits
from .toppra_baseline import solve_toppra, solve_toppra_library

DEFAULT_N_GRID = 400  # grid intervals (see the module docstring for the measured dense-sampling margin)
# grid sizes accepted: below 10 intervals the limits are checked too sparsely to mean anything (a grid of 1 made the
# spline's timing report "the limits leave no motion"); 100,000 intervals are a few seconds of TOPP-RA already
MIN_N_GRID, MAX_N_GRID = 10, 100_000
MAX_N_SUB = 100  # torque check sub-intervals per grid interval
INTERPOLANTS = ("limit_aware", "cubic", "pchip")
DEFAULT_INTERPOLANT = "limit_aware"  # 150 random IRB-6 tasks: see benchmarks/README.md for refusals per interpolant
TOPP_SETS = (ConstraintSet.TORQUE, ConstraintSet.TORQUE_SPEED)  # what a TOPP keeps: the torques, and the speeds
SOLVERS = {"toppra": solve_toppra, "toppra_library": solve_toppra_library, "convex": solve_convex_topp}


def retime_path(robot, path: JointPath, *, constraint_set: ConstraintSet | str, solver: str = "toppra",
                n_grid: int = DEFAULT_N_GRID, n_sub: int = DEFAULT_N_SUB, torque_margin: float = 0.0,
                speed_margin: float = 0.0) -> Result:
    """Time-optimal rest-to-rest motion along ``path`` with ``solver`` (``"toppra"`` or ``"convex"``).

    Args:
        robot: a :class:`~trajopt.core.robots.SerialRobot`.
        path: the geometric path.
        constraint_set: ``torque`` or ``torque+speed``.
        solver: ``"toppra"`` (method ``"toppra"``) or ``"convex"`` (method ``"convex_topp"``).
        n_grid: about this many grid intervals (plus the path's knots and via parameters).
        n_sub: torque check sub-intervals per grid interval.
        torque_margin: fraction by which the torque limits are tightened during the solve.
        speed_margin: fraction by which the speed limits are tightened during the solve.

    Raises:
        InvalidInputError: unknown solver, bad grid size.
        JointLimitError: the path leaves the joint position limits.
        InfeasibleError: the limits admit no motion along the path (gravity alone, or the solver's verdict).
        SolverError: the solver failed otherwise.
    """
    solve = SOLVERS.get(solver) if isinstance(solver, str) else None
    if solve is None:
        raise InvalidInputError(f"unknown TOPP solver {describe_value(solver)}; valid: {', '.join(sorted(SOLVERS))}")
    if not isinstance(path, JointPath):
        raise InvalidInputError(f"the path must be a baselines.path.JointPath (JointPath.cubic_spline(points), "
                                f"JointPath.from_trajectory(trajectory)), got {describe_value(path)}")
    if path.dof != robot.nq:
        raise InvalidInputError(f"{path.name}: the path has {path.dof} joints, the robot {robot.name} has {robot.nq}")
    if ConstraintSet(constraint_set) not in TOPP_SETS:
        raise InvalidInputError(f"TOPP keeps the torque limits: constraint_set must be one of "
                                f"{', '.join(c.value for c in TOPP_SETS)}, got {ConstraintSet(constraint_set).value!r}")
    check_grid(n_grid, n_sub)
    check_margins(torque_margin, speed_margin)
    path.check_position_limits(robot)
    grid = path.grid(n_grid)
    if solve is not solve_toppra:  # the closed form checks it on the gravity rows of its own coefficients
        check_statically_feasible(robot, path, grid, torque_limits(robot, torque_margin))
    result = solve(robot, path, grid, constraint_set=constraint_set, n_sub=n_sub, torque_margin=torque_margin,
                   speed_margin=speed_margin)
    result.diagnostics.grid_request = int(n_grid)
    return result


def retime_trajectory(robot, trajectory: Trajectory, *, constraint_set: ConstraintSet | str,
                      solver: str = "toppra", n_grid: int = DEFAULT_N_GRID, n_sub: int = DEFAULT_N_SUB,
                      torque_margin: float = 0.0, speed_margin: float = 0.0,
                      visits_via_points: bool = True) -> Result:
    """Re-time the geometric path a trajectory traces (s = t / T), time-optimally, rest to rest.

    The trajectory's knots and via times are grid points, so the result passes its via configurations at the
    corresponding times. A time-optimal parameterisation is never slower than any feasible timing of the same
    path, in particular the given trajectory's own timing (if that one respects the limits).

    Args:
        robot: a :class:`~trajopt.core.robots.SerialRobot`.
        trajectory: any shared :class:`~trajopt.core.trajectory.Trajectory` (AP, ILA, ...).
        constraint_set: ``torque`` or ``torque+speed``.
        solver: ``"toppra"`` or ``"convex"``.
        n_grid: about this many grid intervals (plus the trajectory's knots).
        n_sub: torque check sub-intervals per grid interval.
        torque_margin: fraction by which the torque limits are tightened during the solve.
        speed_margin: fraction by which the speed limits are tightened during the solve.
        visits_via_points: whether the source trajectory passes through its via points (ILA case A does not);
            copied into the result.
    """
    result = retime_path(robot, JointPath.from_trajectory(trajectory), constraint_set=constraint_set, solver=solver,
                         n_grid=n_grid, n_sub=n_sub, torque_margin=torque_margin, speed_margin=speed_margin)
    result.visits_via_points = bool(visits_via_points)
    result.diagnostics.source_duration_s = trajectory.duration_s
    return result


def check_grid(n_grid, n_sub) -> None:
    """Refuse grid sizes outside [MIN_N_GRID, MAX_N_GRID] intervals and [1, MAX_N_SUB] check sub-intervals."""
    grid, sub = plain_value(n_grid, int), plain_value(n_sub, int)
    if not (isinstance(grid, int) and MIN_N_GRID <= grid <= MAX_N_GRID):
        raise InvalidInputError(f"n_grid must be an integer in [{MIN_N_GRID}, {MAX_N_GRID}] (grid intervals along the "
                                f"path; default {DEFAULT_N_GRID}), got {describe_value(n_grid)}")
    if not (isinstance(sub, int) and 1 <= sub <= MAX_N_SUB):
        raise InvalidInputError(f"n_sub must be an integer in [1, {MAX_N_SUB}] (torque check sub-intervals per grid "
                                f"interval; default {DEFAULT_N_SUB}), got {describe_value(n_sub)}")


def spline_path(robot, joint_points, *, interpolant: str = DEFAULT_INTERPOLANT,
                bc_type: str = "natural") -> JointPath:
    """The joint path through the via points by ``interpolant``.

    ``cubic``: the cubic spline; ``pchip``: the shape-preserving C1 interpolant; ``limit_aware``: the cubic
    spline, with PCHIP on the joints whose spline would leave their position limits.
    """
    if bc_type not in BC_TYPES:
        raise InvalidInputError(f"bc_type must be one of {', '.join(BC_TYPES)} (the spline's end condition), got "
                                f"{bc_type!r}")
    if interpolant == "cubic":
        return JointPath.cubic_spline(joint_points, bc_type=bc_type)
    if interpolant == "pchip":
        return JointPath.pchip(joint_points)
    if interpolant == "limit_aware":
        return JointPath.limit_aware_spline(joint_points, robot.limits, bc_type=bc_type)
    raise InvalidInputError(f"unknown interpolant {interpolant!r}; valid: {list(INTERPOLANTS)}")


def spline_toppra(robot, joint_points, *, constraint_set: ConstraintSet | str, solver: str = "toppra",
                  n_grid: int = DEFAULT_N_GRID, n_sub: int = DEFAULT_N_SUB, bc_type: str = "natural",
                  interpolant: str = DEFAULT_INTERPOLANT, torque_margin: float = 0.0,
                  speed_margin: float = 0.0) -> Result:
    """The field's default: a spline through the joint via points, then time-optimal parameterisation.

    Args:
        robot: a :class:`~trajopt.core.robots.SerialRobot`.
        joint_points: via points in joint space (n_points, nq) [rad], e.g. ``task.joint_points(robot)``.
        constraint_set: ``torque`` or ``torque+speed``.
        solver: ``"toppra"`` or ``"convex"``.
        n_grid: about this many grid intervals.
        n_sub: torque check sub-intervals per grid interval.
        bc_type: spline end condition (``"natural"`` or ``"clamped"``).
        interpolant: ``limit_aware`` (default), ``cubic`` (refuses a spline that leaves the position limits) or
            ``pchip`` (see :func:`spline_path`).
        torque_margin: fraction by which the torque limits are tightened during the solve.
        speed_margin: fraction by which the speed limits are tightened during the solve.
    """
    path = spline_path(robot, joint_points, interpolant=interpolant, bc_type=bc_type)
    return retime_path(robot, path, constraint_set=constraint_set, solver=solver, n_grid=n_grid, n_sub=n_sub,
                       torque_margin=torque_margin, speed_margin=speed_margin)


def check_margins(torque_margin, speed_margin) -> None:
    """Refuse a torque or speed margin (the fraction by which the limits are tightened) outside [0, 1)."""
    for name, margin in (("torque margin", torque_margin), ("speed margin", speed_margin)):
        x = plain_value(margin, float)
        if not (isinstance(x, float) and 0.0 <= x < 1.0):
            raise InvalidInputError(f"{name} must be a number in [0, 1), got {describe_value(margin)}")
