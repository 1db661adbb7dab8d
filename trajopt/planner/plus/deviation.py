"""Rectification points: the thesis's step 5 and improvement 3, a bound on the deviation (seed line 1157).

The deviation of a MOVEL segment is the largest distance of the hand from the straight line between its via
points, on dense samples of the path (the validator's measure, :func:`trajopt.core.validation.segment_deviation_m`;
the final timing keeps the path, so it is the trajectory's too). The thesis (step 5) adds at most one point per
segment, eq. 3.17's, when the hand at mid-segment is farther from the line than that point. Improvement 3 adds
points until the deviation is within a bound: each at the segment's worst sample, placed on the line at that
sample's projection and moved a fraction of the bound back towards the hand (the tube is used, not only its
axis), with the inverse kinematics nearest the path there and the joint unit velocity of the line's direction
(eq. 3.15 on the segment's position and orientation directions), or, by default, with the orientation free (the
bound is on the position; :func:`bound_rectification`).
"""

from __future__ import annotations

import numpy as np

from ...core.tasks import Command
from ...core.trajectory import Trajectory
from ...core.validation import segment_deviation_m
from ..shape import ShapeConstraints, joint_unit_velocity
from .path import Knots

SAMPLES_PER_TRANSITION = 20  # nominal-time samples per transition for the deviation during planning


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else np.zeros_like(v)


def line_direction(shape: ShapeConstraints, j: int) -> np.ndarray:
    """The generalised Cartesian direction of segment j's line: unit position part, unit orientation part (6,)."""
    d = shape.poses[j + 1] - shape.poses[j]
    return np.r_[_unit(d[:3]), _unit(d[3:])]


def segment_deviations(robot, path: Trajectory, via_xyz: np.ndarray, samples: np.ndarray | None = None):
    """Per segment: (largest distance [m], its sample time [s], hand position there, line parameter in [0, 1]).

    ``samples``: times to sample (default SAMPLES_PER_TRANSITION per transition of the path, knots included).
    """
    if samples is None:
        b = path.breakpoints_s
        samples = np.unique(np.concatenate([np.linspace(b[k], b[k + 1], SAMPLES_PER_TRANSITION + 1)
                                            for k in range(len(b) - 1)]))
    hand = robot.hand_positions(path.q(samples))
    vt = path.via_times_s
    out = []
    for j in range(len(vt) - 1):
        sel = np.flatnonzero((samples >= vt[j]) & (samples <= vt[j + 1]))
        d = segment_deviation_m(hand[sel], via_xyz[j], via_xyz[j + 1])
        i = int(np.argmax(d))
        chord = via_xyz[j + 1] - via_xyz[j]
        lam = float(np.clip((hand[sel[i]] - via_xyz[j]) @ chord / max(float(chord @ chord), 1e-300), 0.0, 1.0))
        out.append((float(d[i]), float(samples[sel[i]]), hand[sel[i]], lam))
    return out


KNOT_MATCH_RAD = 1e-7  # [rad] a breakpoint of a timed trajectory is a knot when every joint is this close to it


def knot_times_s(knots: Knots, path: Trajectory) -> np.ndarray:
    """The time of every knot on ``path`` [s], shape (K + 1,).

    On the nominal-time path the knots are its breakpoints. The timed trajectory has a breakpoint at every grid
    point of its timing, the knots among them (:func:`~trajopt.planner.plus.timing.time_grid`): each knot is the
    first breakpoint after the previous knot's where the path is at the knot's joint vector.
    """
    b = path.breakpoints_s
    if len(b) == knots.n_knots:
        return b.copy()
    Q = path.q(b)
    out = np.empty(knots.n_knots)
    i = 0
    for k in range(knots.n_knots):
        far = np.max(np.abs(Q[i:] - knots.q[k]), axis=1)
        hits = np.flatnonzero(far <= KNOT_MATCH_RAD)
        i += int(hits[0]) if hits.size else int(np.argmin(far))
        out[k] = b[i]
    return out


