"""The driver of ``ap_plus``: step 1, the knots, the speeds, the accelerations, the rectification, the timing.

1. Step 1 of the thesis (:func:`~trajopt.planner.step1_shape_constraints`): the joint unit velocities e_w at the
   via points (eq. 3.15) and the rectification points of eq. 3.17: the shape constraints, kept as they are.
2. The knots: the via points, then the rectification points, by the thesis's step 5 or, with
   ``max_deviation_m``, by improvement 3 (:mod:`.deviation`), rounds of one point per segment over the bound
   on the path with step 2's speeds, until every MOVEL segment is within it.
3. The speeds at the knots: step 2's heuristic or improvement 1's search (:mod:`.via_speeds`), the deviation
   bound a penalty of the search; a search result over the bound or leaving the joint limits is not taken.
4. The accelerations at the knots: zero (E = F = 0) or improvement 2's (:mod:`.accelerations`).
5. The exact timing (:mod:`.timing`): TOPP-RA on the path, checked on the validator's dense sampling, no
   uniform scaling afterwards. The deviation is measured on the final trajectory every millisecond; a segment
   over the bound there gets one more point and steps 3-5 run again.
6. Improvement 1 with the dynamics in the loop (:mod:`.knot_states`, ``knot_programme``): on the final knots, a
   nonlinear programme chooses the knots' speeds (and directions), accelerations and the transition durations
   from the timed path of step 5; its path is timed exactly as in step 5 and replaces step 5's when it is faster,
   keeps the joint limits exactly and, with a bound, keeps the hand within it on the 1 ms samples. A second,
   moving stage (``free_rectification_points``, ``free_midpoints``, ``movel_midpoints``), also from step 5's
   trajectory, moves the rectification points and a knot added inside every MOVEA transition too (and, with
   ``movel_midpoints``, inside every MOVEL one), the MOVEL segments kept within the bound or, without one, within
   their step-5 deviation; the faster of the two stages is the result.

Improvement 4 (``avoid_obstacles``, the task's obstacle spheres): between steps 5 and 6, where the timed trajectory
takes the hand into a sphere (1 ms samples), a ``"free"`` knot is added at the deepest sample, the hand there moved
out of the sphere by position-only IK (:meth:`_Planner.out_of`), and steps 3-5 run again, until the hand keeps out
of every sphere; step 6's programmes keep it out at their samples, and a stage's result that enters one is not
kept. Only the hand point is kept out (not the links). With ``max_deviation_m``, a sphere that covers a MOVEL
segment's bound (radius >= its distance from the line + the bound, centre projecting inside the segment) is refused
before planning, and a free knot on a MOVEL segment goes first across the line from the centre, half way from the
sphere to the bound; the obstacle rounds fall back to step 2's speeds like the main ones.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ...core.codegen import CompileError, SetupError
from ...core.errors import (
    ConvergenceError,
    InfeasibleError,
    InvalidInputError,
    JointLimitError,
    SolverError,
    TrajoptError,
)
from ...core.joint_points import check_rest_gravity
from ...core.result import ConstraintSet, Result, Status
from ...core.tasks import Command
from ...core.trajectory import DEFAULT_SAMPLE_STEP_S, Trajectory
from ...core.validation import segment_deviation_m
from ..shape import ShapeConstraints, step1_shape_constraints
from .accelerations import knot_accelerations
from .deviation import bound_rectification, knot_times_s, position_ik, segment_deviations, thesis_rectification
from .knot_states import KnotStateProgramme, path_states, states_on
from .options import ApPlusOptions
from .path import Knots, build_path, nominal_durations_s
from .timing import TimingInfo, profile_duration_s, time_grid, time_optimal, topp_profile
from .via_speeds import PENALTY_S_PER_M, heuristic_speeds, optimise_speeds

METHOD_NAME = "ap_plus"
POSITION_SAMPLES_PER_TRANSITION = 20  # nominal-time samples per transition for the joint position check
POSITION_TOLERANCE_RAD = 1e-9  # [rad] excursion beyond a joint limit that counts as leaving it
SPEED_FALLBACK_FACTORS = (0.5, 0.25, 0.0)  # magnitudes tried, times the chosen ones, when a joint leaves its limits
MAX_FINAL_ROUNDS = 3  # extra rounds when the trajectory's own deviation (1 ms samples) is over the bound
# step 6 solves again (from its solution) when its converged path leaves a position limit between its samples, the
# rows of the transitions and joints that do moved inside by REPAIR_FACTOR x the excess; before, it doubled the samples,
# which shrank the excess (0.04 -> 0.002 deg on panda-joint-0001) but did not remove it
PROGRAMME_ATTEMPTS = 3
REPAIR_FACTOR = 2.0
REST_HAND_SPEED_M_S = 1e-9  # [m/s] (and [m] for the radial fallback) below it a direction is taken as zero
MIN_SHAPE_BOUND_M = 1e-3  # [m] floor of a segment's bound in step 6's moving stage without max_deviation_m
# improvement 4: a knot added where the hand goes deepest into an obstacle is put this far outside its sphere
OBSTACLE_CLEARANCE_FRACTION = 0.25  # of the radius, plus OBSTACLE_CLEARANCE_M
OBSTACLE_CLEARANCE_M = 0.01  # [m]
OBSTACLE_TOLERANCE_M = 1e-4  # [m] depth that counts as entering (the validator's Tolerances.obstacle_m)
MAX_OBSTACLE_ROUNDS = 6  # rounds of one knot per obstacle the hand enters, each followed by steps 3-5
# with a deviation bound, the side across the segment's line from an obstacle's centre is tried at this fraction of
# the room between the sphere and the bound (no further out than the other sides), when that puts the hand at least
# OBSTACLE_MIN_CLEARANCE_M outside the sphere
OBSTACLE_LINE_FRACTION = 0.5
OBSTACLE_MIN_CLEARANCE_M = 2e-3  # [m]


@dataclass
class ApPlusDiagnostics:
    """What ``ap_plus`` did.

    Attributes:
        improvements: the switches of the run (dynamic_via_speeds, boundary_accelerations, deviation_bound_m,
            knot_programme: whether step 6 ran, obstacles: the spheres planned around).
        knot_kinds: ``via``, ``thesis`` (eq. 3.17), ``line`` (improvement 3) or ``free`` (step 6's knot inside a
            MOVEA transition, or a MOVEL one with ``movel_midpoints`` or in a refinement round) per knot of the
            final path, in path order.
        rectification_points: rectification points per segment.
        speed_magnitudes_rad_s: K per knot (the chosen ones) of step 5's knots (the search's).
        heuristic_magnitudes_rad_s: step 2's K per knot on the same knots.
        heuristic_duration_s: the coarse timing's duration with step 2's K [s] (the search starts there).
        search_duration_s: the coarse timing's duration with the chosen K [s] (penalties included).
        search_evaluations: timings of the path made by the speed search (every round).
        rounds: planning rounds (rectification rounds of improvement 3 included).
        position_fallback: the smallest factor applied to a knot's magnitude to keep the joint limits (1: none;
            :meth:`_Planner.within_position_limits`).
        deviation_m: largest hand distance from each segment's line on the trajectory, 1 ms samples [m].
        via_times_s: via times of the trajectory [s].
        segment_durations_s: durations of the segments [s].
        timing: the final timing's :class:`~trajopt.planner.plus.timing.TimingInfo`.
        programme: what step 6 did (None when it did not run): the record of the stage whose result was kept (or
            of the last one): IPOPT's status and iterations, the sampled duration, the exactly timed duration of
            its path, step 5's duration, why it was not kept, the knots it moved, the deviations and bounds per
            segment [m], its compute time [s]; ``kept`` (a stage's result replaced step 5's) and ``stages``
            (each stage's record, the fixed one first, then those of the ``knot_refinements`` rounds, marked
            ``refinement``).
        shape: the step-1 :class:`~trajopt.planner.shape.ShapeConstraints`.
        path: the path the final timing parameterised: step 5's in its nominal time s, or step 6's (in the real time
            of its programme) when that one was kept.
        build_time_s: step 1 [s]; solve_time_s: the rest [s].
    """

    improvements: dict
    knot_kinds: tuple[str, ...]
    rectification_points: list[int]
    speed_magnitudes_rad_s: list[float]
    heuristic_magnitudes_rad_s: list[float]
    heuristic_duration_s: float
    search_duration_s: float
    search_evaluations: int
    rounds: int
    position_fallback: float
    deviation_m: list[float]
    via_times_s: list[float]
    segment_durations_s: list[float]
    timing: TimingInfo
    programme: dict | None
    shape: ShapeConstraints = field(repr=False)
    path: Trajectory = field(repr=False)
    build_time_s: float = 0.0
    solve_time_s: float = 0.0

    @property
    def max_deviation_m(self) -> float:
        """Largest deviation over the segments [m]."""
        return max(self.deviation_m) if self.deviation_m else 0.0


def _limit_excess_rad(robot, path: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(below the lower limits, above the upper ones) [rad], each (pieces, n), of every joint on every piece.

    Exact (:meth:`Trajectory.piece_position_ranges`); 0 where the piece keeps the limit.
    """
    lo, hi = path.piece_position_ranges()
    lim = robot.limits
    return np.maximum(lim.q_lower_rad - lo, 0.0), np.maximum(hi - lim.q_upper_rad, 0.0)


