"""Step 6 of the thesis planner: dynamic time scaling (section 3.2.6, eqs. 3.22-3.25; annex B.3, Table A.1).

Code STEP7 (``tetreault_asea.F`` lines 1632-1894; seed lines 1243-1306 for annex B.3). Hollerbach's scaling:
slowing a trajectory by a factor 1/k multiplies the velocity and acceleration part of the torques,
tau_A = M(q) q_ddot + C(q, q_dot) q_dot, by k^2 while the gravity part G(q) stays, so the largest admissible
k^2 at a sample is, per motor (Table A.1, with N- = -N_max - G, N+ = N_max - G):

* case 1 (N- < 0 < N+): k^2 = N+ / tau_A if tau_A > 0, N- / tau_A if tau_A < 0, unbounded if 0;
* case 2 (0 < N-, gravity alone below -N_max): k^2 = N+ / tau_A, feasible only if tau_A > 0;
* case 3 (N+ < 0, gravity alone above N_max): k^2 = N- / tau_A, feasible only if tau_A < 0;
  otherwise "infaisable".

The segment is sampled at the mid-point of every sub-segment of every joint (the peaks of the transitions)
and refined to steps of at most ``tolerance`` times the segment time. The smallest k^2 over the samples of a
sub-segment scales its bound: the plateau speed (VMAX, sub-segments 1 and 4) or the peak acceleration (AMAX,
the blends) becomes the current one times k = sqrt(k^2), limited by the jerk bound and at least 0.1 rad/s^2.
The pass has converged when no bound changed by more than ``tolerance`` (relative). Motor i scales joint i.

One departure from the listing, where it would diverge: when no sample of a plateau has a dynamic torque (tau_A = 0
at constant speed, as on a one-joint arm or a Cartesian gantry, which have no velocity product terms), k^2 is the
unbounded 3.4E38 and the listing would set VMAX to about 1e19 rad/s; here step 6 stops with a ConvergenceError
naming the joint (never met on the IRB-6, the UR5 or the Panda: 199 plans checked, 2026-12-18).
"""

from __future__ import annotations

import math

import numpy as np

from ..core.errors import ConvergenceError, InfeasibleError
from .segment import N_SUB, SegmentModel, quartic_coefficients, quartic_evaluate

UNBOUNDED_SCALE = 3.4e38  # the listing's 3.4E38 (REAL*4 maximum) for "no torque limit on k^2"
MIN_ACCELERATION_RAD_S2 = 0.1  # STEP7's AMAX1(AMAX, .1)
NEGATIVE_DURATION_TOLERANCE_S = 1e-12  # [s] a sub-segment shorter than minus this is a coordination failure
MIN_CHANGE_RAD = 1e-3  # STEP7's EPS: a sub-segment whose distance or speed change is below this keeps its bound


def sample_times(model: SegmentModel, j: int, refine_step_s: float) -> np.ndarray:
    """STEP7's sample times [s] in segment j: sub-segment mid-points, sorted, refined; the end time dropped.

    The mid-points of every sub-segment of positive duration of every joint, and the last joint's end time,
    sorted without duplicates; every gap of more than ``refine_step_s`` is split into equal parts no longer than
    that; the last time (the segment's end) is dropped.
    """
    T = model.T[:, j, :]
    ends = np.cumsum(2.0 * T, axis=1)
    points = sorted(set((ends - T)[T > 0.0].tolist()) | {float(ends[-1, -1])})
    # a Python loop: a segment has a few dozen samples, where numpy's per-call cost dominates (same arithmetic)
    out: list[float] = []
    before = 0.0
    for t in points:
        gap = t - before
        n = int(gap / refine_step_s)
        if n:
            start, parts = t - gap, n + 1
            out.extend(start + gap * s / parts for s in range(1, parts))
        out.append(t)
        before = t
    return np.array(out[:-1])


