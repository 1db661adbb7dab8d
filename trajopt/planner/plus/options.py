"""Options of ``ap_plus`` (the thesis planner with the improvements of its conclusion)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from ...core.errors import InvalidInputError, fmt_number
from ...core.option_types import Inactive, check_field_types, check_no_inactive
from ...core.result import ConstraintSet
from ...core.validation import MAX_DEVIATION_BOUND_M
from ..shape import VARIANTS

FIXED_STAGE_MODES = ("always", "fallback")  # step 6's fixed stage: beside the moving one, or only when it is not kept
MAX_GRID = 100_000  # TOPP-RA grid intervals (the final timing and the search's): a few seconds per timing already
# constraint samples per transition of step 6's programme: 6-16 were measured (benchmarks/README.md); 100000 made the
# NLP's graph too large to build in minutes
MAX_PROGRAMME_SAMPLES = 200
# rounds of step 6's refinement: each doubles the transitions, and a round took 5-15 s on UR5 suite tasks
MAX_KNOT_REFINEMENTS = 4

STEP6 = "knot_programme = true and dynamic_via_speeds = true (step 6 runs after the speed search)"
# options that act only in some configurations (plan_ap_plus: step 6 runs when both knot_programme and
# dynamic_via_speeds; its moving stage when a knot may move; steps 3-5's added points only under a deviation bound)
INACTIVE: tuple[Inactive, ...] = (
    Inactive(("max_evaluations", "knot_programme"), lambda o: o.dynamic_via_speeds,
             "dynamic_via_speeds = true (the speed search, which step 6 starts from)"),
    Inactive(("free_directions", "free_rectification_points", "free_midpoints", "movel_midpoints", "path_start",
              "fixed_stage", "knot_refinements", "programme_samples", "programme_max_iterations",
              "programme_max_time_s", "programme_bound_fraction"),
             lambda o: o.knot_programme and o.dynamic_via_speeds, STEP6),
    Inactive(("path_start", "fixed_stage"),
             lambda o: o.free_rectification_points or o.free_midpoints or o.movel_midpoints,
             "free_rectification_points, free_midpoints or movel_midpoints is true (step 6's moving stage)"),
    Inactive(("rectification_offset", "max_rectification_points", "free_orientation"),
             lambda o: o.max_deviation_m is not None, "max_deviation_m is set (improvement 3's added points)",
             false_is_off=False),  # free_orientation = false chooses how the points are placed: a mode
)


@dataclass(frozen=True)
class ApPlusOptions:
    """Options of :func:`trajopt.planner.plus.plan_ap_plus`; each improvement can be switched off (ablation).

    Attributes:
        dynamic_via_speeds: improvement 1 (seed line 1153): the speed magnitude K [rad/s] at every interior knot
            (via points and rectification points) is chosen to minimise the time-optimal duration of the path
            (a derivative-free search whose inner loop is the TOPP-RA timing on a coarse grid). False: step 2's
            heuristic (eq. 3.19 at the via points, the coordinated speed at the rectification points).
        boundary_accelerations: improvement 2 (seed lines 1153-1156): non-zero accelerations E, F at the ends of
            the transitions, the mean of the two adjoining cubic transitions' end accelerations, so a joint
            limiting on two consecutive transitions in the same direction need not decelerate between them.
            False: E = F = 0 (the thesis).
        max_deviation_m: improvement 3 (seed line 1157): bound [m] on the hand's distance from the straight line of
            every MOVEL segment, met by adding rectification points (on the line, at the worst deviation, moved
            ``rectification_offset`` of the bound towards the hand) until the trajectory, sampled every
            millisecond, keeps it. None (default): the thesis's step 5, one eq. 3.17 point in a MOVEL segment
            whose mid-time position is farther from its line than that point.
        variant: step-1 velocity directions, ``"listing"`` (appendix E) or ``"text"`` (eq. 3.13).
        epsilon: shape factor of eq. 3.17, in [0, 1] (thesis: 0.10).
        constraint_set: ``torque`` (motor torques and joint positions) or ``torque+speed`` (plus joint speeds).
        n_grid: intervals of the final TOPP-RA grid (refined up to three times if the dense check asks).
        n_grid_search: intervals of the coarse TOPP-RA grid of the speed search.
        max_evaluations: cap on the path timings of the speed search (per rectification round).
        torque_margin: fraction by which the limits are tightened in the final timing (the torques between
            grid points are not constrained; the dense check must find every ratio <= 1).
        timing_midpoints: the final timing's torque rows at the midpoint of every grid interval too, not only at
            its ends. False (the default, with which every stored row was planned): the torque bulges between the
            grid points and the dense check raises the margin (0.5 % -> 1.35-1.6 % on the thesis task). True, with
            ``torque_margin = 0``: 0.21-0.29 % shorter on the thesis task, up to 3.1 % on 27 suite tasks, never longer
            (``benchmarks/README.md``, twenty-sixth session).
        rectification_offset: fraction of ``max_deviation_m`` by which an added rectification point is moved off
            the line towards the hand's worst position, in [0, 1) (0: on the line).
        max_rectification_points: cap on the rectification points added to one segment by improvement 3.
        free_orientation: improvement 3's points leave the hand's orientation free (position-only IK nearest the
            joint-space line between the neighbouring knots); False: the orientation interpolated along the line
            too, as the thesis's MOVEL and eq. 3.17's point.
        knot_programme: improvement 1 with the dynamics in the loop (:mod:`.knot_states`): after the search, the
            knots' speeds, accelerations and the transition durations are chosen by a nonlinear programme (IPOPT,
            exact derivatives of the robot's inverse dynamics) minimising the motion time, its path then timed
            exactly; kept when faster and within every bound. Needs ``dynamic_via_speeds``.
        free_directions: the programme chooses the knots' speed vectors (magnitude and direction, the conclusion's
            "optionally, direction"); False: the magnitudes along step 1's directions only (the shape constraint).
        free_rectification_points: step 6 runs a second, moving stage beside its fixed one (both from step 5's
            result; the faster is kept) that also moves the rectification points (their joint vectors, orthogonally
            to their direction), the hand kept within ``max_deviation_m`` of the lines or, without it, within step
            5's deviation on each MOVEL segment (the shape never widens); the via points never move. False: the
            points stay where improvement 3 or the thesis's rule put them.
        free_midpoints: the moving stage also adds a knot inside every MOVEA transition (the timed trajectory's
            point halfway in time) and moves it in joint space (a MOVEA segment has no line to keep).
        movel_midpoints: the moving stage also adds a knot inside every MOVEL transition and moves it, the hand kept
            within the stage's bound of the segment's line (``max_deviation_m``, or step 5's deviation on that
            segment), as a ``knot_refinements`` round does, but in the stage itself (from step 5's trajectory).
            Measured on 48 suite tasks and the thesis task in ``benchmarks/README.md`` ("Knots inside the MOVEL
            transitions").
        knot_refinements: rounds of step 6's refinement after its stages (0: none). Each round starts from the
            kept result, adds a ``"free"`` knot inside every transition (MOVEL ones too, the hand kept within the
            moving stage's bound of its segment) and solves the programme again; its path is kept when its exact
            timing is faster, and the rounds stop at the first one not kept. Measured with 2 rounds on 48 suite
            tasks (``experiments/suites/README.md``): T 0.978 / 0.913 / 0.898 of the default's (median, IRB-6 /
            UR5 / Panda), never slower, at 8-10 times the compute.
        path_start: step 6's moving stage runs from a second start, step 5's path itself (its nominal states at the
            knots, slowed uniformly until the samples keep the torque limits), beside step 5's timed states; the
            faster kept result is taken. Measured in ``benchmarks/README.md`` ("Step 6's start and its position rows").
        fixed_stage: when step 6's fixed stage runs beside the moving one: ``"always"`` (both run, the faster result
            is kept) or ``"fallback"`` (the moving stage first; the fixed stage only when the moving stage's result
            is not kept). Measured (``benchmarks/README.md``): the same T on 299 of the 300 suite tasks at 0.72-0.73x
            the compute; on the thesis task case B 1.1506 s against 1.1316 s (the fixed stage wins there).
        avoid_obstacles: improvement 4 (seed line 1158): the task's obstacle spheres are answered by free knots
            (one where the hand goes deepest into each sphere it enters, moved out of it, steps 3-5 again, up to
            ``MAX_OBSTACLE_ROUNDS``), and step 6 keeps the hand out of them. False: they are ignored (the
            method boundary's validator still checks them, so a trajectory through one is ``validation_failed``).
        programme_samples: constraint samples per transition of the programme (the knots besides).
        programme_max_iterations: IPOPT's iteration cap in the programme (its last iterate's path is still timed
            exactly and kept only if faster). The thesis task converges in 94 iterations (3 cm, points fixed) and
            106-142 (points free, 1 and 2 MUMPS threads); 300 leaves room for round-off elsewhere.
        programme_max_time_s: IPOPT's wall-time cap in the programme [s] (a machine-dependent stop, like the
            iteration cap; measured programmes take 1-10 s on the suites' tasks).
        programme_bound_fraction: the deviation bound the programme keeps at its samples, as a fraction of
            ``max_deviation_m`` (the hand between samples may go further; the trajectory is measured at 1 ms).
    """

    dynamic_via_speeds: bool = True
    boundary_accelerations: bool = True
    max_deviation_m: float | None = None
    variant: str = "listing"
    epsilon: float = 0.10
    constraint_set: ConstraintSet = ConstraintSet.TORQUE
    n_grid: int = 400
    n_grid_search: int = 60
    max_evaluations: int = 60
    torque_margin: float = 0.005
    timing_midpoints: bool = False
    rectification_offset: float = 0.5
    max_rectification_points: int = 8
    free_orientation: bool = True
    knot_programme: bool = True
    free_directions: bool = True
    free_rectification_points: bool = True
    free_midpoints: bool = True
    movel_midpoints: bool = False
    path_start: bool = True
    fixed_stage: str = "always"
    knot_refinements: int = 0
    avoid_obstacles: bool = True
    programme_samples: int = 12
    programme_max_iterations: int = 300
    programme_max_time_s: float = 30.0
    programme_bound_fraction: float = 0.95
    INACTIVE_RULES: ClassVar[tuple[Inactive, ...]] = INACTIVE

    def __post_init__(self):
        check_field_types(self)
        if self.variant not in VARIANTS:
            raise InvalidInputError(f"unknown variant {self.variant!r}; valid: {', '.join(VARIANTS)}")
        if not (math.isfinite(self.epsilon) and 0.0 <= self.epsilon <= 1.0):
            raise InvalidInputError(f"shape factor epsilon must be in [0, 1] (thesis: 0.10), got "
                                    f"{fmt_number(self.epsilon)}")
        if self.max_deviation_m is not None and not (math.isfinite(self.max_deviation_m)
                                                     and 0.0 < self.max_deviation_m <= MAX_DEVIATION_BOUND_M):
            raise InvalidInputError(f"max_deviation_m must be in (0, {MAX_DEVIATION_BOUND_M:g}] m or None, got "
                                    f"{fmt_number(self.max_deviation_m)}")
        if self.fixed_stage not in FIXED_STAGE_MODES:
            raise InvalidInputError(f"fixed_stage must be one of {', '.join(FIXED_STAGE_MODES)}, got "
                                    f"{self.fixed_stage!r}")
        object.__setattr__(self, "constraint_set", ConstraintSet(self.constraint_set))
        if self.constraint_set is ConstraintSet.SPEED_ACCELERATION:
            raise InvalidInputError("ap_plus keeps the torque limits: constraint_set must be 'torque' or "
                                    "'torque+speed'")
        for name, low, high in (("n_grid", 10, MAX_GRID), ("n_grid_search", 10, MAX_GRID),
                                ("max_evaluations", 0, None), ("max_rectification_points", 0, None),
                                ("programme_samples", 1, MAX_PROGRAMME_SAMPLES), ("programme_max_iterations", 1, None),
                                ("knot_refinements", 0, MAX_KNOT_REFINEMENTS)):
            if int(getattr(self, name)) < low:
                raise InvalidInputError(f"{name} must be >= {low}, got {fmt_number(getattr(self, name))}")
            if high is not None and int(getattr(self, name)) > high:
                raise InvalidInputError(f"{name} must be <= {high}, got {fmt_number(getattr(self, name))}")
        if not (0.0 <= self.torque_margin < 0.5):
            raise InvalidInputError(f"torque_margin must be in [0, 0.5), got {fmt_number(self.torque_margin)}")
        if not (math.isfinite(self.programme_max_time_s) and self.programme_max_time_s > 0.0):
            raise InvalidInputError(f"programme_max_time_s must be > 0 [s], got "
                                    f"{fmt_number(self.programme_max_time_s)}")
        if not (0.0 < self.programme_bound_fraction <= 1.0):
            raise InvalidInputError(f"programme_bound_fraction must be in (0, 1], got "
                                    f"{fmt_number(self.programme_bound_fraction)}")
        if not (0.0 <= self.rectification_offset < 1.0):
            raise InvalidInputError(f"rectification_offset must be in [0, 1), got "
                                    f"{fmt_number(self.rectification_offset)}")
        check_no_inactive(self, INACTIVE)