def _piece_position_excess_rad(robot, path: Trajectory) -> np.ndarray:
    """Largest excursion [rad] of a joint beyond its position limits on each piece (transition), exact, (pieces,)."""
    below, above = _limit_excess_rad(robot, path)
    return np.maximum(below, above).max(axis=1)


def _exact_position_excess_rad(robot, path: Trajectory) -> float:
    """Largest excursion [rad] of a joint beyond its position limits, exact (:meth:`Trajectory.position_range`)."""
    return float(_piece_position_excess_rad(robot, path).max())


def _position_excess_rad(robot, path: Trajectory) -> float:
    """Largest excursion [rad] of a joint beyond its position limits on nominal samples of the path.

    The search's penalty: cheap, and it can miss a peak between samples, so the chosen path is checked exactly.
    """
    b = path.breakpoints_s
    s = np.unique(np.concatenate([np.linspace(b[k], b[k + 1], POSITION_SAMPLES_PER_TRANSITION + 1)
                                  for k in range(len(b) - 1)]))
    q = path.q(s)
    lim = robot.limits
    return float(max(np.max(q - lim.q_upper_rad), np.max(lim.q_lower_rad - q), 0.0))


@dataclass
class StageProgramme:
    """A stage of step 6: its knots, their times [s] on the start's trajectory, which of them move.

    ``programme``: the :class:`KnotStateProgramme` on them, once :meth:`_Planner.programme` has built it.
    """

    knots: Knots
    times_s: np.ndarray
    free: np.ndarray
    programme: KnotStateProgramme | None = None


