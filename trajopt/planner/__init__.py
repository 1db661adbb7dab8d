"""The thesis planner (PLT, "the proposed algorithm", chapter 3 of Tetreault 1989) on any serial arm.

A port of the appendix-E Fortran (MOVELA, STEP1-STEP7, COEFFI/SOLVE; the oracle's ``tetreault_asea.F``):

* step 1, :mod:`.shape`: velocity directions at the via points and rectification points (eqs. 3.12-3.17);
* step 2, :mod:`.via_speed`: via-point speeds (eqs. 3.18-3.19, STEP2/STEP3);
* step 3, :mod:`.limiting`: fastest profile and limiting joint (fig. 3.6, STEP4);
* step 4, :mod:`.coordination`: coordination of the other joints (STEP5);
* step 5, :mod:`.rectification`: the rectification point (STEP6, MOVELA's second loop);
* step 6, :mod:`.time_scaling`: dynamic time scaling (annex B.3, Table A.1, STEP7);
* :mod:`.segment`: the segment model and its quartic transitions (eqs. 3.3-3.11), conversion to a Trajectory;
* :mod:`.driver`: MOVELA and :func:`plan_ap`.

``plan_ap(robot, task, options)`` returns a :class:`~trajopt.core.result.Result` (method ``"ap"``) whose
diagnostics hold: ``iterations`` ({"phase1", "phase2"}), ``limiting_joints`` (1-based), ``segment_durations_s``,
``via_times_s``, ``profile_cases`` (STEP4 case a-d per joint), ``rectified_segments`` (1-based),
``rectification_test`` (mid-time distances from the line), ``scaling_factors`` (smallest k per segment in the
last pass) and ``scaling_per_subsegment``, ``zero_speed_retries``, ``peak_speed_ratio_model``,
``via_speeds_rad_s``, the step-1 ``shape`` and the final ``segment_model``, ``build_time_s``, ``solve_time_s``.
"""

from .driver import movela, plan_ap
from .options import PlannerOptions
from .shape import ShapeConstraints, step1_shape_constraints

__all__ = ["PlannerOptions", "ShapeConstraints", "movela", "plan_ap", "step1_shape_constraints"]