def evaluate_segments(model: SegmentModel, segments: list[int], times: list[np.ndarray]):
    """(q, q_dot, q_ddot) of every joint at times [s] within each of ``segments``, from the quartics, each (N, nq).

    The samples of the segments are concatenated in the given order (``times[i]`` in segment ``segments[i]``). Each
    joint uses the sub-segment that contains the time (the first whose end is at or after it); also returns that
    sub-segment index, (N, nq). COEFFI's coefficients are computed once per segment, joint and sub-segment, then
    gathered for the samples (the same elementwise arithmetic as per sample, so each sample gets the numbers of its
    own segment evaluated alone).
    """
    nq = model.nq
    js = np.asarray(segments, dtype=int)
    T = model.T[:, js, :].transpose(1, 0, 2)  # (S, nq, 6)
    ends = np.cumsum(2.0 * T, axis=2)
    ts = np.concatenate(times)
    seg = np.repeat(np.arange(len(js)), [len(t) for t in times])  # each sample's segment (position in js)
    k = np.minimum((ends[seg] < ts[:, None, None]).sum(axis=2), N_SUB - 1)  # (N, nq)
    A, C = model.A[:, js, :].transpose(1, 0, 2), model.C[:, js, :].transpose(1, 0, 2)
    # end angle and speed of every sub-segment: the next one's start, the next segment's for the last
    B = np.concatenate([A[:, :, 1:], model.A[:, js + 1, :1].transpose(1, 0, 2)], axis=2)
    D = np.concatenate([C[:, :, 1:], model.C[:, js + 1, :1].transpose(1, 0, 2)], axis=2)
    pos = T > 0.0
    coeffs = quartic_coefficients(A, B, C, D, np.where(pos, T, 1.0))
    flat = k + N_SUB * (np.arange(nq)[None, :] + nq * seg[:, None])  # (N, nq) into the (S, nq, 6) arrays
    p = pos.ravel()[flat]
    tau = np.where(p, T.ravel()[flat] - (ends.ravel()[flat] - ts[:, None]), 0.0)
    q, qd, qdd = quartic_evaluate(tuple(c.ravel()[flat] for c in coeffs), tau)
    return np.where(p, q, B.ravel()[flat]), np.where(p, qd, D.ravel()[flat]), np.where(p, qdd, 0.0), k


def admissible_scale(tau_gravity: np.ndarray, tau_rest: np.ndarray, tau_max: np.ndarray, ts: np.ndarray,
                     where: str) -> np.ndarray:
    """Table A.1: the largest k^2 per sample and motor, (N, nq); raises InfeasibleError where there is none."""
    lo = -tau_max - tau_gravity
    hi = tau_max - tau_gravity
    positive, negative = tau_rest > 0.0, tau_rest < 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        k2 = np.where(positive, hi, lo) / tau_rest  # N+ / tau_A or N- / tau_A (tau_A = 0 is replaced below)
    k2[~(positive | negative)] = UNBOUNDED_SCALE
    case1 = (hi > 0.0) & (lo < 0.0)
    if not case1.all():  # gravity alone beyond a limit somewhere (or a NaN): cases 2, 3 and "infaisable"
        case2 = (hi > 0.0) & (lo > 0.0)
        case3 = (hi < 0.0) & (lo < 0.0)
        bad = (~case1 & ~case2 & ~case3) | (case2 & ~positive) | (case3 & ~negative)
        if np.any(bad):
            s, i = (int(x[0]) for x in np.nonzero(bad))
            raise InfeasibleError(
                f"{where}: motor {i + 1} at t = {ts[s]:.4f} s in the segment: gravity torque {tau_gravity[s, i]:.2f} "
                f"N m against the limit {tau_max[i]:g} N m, dynamic torque {tau_rest[s, i]:.3g} N m cannot bring it "
                "within the limit (Table A.1: infeasible); raise the torque limit or move the via points")
    # (cases 2 and 3 keep the k^2 chosen above by the sign of tau_A: where they are not "infaisable", tau_A has
    # the sign that picks N+ / tau_A, resp. N- / tau_A)
    return np.minimum(k2, UNBOUNDED_SCALE)