def _knot_before(knots: Knots, path: Trajectory, s: float, times: np.ndarray | None = None) -> int:
    """The knot that starts the transition holding time s of ``path``."""
    t = knot_times_s(knots, path) if times is None else times
    return int(np.clip(np.searchsorted(t, s, side="right") - 1, 0, knots.n_knots - 2))


def thesis_rectification(robot, shape: ShapeConstraints, knots: Knots, path: Trajectory) -> tuple[Knots, list[int]]:
    """Step 5: eq. 3.17's point in every MOVEL segment whose mid-time hand position is farther from its line.

    Returns the knots and the rectified segments (0-based).
    """
    vt = path.via_times_s
    via_xyz = shape.poses[:, :3]
    rectified = []
    for j in reversed(range(len(vt) - 1)):
        if shape.commands[j] is not Command.MOVEL:
            continue
        mid = 0.5 * (vt[j] + vt[j + 1])
        hand = robot.hand_positions(path.q([mid]))
        if float(segment_deviation_m(hand, via_xyz[j], via_xyz[j + 1])[0]) <= shape.rectification_distance_m[j, 0]:
            continue
        q = shape.rectification_q_of(j)
        e, _ = joint_unit_velocity(robot, q, line_direction(shape, j))
        knots = knots.insert(_knot_before(knots, path, mid), q, e, shape.rectification_pose[j], "thesis")
        rectified.append(j)
    return knots, sorted(rectified)


POSITION_IK_TOLERANCE_M = 1e-9  # [m] hand position error at which the position-only IK stops
POSITION_IK_MAX_ITERATIONS = 60
DISTINCT_KNOT_RAD = 1e-3  # [rad] a new knot closer than this to a neighbour (every joint) is not inserted
POSITION_IK_LIMIT_MARGIN = 0.01  # fraction of a joint's range kept free at both ends: a knot at a limit overshoots
POSITION_IK_DAMPING = 1e-6  # damping of the least-squares steps (squared, in m^2 units of J J^T)


def position_ik(robot, position_m: np.ndarray, q_ref: np.ndarray) -> np.ndarray | None:
    """A joint vector within the limits putting the hand at ``position_m`` [m], near ``q_ref`` [rad]; None if none.

    The orientation is free: damped least-squares steps of minimum joint norm from ``q_ref`` on the position part
    of the hand Jacobian, so a redundant arm (6 joints, 3 equations) stays near the joint-space path it starts
    from instead of following an interpolated orientation through a wrist singularity.
    """
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    margin = POSITION_IK_LIMIT_MARGIN * (hi - lo)
    lo, hi = lo + margin, hi - margin
    q = np.clip(np.asarray(q_ref, dtype=float), lo, hi)
    for _ in range(POSITION_IK_MAX_ITERATIONS):
        err = np.asarray(position_m, dtype=float) - robot.forward_kinematics(q)[:3, 3]
        if float(np.linalg.norm(err)) <= POSITION_IK_TOLERANCE_M:
            return q
        J = np.asarray(robot.hand_jacobian(q), dtype=float)[:3]
        step = J.T @ np.linalg.solve(J @ J.T + POSITION_IK_DAMPING * np.eye(3), err)
        q = np.clip(q + step, lo, hi)
    return None


def _free_orientation_direction(robot, q: np.ndarray, line_unit: np.ndarray, chord_rad: np.ndarray) -> np.ndarray:
    """Joint unit velocity at q moving the hand along the line (minimum norm) plus the joint chord's null-space part."""
    J = np.asarray(robot.hand_jacobian(q), dtype=float)[:3]
    Jp = np.linalg.pinv(J)
    along = Jp @ line_unit
    null = chord_rad - Jp @ (J @ chord_rad)
    scale = float(np.linalg.norm(J @ chord_rad)) or 1.0  # the hand speed the chord gives, as the line's
    return _unit(along * scale + null)


