"""The planner's driver: MOVELA of appendix E (``tetreault_asea.F`` lines 838-1035) and :func:`plan_ap`.

Phase 1 (MOVELA's first loop), repeated until step 6 changes no bound by more than the tolerance (the listing's
FIN: every segment's STEP7 found every bound within ``ERROR`` of its previous value; no cap in the listing,
``max_iterations_phase1`` here): for every segment, the via-point speed (step 2: STEP2, STEP3), the fastest
profile of every joint and the limiting joint (step 3: STEP4), the coordination of the others (step 4: STEP5;
if one cannot be coordinated the segment is redone with zero speed at its end via point; if it still cannot,
the listing loops forever at its label 90, and the planner stops with an error naming the segment, the joint and
the pass), and the dynamic time scaling (step 6: STEP7).
Phase 2 (the second loop): the rectification test of every MOVEL segment, then for the rectified segments the
limiting joint's profile (STEP4), the rectification point (step 5: STEP6) and the time scaling (STEP7), repeated
until converged. Durations are those of the limiting joints (CTRPL).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..core.errors import ConvergenceError, InfeasibleError, InvalidInputError, JointLimitError
from ..core.joint_points import check_rest_gravity
from ..core.result import Result, Status
from ..core.robots.joints import fmt_joint, fmt_joint_change, fmt_joint_range
from ..core.tasks import Command
from .coordination import SAME_DISTANCE_TOLERANCE_RAD, step4_coordinate
from .diagnostics import ApDiagnostics
from .limiting import step3_limiting_profile
from .options import PlannerOptions
from .rectification import deviation_from_line, mid_time_state, step5_add_rectification_point
from .segment import SegmentModel, to_trajectory
from .shape import ShapeConstraints, listing_joint_points, step1_shape_constraints, whole_turns_into_limits
from .time_scaling import admissible_scale, scale_table, step6_time_scaling_segments
from .via_speed import step2_decouple, step2_via_speed

POSITION_CHECK_STEP_S = 1e-3  # [s] sampling of the position-limit check (the validator's default step)
POSITION_LIMIT_TOLERANCE_RAD = 1e-9  # [rad] excursion beyond a joint limit that counts as leaving it
TORQUE_NOTE_TOLERANCE = 0.01  # peak torque ratios above 1 + this are noted (the validator's 1%)


class _StopAtViaPoint(Exception):
    """STEP5 failed with zero speed at the segment's end: the start via point must be at rest too."""

    def __init__(self, point: int):
        super().__init__(point)
        self.point = point


@dataclass
class MovelaState:
    """What MOVELA leaves (the listing's names in ``docs/glossary.md``).

    Attributes:
        model: the segment model (``/DONNEE/`` A, C, T and ``/CSTEP2/`` VMAX, AMAX).
        limiting_joint: limiting joint of every segment, 0-based (``LENT``), shape (m,).
        segment_duration_s: duration [s] of every segment (``TLENT``), shape (m,).
        iterations: pass counts {"phase1", "phase2", "phase1_free"}.
        rectified: True for the segments given a rectification point (``LPOINT``), shape (m,).
        rectification_test: mid-time distances from the line (position [m], orientation [rad]), shape (m, 2).
        profile_cases: step 3's case ('a'-'d') per segment and joint.
        scaling: step 6's details per segment in the last pass (``min_scale``, ``flags``: see ``scale_table``).
        zero_speed_retries: 1-based segments redone with zero end speed (``RK = 0``).
        forced_stops: 0-based via points given zero speed.
    """

    model: SegmentModel
    limiting_joint: np.ndarray
    segment_duration_s: np.ndarray
    iterations: dict = field(default_factory=dict)
    rectified: np.ndarray | None = None
    rectification_test: np.ndarray | None = None
    profile_cases: list = field(default_factory=list)
    scaling: list = field(default_factory=list)
    zero_speed_retries: list = field(default_factory=list)
    forced_stops: frozenset = frozenset()


