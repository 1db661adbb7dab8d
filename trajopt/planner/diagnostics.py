"""What the thesis planner reports besides its trajectory: :class:`ApDiagnostics` (``Result.diagnostics``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .segment import SegmentModel
from .shape import ShapeConstraints


@dataclass
class ApDiagnostics:
    """Diagnostics of :func:`trajopt.planner.plan_ap` (the names of appendix E in ``docs/glossary.md``).

    Attributes:
        variant: ``"listing"`` or ``"text"`` (step 1's velocity directions).
        iterations_phase1: passes of MOVELA's first loop (thesis steps 2-4 and 6) until no bound changed by more
            than the tolerance (the last run when ``fixed_durations_s`` is given).
        iterations_phase2: passes of the rectification loop (steps 3, 5, 6); 0 when no segment is rectified.
        iterations_phase1_free: with ``fixed_durations_s``, the passes of the free first run; else None.
        limiting_joints: limiting joint of every segment, 1-based (the listing's ``LENT``).
        via_times_s: time [s] of every via point after the first (``BTIME``).
        segment_durations_s: duration [s] of every segment (``TLENT``).
        profile_cases: step 3's profile case ('a'-'d', fig. 3.6) per segment and joint.
        rectified_segments: 1-based segments given a rectification point (``LPOINT``).
        rectification_test: distances of the mid-time hand pose from the straight line, (position [m],
            orientation [rad]) per segment, NaN for MOVEA segments, shape (m, 2).
        scaling_factors: smallest time-scaling factor k of step 6 per segment in the last pass (k = 1: the
            torques reach their limits; k > 1: the segment could be faster).
        scaling_per_subsegment: k per segment, joint and sub-segment, shape (m, nq, 6), NaN where not sampled.
        uniform_rescale: factor 1/k of the optional whole-motion rescaling (``rescale_torque_ratio``), 1 if none.
        zero_speed_retries: 1-based segments redone with zero speed at their end via point (step 4 failed).
        forced_stops: 1-based via points given zero speed (``rest_on_coordination_failure``,
            ``keep_position_limits``).
        whole_turns: whole turns added per joint so that the motion starts inside the robot's joint limits (the
            listing's angles are in [0, 2 pi)), shape (nq,).
        peak_speed_ratio_model: largest plateau or via speed of the segment model over the joint speed limit,
            per joint, shape (nq,).
        peak_torque_ratio: largest |motor torque| / limit per motor, sampled every millisecond, shape (nq,).
        via_speeds_rad_s: joint speeds at the via points [rad/s], shape (n_points, nq).
        notes: where the listing does something a careful planner would not (a joint beyond its limits,
            torques above their limits): the result reproduces it faithfully and says so here.
        shape: the step-1 :class:`~trajopt.planner.shape.ShapeConstraints` (directions, rectification points).
        segment_model: the final :class:`~trajopt.planner.segment.SegmentModel` (A, C, T, bounds of every
            sub-segment; the listing's ``/DONNEE/`` and ``/CSTEP2/``).
        build_time_s: step 1 [s].
        solve_time_s: MOVELA and the conversion to a trajectory [s].
    """

    variant: str
    iterations_phase1: int
    iterations_phase2: int
    limiting_joints: list[int]
    via_times_s: list[float]
    segment_durations_s: list[float]
    profile_cases: list[list[str]]
    rectified_segments: list[int]
    rectification_test: np.ndarray
    scaling_factors: list[float]
    scaling_per_subsegment: np.ndarray
    uniform_rescale: float
    zero_speed_retries: list[int]
    forced_stops: list[int]
    whole_turns: np.ndarray
    peak_speed_ratio_model: np.ndarray
    peak_torque_ratio: np.ndarray
    via_speeds_rad_s: np.ndarray
    shape: ShapeConstraints = field(repr=False)
    segment_model: SegmentModel = field(repr=False)
    notes: list[str] = field(default_factory=list)
    iterations_phase1_free: int | None = None
    build_time_s: float = 0.0
    solve_time_s: float = 0.0

    @property
    def iterations(self) -> dict[str, int]:
        """Pass counts by phase: {"phase1": ..., "phase2": ...}."""
        return {"phase1": self.iterations_phase1, "phase2": self.iterations_phase2}