def _update_bounds(model: SegmentModel, j: int, flags: list, tolerance: float, jerk: float,
                   speed_cap, monotone: bool = False) -> bool:
    """Scale the bounds of the finalised sub-segments; True when one changed by more than the tolerance.

    ``flags[i]`` lists (k, k^2) for joint i: a plateau (k = 1, 4) gets VMAX = |distance| k / (2 T), a blend
    AMAX = 0.75 |speed change| k / T, limited by the jerk bound and at least 0.1 rad/s^2; sub-segments moving
    less than 1e-3 rad (or changing speed less than 1e-3 rad/s) keep their bounds. ``monotone``: a bound may
    only fall (see ``PlannerOptions.monotone_after_passes``).
    """
    A = model.A[:, j, :].tolist()
    C = model.C[:, j, :].tolist()
    T = model.T[:, j, :].tolist()
    c_next = model.C[:, j + 1, 0].tolist()
    vmax, amax = model.vmax[:, j, :], model.amax[:, j, :]
    changed = False
    for i, fl in enumerate(flags):
        for k, k2 in fl:
            t = T[i][k]
            scale = math.sqrt(min(k2, UNBOUNDED_SCALE))
            if k in (1, 4):
                dist = A[i][k + 1] - A[i][k]
                if abs(dist) <= MIN_CHANGE_RAD or t <= 0.0:
                    continue
                if k2 >= UNBOUNDED_SCALE and speed_cap is None:
                    raise ConvergenceError(
                        f"segment {j + 1}, joint {i + 1}: no sample of its constant-speed part has a dynamic torque "
                        "(M q_ddot + C q_dot = 0, as on a one-joint arm), so the torque limits do not bound its speed "
                        "(Table A.1: k^2 unbounded) and step 6 diverges; plan in the torque+speed set "
                        "(--keep-speed-limits)")
                old = float(vmax[i, k])
                new = abs(dist * scale / (2.0 * t))
                if speed_cap is not None:
                    new = min(new, float(speed_cap[i]))
                if monotone:
                    new = min(new, old)
                vmax[i, k] = new
            else:
                dist = (c_next[i] if k == N_SUB - 1 else C[i][k + 1]) - C[i][k]
                if abs(dist) <= MIN_CHANGE_RAD or t <= 0.0:
                    continue
                old = float(amax[i, k])
                new = abs(0.75 * dist * scale / t)
                new = max(min(new, math.sqrt(3.0 * abs(dist * jerk) / 8.0)), MIN_ACCELERATION_RAD_S2)
                if monotone:
                    new = min(new, old)
                amax[i, k] = new
            if abs(old - new) / old > tolerance:
                changed = True
    return changed


def _propagate(model: SegmentModel, i: int, j: int, k_last: int) -> None:
    """Bounds of the sub-segments after the last sampled one (STEP7's loop 110)."""
    vmax, amax = model.vmax, model.amax
    for k in range(k_last + 1, N_SUB):
        if k == 2:
            amax[i, j, 2] = amax[i, j, 0]
        elif k == 3:
            amax[i, j, 3] = amax[i, j, 2]
        elif k == 4:
            vmax[i, j, 4] = vmax[i, j, 1]
        elif k == 5:
            amax[i, j, 5] = amax[i, j, 3]


def _negative_duration(model: SegmentModel, j: int) -> InfeasibleError | None:
    """The error of a segment coordinated with a negative sub-segment duration, or None."""
    if model.T[:, j, :].min() >= -NEGATIVE_DURATION_TOLERANCE_S:
        return None
    # STEP5 around a rectification point (``ligne``) never fails, but can leave this behind
    i, k = (int(x) for x in np.argwhere(model.T[:, j, :] < -NEGATIVE_DURATION_TOLERANCE_S)[0])
    return InfeasibleError(f"segment {j + 1}: joint {i + 1} was coordinated with a negative sub-segment duration "
                           f"({model.T[i, j, k]:.3g} s in sub-segment {k + 1}): it cannot pass the rectification "
                           "point in the segment time; plan the segment with MOVEA, choose a smaller epsilon, or "
                           "move its via points")


def step6_time_scaling(model: SegmentModel, robot, j: int, duration_s: float, *, tolerance: float, jerk: float,
                       speed_cap=None, scale_last: bool = False, monotone: bool = False) -> tuple[bool, dict]:
    """STEP7 on segment j: new VMAX / AMAX from the dynamics; returns (converged, details).

    Args:
        model: the segment model (bounds updated in place).
        robot: a SerialRobot (motor torques, limits).
        j: segment (0-based).
        duration_s: the segment time [s] (refinement step = tolerance * duration_s).
        tolerance: relative change below which a bound has converged (thesis: 0.05).
        jerk: jerk bound [rad/s^3] (math.inf: none).
        speed_cap: per-joint speed limits [rad/s] the plateau speeds may not exceed, or None (the listing).
        scale_last: also scale the bound of a sub-segment whose only sample is the last one (the listing
            does not: it gives that blend the bound of the previous one, see PlannerOptions.scale_last_blend).
        monotone: a bound may only fall in this pass (PlannerOptions.monotone_after_passes).

    Returns:
        (True if no bound changed by more than ``tolerance``, {"min_scale": smallest k over the samples,
        "n_samples": samples, "flags": per joint, the (sub-segment, smallest k^2) of its runs, for
        :func:`scale_table`}).
    """
    return step6_time_scaling_segments(model, robot, [j], [duration_s], tolerance=tolerance, jerk=jerk,
                                       speed_cap=speed_cap, scale_last=scale_last, monotone=monotone)[0]


