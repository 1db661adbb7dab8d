"""Parameters of the thesis planner, with the thesis's defaults (BLOCK DATA of appendix E)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from ..core.errors import InvalidInputError, fmt_number, fmt_values
from ..core.option_types import Inactive, check_field_types, check_no_inactive
from ..core.result import ConstraintSet
from .shape import VARIANTS

MIN_TOLERANCE = 1e-4  # step 6 samples every tolerance x segment time: at 1e-9, billions of samples a pass (a hang)
# [s] a segment's fixed duration: at least the validator's 1 ms sampling step, at most what it can sample (1e9 s was
# refused only by the sampler's cap, in a message that did not name the option)
MIN_FIXED_DURATION_S, MAX_FIXED_DURATION_S = 1e-3, 1e4
MAX_INITIAL_BOUND = 1e4  # [rad/s], [rad/s^2] initial bounds beyond are a unit mistake (1e308 overflowed step 3)
MIN_INITIAL_BOUND = 1e-3  # [rad/s], [rad/s^2] and below (1e-300 made step 4's sub-segment durations -inf)

# a monotone rule that starts at or after both loops' caps never acts (the loops stop first)
INACTIVE: tuple[Inactive, ...] = (
    Inactive(("monotone_after_passes",),
             lambda o: o.monotone_after_passes is None
             or o.monotone_after_passes < max(o.max_iterations_phase1, o.max_iterations_phase2),
             "it is below a loop's iteration cap (max_iterations_phase1, max_iterations_phase2)"),
)


@dataclass(frozen=True)
class PlannerOptions:
    """Options of :func:`trajopt.planner.plan_ap`.

    Attributes:
        variant: step-1 velocity directions: ``"listing"`` (appendix E, Table 4.2) or ``"text"`` (eq. 3.13).
        epsilon: shape factor of the rectification point, eq. 3.17, in [0, 1] (``E`` = 0.10).
        tolerance: relative change of the bounds below which step 6 has converged (``ERROR`` = 0.05).
        initial_speed_rad_s: initial approximation of the joint speed bounds [rad/s]; None (default): the
            robot's joint speed limits (the IRB-6: Table A.4's 1.75 rad/s, the listing's ``TDM``).
        initial_acceleration_rad_s2: initial approximation of the acceleration bounds [rad/s^2]; None
            (default): the robot's acceleration limits (the IRB-6: the listing's ``ADM`` = 6.5 rad/s^2).
        jerk_max_rad_s3: jerk bound used by step 6 (``XJERK`` = 1e20, i.e. none: ``None``).
        constraint_set: ``torque`` (default, the listing: step 6 raises the speed bounds above the joint speed
            limits, and the result keeps only the motor torque and position limits) or ``torque+speed``
            (the plateau speeds are capped at the robot's joint speed limits in step 6).
        keep_position_limits: take every via point's angles within the joint limits (the listing's are in
            [0, 2 pi), so that a wrist may turn the long way round between two points), give zero speed to a
            via point whose speed lets a joint overshoot its position
            limits in an adjacent segment, and plan again (False, default: the listing, which does not check
            them; variant text, case A overshoots joint 3 by 2.55 deg, as the oracle's eqfix does).
        scale_last_blend: in step 6, also scale the bound of a segment's last blend when its only sample is the
            segment's last sample (the listing does not, and gives it the bound of the first blend; with the
            speed bounds kept, the limiting joint's accelerations then grow unchecked). None (default):
            True exactly when ``keep_speed_limits``.
        rescale_torque_ratio: when set (e.g. 1.05) and the peak motor torque over its limit, sampled every
            millisecond, exceeds it, the whole motion is slowed uniformly (Hollerbach's scaling of annex B.3 on
            the whole trajectory) so that the peak ratio is 1. The thesis planner's per-joint scaling assumes
            motor i is loaded by joint i only; on coupled wrists it can converge above the limits. None
            (default): the listing, no such check.
        phase2_time_convergence: also end the rectification loop when no rectified segment's time changed by
            more than ``tolerance`` in a pass (the listing waits for every bound to settle, which on some tasks
            never happens: a non-limiting joint's bounds follow the shrinking segment time in a limit cycle).
        rest_on_coordination_failure: when step 4 cannot coordinate a joint even with zero speed at the
            segment's end via point, give its start via point zero speed too and plan again (False, default: the
            listing, which then loops forever at MOVELA's label 90; the planner stops with a ConvergenceError).
        fixed_durations_s: a duration [s] per segment instead of the limiting joint's (coordination with other
            machines, section 2.2.1); every joint is then coordinated to it and step 6 only rescales bounds.
        decoupling_count: STEP3 reduces the via speed when at least this many joints could not stop in the next
            segment; None (default): the number of joints plus one, i.e. never (the listing's ``NOMBRE`` = 7 on
            its six-joint arm).
        max_iterations_phase1: cap on the passes of the first loop of MOVELA (steps 2-4 and 6).
        max_iterations_phase2: cap on the passes of the rectification loop (steps 3, 5, 6).
        monotone_after_passes: after this many passes of a loop, step 6 may only lower a bound (never raise it),
            so that the bounds form a decreasing sequence and the loop ends (default 50; None: the listing,
            which iterates until no bound changes, with no cap). On the thesis task every loop ends before
            (phase 1 in 8-9 passes, phase 2 in 30-45) and nothing changes; on other arms the fixed-point
            iteration of steps 2-6 can fall into a limit cycle (measured on the UR5 suite: one segment's time
            cycling 0.80 -> 1.13 -> 0.80 s with a period of 6 passes, 24 of 100 tasks). A bound can only fall
            while some sample needs it (k < 1 - tolerance), so the result keeps the loop's own 5 % criterion;
            where the thesis's program leaves such a cycle by chance after some 800 passes, this ends within
            0.25 % of its motion time (tests/test_planner_campaign.py).
    """

    variant: str = "listing"
    epsilon: float = 0.10
    tolerance: float = 0.05
    initial_speed_rad_s: float | None = None
    initial_acceleration_rad_s2: float | None = None
    jerk_max_rad_s3: float | None = None
    constraint_set: ConstraintSet = ConstraintSet.TORQUE
    keep_position_limits: bool = False
    scale_last_blend: bool | None = None
    rescale_torque_ratio: float | None = None
    phase2_time_convergence: bool = False
    rest_on_coordination_failure: bool = False
    fixed_durations_s: tuple[float, ...] | None = None
    decoupling_count: int | None = None
    max_iterations_phase1: int = 100
    max_iterations_phase2: int = 200
    monotone_after_passes: int | None = 50
    INACTIVE_RULES: ClassVar[tuple[Inactive, ...]] = INACTIVE

    def __post_init__(self):
        check_field_types(self)
        if self.variant not in VARIANTS:
            raise InvalidInputError(f"unknown variant {self.variant!r}; valid: {', '.join(VARIANTS)}")
        if not (math.isfinite(self.epsilon) and 0.0 <= self.epsilon <= 1.0):
            raise InvalidInputError(f"shape factor epsilon must be in [0, 1] (thesis: 0.10), got "
                                    f"{fmt_number(self.epsilon)}")
        if not (math.isfinite(self.tolerance) and MIN_TOLERANCE <= self.tolerance < 1.0):
            raise InvalidInputError(f"tolerance must be in [{MIN_TOLERANCE:g}, 1) (thesis: 0.05; step 6 samples every "
                                    f"tolerance x segment time), got {fmt_number(self.tolerance)}")
        for name in ("initial_speed_rad_s", "initial_acceleration_rad_s2"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and MIN_INITIAL_BOUND <= v <= MAX_INITIAL_BOUND):
                raise InvalidInputError(f"{name} must be a value in [{MIN_INITIAL_BOUND:g}, {MAX_INITIAL_BOUND:g}], "
                                        f"got {fmt_number(v)}")
        if self.jerk_max_rad_s3 is not None and not self.jerk_max_rad_s3 > 0.0:
            raise InvalidInputError(f"jerk_max_rad_s3 must be > 0 or None, got {fmt_number(self.jerk_max_rad_s3)}")
        if self.rescale_torque_ratio is not None and not self.rescale_torque_ratio >= 1.0:
            raise InvalidInputError(f"rescale_torque_ratio must be >= 1 or None, got "
                                    f"{fmt_number(self.rescale_torque_ratio)}")
        object.__setattr__(self, "constraint_set", ConstraintSet(self.constraint_set))
        if self.constraint_set is ConstraintSet.SPEED_ACCELERATION:
            raise InvalidInputError("the thesis planner keeps the torque limits: constraint_set must be 'torque' or "
                                    "'torque+speed'")
        if self.scale_last_blend is None:
            object.__setattr__(self, "scale_last_blend", bool(self.keep_speed_limits))
        if self.fixed_durations_s is not None:
            raw = self.fixed_durations_s
            items = raw.replace(",", " ").split() if isinstance(raw, str) else raw  # "0.5, 0.6" from the command line
            try:
                d = tuple(float(x) for x in items)
            except (TypeError, ValueError):
                raise InvalidInputError(f"fixed_durations_s must be one duration [s] per segment (a list, or "
                                        f"\"0.5,0.6\" on the command line), got {raw!r:.60}") from None
            if not d or not all(math.isfinite(x) and MIN_FIXED_DURATION_S <= x <= MAX_FIXED_DURATION_S for x in d):
                raise InvalidInputError(f"fixed_durations_s must be durations in [{MIN_FIXED_DURATION_S:g}, "
                                        f"{MAX_FIXED_DURATION_S:g}] s, one per segment, got {fmt_values(d)}")
            object.__setattr__(self, "fixed_durations_s", d)
        for name in ("max_iterations_phase1", "max_iterations_phase2", "decoupling_count", "monotone_after_passes"):
            if getattr(self, name) is not None and int(getattr(self, name)) < 1:
                raise InvalidInputError(f"{name} must be >= 1, got {fmt_number(getattr(self, name))}")
        check_no_inactive(self, INACTIVE)


    @property
    def keep_speed_limits(self) -> bool:
        """True under ``torque+speed``: step 6 caps the plateau speeds at the joint speed limits."""
        return self.constraint_set is ConstraintSet.TORQUE_SPEED

    @property
    def jerk(self) -> float:
        """The jerk bound [rad/s^3] (math.inf when none)."""
        return math.inf if self.jerk_max_rad_s3 is None else float(self.jerk_max_rad_s3)