def bound_rectification(robot, shape: ShapeConstraints, knots: Knots, path: Trajectory, bound_m: float,
                        offset: float, cap: int, deviations=None, free_orientation: bool = True
                        ) -> tuple[Knots, list[int]]:
    """Improvement 3: one point in every MOVEL segment whose deviation exceeds ``bound_m``.

    The point's hand position is on the line at the worst sample's projection, moved ``offset`` of the bound
    towards the hand. With ``free_orientation`` (the default) its orientation is free: the joint vector is the
    position-only IK nearest the joint-space line between the neighbouring knots (:func:`position_ik`), its
    direction the joint velocity moving the hand along the line plus the segment's joint chord in the Jacobian's
    null space. Otherwise, or when that fails or lands on a neighbouring knot, the point takes the line's
    interpolated orientation (the thesis's MOVEL: position and orientation along the line) with the IK nearest
    the path there, and is tried on the line itself, then at the segment's middle. Measured (5 cm bound, the
    reliability campaign's tasks, one run, same code otherwise): UR5, the first 50, 25 plan against 13 with the
    interpolated orientation; Panda, the first 40, 37 against 14 (the whole campaign:
    ``experiments/reliability/README.md``). On a UR5 segment the interpolated orientation took the wrist to 15 deg
    from its singularity (q5 = -165 deg, joint steps of 56 deg per 5 % of the line), and each point added there
    made the deviation worse (39 -> 124 cm).

    Returns the knots and the segments (0-based) that got a point (empty: every segment within the bound, or at
    its cap).
    """
    from ...core.errors import JointLimitError, UnreachablePoseError

    dev = segment_deviations(robot, path, shape.poses[:, :3]) if deviations is None else deviations
    counts = knots.rectification_count()
    # the knots' times on the path, once: the segments are visited last first, so a point inserted for one leaves
    # the indices (and times) of the knots before it unchanged
    b = knot_times_s(knots, path)
    added = []
    for j in reversed(range(len(dev))):
        d, s, hand, lam = dev[j]
        if shape.commands[j] is not Command.MOVEL or d <= bound_m or counts[j] >= cap:
            continue
        line = shape.poses[j] + lam * (shape.poses[j + 1] - shape.poses[j])
        k = _knot_before(knots, path, s, b)
        f = float(np.clip((s - b[k]) / max(b[k + 1] - b[k], 1e-300), 0.0, 1.0))
        q_lin = (1.0 - f) * knots.q[k] + f * knots.q[k + 1]  # the joint-space line between the neighbouring knots
        target = line[:3] + offset * bound_m * _unit(hand - line[:3])
        q = position_ik(robot, target, q_lin) if free_orientation else None
        if q is not None and min(np.max(np.abs(q - knots.q[k])), np.max(np.abs(q - knots.q[k + 1]))) \
                < DISTINCT_KNOT_RAD:  # on a neighbouring knot: it would make a transition of zero length
            q = None
        if q is not None:
            chord = shape.joint_points[j + 1] - shape.joint_points[j]
            e = _free_orientation_direction(robot, q, _unit(shape.poses[j + 1, :3] - shape.poses[j, :3]), chord)
            xyz, rpy_deg = robot.hand_position_rpy(q)  # the pose the point has (its orientation is not the line's)
            pose = np.r_[xyz, np.radians(rpy_deg)]
            knots = knots.insert(k, q, e, pose, "line")
            added.append(j)
            continue
        q_ref = path.q([s])[0]
        for pose in (np.r_[line[:3] + offset * bound_m * _unit(hand - line[:3]), line[3:]], line,
                     0.5 * (shape.poses[j] + shape.poses[j + 1])):
            try:
                q = robot.inverse_kinematics(pose[:3], np.degrees(pose[3:]), point_name=f"rectification point of "
                                             f"segment {j + 1}", q_ref=q_ref)
            except (JointLimitError, UnreachablePoseError):
                continue
            e, _ = joint_unit_velocity(robot, q, line_direction(shape, j))
            knots = knots.insert(k, q, e, pose, "line")
            added.append(j)
            break
    return knots, sorted(added)