def step6_time_scaling_segments(model: SegmentModel, robot, segments: list[int], durations_s: list[float], *,
                                tolerance: float, jerk: float, speed_cap=None, scale_last: bool = False,
                                monotone: bool = False) -> list[tuple[bool, dict]]:
    """:func:`step6_time_scaling` on each of ``segments`` in turn, their samples' dynamics in one call.

    For segments whose step 6 reads nothing another's writes: the segments of one pass of MOVELA's loops, whose
    earlier steps have all run (step 6 of a segment writes only its own bounds; the first loop's steps 2-4 of the
    later segments do not read them, and the second loop's steps 3 and 5 read and write a segment's own
    sub-segments and bounds, and the via states, which that loop does not change). The same numbers as one call
    per segment, in order (the quartics are evaluated elementwise, each segment's samples mapped to the motors on
    their own), and the same first error: a segment's error is raised after the earlier segments' bounds are
    updated and before the later ones'. One dynamics call per pass instead of one per segment: on the thesis task,
    case B, the plan takes 16-18 % less time, and 27 % on random walks of 3-80 via points (2026-12-25;
    ``benchmarks/README.md``).
    """
    todo, times, stop = [], [], None
    for j, d in zip(segments, durations_s, strict=True):
        stop = _negative_duration(model, j)
        if stop is not None:
            break
        todo.append(j)
        times.append(sample_times(model, j, tolerance * d))
    out: list[tuple[bool, dict]] = []
    if todo:
        q, qd, qdd, kt = evaluate_segments(model, todo, times)
        sizes = [len(t) for t in times]
        parts = robot.inverse_dynamics_split_blocks(q, qd, qdd, sizes)
        tau_max = np.asarray(robot.limits.tau_max_nm, float)
        start = 0
        for j, ts, (g, rest) in zip(todo, times, parts, strict=True):
            k2 = admissible_scale(g, rest, tau_max, ts, f"segment {j + 1}")
            out.append(_scale_bounds(model, j, k2, kt[start:start + len(ts)], tolerance=tolerance, jerk=jerk,
                                     speed_cap=speed_cap, scale_last=scale_last, monotone=monotone))
            start += len(ts)
    if stop is not None:
        raise stop
    return out


def _scale_bounds(model: SegmentModel, j: int, k2: np.ndarray, kt: np.ndarray, *, tolerance: float, jerk: float,
                  speed_cap, scale_last: bool, monotone: bool) -> tuple[bool, dict]:
    """The bounds of segment j from the admissible k^2 of its samples, (N, nq), in sub-segments kt (N, nq)."""
    N = len(kt)
    # the runs of equal sub-segment index, joint by joint (every joint's first sample starts a run, so no run
    # spans two joints), and the smallest k^2 of each run, in one pass over all joints
    kT = kt.T
    change = np.ones(kT.shape, dtype=bool)
    change[:, 1:] = kT[:, 1:] != kT[:, :-1]
    starts = np.flatnonzero(change)
    mins = np.minimum.reduceat(k2.T.ravel(), starts).tolist()
    ks = kT.ravel()[starts].tolist()
    joint_of, sample_of = np.divmod(starts, N)
    flags_all: list[list[list[float]]] = [[[0, UNBOUNDED_SCALE]] for _ in range(model.nq)]
    closed = [False] * model.nq
    for r, (i, s0) in enumerate(zip(joint_of.tolist(), sample_of.tolist(), strict=True)):
        if closed[i]:
            continue
        flags = flags_all[i]
        if ks[r] == flags[-1][0]:
            flags[-1][1] = min(flags[-1][1], mins[r])
        elif s0 == N - 1 and not scale_last:
            closed[i] = True  # the last sample opened a new sub-segment: the listing does not finalise it
        else:
            flags.append([ks[r], mins[r]])
    converged = not _update_bounds(model, j, flags_all, tolerance, jerk, speed_cap, monotone)
    for i, flags in enumerate(flags_all):
        _propagate(model, i, j, int(flags[-1][0]))
    # the runs' k^2 are kept as they are; scale_table turns the last pass's into the diagnostics' table
    return converged, {"min_scale": math.sqrt(k2.min()), "n_samples": N, "flags": flags_all}


def scale_table(info: dict) -> np.ndarray:
    """The scale k per joint and sub-segment, (nq, 6), NaN where not sampled, from a step-6 call's details."""
    flags_all = info["flags"]
    scale = np.full((len(flags_all), N_SUB), np.nan)
    for i, flags in enumerate(flags_all):
        for k_flag, c2 in flags:
            scale[i, int(k_flag)] = math.sqrt(min(c2, UNBOUNDED_SCALE))
    return scale