class _Planner:
    """Steps 2-5 on a set of knots (the state of one planning call)."""

    def __init__(self, robot, shape: ShapeConstraints, options: ApPlusOptions, obstacles: tuple = ()):
        self.robot, self.shape, self.options = robot, shape, options
        self.obstacles = tuple(obstacles)
        self.speed = np.asarray(robot.limits.qd_max_rad_s, dtype=float)
        self.cs = ConstraintSet(options.constraint_set)
        self.movel = np.array([c is Command.MOVEL for c in shape.commands])
        self.evaluations = 0

    def path_of(self, knots: Knots, K: np.ndarray, h: np.ndarray) -> Trajectory:
        a = knot_accelerations(knots, K, h, self.options.boundary_accelerations)
        return build_path(knots, K, a, h)

    def timed(self, path: Trajectory) -> tuple[Trajectory, TimingInfo, list]:
        """Step 5 on a path: its exact timing (TOPP-RA, checked densely) and the deviations on its 1 ms samples."""
        o = self.options
        traj, timing = time_optimal(self.robot, path, self.cs, n_grid=o.n_grid, torque_margin=o.torque_margin,
                                    target_ratio=1.0, midpoints=o.timing_midpoints)
        return traj, timing, segment_deviations(self.robot, traj, self.shape.poses[:, :3],
                                                traj.sample_times(DEFAULT_SAMPLE_STEP_S))

    def coarse_duration_s(self, path: Trajectory) -> float:
        grid = time_grid(path, self.options.n_grid_search)
        return profile_duration_s(grid, topp_profile(self.robot, path, grid, self.cs, 0.0))

    def over_bound_m(self, path: Trajectory) -> float:
        bound = self.options.max_deviation_m
        if bound is None:
            return 0.0
        dev = segment_deviations(self.robot, path, self.shape.poses[:, :3])
        return float(sum(max(0.0, d[0] - bound) for j, d in enumerate(dev) if self.movel[j]))

    def speeds(self, knots: Knots) -> dict:
        """Steps 3-4 on the knots: the magnitudes, the path, and what the search did."""
        h = nominal_durations_s(knots, self.speed)
        K0 = heuristic_speeds(knots, h, self.shape.delta, self.speed)

        def objective(K):
            path = self.path_of(knots, K, h)
            penalty = PENALTY_S_PER_M * (self.over_bound_m(path) + _position_excess_rad(self.robot, path))
            return self.coarse_duration_s(path) + penalty

        if self.options.dynamic_via_speeds:
            K, value, n = optimise_speeds(objective, K0, knots.interior, self.options.max_evaluations)
            self.evaluations += n
            heuristic = objective(K0)
        else:
            K, value = K0, objective(K0)
            heuristic = value
        K, path, factor, others = self.within_position_limits(knots, K, h)
        return {"K": K, "K0": K0, "h": h, "path": path, "value": value, "heuristic": heuristic, "factor": factor,
                "alternatives": others}

    def bounded_speeds(self, knots: Knots) -> dict:
        """:meth:`speeds`, with step 2's speeds when the search's path crosses ``max_deviation_m``.

        The search's bound is a penalty, not a promise: the main rounds and the obstacle rounds alike fall back.
        """
        plan = self.speeds(knots)
        if self.options.max_deviation_m is not None and self.over_bound_m(plan["path"]) > 0.0:
            K, path, factor, others = self.within_position_limits(knots, plan["K0"], plan["h"])
            plan |= {"K": K, "path": path, "value": plan["heuristic"], "factor": factor, "alternatives": others}
        return plan

    def within_position_limits(self, knots: Knots, K: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, Trajectory,
                                                                                            float, list]:
        """(magnitudes, path, factor, the other candidates) keeping the joint position limits exactly.

        Two candidates when the path of K leaves a limit (``factor``: the smallest factor applied to a knot; 1: K
        as given):

        - knot by knot (:meth:`local_fallback`): only the knots of the transitions that leave a limit slow down;
        - all the magnitudes scaled by the first SPEED_FALLBACK_FACTORS entry whose path keeps the limits (0: rest
          at every knot, zero accelerations), the only one before.

        The first is the global one (the local one when there is none); :meth:`timed_plan` times both exactly and
        keeps the faster. A via point with a joint on its limit (a Cartesian task whose IK ends there) needs that
        joint at rest there, and the global fallback stopped the motion at every knot for it (``panda-cart-0004``:
        3.134 s, against an optimum of 0.83 s).
        """
        first = self.path_of(knots, K, h)
        if _exact_position_excess_rad(self.robot, first) <= POSITION_TOLERANCE_RAD:
            return K, first, 1.0, []
        candidates = []
        for factor in SPEED_FALLBACK_FACTORS:
            path = self.path_of(knots, K * factor, h) if factor > 0 else build_path(
                knots, np.zeros_like(K), np.zeros_like(knots.q), h)
            if _exact_position_excess_rad(self.robot, path) <= POSITION_TOLERANCE_RAD:
                candidates.append((K * factor, path, factor))
                break
        local = self.local_fallback(knots, K, h, first)
        if local is not None:
            candidates.append(local)
        if not candidates:
            raise JointLimitError("ap_plus: the path leaves the joint position limits even at rest at every knot; "
                                  "move the via points or plan the segments with MOVEA")
        return (*candidates[0], candidates[1:])

    def timed_plan(self, plan: dict) -> tuple[dict, Trajectory, TimingInfo, list]:
        """(plan, trajectory, timing, deviations): :meth:`timed` on the plan's path and on its other candidates.

        The candidates of :meth:`within_position_limits` are all timed exactly, and the plan takes the fastest
        that has a timing, so step 5 is never slower than with the global fallback alone: the knot-by-knot path
        can be slower (``irb6-joint-0031`` without step 6: 9 % once timed exactly, though faster on the search's
        coarse grid) or have no timing at all (``panda-cart-0028`` without improvement 2).
        """
        options = [(plan["K"], plan["path"], plan["factor"]), *plan.get("alternatives", [])]
        best, failures = None, []
        for K, path, factor in options:
            try:
                timed = self.timed(path)
            except (InfeasibleError, SolverError) as exc:
                failures.append(exc)
                continue
            if best is None or timed[0].duration_s < best[1][0].duration_s:
                best = ((K, path, factor), timed)
        if best is None:
            raise failures[0]  # the plan's own path's reason
        (K, path, factor), timed = best
        return (plan | {"K": K, "path": path, "factor": factor, "alternatives": []}, *timed)

    def local_fallback(self, knots: Knots, K: np.ndarray, h: np.ndarray, path: Trajectory
                       ) -> tuple[np.ndarray, Trajectory, float] | None:
        """The knot-by-knot candidate of :meth:`within_position_limits` from the path of K, or None.

        The magnitudes at both ends of every transition that leaves a position limit take the next
        SPEED_FALLBACK_FACTORS entry (a knot brought to rest also gets a zero acceleration), until no transition
        leaves one; None when the knots of such a transition are all at rest already.
        """
        level = np.zeros(knots.n_knots, dtype=int)  # per knot: 0 = K as given, i = SPEED_FALLBACK_FACTORS[i - 1]
        factors = np.array((1.0, *SPEED_FALLBACK_FACTORS))
        interior = np.zeros(knots.n_knots, dtype=bool)
        interior[knots.interior] = True
        while True:
            over = _piece_position_excess_rad(self.robot, path) > POSITION_TOLERANCE_RAD
            if not over.any():
                scale = factors[level]
                return K * scale, path, float(scale.min())
            ends = np.zeros(knots.n_knots, dtype=bool)
            ends[:-1] |= over
            ends[1:] |= over
            ends &= interior & (level < len(SPEED_FALLBACK_FACTORS))
            if not ends.any():
                return None
            level[ends] += 1
            scale = factors[level]
            a = knot_accelerations(knots, K * scale, h, self.options.boundary_accelerations)
            a[scale == 0.0] = 0.0
            path = build_path(knots, K * scale, a, h)

    def segments_over_bound(self, dev: list, bound_m: np.ndarray | None = None) -> list[int]:
        """The MOVEL segments whose measured deviation (``segment_deviations``) is over their bound.

        ``bound_m``: one bound [m] per segment; None: ``max_deviation_m`` for all (none over without it).
        """
        if bound_m is None:
            if self.options.max_deviation_m is None:
                return []
            bound_m = np.full(len(self.movel), self.options.max_deviation_m)
        return [j for j, d in enumerate(dev) if self.movel[j] and d[0] > bound_m[j]]

    def intrusions(self, traj: Trajectory) -> list[tuple[int, float, float]]:
        """(obstacle, time [s], depth [m]) of the deepest 1 ms sample inside each obstacle the hand enters."""
        if not self.obstacles:
            return []
        t = traj.sample_times(DEFAULT_SAMPLE_STEP_S)
        xyz = self.robot.hand_positions(traj.q(t))
        out = []
        for k, ob in enumerate(self.obstacles):
            c = ob.clearance_m(xyz)
            i = int(np.argmin(c))
            if c[i] < -OBSTACLE_TOLERANCE_M:
                out.append((k, float(t[i]), float(-c[i])))
        return out

    def around_obstacles(self, knots: Knots, traj: Trajectory, hits: list[tuple[int, float, float]]) -> Knots:
        """Improvement 4: a ``"free"`` knot where the hand goes deepest into each obstacle it enters.

        The hand there is moved radially out of the sphere (to ``OBSTACLE_CLEARANCE_FRACTION`` of its radius plus
        ``OBSTACLE_CLEARANCE_M`` outside), by position-only IK from the trajectory's joint vector there.

        Raises:
            ConvergenceError: no joint vector within the limits puts the hand there.
        """
        times = knot_times_s(knots, traj)
        for k_ob, t, _ in sorted(hits, key=lambda h: -h[1]):  # latest first: the earlier transitions keep their index
            ob = self.obstacles[k_ob]
            q, qd = traj.q(np.array([t]))[0], traj.qd(np.array([t]))[0]
            j = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, knots.n_knots - 2))
            seg = int(knots.segment[j])
            line = None
            if self.options.max_deviation_m is not None and self.movel[seg]:
                line = (self.shape.poses[seg, :3], self.shape.poses[seg + 1, :3], self.options.max_deviation_m)
            q_new, target = self.out_of(ob, q, qd, line)
            name = ob.name or f"obstacle {k_ob + 1}"
            if q_new is None:
                raise ConvergenceError(f"ap_plus: no joint vector within the limits puts the hand outside {name} near "
                                       f"t = {t:.3f} s (position-only IK towards {np.round(target, 3).tolist()} m and "
                                       "four other sides failed); move the obstacle or the via points")
            e = qd / max(float(np.linalg.norm(qd)), np.finfo(float).tiny)
            xyz_new, rpy_deg = self.robot.hand_position_rpy(q_new)
            knots = knots.insert(j, q_new, e, np.concatenate([xyz_new, np.radians(rpy_deg)]), "free")
            times = np.insert(times, j + 1, t)
        return knots

    def out_of(self, ob, q: np.ndarray, qd: np.ndarray, line: tuple | None = None
               ) -> tuple[np.ndarray | None, np.ndarray]:
        """A joint vector putting the hand outside the sphere ``ob``, near q; and the first side tried [m].

        The sides: radially out from the centre (when the hand is off it by a tenth of the radius or more), then the
        four directions perpendicular to the hand's velocity; the IK that reaches one with the smallest joint
        displacement wins (a side can be out of the arm's reach). None when none is reached.

        ``line``: (start [m], end [m], bound [m]) of the MOVEL segment the knot is on, with ``max_deviation_m``.
        One more side is then tried first, across the line from the centre, ``OBSTACLE_LINE_FRACTION`` of the way
        from the sphere to the bound, and the sides within the bound of the line win over those beyond it (a knot
        beyond the bound can only end in a refusal).
        """
        xyz = self.robot.hand_positions(q[None, :])[0]
        c = np.asarray(ob.center_m, dtype=float)
        d = xyz - c
        n1, n2 = side_directions(np.asarray(self.robot.hand_jacobian(q), dtype=float)[:3] @ qd, d)
        sides = [n1, -n1, n2, -n2]
        if float(np.linalg.norm(d)) >= 0.1 * ob.radius_m:
            sides.insert(0, d / float(np.linalg.norm(d)))
        reach = ob.radius_m * (1.0 + OBSTACLE_CLEARANCE_FRACTION) + OBSTACLE_CLEARANCE_M
        targets = [c + reach * u for u in sides]
        if line is not None:
            a, b, bound = (np.asarray(x, dtype=float) for x in line)
            _, foot = _line_foot(a, b, c)
            across = foot - c
            from_line = float(np.linalg.norm(across))  # [m] of the centre from the line
            room = from_line + float(bound) - ob.radius_m  # [m] between the sphere and the bound, across the line
            if from_line > 0.0 and OBSTACLE_LINE_FRACTION * room >= OBSTACLE_MIN_CLEARANCE_M:
                r_line = ob.radius_m + min(reach - ob.radius_m, OBSTACLE_LINE_FRACTION * room)
                targets.insert(0, c + r_line * across / from_line)

        def off_line(x: np.ndarray) -> float:  # distance beyond the bound of the segment [m] (0: within)
            if line is None:
                return 0.0
            return max(0.0, float(segment_deviation_m(x[None, :], a, b)[0]) - float(bound))

        found = [(off_line(x), float(np.linalg.norm(q_new - q)), q_new)
                 for x, q_new in ((x, position_ik(self.robot, x, q)) for x in targets) if q_new is not None]
        best = min(found, key=lambda f: f[:2])[2] if found else None
        return best, targets[0]

    def with_midpoints(self, knots: Knots, traj: Trajectory, times_s: np.ndarray, *, movea: bool = True,
                       movel: bool = False) -> tuple[Knots, np.ndarray]:
        """The knots with a ``"free"`` knot inside the MOVEA (``movea``) and MOVEL (``movel``) transitions, and times.

        The times are the knots' on ``traj``. A new knot is the trajectory's breakpoint nearest the middle (in time)
        of the transition, its direction the trajectory's there. A MOVEA segment has no line to keep, so step 6 may
        move it anywhere in joint space; in a MOVEL segment the programme keeps the hand within the segment's bound.
        """
        b = traj.breakpoints_s
        for k in range(knots.n_knots - 2, -1, -1):
            if not (movel if self.movel[int(knots.segment[k])] else movea):
                continue
            inside = b[(b > times_s[k]) & (b < times_s[k + 1])]
            if inside.size == 0:
                continue
            tm = np.array([inside[np.argmin(np.abs(inside - 0.5 * (times_s[k] + times_s[k + 1])))]])
            qd = traj.qd(tm)[0]
            e = qd / max(float(np.linalg.norm(qd)), np.finfo(float).tiny)
            q = traj.q(tm)[0]
            xyz, rpy_deg = self.robot.hand_position_rpy(q)
            knots = knots.insert(k, q, e, np.concatenate([xyz, np.radians(rpy_deg)]), "free")
            times_s = np.insert(times_s, k + 1, tm[0])
        return knots, times_s

    def stage_knots(self, knots: Knots, traj: Trajectory, movable: bool, every_transition: bool = False
                    ) -> StageProgramme:
        """A stage's knots (with its free midpoints), their times on ``traj`` and which of them move.

        See :meth:`programme`. The stage's :class:`KnotStateProgramme` is built by the first :meth:`programme` call
        that solves it and kept with them, so that the moving stage builds one programme for both of its starts (it
        depends on the stage, not on the start).
        """
        o = self.options
        times = knot_times_s(knots, traj)
        if movable and (o.free_midpoints or o.movel_midpoints or every_transition):
            knots, times = self.with_midpoints(knots, traj, times, movea=o.free_midpoints or every_transition,
                                               movel=o.movel_midpoints or every_transition)
        free = np.array([movable and ((kd == "free") or (kd != "via" and o.free_rectification_points))
                         for kd in knots.kind])
        return StageProgramme(knots, times, free)

    def programme(self, knots: Knots, traj: Trajectory, bound_m: np.ndarray | None, movable: bool,
                  every_transition: bool = False, start_path: tuple[Trajectory, int] | None = None,
                  built: StageProgramme | None = None) -> tuple[dict, tuple | None]:
        """One stage of step 6 from step 5's trajectory (or, ``every_transition``, a refinement round from a kept one).

        Returns (what it did, (trajectory, timing, deviations, path, knots) or None).

        Args:
            knots: the knots ``traj`` passes.
            traj: step 5's timed trajectory, the start.
            bound_m: the bound [m] of each MOVEL segment's deviation (None: no deviation rows).
            movable: the stage moves the rectification points (``free_rectification_points``) and, with
                ``free_midpoints``, a knot added inside every MOVEA transition (with ``movel_midpoints``, inside every
                MOVEL one too); False: the knots stay.
            every_transition: a refinement round (``knot_refinements``): a knot is added inside every transition
                and moved, whatever ``free_midpoints`` says (``movable`` must be True).
            start_path: (step 5's path, the refinements of its timing): the programme starts on that path, its nominal
                states at the knots (:func:`.knot_states.path_states`), instead of at the states ``traj`` passes
                the knots with (None).
            built: the stage's knots from :meth:`stage_knots` with these arguments, and the programme a previous call
                built on them (None: built here).

        The programme's path replaces ``traj`` only if its exact timing is faster, it keeps the joint position
        limits exactly and every MOVEL segment within ``bound_m`` on 1 ms samples. A converged path that crosses a
        position limit between the samples is repaired first (up to ``PROGRAMME_ATTEMPTS`` solves; the record's
        ``iterations`` are their sum). A programme or a timing that
        fails leaves ``traj``.
        """
        o = self.options
        t0 = time.perf_counter()
        info: dict = {"kept": False, "moves_knots": movable, "duration_before_s": traj.duration_s,
                      "start": "timed" if start_path is None else "path"}
        if every_transition:
            info["refinement"] = True
        try:
            if built is None:
                built = self.stage_knots(knots, traj, movable, every_transition)
            knots, times, free = built.knots, built.times_s, built.free
            info["moved_knots"] = int(free.sum())
            if movable and not free.any():  # nothing to move: the fixed stage's programme
                info["reason"] = "no knot can move (no rectification point, no MOVEA transition to split)"
                return info | {"solve_time_s": time.perf_counter() - t0}, None
            if start_path is None:
                start = states_on(knots, traj, times)
            else:
                p5, refinements = start_path
                start = path_states(knots, p5, traj, times, time_grid(p5, o.n_grid * 2 ** refinements))
            if built.programme is None:
                built.programme = KnotStateProgramme(
                    self.robot, knots, self.cs, torque_margin=o.torque_margin, free_directions=o.free_directions,
                    accelerations=o.boundary_accelerations, free_positions=free,
                    bound_m=None if bound_m is None else bound_m * o.programme_bound_fraction,
                    via_xyz=self.shape.poses[:, :3], movel=self.movel, samples_per_transition=o.programme_samples,
                    obstacles=self.obstacles)
            prog = built.programme
            tighten, state = None, start
            for attempt in range(PROGRAMME_ATTEMPTS):
                sol = prog.solve(state, {"max_iter": int(o.programme_max_iterations),
                                         "max_wall_time": float(o.programme_max_time_s)}, tighten_rad=tighten)
                info |= {"status": sol.status, "iterations": info.get("iterations", 0) + sol.iterations,
                         "sampled_duration_s": sol.duration_s, "samples_per_transition": o.programme_samples,
                         "attempts": attempt + 1}
                path = sol.states.path(knots)
                below, above = _limit_excess_rad(self.robot, path)
                excess = float(max(below.max(), above.max()))
                if excess <= POSITION_TOLERANCE_RAD or not sol.solved:
                    break
                # the quintics bulged past a limit between the samples: the rows of those transitions and joints move
                # inside by REPAIR_FACTOR x the excess, and the programme is solved again from its solution
                below, above = REPAIR_FACTOR * below, REPAIR_FACTOR * above
                tighten = (below, above) if tighten is None else (tighten[0] + below, tighten[1] + above)
                state = sol.states
            if excess > POSITION_TOLERANCE_RAD:
                info["reason"] = f"its path leaves a joint position limit by {np.degrees(excess):.3g} deg"
                return info | {"solve_time_s": time.perf_counter() - t0}, None
            new, timing, new_dev = self.timed(path)
        except (SetupError, CompileError):
            raise  # the machine's set-up, not this programme's outcome: it would fail every programme alike
        except TrajoptError as exc:
            info["reason"] = f"{type(exc).__name__}: {exc}"[:300]
            return info | {"solve_time_s": time.perf_counter() - t0}, None
        info |= {"duration_s": new.duration_s, "solve_time_s": time.perf_counter() - t0,
                 "deviation_m": [d[0] for d in new_dev], "bound_m": None if bound_m is None else bound_m.tolist()}
        if bound_m is not None and self.segments_over_bound(new_dev, bound_m):
            info["reason"] = "its trajectory leaves the deviation bound"
            return info, None
        if self.intrusions(new):
            info["reason"] = "its trajectory enters an obstacle"
            return info, None
        if not new.duration_s < traj.duration_s:
            info["reason"] = "not faster"
            return info, None
        info["kept"] = True
        moved = replace(knots, q=sol.states.q.copy())
        return info, (new, timing, new_dev, path, moved)

    def step6(self, knots: Knots, traj: Trajectory, dev: list, path: tuple[Trajectory, int] | None = None
              ) -> tuple[dict, tuple | None]:
        """Step 6: the fixed stage (the knots stay) and, if any knot may move, the moving stage, both from step 5.

        The moving stage keeps every MOVEL segment within the bound or, without one, within step 5's deviation on
        that segment (moving the points never widens the shape). The faster kept result wins. Both start from
        step 5's trajectory: on the thesis task at 3 cm the moving stage reached 1.1325 s from there and 1.1513 s
        from the fixed stage's result; on 16 UR5 and Panda suite tasks, started from the fixed stage's result it
        was slower on 6 (by 0.6-54 %), faster on 3 and within 0.5 % on 7. With ``path_start`` (and ``path``, step
        5's path and its timing's refinements) the moving stage runs from two starts (:meth:`moving_stage`). With
        ``fixed_stage = "fallback"`` the moving stage runs first and the fixed one only when the moving stage's
        result is not kept. Then the ``knot_refinements`` rounds (:meth:`refined`). Returns (the record of the
        stage or round that won, or of the last one, with ``stages`` holding every record, the fixed stage first;
        the result or None).
        """
        o, bound = self.options, self.options.max_deviation_m
        n_seg = len(self.movel)
        fixed_bound = None if bound is None else np.full(n_seg, bound)
        moving = o.free_rectification_points or o.free_midpoints or o.movel_midpoints
        if moving and o.fixed_stage == "fallback":  # the moving stage first, the fixed one only if it is not kept
            info2, other, records = self.moving_stage(knots, traj, dev, path)
            if other is not None:
                return self.refined(info2 | {"kept": True, "stages": [{"moves_knots": False, "kept": False,
                                                                       "reason": "not run (fixed_stage = fallback)"},
                                                                      *records]}, other, dev)
            info, best = self.programme(knots, traj, fixed_bound, movable=False)
            return self.refined((info if best is not None else info2) | {"kept": best is not None,
                                                                         "stages": [info, *records]}, best, dev)
        info, best = self.programme(knots, traj, fixed_bound, movable=False)
        stages = [info]
        if moving:
            info2, other, records = self.moving_stage(knots, traj, dev, path)
            stages.extend(records)
            if other is not None and (best is None or other[0].duration_s < best[0].duration_s):
                info, best = info2, other
            elif best is None:
                info = info2
        return self.refined(info | {"kept": best is not None, "stages": stages}, best, dev)

    def moving_stage(self, knots: Knots, traj: Trajectory, dev: list, path: tuple[Trajectory, int] | None
                     ) -> tuple[dict, tuple | None, list[dict]]:
        """The moving stage from step 5's timed states and, with ``path_start``, from step 5's path too.

        Returns (the record of the faster kept start, or of the last; its result or None; both records). The two
        starts reach different local optima (``benchmarks/README.md``, "Step 6's start and its position rows"): the
        timed states carry the timing's transition durations, the path start keeps the path's geometry.
        """
        bound = self.shape_bound_m(dev)
        try:  # one programme for both starts (it depends on the stage only)
            built: StageProgramme | None = self.stage_knots(knots, traj, movable=True)
        except (SetupError, CompileError):
            raise
        except TrajoptError:
            built = None  # each start's programme() meets the error again and records it
        info, best = self.programme(knots, traj, bound, movable=True, built=built)
        records = [info]
        if path is None or not self.options.path_start or info.get("moved_knots") == 0:
            return info, best, records  # no second start, or no knot to move
        info_p, other = self.programme(knots, traj, bound, movable=True, start_path=path, built=built)
        records.append(info_p)
        if other is not None and (best is None or other[0].duration_s < best[0].duration_s):
            return info_p, other, records
        return (info if best is not None else info_p), best, records

    def refined(self, info: dict, best: tuple | None, dev: list) -> tuple[dict, tuple | None]:
        """Step 6's refinement (``knot_refinements`` rounds) from the stages' result ``best``.

        Each round adds a knot inside every transition of the kept path's knots and moves every non-via knot, the
        hand within the moving stage's bound of each MOVEL segment (``max_deviation_m``, or step 5's deviation
        ``dev``); its result must be faster than the one it starts from, and the rounds stop at the first that is
        not. Returns the record of the last kept stage or round (``stages`` with every record) and the result.
        """
        stages = info["stages"]
        for _ in range(self.options.knot_refinements):
            if best is None:
                break
            traj, _timing, _dev, _path, knots = best
            info_r, other = self.programme(knots, traj, self.shape_bound_m(dev), movable=True, every_transition=True)
            stages.append(info_r)
            if other is None:
                break
            info, best = info_r, other
        return info | {"kept": best is not None, "stages": stages}, best

    def shape_bound_m(self, dev: list) -> np.ndarray:
        """The moving stage's bound per segment [m]: ``max_deviation_m``, or step 5's deviation (1 mm at least)."""
        bound = self.options.max_deviation_m
        if bound is None:
            return np.array([max(d[0], MIN_SHAPE_BOUND_M) for d in dev])
        return np.full(len(self.movel), bound)


