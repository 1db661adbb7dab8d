"""``ap_plus`` as a registered method."""

from __future__ import annotations

from ...core.methods import MethodSpec
from ...core.result import ConstraintSet
from .driver import plan_ap_plus
from .options import ApPlusOptions

AP_PLUS = MethodSpec(
    name="ap_plus",
    summary="the thesis planner with its conclusion's improvements (dynamic via speeds, non-zero E/F, a deviation "
            "bound) and an exact time-optimal timing of its path",
    options_type=ApPlusOptions,
    constraint_sets=(ConstraintSet.TORQUE, ConstraintSet.TORQUE_SPEED),
    solve=plan_ap_plus,
)
