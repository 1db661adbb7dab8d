"""Step 5 of the thesis planner: the rectification point (section 3.2.5; eqs. 3.16-3.17 for the point).

Code: the second loop of MOVELA (``tetreault_asea.F`` lines 946-1009) and STEP6 (lines 1597-1630). After the
first loop has converged, every MOVEL segment is tested: the hand pose of the planned trajectory at half the
segment time is compared with the rectification point of step 1; when it lies farther from the straight line
(position or orientation part) than the rectification point, the segment gets the point: the non-limiting
joints go through its inverse kinematics at half time, with the speed there interpolated from the segment
model, each half coordinated by STEP5 (six sub-segments), and the segment is re-scaled by step 6.

The orientation part of the test compares, as the listing does, the roll-pitch-yaw of the forward kinematics
as FORKIN returns them (roll and yaw in (-pi, pi], pitch in [-pi/2, pi/2]; the robot's ``hand_position_rpy``
gives the same) with the line between the via-point angles reduced into [0, 2 pi): for the pitch of 135 deg of
the thesis task every segment is then at about 4.4 rad from its line, and every MOVEL segment is rectified. A
faithful reproduction of the listing, not what the text means (a distance of orientations).
"""

from __future__ import annotations

import numpy as np

from .coordination import step4_coordinate
from .segment import N_SUB, SegmentModel, sub_segment_state
from .shape import _unit


def mid_time_state(model: SegmentModel, j: int, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(TL, TDL): joint angles [rad] at half the segment time, and the speeds [rad/s] interpolated there.

    TL is the quartic of the sub-segment containing duration_s / 2; TDL interpolates linearly between the
    sub-segment's start and end speeds (MOVELA's loop 150).
    """
    nq = model.nq
    tl, tdl = np.zeros(nq), np.zeros(nq)
    half = duration_s / 2.0
    for i in range(nq):
        k, time = -1, 0.0
        while time < half and k < N_SUB - 1:
            k += 1
            time += 2.0 * float(model.T[i, j, k])
        t = float(model.T[i, j, k])
        dtime = 2.0 * t - (time - half)
        tl[i] = sub_segment_state(model, i, j, k, -t + dtime)[0]
        c4 = model.end_state(i, j, k)[1]
        c = float(model.C[i, j, k])
        tdl[i] = (c4 - c) * dtime / (2.0 * t) + c if t > 0.0 else c4
    return tl, tdl


def deviation_from_line(robot, q: np.ndarray, pose_a: np.ndarray, pose_b: np.ndarray) -> np.ndarray:
    """Distances of the hand pose at q from the straight line pose_a -> pose_b: (position [m], orientation [rad])."""
    pos, rpy_deg = robot.hand_position_rpy(q)
    x = np.r_[pos, np.radians(rpy_deg)]
    out = np.zeros(2)
    for p, sl in enumerate((slice(0, 3), slice(3, 6))):
        out[p] = float(np.linalg.norm(np.cross(_unit(pose_b[sl] - pose_a[sl]), x[sl] - pose_a[sl])))
    return out


def step5_add_rectification_point(model: SegmentModel, j: int, limiting_joint: int, duration_s: float,
                                  q_rect: np.ndarray, qd_rect: np.ndarray) -> None:
    """STEP6: the non-limiting joints through q_rect [rad] at half time with speed qd_rect [rad/s].

    Each half is coordinated by STEP5 in step-5 mode (sub-segments 0-2, then 3-5); when the second half had to
    move the rectification point (``moved_point``), the first half is coordinated again.
    """
    for i in range(model.nq):
        if i != limiting_joint:
            model.A[i, j, 3] = q_rect[i]
            model.C[i, j, 3] = qd_rect[i]
        step4_coordinate(model, i, j, 0, True, limiting_joint, duration_s)
        moved_point, _ = step4_coordinate(model, i, j, 3, True, limiting_joint, duration_s)
        if moved_point:
            step4_coordinate(model, i, j, 0, True, limiting_joint, duration_s)
