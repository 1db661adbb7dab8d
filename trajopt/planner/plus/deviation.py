"""Rectification points: the thesis's step 5 and improvement 3, a bound on the deviation (seed line 1157).

The deviation of a MOVEL segment is the largest distance of the hand from the straight line between its via
points, on dense samples of the path (the validator's measure, :func:`trajopt.core.validation.segment_deviation_m`;
the final timing keeps the path, so it is the trajectory's too). The thesis (step 5) adds at most one point per
segment, eq. 3.17's, when the hand at mid-segment is farther from the line than that point. Improvement 3 adds
points until the deviation is within a bound: each at the segment's worst sample, placed on the line at that
sample's projection and moved a fraction of the bound back towards the hand (the tube is used, not only its
axis), with the inverse kinematics nearest the path there and the joint unit velocity of the line's direction
(eq. 3.15 on the segment's position and orientation directions).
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


def _knot_before(knots: Knots, path: Trajectory, s: float) -> int:
    return int(np.clip(np.searchsorted(path.breakpoints_s, s, side="right") - 1, 0, knots.n_knots - 2))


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


def bound_rectification(robot, shape: ShapeConstraints, knots: Knots, path: Trajectory, bound_m: float,
                        offset: float, cap: int, deviations=None) -> tuple[Knots, list[int]]:
    """Improvement 3: one point in every MOVEL segment whose deviation exceeds ``bound_m``.

    Returns the knots and the segments (0-based) that got a point (empty: every segment within the bound, or at
    its cap). A point whose inverse kinematics fails is tried on the line itself, then at the segment's middle.
    """
    from ...core.errors import JointLimitError, UnreachablePoseError

    dev = segment_deviations(robot, path, shape.poses[:, :3]) if deviations is None else deviations
    counts = knots.rectification_count()
    added = []
    for j in reversed(range(len(dev))):
        d, s, hand, lam = dev[j]
        if shape.commands[j] is not Command.MOVEL or d <= bound_m or counts[j] >= cap:
            continue
        line = shape.poses[j] + lam * (shape.poses[j + 1] - shape.poses[j])
        q_ref = path.q([s])[0]
        for pose in (np.r_[line[:3] + offset * bound_m * _unit(hand - line[:3]), line[3:]], line,
                     0.5 * (shape.poses[j] + shape.poses[j + 1])):
            try:
                q = robot.inverse_kinematics(pose[:3], np.degrees(pose[3:]), point_name=f"rectification point of "
                                             f"segment {j + 1}", q_ref=q_ref)
            except (JointLimitError, UnreachablePoseError):
                continue
            e, _ = joint_unit_velocity(robot, q, line_direction(shape, j))
            knots = knots.insert(_knot_before(knots, path, s), q, e, pose, "line")
            added.append(j)
            break
    return knots, sorted(added)