def _coordinate_segment(model, robot, shape, options, j, fixed, state, itera) -> None:
    """Steps 2-4 for segment j (MOVELA's loop 90): via speed, limiting joint, coordination, zero-speed retry."""
    ew = shape.joint_unit_velocity
    rk = step2_via_speed(model, j, ew, shape.delta)
    count = model.nq + 1 if options.decoupling_count is None else options.decoupling_count
    rk = step2_decouple(model, j, rk, ew, count)
    if j + 1 in state.forced_stops:
        rk = 0.0
    while True:
        model.C[:, j + 1, 0] = rk * ew[j + 1]
        best, limiting, cases = 0.0, -1, []
        for i in range(model.nq):
            cases.append(step3_limiting_profile(model, i, j))
            t1 = float(model.T[i, j, 0:3].sum())
            if t1 > best:
                best, limiting = t1, i
        state.limiting_joint[j] = limiting
        state.profile_cases[j] = cases
        if fixed is None:
            state.segment_duration_s[j], coord_limiting = 2.0 * best, limiting
        else:
            state.segment_duration_s[j], coord_limiting = fixed[j], -1
        failed = None
        for i in range(model.nq):
            if step4_coordinate(model, i, j, 0, False, coord_limiting, state.segment_duration_s[j])[1]:
                failed = i
                break
        if failed is None:
            return
        if rk == 0.0:
            if options.rest_on_coordination_failure and j > 0 and np.any(model.C[:, j, 0] != 0.0):
                raise _StopAtViaPoint(j)
            what = ("lengthen the fixed duration" if fixed is not None else
                    "set rest_on_coordination_failure to stop at the segment's start via point instead, or move "
                    "the via points")
            raise ConvergenceError(f"segment {j + 1}, pass {itera} of phase 1: joint {failed + 1} cannot be "
                                   f"coordinated to {state.segment_duration_s[j]:.4f} s even with zero speed at via "
                                   f"point {j + 2} (STEP5); the thesis program loops forever here (MOVELA, label "
                                   f"90); {what}")
        state.zero_speed_retries.append(j + 1)
        rk = 0.0


def _monotone(options: PlannerOptions, itera: int) -> bool:
    """True when step 6 may only lower the bounds in pass ``itera`` (``monotone_after_passes``)."""
    return options.monotone_after_passes is not None and itera > options.monotone_after_passes


def _step6(model, robot, options, state, segments: list[int], speed_cap, itera: int) -> list[tuple[bool, dict]]:
    """Step 6 of one pass on ``segments``, whose earlier steps have run (their dynamics in one call)."""
    return step6_time_scaling_segments(model, robot, segments, [state.segment_duration_s[j] for j in segments],
                                       tolerance=options.tolerance, jerk=options.jerk, speed_cap=speed_cap,
                                       scale_last=options.scale_last_blend, monotone=_monotone(options, itera))


def _phase1(model, robot, shape, options, state, fixed=None) -> int:
    """MOVELA's first loop; returns its pass count."""
    cap = options.max_iterations_phase1
    speed_cap = np.asarray(robot.limits.qd_max_rad_s, float) if options.keep_speed_limits else None
    for itera in range(1, cap + 1):
        # steps 2-4 of every segment in turn, then their steps 6 together: step 6 of segment j writes only its own
        # bounds, which steps 2-4 of the later segments do not read (step 2 of segment j reads the speed bounds of
        # segments j and j + 1, the others their own segment's), so this is MOVELA's segment by segment order with
        # the same numbers (time_scaling.step6_time_scaling_segments); an error of steps 2-4 (or the stop of
        # rest_on_coordination_failure) comes after the step 6 of the segments before it, as in that order
        ready: list[int] = []
        try:
            for j in range(model.m):
                _coordinate_segment(model, robot, shape, options, j, fixed, state, itera)
                ready.append(j)
        finally:
            scaled = _step6(model, robot, options, state, ready, speed_cap, itera)
        state.scaling = [info for _, info in scaled]
        if all(conv for conv, _ in scaled):
            return itera
    raise ConvergenceError(f"phase 1 (steps 2-6) did not converge in {cap} passes (tolerance "
                           f"{options.tolerance:g}; segment times {np.round(state.segment_duration_s, 4).tolist()} s); "
                           "raise max_iterations_phase1 or the tolerance")