def side_directions(hand_velocity: np.ndarray, radial: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two orthonormal directions [unit] perpendicular to the hand's velocity (the sides a free knot is tried on).

    Where the hand is at rest (velocity below ``REST_HAND_SPEED_M_S``; seen on a UR5 task whose deepest intrusion
    fell where the timed trajectory stops), perpendicular to the radial direction from the sphere's centre instead,
    and to the vertical if the hand is at the centre too.
    """
    axis = np.asarray(hand_velocity, dtype=float)
    if float(np.linalg.norm(axis)) < REST_HAND_SPEED_M_S:
        axis = np.asarray(radial, dtype=float)
        if float(np.linalg.norm(axis)) < REST_HAND_SPEED_M_S:
            axis = np.array([0.0, 0.0, 1.0])
    axis = axis / float(np.linalg.norm(axis))
    n1 = np.cross(axis, [0.0, 0.0, 1.0])
    if float(np.linalg.norm(n1)) < 1e-6:
        n1 = np.cross(axis, [1.0, 0.0, 0.0])
    n1 /= float(np.linalg.norm(n1))
    return n1, np.cross(axis, n1)


def _point_names(task) -> list[str]:
    """The task's via points as messages name them: their names, or ``point k``."""
    return [p.name or f"point {k + 1}" for k, p in enumerate(task.points)]


def _line_foot(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[float, np.ndarray]:
    """(lambda, foot): the point of the line a + lambda (b - a) nearest c, and its parameter."""
    d = b - a
    lam = float((c - a) @ d / max(float(d @ d), np.finfo(float).tiny))
    return lam, a + lam * d


def _check_bound_passable(task, shape: ShapeConstraints, obstacles: tuple, bound_m: float) -> None:
    """Refuse a task whose deviation bound no path can keep around an obstacle.

    A MOVEL segment's hand path stays within ``bound_m`` of the segment, so it crosses the plane perpendicular to
    the segment through an obstacle's centre (when the centre projects inside the segment) inside the disk of
    radius ``bound_m`` around the line; the sphere cuts that plane in a disk of its radius, ``d`` from the line.
    When ``radius >= d + bound_m`` the sphere's disk covers the bound's: every admissible path enters the sphere.

    Raises:
        InfeasibleError: naming the segment, the obstacle, and the bound that would leave room.
    """
    names = _point_names(task)
    xyz = shape.poses[:, :3]
    for j, cmd in enumerate(shape.commands):
        if cmd is not Command.MOVEL:
            continue
        for k, ob in enumerate(obstacles):
            c = np.asarray(ob.center_m, dtype=float)
            lam, foot = _line_foot(xyz[j], xyz[j + 1], c)
            d = float(np.linalg.norm(c - foot))
            if 0.0 < lam < 1.0 and ob.radius_m >= d + bound_m:
                raise InfeasibleError(
                    f"segment {j + 1} ({names[j]} -> {names[j + 1]}, MOVEL): {ob.name or f'obstacle {k + 1}'} "
                    f"(radius {100 * ob.radius_m:.3g} cm) lies {100 * d:.3g} cm from the line and covers its "
                    f"{100 * bound_m:g} cm bound: no path within the bound passes it; raise max_deviation_m above "
                    f"{100 * (ob.radius_m - d):.3g} cm, move the obstacle, or plan the segment with MOVEA")


def _knots_of(shape: ShapeConstraints) -> Knots:
    n = len(shape.joint_points)
    return Knots(shape.joint_points.copy(), shape.joint_unit_velocity.copy(), np.arange(n - 1),
                 np.ones(n, dtype=bool), shape.poses.copy(), ("via",) * n)


def plan_ap_plus(robot, task, options: ApPlusOptions | None = None) -> Result:
    """Plan a task with ``ap_plus``: the thesis planner with the improvements of its conclusion, timed exactly.

    Args:
        robot: a :class:`~trajopt.core.robots.SerialRobot`.
        task: the :class:`~trajopt.core.tasks.Task`.
        options: :class:`ApPlusOptions` (every improvement on, the thesis's rectification rule).

    Returns:
        A :class:`~trajopt.core.result.Result` (method ``"ap_plus"``) whose trajectory visits the via points at
        its via times and keeps the limits of the constraint set on the validator's dense sampling, with an
        :class:`ApPlusDiagnostics`.

    Raises:
        InvalidInputError, JointLimitError, UnreachablePoseError, InfeasibleError, SolverError.
        ConvergenceError: with ``max_deviation_m``, a MOVEL segment still over the bound after the last round.
    """
    options = options or ApPlusOptions()
    t0 = time.perf_counter()
    q_pts = task.joint_points(robot)
    check_rest_gravity(robot, q_pts)
    shape = step1_shape_constraints(robot, task, q_pts, epsilon=options.epsilon, variant=options.variant)
    t1 = time.perf_counter()
    planner = _Planner(robot, shape, options, task.obstacles if options.avoid_obstacles else ())
    if options.max_deviation_m is not None:
        _check_bound_passable(task, shape, planner.obstacles, options.max_deviation_m)
    knots = _knots_of(shape)
    bound = options.max_deviation_m
    rounds = 0
    if bound is None:  # the thesis's step 5 on the path of step 2's speeds
        first = planner.path_of(knots, heuristic_speeds(knots, nominal_durations_s(knots, planner.speed),
                                                        shape.delta, planner.speed),
                                nominal_durations_s(knots, planner.speed))
        knots, _ = thesis_rectification(robot, shape, knots, first)
    else:  # improvement 3 with step 2's speeds: rounds of one point per segment over the bound
        while True:
            rounds += 1
            h = nominal_durations_s(knots, planner.speed)
            path = planner.path_of(knots, heuristic_speeds(knots, h, shape.delta, planner.speed), h)
            knots, added = bound_rectification(robot, shape, knots, path, bound, options.rectification_offset,
                                               options.max_rectification_points,
                                               free_orientation=options.free_orientation)
            if not added:
                break
    final_rounds = 0
    while True:
        rounds += 1
        plan, traj, timing, dev = planner.timed_plan(planner.bounded_speeds(knots))
        if bound is None or final_rounds >= MAX_FINAL_ROUNDS:
            break
        knots, added = bound_rectification(robot, shape, knots, traj, bound, options.rectification_offset,
                                           options.max_rectification_points, deviations=dev,
                                           free_orientation=options.free_orientation)
        if not added:
            break
        final_rounds += 1
    for obstacle_round in range(MAX_OBSTACLE_ROUNDS + 1):  # improvement 4: a knot out of every obstacle entered
        hits = planner.intrusions(traj)
        if not hits:
            break
        if obstacle_round == MAX_OBSTACLE_ROUNDS:
            k_ob, t_hit, depth = max(hits, key=lambda h: h[2])
            ob = planner.obstacles[k_ob]
            raise ConvergenceError(f"ap_plus: the hand still enters {ob.name or f'obstacle {k_ob + 1}'} by "
                                   f"{100 * depth:.3g} cm (t = {t_hit:.3f} s) after {MAX_OBSTACLE_ROUNDS} rounds of "
                                   "free knots; move the obstacle or the via points")
        knots = planner.around_obstacles(knots, traj, hits)
        rounds += 1
        try:
            plan, traj, timing, dev = planner.timed_plan(planner.bounded_speeds(knots))
        except InvalidInputError:
            raise
        except TrajoptError as exc:  # the path around the obstacles could not be timed: say where it came from
            around = ", ".join(planner.obstacles[k].name or f"obstacle {k + 1}" for k, _, _ in hits)
            why = str(exc).removeprefix("ap_plus: ")
            raise ConvergenceError(f"ap_plus: round {obstacle_round + 1} of free knots around {around}: {why}; move "
                                   "the obstacle or the via points"
                                   + (", or raise max_deviation_m" if bound is not None else "")) from exc
    programme = None
    # step 6 is for speed: a result step 5 left over the bound is refused below (on the UR5 reliability tasks such
    # a programme took 134 s to fail; it can bring some within, e.g. the thesis task with no rectification point)
    if options.knot_programme and options.dynamic_via_speeds and not planner.segments_over_bound(dev):
        programme, better = planner.step6(knots, traj, dev, path=(plan["path"], timing.refinements))
        if better is not None:
            traj, timing, dev, path, knots = better
            plan = plan | {"path": path}
    if bound is not None:  # the bound is a promise: a segment still over it after the last round is a refusal
        over = planner.segments_over_bound(dev)
        if over:
            j = over[0]
            names = _point_names(task)
            free = sum(1 for k in np.flatnonzero(~knots.is_via)
                       if knots.kind and knots.kind[k] == "free" and int(knots.segment[k]) == j)
            if free and planner.obstacles:  # improvement 4's knots pushed the hand out, not a lack of points
                around = ", ".join(ob.name or f"obstacle {k + 1}" for k, ob in enumerate(planner.obstacles))
                raise ConvergenceError(
                    f"ap_plus: segment {j + 1} ({names[j]} -> {names[j + 1]}) keeps the hand {100 * dev[j][0]:.2f} "
                    f"cm from its line, over the {100 * bound:g} cm bound: its {free} free knot(s) around the "
                    f"obstacles ({around}) leave the bound; raise max_deviation_m, move the obstacle, or plan the "
                    "segment with MOVEA")
            raise ConvergenceError(
                f"ap_plus: segment {j + 1} ({names[j]} -> {names[j + 1]}) keeps the hand {100 * dev[j][0]:.2f} cm "
                f"from its line, over the {100 * bound:g} cm bound, after {rounds} rounds "
                f"({knots.rectification_count()[j]} rectification points; at most {options.max_rectification_points} "
                f"per segment, {MAX_FINAL_ROUNDS} rounds on the timed trajectory); raise max_deviation_m or "
                "max_rectification_points")
    t2 = time.perf_counter()
    diagnostics = ApPlusDiagnostics(
        improvements={"dynamic_via_speeds": options.dynamic_via_speeds,
                      "boundary_accelerations": options.boundary_accelerations,
                      "deviation_bound_m": bound, "knot_programme": programme is not None,
                      "obstacles": len(planner.obstacles)},
        knot_kinds=knots.kind, rectification_points=knots.rectification_count().tolist(),
        speed_magnitudes_rad_s=plan["K"].tolist(), heuristic_magnitudes_rad_s=plan["K0"].tolist(),
        heuristic_duration_s=float(plan["heuristic"]), search_duration_s=float(plan["value"]),
        search_evaluations=planner.evaluations, rounds=rounds, position_fallback=float(plan["factor"]),
        deviation_m=[d[0] for d in dev], via_times_s=traj.via_times_s.tolist(),
        segment_durations_s=np.diff(traj.via_times_s).tolist(), timing=timing, programme=programme, shape=shape,
        path=plan["path"],
        build_time_s=t1 - t0, solve_time_s=t2 - t1)
    return Result(METHOD_NAME, traj, planner.cs, Status.OK, t1 - t0, t2 - t1, visits_via_points=True,
                  diagnostics=diagnostics)
