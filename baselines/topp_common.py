"""What TOPP-RA and the convex solver share: the discretised path dynamics, limits and the reconstruction.

Discretisation (both solvers, identical): on the grid s_0 = 0 < ... < s_N = 1, x_i = s_dot^2 at s_i and a
constant path acceleration u_i on [s_i, s_{i+1}], so x_{i+1} = x_i + 2 (s_{i+1} - s_i) u_i. The motor torque
along the path is tau(s) = m(s) s_ddot + c(s) s_dot^2 + g(s) with, from the robot's motor inverse dynamics
ID(q, v, a) through the closed chain,

    g(s) = ID(q, 0, 0),   m(s) = ID(q, 0, q') - g(s),   c(s) = ID(q, q', q'') - g(s).

The torque limits are imposed at R = n_sub + 1 points of every interval (toppra's *interpolation* scheme is
n_sub = 1): at s = s_i + theta h_i, with x linear in s and u_i constant, tau = (m + 2 theta h_i c) u_i + c x_i + g,
linear in the stage variables (u_i, x_i), so both solvers take the same rows. Rows at theta = 1 use left-hand
q', q'' at knots where they jump. Between check points the torque differs from the checked values only by the
curvature of m, c, g and x over the interval; the grid and the check points are chosen so that the dense check
is met (measured margins in :mod:`baselines.topp`). Speed limits: x_i <= min_j (qd_max_j / |q'_j(s_i)|)^2 at the
grid points. s_dot = 0 is imposed at both ends (rest) and at stationary points of the path (q' = 0), see
:func:`rest_mask`.

Reconstruction (exact): with u_i constant, s(tau) = s_i + s_dot_i tau + u_i tau^2 / 2 on an interval of duration
2 (s_{i+1} - s_i) / (s_dot_i + s_dot_{i+1}), and the path piece is a polynomial in s, so q(t) = q(s(t)) is a
polynomial of degree 2 M in tau, computed by composition: the returned Trajectory *is* the discrete solution
(no fitting error). q and q_dot are continuous, q_ddot jumps with u at the grid points (continuity order 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajopt.core.errors import InfeasibleError, InvalidInputError
from trajopt.core.result import ConstraintSet
from trajopt.core.trajectory import Trajectory, compose_path_profile

from .path import JointPath

DEFAULT_N_SUB = 2  # torque check sub-intervals per grid interval (rows at both ends and the midpoint)
KNOT_JUMP_TOLERANCE = 1e-12  # relative jump of q', q'' at a knot below which one-sided values are not needed
ROUND_OFF_RELATIVE = 1e-12  # torque-row coefficients below this times their joint's largest are set to 0
MAX_SQUARED_PATH_SPEED = 1e8  # cap of x = s_dot^2 where no speed limit binds (q' = 0)
REST_TOLERANCE_RAD_S = 1e-12  # [rad/s] |q_dot| at a via point below which the trajectory stops there


@dataclass
class ToppDiagnostics:
    """What a time-optimal path parameterisation reports (TOPP-RA and convex TOPP alike).

    Attributes:
        solver: the solver and its version.
        status: the solver's return code or status.
        path: the path's name.
        n_intervals: grid intervals.
        n_sub: torque check sub-intervals per grid interval.
        torque_margin, speed_margin: limit tightening fractions used in the solve.
        profile_duration_s: sum of 2 h_i / (sqrt(x_i) + sqrt(x_i+1)) [s] (equals the trajectory's duration).
        coefficients_time_s: time of the constraint coefficients (batched dynamics) [s].
        parameterisation_time_s: time of the solver proper [s].
        reconstruct_time_s: time of the exact reconstruction q(s(t)) [s].
        grid: the s grid, (N + 1,).
        x: squared path speed at the grid points, (N + 1,).
        iterations: solver iterations (convex solver; None for TOPP-RA).
        objective_s: the solver's objective [s] (convex solver).
        one_sided_knots: grid points where the path's derivatives jump (rows use the left-hand values there).
        grid_request: the grid size asked for (the grid adds the path's knots and via parameters).
        source_duration_s: duration of the re-timed trajectory [s] (re-timing only).
        time_scale: factor by which the registered method slowed the parameterisation uniformly so that it
            passes the shared validator between the grid's check points (1: it passed as solved).
    """

    solver: str
    status: str
    path: str
    n_intervals: int
    n_sub: int
    torque_margin: float
    speed_margin: float
    profile_duration_s: float
    coefficients_time_s: float
    parameterisation_time_s: float
    reconstruct_time_s: float
    grid: np.ndarray
    x: np.ndarray
    iterations: int | None = None
    objective_s: float | None = None
    one_sided_knots: int = 0
    grid_request: int | None = None
    source_duration_s: float | None = None
    time_scale: float = 1.0


@dataclass
class PathDynamics:
    """Torque rows per interval: tau = A u_i + B x_i + C at the R check points of interval i.

    Attributes:
        grid: s values, shape (N + 1,).
        theta: check-point fractions of an interval, shape (R,), 0 and 1 included.
        A, B, C: shape (N, R, n) [N m]: A = m(s) + 2 theta h_i c(s), B = c(s), C = g(s) at s = s_i + theta h_i.
        dq: q'(s_i) at the grid points, shape (N + 1, n) [rad].
    """

    grid: np.ndarray
    theta: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    dq: np.ndarray


def one_sided_knots(path: JointPath, grid: np.ndarray) -> np.ndarray:
    """Boolean mask of grid points where q' or q'' of the path differ between the left and the right side."""
    interior = np.zeros(len(grid), dtype=bool)
    knots = np.isin(grid, path.breakpoints[1:-1])
    if not np.any(knots):
        return interior
    s = grid[knots]
    jump = np.zeros(len(s))
    lefts, rights = path.evaluate_upto(s, 2, side="left"), path.evaluate_upto(s, 2, side="right")
    for left, right in zip(lefts[1:], rights[1:], strict=True):
        scale = 1.0 + np.max(np.abs(right))
        jump = np.maximum(jump, np.max(np.abs(left - right), axis=1) / scale)
    interior[np.flatnonzero(knots)[jump > KNOT_JUMP_TOLERANCE]] = True
    return interior


@dataclass
class CheckPoints:
    """The distinct path states at which torques are imposed, and where each interval's rows take them from.

    Attributes:
        q, dq, ddq: path states (P, n) (one-sided q', q'' at knots where they jump).
        index: shape (N, R): row r of interval i uses state index[i, r].
        theta: shape (R,): fractions of the interval, 0 (s_i, right side) ... 1 (s_{i+1}, left side).
    """

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    index: np.ndarray
    theta: np.ndarray


def check_points(path: JointPath, grid: np.ndarray, n_sub: int) -> CheckPoints:
    """States at the grid points and at ``n_sub - 1`` interior points of every interval (both ends included)."""
    if int(n_sub) < 1:
        raise InvalidInputError(f"{path.name}: need at least 1 torque check sub-interval, got {n_sub}")
    n_sub = int(n_sub)
    N = len(grid) - 1
    theta = np.linspace(0.0, 1.0, n_sub + 1)
    h = np.diff(grid)
    sided = np.flatnonzero(one_sided_knots(path, grid))
    interior = (grid[:-1, None] + theta[None, 1:-1] * h[:, None]).ravel()
    s_right = np.concatenate([grid, interior])
    q_r, dq_r, ddq_r = path.evaluate_upto(s_right, 2)
    _, dq_l, ddq_l = path.evaluate_upto(grid[sided], 2, side="left")
    # the one-sided states' configurations are the knots' own (q is continuous): the right-hand value, as before
    q = np.vstack([q_r, q_r[sided]])
    dq, ddq = np.vstack([dq_r, dq_l]), np.vstack([ddq_r, ddq_l])
    index = np.empty((N, n_sub + 1), dtype=int)
    index[:, 0] = np.arange(N)
    index[:, 1:-1] = N + 1 + np.arange(N * (n_sub - 1)).reshape(N, n_sub - 1)
    index[:, -1] = np.arange(1, N + 1)
    ends = sided >= 1  # a one-sided knot k ends interval k - 1 (the start of the grid ends none)
    index[sided[ends] - 1, -1] = len(s_right) + np.flatnonzero(ends)
    return CheckPoints(q, dq, ddq, index, theta)


def stage_rows(points: CheckPoints, grid: np.ndarray, m, c, g) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows (A, B, C), each (N, R, n), from (m, c, g) at the check points: tau = A u_i + B x_i + C.

    Coefficients below ``ROUND_OFF_RELATIVE`` times their joint's largest are round-off (e.g. a joint that does
    not move) and are set to zero: left in, they make nearly degenerate rows for the LP solvers.
    """
    two_theta_h = 2.0 * points.theta[None, :, None] * np.diff(grid)[:, None, None]
    M, Cc, G = m[points.index], c[points.index], g[points.index]
    A = M + two_theta_h * Cc
    for X in (A, Cc):
        X[np.abs(X) <= ROUND_OFF_RELATIVE * np.max(np.abs(X), axis=(0, 1), keepdims=True)] = 0.0
    return A, Cc, G


def rest_mask(path: JointPath, grid: np.ndarray) -> np.ndarray:
    """Grid points where s_dot = 0 is imposed: both ends (rest) and the path's stationary points (q' = 0).

    At a stationary point the torque rows do not bound s_dot (m = c = 0 when q' = q'' = 0), and a large s_dot
    there makes the torque overshoot between grid points; stopping in s costs no motion (q_dot = q' s_dot = 0
    anyway) and, with the geometric grid refinement of :meth:`JointPath.grid`, a negligible time.
    """
    mask = np.isin(grid, path.stationary_parameters())
    mask[0] = mask[-1] = True
    return mask


def torque_coefficients(robot, q, dq, ddq) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(m, c, g) rows [N m] for stacked path states (N, n), from the robot's batched motor inverse dynamics."""
    return robot.path_torque_coefficients_batch(q, dq, ddq)


def grid_gravity(dyn: PathDynamics) -> np.ndarray:
    """The gravity torques at the grid points (N + 1, n), read from the rows (C at each interval's ends)."""
    return np.vstack([dyn.C[:, 0, :], dyn.C[-1:, -1, :]])


def path_dynamics(robot, path: JointPath, grid: np.ndarray, n_sub: int) -> PathDynamics:
    """Torque rows of the path on the grid, ``n_sub`` sub-intervals per interval (one-sided at knots)."""
    pts = check_points(path, grid, n_sub)
    A, B, C = stage_rows(pts, grid, *torque_coefficients(robot, pts.q, pts.dq, pts.ddq))
    return PathDynamics(grid, pts.theta, A, B, C, pts.dq[:len(grid)])


def torque_limits(robot, margin: float) -> np.ndarray:
    """Motor torque limits used in the solve [N m]: tau_max (1 - margin)."""
    if not 0.0 <= margin < 1.0:
        raise InvalidInputError(f"torque margin must be in [0, 1), got {margin}")
    return np.asarray(robot.limits.tau_max_nm, dtype=float) * (1.0 - margin)


def speed_bounds(robot, dq: np.ndarray, margin: float) -> np.ndarray:
    """Upper bounds on x = s_dot^2 at the grid points from the joint speed limits, shape (N + 1,)."""
    vmax = np.asarray(robot.limits.qd_max_rad_s, dtype=float) * (1.0 - margin)
    with np.errstate(divide="ignore"):
        bound = np.where(np.abs(dq) > 0, (vmax / np.abs(dq)) ** 2, np.inf)
    return np.minimum(bound.min(axis=1), MAX_SQUARED_PATH_SPEED)


def check_statically_feasible(robot, path: JointPath, grid: np.ndarray, tau_lim_nm: np.ndarray,
                              gravity_nm: np.ndarray | None = None) -> None:
    """Raise :class:`InfeasibleError` if the gravity torque alone exceeds a limit somewhere on the grid.

    ``gravity_nm``: the gravity torques at the grid points (N + 1, n) when already computed (the rows of
    :func:`path_dynamics` hold them); otherwise one batched dynamics call.
    """
    G = robot.gravity_torque_batch(path.evaluate(grid)) if gravity_nm is None else gravity_nm
    ratio = np.abs(G) / tau_lim_nm
    if np.max(ratio) > 1.0:
        k, j = np.unravel_index(np.argmax(ratio), ratio.shape)
        raise InfeasibleError(f"{path.name}: the gravity torque of motor {j + 1} is {G[k, j]:.2f} N m at s = "
                              f"{grid[k]:.4f}, beyond its limit {tau_lim_nm[j]:.2f} N m: no motion along this path "
                              "can respect the torque limits; raise the limits or change the path")


def profile_duration_s(grid: np.ndarray, x: np.ndarray) -> float:
    """Duration [s] of the profile: sum of 2 (s_{i+1} - s_i) / (sqrt(x_i) + sqrt(x_{i+1}))."""
    sd = np.sqrt(np.clip(x, 0.0, None))
    return float(np.sum(2.0 * np.diff(grid) / (sd[:-1] + sd[1:])))


def reconstruct(path: JointPath, grid: np.ndarray, x: np.ndarray) -> Trajectory:
    """The trajectory q(t) = q(s(t)) of a squared-path-speed profile x on the grid (exact composition).

    Args:
        path: the path.
        grid: s values, shape (N + 1,), containing every path knot and via parameter.
        x: s_dot^2 at the grid points, shape (N + 1,), x_0 = x_N = 0 (rest), non-negative.
    """
    return compose_path_profile(path.breakpoints, path.coefficients, grid, x, path.via_parameters, name=path.name)



def uses_speed(constraint_set: ConstraintSet | str) -> bool:
    """True for ``torque+speed``."""
    return ConstraintSet(constraint_set) is ConstraintSet.TORQUE_SPEED