def _phase2(model, robot, shape, options, state, fixed=None) -> int:
    """MOVELA's second loop (rectification); returns its pass count (0 when no segment is rectified)."""
    m = model.m
    lpoint = np.array([c is Command.MOVEL for c in shape.commands])
    tdl_all = np.zeros((m, model.nq))
    test = np.full((m, 2), np.nan)
    for j in range(m):
        if lpoint[j]:
            tl, tdl_all[j] = mid_time_state(model, j, state.segment_duration_s[j])
            test[j] = deviation_from_line(robot, tl, shape.poses[j], shape.poses[j + 1])
            lpoint[j] = bool(np.any(test[j] > shape.rectification_distance_m[j]))
    state.rectified, state.rectification_test = lpoint, test
    if not lpoint.any():
        return 0
    q_rect = {int(j): shape.rectification_q_of(int(j)) for j in np.flatnonzero(lpoint)}
    speed_cap = np.asarray(robot.limits.qd_max_rad_s, float) if options.keep_speed_limits else None
    cap = options.max_iterations_phase2
    rectified = [int(x) for x in np.flatnonzero(lpoint)]
    for itera in range(1, cap + 1):
        before = state.segment_duration_s.copy()
        # steps 3 and 5 of every rectified segment, then their steps 6 together: a segment's steps read and write its
        # own sub-segments and bounds only (and the via states, fixed here), so this is the listing's segment by
        # segment order with the same numbers (time_scaling.step6_time_scaling_segments); an error of steps 3 or 5
        # comes after the step 6 of the segments before it, as in that order
        ready: list[int] = []
        try:
            for j in rectified:
                if fixed is None:
                    limiting = int(state.limiting_joint[j])
                    step3_limiting_profile(model, limiting, j)
                    state.segment_duration_s[j] = 2.0 * float(model.T[limiting, j, 0:3].sum())
                else:
                    limiting = -1
                step5_add_rectification_point(model, j, limiting, state.segment_duration_s[j], q_rect[j],
                                              tdl_all[j])
                ready.append(j)
        finally:
            scaled = _step6(model, robot, options, state, ready, speed_cap, itera)
        fin = True
        for j, (conv, info) in zip(ready, scaled, strict=True):
            state.scaling[j] = info
            fin = fin and conv
        change = np.max(np.abs(state.segment_duration_s / before - 1.0))
        if options.phase2_time_convergence and change <= options.tolerance:
            fin = True
        if fin:
            return itera
    raise ConvergenceError(f"phase 2 (rectification, steps 3, 5, 6) did not converge in {cap} passes "
                           f"(segments {(np.flatnonzero(lpoint) + 1).tolist()}); raise max_iterations_phase2")


def initial_bounds(robot, options: PlannerOptions) -> tuple[np.ndarray, np.ndarray]:
    """Initial approximations of the joint speed [rad/s] and acceleration [rad/s^2] bounds, (nq,) each.

    From the options when given, else from the robot's limits (speed limits, acceleration limits).
    """
    nq = robot.nq
    lim = robot.limits
    speed = (np.asarray(lim.qd_max_rad_s, float).copy() if options.initial_speed_rad_s is None
             else np.full(nq, float(options.initial_speed_rad_s)))
    if options.initial_acceleration_rad_s2 is not None:
        accel = np.full(nq, float(options.initial_acceleration_rad_s2))
    elif lim.qdd_max_rad_s2 is not None:
        accel = np.asarray(lim.qdd_max_rad_s2, float).copy()
    else:
        raise InvalidInputError(f"robot {robot.name!r} has no joint acceleration limits; give the planner option "
                                "initial_acceleration_rad_s2 [rad/s^2]")
    return speed, accel


