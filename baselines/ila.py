"""ILA: Paul's linear joint interpolation with symmetric quartic blends (thesis annex E, seed lines 1326-1387).

Per segment j the slowest joint at its speed limit sets the time, ``T_j = max(max_i |dq_ij| / qd_max_i, 2 T_acc)``;
every joint moves at constant speed ``dq_ij / T_j`` between blends, and a blend of duration ``2 T_acc`` centred on
the nominal time of each point joins the incoming speed ``v_in`` to the outgoing speed ``v_out`` with annex E's
quartic: with ``h = (t - t_k + T_acc) / (2 T_acc)``, ``q* = q_k - v_in T_acc``, ``Delta* = q* - q_k`` and
``Phi = v_out T_acc + Delta*``, ``q(h) = [Phi (2 - h) h^2 - 2 Delta*] h + q*``. Position, speed and acceleration
are continuous (q_ddot is zero at both ends of a blend). The arm therefore misses every intermediate point it
does not stop at, by ``3/16 |v_out - v_in| T_acc`` per joint at the nominal time.

Motions start and end at rest: the first and last points are blends from and to zero speed, so a rest-to-rest
motion over points q_0..q_m lasts ``sum_j T_j + 2 T_acc`` (half a blend before the first nominal time, half after
the last). A stop at an intermediate point ends one such motion and starts the next, so each stop adds exactly
``2 T_acc``. ILA keeps the joint speed limits (constant speeds are at most qd_max and a blend's speed lies between
its end speeds) and nothing else: no motor torques, no joint position limits (blends cut corners).

Times against Table 4.2 (thesis task, T_acc = 0.2 s, 1.75 rad/s): here sum_j T_j = 1.852 s, and the motion
times are A 2.252 s, B 3.052 s, C 3.452 s. The thesis prints 3.05 s and 3.45 s for B and C (the full motion
time, as here) but 1.83 s for A, which is sum_j T_j without the two end half-blends. Its account of B ("three
points, each adding 2 T_acc") charges 2 T_acc to the added point passed without stopping, which annex E's
algorithm does not do; so its three times cannot all come from annex E under one timing convention. This module
follows annex E; ``diagnostics.sum_segment_times_s`` gives the figure comparable to the thesis's case A.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from trajopt.core.errors import InvalidInputError, fmt_number
from trajopt.core.joint_points import check_joint_points
from trajopt.core.result import ConstraintSet, Result, Status
from trajopt.core.trajectory import Trajectory

THESIS_T_ACC_S = 0.2  # [s] Table A.5 (seed lines 1497-1556) and section 4.2.1: transition half-time
MAX_T_ACC_S = 1e4  # [s] a blend of hours is a unit mistake (1e308 overflowed the blend's coefficients)
MIN_T_ACC_S = 1e-3  # [s] the validator's 1 ms sampling step (1e-12 s ended "not at rest" at 2.6e-9 rad/s)
MIN_SPEED_RAD_S = 1e-3  # [rad/s] slower is a unit mistake (1e-12 rad/s made a motion of 1e12 s, too long to sample)
MIN_PIECE_S = 1e-12  # [s] a constant-speed piece shorter than this (T_j = 2 T_acc exactly) is dropped
LIMITING_TIE_S = 1e-12  # [s] T_j within this of 2 T_acc counts as set by the blend floor


@dataclass
class IlaDiagnostics:
    """What ILA reports besides its trajectory.

    Attributes:
        t_acc_s: T_acc, half the blend duration [s].
        qd_max_rad_s: the joint speed limits used [rad/s].
        segment_times_s: T_j of every segment [s] (annex E step 1).
        segment_speeds_rad_s: constant joint speeds of every segment [rad/s], (n_segments, nq).
        limiting_joint: per segment, the 1-based joint at its speed limit, or 0 when T_j = 2 T_acc (blend floor).
        stop_at: indices of the points where the arm stops.
        added_points_at: indices of points added by the method (not task via points).
        n_motions: number of rest-to-rest motions.
        n_transitions: number of blends.
        point_times_s: instant at which each point is reported [s].
        nominal_point_times_s: blend centre of each point [s].
        sum_segment_times_s: sum_j T_j [s] (the figure comparable to the thesis's case A).
        time_between_nominal_ends_s: from the first to the last nominal point time [s].
        added_point_q_rad: the added point [rad] (thesis cases B and C), if any.
        added_point_source: where the added point comes from.
        thesis_case: ``A``, ``B`` or ``C`` when run by :func:`ila_thesis_cases`.
        enforces_torque_limits: always False: ILA keeps joint speeds only (no torques, no positions).
    """

    t_acc_s: float
    qd_max_rad_s: list[float]
    segment_times_s: list[float]
    segment_speeds_rad_s: list[list[float]]
    limiting_joint: list[int]
    stop_at: list[int]
    added_points_at: list[int]
    n_motions: int
    n_transitions: int
    point_times_s: list[float]
    nominal_point_times_s: list[float]
    sum_segment_times_s: float
    time_between_nominal_ends_s: float
    added_point_q_rad: list[float] | None = None
    added_point_source: str = ""
    thesis_case: str = ""
    enforces_torque_limits: bool = False


def blend_coefficients(q_k: np.ndarray, v_in: np.ndarray, v_out: np.ndarray, t_acc_s: float) -> np.ndarray:
    """Local monomial coefficients (n, 5) in tau = t - (t_k - T_acc) of annex E's blend at point q_k.

    Expanding annex E's quartic in tau = 2 T_acc h gives
    ``q = q* + v_in tau + (v_out - v_in) (tau^3 / (4 T_acc^2) - tau^4 / (16 T_acc^3))``.
    """
    dv = v_out - v_in
    q_star = q_k - v_in * t_acc_s
    zeros = np.zeros_like(q_k)
    return np.stack([q_star, v_in, zeros, dv / (4.0 * t_acc_s ** 2), -dv / (16.0 * t_acc_s ** 3)], axis=-1)


def segment_times(joint_points: np.ndarray, qd_max_rad_s: np.ndarray, t_acc_s: float):
    """Annex E step 1: segment times T_j [s] and what sets each (joint number 1..n, or 0 for the 2 T_acc floor)."""
    t_joint = np.abs(np.diff(joint_points, axis=0)) / qd_max_rad_s  # (n_seg, n) [s]
    t_speed = t_joint.max(axis=1)
    times = np.maximum(t_speed, 2.0 * t_acc_s)
    limiting = np.where(t_speed > 2.0 * t_acc_s + LIMITING_TIE_S, np.argmax(t_joint, axis=1) + 1, 0)
    return times, limiting


def _check_inputs(robot, joint_points, t_acc_s, qd_max_rad_s, stop_at, added_points_at):
    q = check_joint_points(robot, joint_points, who="ILA")
    nq = robot.nq
    if not (np.isfinite(t_acc_s) and MIN_T_ACC_S <= t_acc_s <= MAX_T_ACC_S):
        raise InvalidInputError(f"ILA: t_acc_s must be a time in [{MIN_T_ACC_S:g}, {MAX_T_ACC_S:g}] s (Table A.5: "
                                f"0.2 s), got {fmt_number(t_acc_s)}")
    qd = robot.limits.qd_max_rad_s if qd_max_rad_s is None else qd_max_rad_s
    qd = np.broadcast_to(np.asarray(qd, dtype=float), (nq,)).copy() if np.ndim(qd) == 0 else np.asarray(qd, float)
    if qd.shape != (nq,):
        raise InvalidInputError(f"ILA: qd_max_rad_s must be a scalar or have shape ({nq},), got {qd_max_rad_s!r}")
    ok = np.isfinite(qd) & (qd >= MIN_SPEED_RAD_S)
    if not np.all(ok):
        i = int(np.argmax(~ok))
        raise InvalidInputError(f"ILA: qd_max_rad_s: the speed limit of joint {i + 1} must be finite and >= "
                                f"{MIN_SPEED_RAD_S:g} rad/s, got {fmt_number(qd[i])}")
    interior = range(1, len(q) - 1)
    stops = sorted({int(k) for k in stop_at})
    added = sorted({int(k) for k in added_points_at})
    for name, idx in (("stop_at", stops), ("added_points_at", added)):
        bad = [k for k in idx if k not in interior]
        if bad:
            raise InvalidInputError(f"ILA: {name} index {bad[0]} is not an intermediate point (valid: 1..{len(q) - 2})")
    return q, qd, stops, added


def plan_ila(robot, joint_points, *, t_acc_s: float = THESIS_T_ACC_S, qd_max_rad_s=None,
             stop_at: Sequence[int] = (), added_points_at: Sequence[int] = ()) -> Result:
    """Plan Paul's linear joint interpolation through joint points, at rest at both ends.

    Args:
        robot: a :class:`~trajopt.core.robots.SerialRobot` (only ``nq`` and ``limits`` are used: ILA ignores dynamics).
        joint_points: points in joint space [rad], shape (n_points, nq), n_points >= 2.
        t_acc_s: T_acc [s], half the blend duration (annex E; 0.2 s in Table A.5).
        qd_max_rad_s: joint speed limits [rad/s], scalar or (nq,); default ``robot.limits.qd_max_rad_s``.
        stop_at: indices (0-based, intermediate points only) of points where the arm stops; it visits those.
        added_points_at: indices of points added by the method (e.g. a rectification point) rather than task
            via points: they shape the motion, but the trajectory's ``via_times_s`` lists only the other points.

    Returns:
        A :class:`Result` (method ``"ila"``). ``trajectory.via_times_s``: 0 and the duration for the end
        points, the rest instant for a stop point, and the nominal time (blend centre) for a point passed by.

    Raises:
        InvalidInputError: bad shape, non-finite value, T_acc <= 0, speed limit <= 0, bad index.
    """
    t0 = time.perf_counter()
    q, qd_max, stops, added = _check_inputs(robot, joint_points, t_acc_s, qd_max_rad_s, stop_at, added_points_at)
    n_pts, nq = q.shape
    seg_t, limiting = segment_times(q, qd_max, t_acc_s)
    seg_v = np.diff(q, axis=0) / seg_t[:, None]  # constant joint speeds [rad/s]
    rest = np.zeros(nq)

    durations, coeffs = [], []
    point_time = np.zeros(n_pts)  # instant at which each point is reported
    nominal_time = np.zeros(n_pts)  # blend centre of each point
    clock = 0.0  # start time of the current piece [s]
    n_blends = 0
    for k in range(n_pts):
        first_of_motion = k == 0 or k in stops
        last_of_motion = k == n_pts - 1 or k in stops
        if k > 0:
            # constant-speed part of segment k-1: from the end of blend k-1 to the start of blend k
            h = seg_t[k - 1] - 2.0 * t_acc_s
            if h > MIN_PIECE_S:
                coeffs.append(np.stack([q[k - 1] + seg_v[k - 1] * t_acc_s, seg_v[k - 1]], axis=-1))
                durations.append(h)
                clock += h
        if last_of_motion and k > 0:  # blend into rest at q_k
            coeffs.append(blend_coefficients(q[k], seg_v[k - 1], rest, t_acc_s))
            durations.append(2.0 * t_acc_s)
            nominal_time[k] = clock + t_acc_s
            clock += 2.0 * t_acc_s
            point_time[k] = clock
            n_blends += 1
        if first_of_motion and k < n_pts - 1:  # blend out of rest at q_k
            coeffs.append(blend_coefficients(q[k], rest, seg_v[k], t_acc_s))
            durations.append(2.0 * t_acc_s)
            point_time[k] = clock
            nominal_time[k] = clock + t_acc_s if k == 0 else nominal_time[k]
            clock += 2.0 * t_acc_s
            n_blends += 1
        if not (first_of_motion or last_of_motion):  # passing blend, centred on the nominal time
            coeffs.append(blend_coefficients(q[k], seg_v[k - 1], seg_v[k], t_acc_s))
            durations.append(2.0 * t_acc_s)
            nominal_time[k] = point_time[k] = clock + t_acc_s
            clock += 2.0 * t_acc_s
            n_blends += 1

    pad = max(c.shape[1] for c in coeffs)
    coef = np.stack([np.pad(c, ((0, 0), (0, pad - c.shape[1]))) for c in coeffs])
    task_idx = [k for k in range(n_pts) if k not in added]
    traj = Trajectory.from_pieces(np.array(durations), coef, point_time[task_idx], continuity_order=2)
    traj.via_times_s[-1] = traj.duration_s  # exact, not a sum's round-off
    interior_task = task_idx[1:-1]
    stops_everywhere = all(k in stops for k in interior_task)
    n_motions = len(stops) + 1
    diagnostics = IlaDiagnostics(
        t_acc_s=float(t_acc_s), qd_max_rad_s=qd_max.tolist(), segment_times_s=seg_t.tolist(),
        segment_speeds_rad_s=seg_v.tolist(), limiting_joint=limiting.tolist(), stop_at=stops,
        added_points_at=added, n_motions=n_motions, n_transitions=n_blends, point_times_s=point_time.tolist(),
        nominal_point_times_s=nominal_time.tolist(), sum_segment_times_s=float(seg_t.sum()),
        time_between_nominal_ends_s=float(nominal_time[-1] - nominal_time[0]))
    return Result(method="ila", trajectory=traj, constraint_set=ConstraintSet.SPEED_ACCELERATION, status=Status.OK,
                      build_time_s=0.0, solve_time_s=time.perf_counter() - t0,
                      visits_via_points=stops_everywhere,
                      diagnostics=diagnostics)


# ----------------------------------------------------------------------------- the thesis's cases A, B, C
def midpoint_q(robot, joint_points, segment: int) -> np.ndarray:
    """Stand-in added point: IK of the Cartesian midpoint of a segment's straight line [rad].

    Position: the mean of the end hand positions; orientation: the mean of the end roll-pitch-yaw angles, each
    difference wrapped to (-180, 180] deg. Used only when step 1's rectification point is not wanted.
    """
    q = np.asarray(joint_points, dtype=float)
    p0, r0 = robot.hand_position_rpy(q[segment])
    p1, r1 = robot.hand_position_rpy(q[segment + 1])
    dr = (np.asarray(r1) - np.asarray(r0) + 180.0) % 360.0 - 180.0
    return robot.inverse_kinematics(0.5 * (np.asarray(p0) + np.asarray(p1)), np.asarray(r0) + 0.5 * dr,
                                    point_name=f"midpoint of segment {segment + 1}", q_ref=q[segment])


def ila_thesis_cases(robot, task, *, added_point, t_acc_s: float = THESIS_T_ACC_S,
                     qd_max_rad_s=None) -> dict[str, Result]:
    """Section 4.2.1's three ILA runs on a task: A (no stop), B (stops + added point), C (B, also stopping there).

    A: the task's points, no stop. B: stop at every intermediate point, and add one point inside the last
    segment, passed without stopping. C: as B, and stop at the added point too.

    Which added point: the thesis puts "un seul point au centre du dernier segment", after Taylor, and calls it a
    rectification point, but does not define it for ILA. The table (:mod:`trajopt.bench.rows`) gives the planner's
    rectification point of eq. 3.17 (step 1, shape factor 0.10, end directions of eq. 3.13 as written: ILA's
    program is not in appendix E, so nothing says the listing's STEP1 indexing slip applied to it), so ILA and
    the proposed algorithm share one shape constraint; ``added_point="midpoint"`` takes the IK of the Cartesian
    midpoint instead (:func:`midpoint_q`); an array (nq,) [rad] is used as given. The choice changes the last
    segment's path, and sum_j T_j only if the two halves are not limited by the same, monotone joint at its speed
    limit (on the thesis task joint 1 limits both, so sum_j T_j is unchanged).

    Returns:
        ``{"A": ..., "B": ..., "C": ...}``; each trajectory's ``via_times_s`` lists the task's points only, and
        ``diagnostics.added_point_q_rad`` and ``.added_point_source`` record the added point.

    Raises:
        InvalidInputError: bad arguments (see :func:`plan_ila`) or an unknown ``added_point``.
        JointLimitError, UnreachablePoseError: the added point has no inverse kinematics inside the joint limits.
    """
    q = task.joint_points(robot)
    last = len(q) - 2  # index of the last segment
    if isinstance(added_point, str) and added_point == "midpoint":
        q_add, source = midpoint_q(robot, q, last), "IK of the Cartesian midpoint of the last segment"
    elif isinstance(added_point, str):
        raise InvalidInputError(f"ILA: added_point must be 'midpoint' or a joint vector, got {added_point!r}")
    else:
        q_add = np.asarray(added_point, dtype=float)
        if q_add.shape != (robot.nq,) or not np.all(np.isfinite(q_add)):
            raise InvalidInputError(f"ILA: added_point must be a finite ({robot.nq},) joint vector [rad], "
                                    f"got {added_point!r}")
        source = "given joint vector"
    q_b = np.vstack([q[:-1], q_add, q[-1:]])
    k_add = len(q) - 1
    interior = list(range(1, len(q) - 1))
    cases = {
        "A": plan_ila(robot, q, t_acc_s=t_acc_s, qd_max_rad_s=qd_max_rad_s),
        "B": plan_ila(robot, q_b, t_acc_s=t_acc_s, qd_max_rad_s=qd_max_rad_s, stop_at=interior,
                      added_points_at=[k_add]),
        "C": plan_ila(robot, q_b, t_acc_s=t_acc_s, qd_max_rad_s=qd_max_rad_s, stop_at=interior + [k_add],
                      added_points_at=[k_add]),
    }
    for name, res in cases.items():
        res.diagnostics.thesis_case = name
        if name != "A":
            res.diagnostics.added_point_q_rad = q_add.tolist()
            res.diagnostics.added_point_source = source
    return cases
