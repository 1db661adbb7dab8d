"""The one check of via points given in joint space, used by the task loader and every method.

Via points arrive as an array (n_points, nq) [rad]; :func:`check_joint_points` returns them as floats or raises
:class:`~trajopt.core.errors.InvalidInputError` / :class:`~trajopt.core.errors.JointLimitError` naming the point
(1-based), the joint and the limit, in degrees for revolute joints as task files write them.
"""

from __future__ import annotations

import numpy as np

from .errors import InfeasibleError, InvalidInputError, JointLimitError, fmt_number
from .robots.joints import fmt_joint, fmt_joint_range

# [rad] consecutive via points closer than this on every joint are the same point: a segment that short has no
# meaningful timing (the planner's profiles degenerate, e.g. points 1e-6 deg apart)
SAME_POINT_TOLERANCE_RAD = 1e-6
LIMIT_SLACK_RAD = 1e-12  # [rad] round-off allowed beyond a position limit (an IK solution on the limit)


def outside_limits(robot, q: np.ndarray) -> np.ndarray:
    """Mask of the entries of q [rad] ((nq,) or (n_points, nq)) beyond the robot's position limits (round-off aside)."""
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    return (q < lo - LIMIT_SLACK_RAD) | (q > hi + LIMIT_SLACK_RAD)


def same_point(q_a: np.ndarray, q_b: np.ndarray) -> bool:
    """True when two configurations [rad] are the same via point (every joint within SAME_POINT_TOLERANCE_RAD)."""
    return bool(np.all(np.abs(np.asarray(q_b) - np.asarray(q_a)) < SAME_POINT_TOLERANCE_RAD))


def check_joint_points(robot, joint_points, *, who: str = "via points", check_limits: bool = True,
                       min_points: int = 2) -> np.ndarray:
    """Return the via points [rad] as a float array (n_points, nq) after checking them.

    Args:
        robot: the robot (its ``nq`` and position limits).
        joint_points: the via points [rad], (n_points, nq).
        who: who checks (a method's name), for the messages.
        check_limits: refuse a point outside the joint position limits.
        min_points: the fewest points accepted.

    Raises:
        InvalidInputError: wrong shape, a non-finite value, too few points, two consecutive identical points.
        JointLimitError: a point outside the joint position limits.
    """
    try:
        q = np.asarray(joint_points, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{who}: the via points must be numbers, (n_points, {robot.nq}) [rad]") from None
    if q.ndim != 2 or q.shape[1] != robot.nq:
        raise InvalidInputError(f"{who}: the via points must have shape (n_points, {robot.nq}) [rad], got "
                                f"shape {q.shape}")
    if len(q) < min_points:
        raise InvalidInputError(f"{who}: need at least {min_points} via points, got {len(q)}")
    bad = np.argwhere(~np.isfinite(q))
    if bad.size:
        k, i = bad[0]
        raise InvalidInputError(f"{who}: point {k + 1}, joint {i + 1} is {fmt_number(q[k, i])}; give finite values")
    if check_limits:
        lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
        out = np.argwhere(outside_limits(robot, q))
        if out.size:
            k, i = out[0]
            raise JointLimitError(f"{who}: point {k + 1}: joint {i + 1} = {fmt_joint(robot, i, q[k, i])} is outside "
                                  f"{fmt_joint_range(robot, i, lo[i], hi[i])}")
    same = [k for k in range(len(q) - 1) if same_point(q[k], q[k + 1])]
    if same:
        k = same[0]
        raise InvalidInputError(f"{who}: point {k + 2} is identical to point {k + 1} (segment {k + 1} has zero "
                                "length); remove one of them")
    return q


def check_rest_gravity(robot, joint_points: np.ndarray, *, who: str = "", rest_points=None,
                       torque_margin: float = 0.0) -> None:
    """Raise :class:`InfeasibleError` if gravity alone at a rest point exceeds a motor's torque limit.

    A motion at rest at a via point holds the robot there against gravity: no trajectory through it keeps a
    torque limit below that point's gravity torque (Table A.1's check in the thesis's program). A transcription
    alone would accept a start where the arm falls (an acceleration at t = 0 that meets gravity), but the robot
    could not have been held there before it.

    Args:
        robot: the robot (its ``gravity_torque`` and torque limits).
        joint_points: the via points [rad], (n_points, nq), already checked.
        who: the method, for the message (empty: none).
        rest_points: indices of the points where the motion is at rest (default: the first and the last).
        torque_margin: fraction by which the method tightens the limits (the message then says so).
    """
    q = np.asarray(joint_points, float)
    tau_max = np.asarray(robot.limits.tau_max_nm, float)
    limit = tau_max * (1.0 - torque_margin)
    for k in (0, len(q) - 1) if rest_points is None else rest_points:
        g = np.asarray(robot.gravity_torque(q[k]), float)
        bad = np.flatnonzero(np.abs(g) > limit)
        if bad.size:
            i = int(bad[0])
            head = (f"{who}: " if who else "") + (f"via point {k + 1} (at rest): motor {i + 1} gravity torque "
                                                  f"{g[i]:.2f} N m exceeds its limit {tau_max[i]:g} N m")
            if np.abs(g[i]) > tau_max[i]:
                raise InfeasibleError(f"{head}; raise the torque limit or move the point")
            raise InfeasibleError(f"{head} tightened by torque_margin {fmt_number(torque_margin)} to {limit[i]:.2f} "
                                  "N m; lower torque_margin")