def movela(robot, shape: ShapeConstraints, options: PlannerOptions, forced_stops=frozenset()) -> MovelaState:
    """MOVELA: both loops of the planner on the shape constraints of step 1.

    ``forced_stops``: 0-based indices of via points given zero speed (``keep_position_limits``).
    """
    q_pts = shape.joint_points
    m = len(q_pts) - 1
    speed, accel = initial_bounds(robot, options)
    model = SegmentModel.initial(q_pts, speed, accel)
    state = MovelaState(model, np.full(m, -1), np.zeros(m), profile_cases=[None] * m,
                        forced_stops=frozenset(forced_stops))
    state.iterations["phase1"] = _phase1(model, robot, shape, options, state)
    fixed = options.fixed_durations_s
    if fixed is not None:
        if len(fixed) != m:
            raise InvalidInputError(f"fixed_durations_s has {len(fixed)} values for {m} segments")
        short = [j for j in range(m) if fixed[j] < state.segment_duration_s[j] * (1.0 - 1e-9)]
        if short:
            j = short[0]
            raise InfeasibleError(f"segment {j + 1}: the fixed duration {fixed[j]:.4f} s is shorter than the "
                                  f"planner's torque-limited time {state.segment_duration_s[j]:.4f} s (limiting joint "
                                  f"{state.limiting_joint[j] + 1}); lengthen it")
        state.iterations["phase1_free"] = state.iterations["phase1"]
        state.iterations["phase1"] = _phase1(model, robot, shape, options, state, fixed=np.asarray(fixed))
    state.iterations["phase2"] = _phase2(model, robot, shape, options, state, fixed=fixed)
    return state


def position_limit_stops(robot, traj, model: SegmentModel) -> set[int]:
    """Via points (0-based) whose nonzero speed lets a joint leave its position limits in an adjacent segment.

    Checked on samples every POSITION_CHECK_STEP_S (knots included), as the validator does. Returns the empty set
    when no joint leaves its limits.

    Raises:
        JointLimitError: a joint leaves its limits in a segment whose ends are already at rest (or are the
            first and last points): stopping cannot help (the rectification point's halves, for instance).
    """
    t, q, _, _ = traj.sample(POSITION_CHECK_STEP_S)
    lo, hi = np.asarray(robot.limits.q_lower_rad, float), np.asarray(robot.limits.q_upper_rad, float)
    over = np.maximum(q - hi, lo - q)
    bad_s, bad_i = np.nonzero(over > POSITION_LIMIT_TOLERANCE_RAD)
    if bad_s.size == 0:
        return set()
    seg = np.clip(np.searchsorted(traj.via_times_s, t[bad_s], side="right") - 1, 0, model.m - 1)
    stops: set[int] = set()
    for j, i in set(zip(seg.tolist(), bad_i.tolist(), strict=True)):
        cand = [p for p in (j, j + 1) if 0 < p < model.m and model.C[i, p, 0] != 0.0]
        if cand:  # the via point nearest in time to the worst excursion of this joint in this segment
            sel = (seg == j) & (bad_i == i)
            t_worst = t[bad_s[sel]][np.argmax(over[bad_s[sel], i])]
            stops.add(min(cand, key=lambda p: abs(traj.via_times_s[p] - t_worst)))
    if not stops:
        s = int(bad_s[0])
        i, j = int(bad_i[0]), int(seg[0])
        raise JointLimitError(f"segment {j + 1}: joint {i + 1} reaches {fmt_joint(robot, i, q[s, i])} at "
                              f"t = {t[s]:.4f} s, outside {fmt_joint_range(robot, i, lo[i], hi[i])}, "
                              "with its via points at rest; plan the segment with MOVEA or move its via points")
    return stops


def uniform_torque_rescale(robot, traj, ratio: float):
    """Slow the whole trajectory by 1/k when its peak torque ratio exceeds ``ratio``; returns (trajectory, k).

    k^2 is the smallest admissible factor of Table A.1 over samples every POSITION_CHECK_STEP_S (knots
    included): with q(t) -> q(k t), tau = G + k^2 (M q_ddot + C q_dot) stays within the limits at every sample.
    """
    t, q, qd, qdd = traj.sample(POSITION_CHECK_STEP_S)
    g, rest = robot.inverse_dynamics_split_batch(q, qd, qdd)
    tau_max = np.asarray(robot.limits.tau_max_nm, float)
    if np.max(np.abs(g + rest) / tau_max) <= ratio:
        return traj, 1.0
    k = math.sqrt(float(np.min(admissible_scale(g, rest, tau_max, t, "whole motion"))))
    if k >= 1.0:
        return traj, 1.0
    # the thesis's closed-form factor (annex B.3), not the validator's bisection (core.validation.slowed_to_pass):
    # this is the planner's own option, reproduced as written
    return traj.time_scaled(1.0 / k), k


