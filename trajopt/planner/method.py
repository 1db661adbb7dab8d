"""The thesis planner as a registered method (``ap``)."""

from __future__ import annotations

from ..core.methods import MethodSpec
from ..core.result import ConstraintSet
from .driver import plan_ap
from .options import PlannerOptions

AP = MethodSpec(
    name="ap",
    summary="the thesis planner (chapter 3, appendix E): blends, shape constraints, dynamic time scaling",
    options_type=PlannerOptions,
    constraint_sets=(ConstraintSet.TORQUE, ConstraintSet.TORQUE_SPEED),
    solve=plan_ap,
    holds_limits=False,  # step 6 converges to 5 %, and per joint: the table compares it after a uniform scaling
)