def first_point_into_limits(robot, model: SegmentModel) -> np.ndarray:
    """Shift every joint of the model by whole turns so that its first via point is inside the joint limits.

    The listing's angles (ANGPOS, [0, 2 pi)) need not be the robot's representation (the IRB-6's theta5 is in
    [-pi, pi]); a whole turn changes neither kinematics nor dynamics. Returns the turns per joint, (nq,).
    """
    lo, hi = np.asarray(robot.limits.q_lower_rad, float), np.asarray(robot.limits.q_upper_rad, float)
    q0 = model.A[:, 0, 0]
    turns = np.zeros(model.nq)
    for i in range(model.nq):
        if not lo[i] <= q0[i] <= hi[i]:
            k = math.ceil((lo[i] - q0[i]) / (2.0 * math.pi))
            if q0[i] + 2.0 * math.pi * k <= hi[i]:
                turns[i] = k
    model.A += 2.0 * math.pi * turns[:, None, None]
    return turns


def _notes(robot, t: np.ndarray, q: np.ndarray, peak_torque: np.ndarray) -> list[str]:
    """What the listing does that a careful planner would not: joints beyond their limits, torques above theirs.

    ``t`` [s], ``q`` [rad]: the trajectory sampled every ``POSITION_CHECK_STEP_S`` (knots included).
    """
    notes = []
    lo, hi = np.asarray(robot.limits.q_lower_rad, float), np.asarray(robot.limits.q_upper_rad, float)
    for i in range(q.shape[1]):
        over = np.maximum(q[:, i] - hi[i], lo[i] - q[:, i])
        s = int(np.argmax(over))
        if over[s] > POSITION_LIMIT_TOLERANCE_RAD:
            notes.append(f"joint {i + 1} reaches {fmt_joint(robot, i, q[s, i])} at t = {t[s]:.4f} s, outside "
                         f"{fmt_joint_range(robot, i, lo[i], hi[i])} (the listing checks the position "
                         "limits at the via and rectification points only; keep_position_limits avoids it)")
    for i, r in enumerate(peak_torque):
        if r > 1.0 + TORQUE_NOTE_TOLERANCE:
            notes.append(f"motor {i + 1} reaches {r:.3f} x its torque limit (step 6 scales joint i by motor i "
                         "alone and samples the segment; rescale_torque_ratio avoids it)")
    return notes


def check_shortest_segment(robot, task, joint_points: np.ndarray) -> None:
    """Refuse a segment on which no joint moves more than STEP5's EPS (``SAME_DISTANCE_TOLERANCE_RAD``).

    The listing takes such a move for no move: the limiting joint's profile (step 3) gets no time, and the
    coordination (step 4) then divides by that zero segment time (a NaN that ended in a ``ValueError`` in step 6's
    sampling, for moves of 1.3e-6 to 1e-4 rad). The other methods plan such a segment (in a few milliseconds).
    """
    moves = np.abs(np.diff(np.asarray(joint_points, dtype=float), axis=0))
    for k, move in enumerate(moves):
        if move.max() <= SAME_DISTANCE_TOLERANCE_RAD:  # STEP4 / STEP5 compare with <=
            i = int(move.argmax())
            p = task.points[k + 1]
            raise InvalidInputError(
                f"{p.name or f'point {k + 2}'}: segment {k + 1} moves no joint by more than the thesis planner's "
                f"{fmt_joint_change(robot, i, SAME_DISTANCE_TOLERANCE_RAD)} ({SAME_DISTANCE_TOLERANCE_RAD:g} rad or m; "
                f"the most: joint {i + 1} by {fmt_joint_change(robot, i, float(move[i]))}), which its coordination "
                "(STEP5's EPS) takes for no move; remove one of the two points or move them apart")


def plan_ap(robot, task, options: PlannerOptions | None = None) -> Result:
    """Plan a task with the thesis planner (PLT, chapter 3), method ``"ap"``.

    Args:
        robot: a :class:`~trajopt.core.robots.SerialRobot`.
        task: the :class:`~trajopt.core.tasks.Task` (MOVEA / MOVEL per segment).
        options: :class:`PlannerOptions` (thesis defaults).

    Returns:
        A :class:`~trajopt.core.result.Result` with a C2 trajectory through the via points at the segment end
        times; ``diagnostics`` is an :class:`~trajopt.planner.diagnostics.ApDiagnostics`; ``via_points_q`` the
        via points [rad] the trajectory goes through (the listing's inverse kinematics, by whole turns within
        the joint limits at the first point).

    Raises:
        InvalidInputError, JointLimitError, UnreachablePoseError, InfeasibleError, ConvergenceError.
    """
    options = options or PlannerOptions()
    t0 = time.perf_counter()
    q_pts = None
    if options.keep_position_limits:  # not the listing: every via point in the robot's limits, the shorter way
        q_pts = whole_turns_into_limits(robot, listing_joint_points(robot, task))
    shape = step1_shape_constraints(robot, task, q_pts, epsilon=options.epsilon, variant=options.variant)
    check_shortest_segment(robot, task, shape.joint_points)
    check_rest_gravity(robot, shape.joint_points)
    t1 = time.perf_counter()
    forced: set[int] = set()
    while True:
        try:
            state = movela(robot, shape, options, frozenset(forced))
        except _StopAtViaPoint as stop:  # rest_on_coordination_failure (the listing would loop forever)
            forced.add(stop.point)
            continue
        turns = first_point_into_limits(robot, state.model)
        traj = to_trajectory(state.model, state.segment_duration_s)
        if not options.keep_position_limits:
            break
        new = position_limit_stops(robot, traj, state.model) - forced
        if not new:
            break
        forced |= new
    uniform_scale = 1.0
    if options.rescale_torque_ratio is not None:
        traj, uniform_scale = uniform_torque_rescale(robot, traj, options.rescale_torque_ratio)
    t2 = time.perf_counter()
    model = state.model
    qd_max = np.asarray(robot.limits.qd_max_rad_s, float)
    used = model.T[:, :-1, :] > 0.0
    speeds = np.where(used, np.abs(model.C[:, :-1, :]), 0.0).max(axis=(1, 2)) * uniform_scale
    t_samples, q, qd, qdd = traj.sample(POSITION_CHECK_STEP_S)
    peak_torque = np.abs(robot.inverse_dynamics_batch(q, qd, qdd)).max(axis=0) / np.asarray(robot.limits.tau_max_nm,
                                                                                              float)
    it = state.iterations
    rectified = state.rectified if state.rectified is not None else np.zeros(model.m, dtype=bool)
    rect_test = state.rectification_test if state.rectification_test is not None else np.full((model.m, 2), np.nan)
    diagnostics = ApDiagnostics(
        variant=options.variant,
        iterations_phase1=int(it["phase1"]),
        iterations_phase2=int(it["phase2"]),
        iterations_phase1_free=it.get("phase1_free"),
        limiting_joints=[int(x) + 1 for x in state.limiting_joint],
        via_times_s=[float(x) for x in traj.via_times_s[1:]],
        segment_durations_s=[float(x) for x in np.diff(traj.via_times_s)],
        profile_cases=[list(c) for c in state.profile_cases],
        rectified_segments=[int(j) + 1 for j in np.flatnonzero(rectified)],
        rectification_test=rect_test,
        scaling_factors=[s["min_scale"] for s in state.scaling],
        scaling_per_subsegment=np.array([scale_table(s) for s in state.scaling]),
        uniform_rescale=uniform_scale,
        zero_speed_retries=sorted(set(state.zero_speed_retries)),
        forced_stops=sorted(int(p) + 1 for p in forced),
        whole_turns=turns,
        peak_speed_ratio_model=speeds / qd_max,
        peak_torque_ratio=peak_torque,
        via_speeds_rad_s=model.C[:, :, 0].T.copy(),
        notes=_notes(robot, t_samples, q, peak_torque),
        shape=shape,
        segment_model=model,
        build_time_s=t1 - t0,
        solve_time_s=t2 - t1,
    )
    via_q = shape.joint_points + 2.0 * math.pi * turns[None, :]
    return Result("ap", traj, options.constraint_set, Status.OK, t1 - t0, t2 - t1, visits_via_points=True,
                  diagnostics=diagnostics, via_points_q=via_q, options=options)
