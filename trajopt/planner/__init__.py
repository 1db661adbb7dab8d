"""The thesis planner (PLT, "the proposed algorithm", chapter 3 of Tetreault 1989) on any serial arm.

A port of the appendix-E Fortran (MOVELA, STEP1-STEP7, COEFFI/SOLVE; the oracle's ``tetreault_asea.F``):

* step 1, :mod:`.shape`: velocity directions at the via points and rectification points (eqs. 3.12-3.17);
* step 2, :mod:`.via_speed`: via-point speeds (eqs. 3.18-3.19, STEP2/STEP3);
* step 3, :mod:`.limiting`: fastest profile and limiting joint (fig. 3.6, STEP4; the code's STEP numbers run one
  ahead of the thesis's from here on);
* step 4, :mod:`.coordination`: coordination of the other joints (STEP5);
* step 5, :mod:`.rectification`: the rectification point (STEP6, MOVELA's second loop);
* step 6, :mod:`.time_scaling`: dynamic time scaling (annex B.3, Table A.1, STEP7);
* :mod:`.segment`: the segment model and its quartic transitions (eqs. 3.3-3.11), conversion to a Trajectory;
* :mod:`.driver`: MOVELA and :func:`plan_ap`.

``plan_ap(robot, task, options)`` returns a :class:`~trajopt.core.result.Result` (method ``"ap"``) whose
``diagnostics`` is an :class:`ApDiagnostics` (iterations, limiting joints, segment durations, rectified segments,
scaling factors, notes where the listing does something unreasonable, ...). The ``listing`` and ``text`` variants
follow the listing on any task (its inverse kinematics, its angle representation, its rectification test, its
loops as errors); ``experiments/oracle_campaign`` checks them against the thesis's program on random tasks. The
listing's names are mapped to the project's in ``docs/glossary.md``.
"""

from .diagnostics import ApDiagnostics
from .driver import movela, plan_ap
from .options import PlannerOptions
from .shape import ShapeConstraints, step1_shape_constraints

__all__ = ["ApDiagnostics", "PlannerOptions", "ShapeConstraints", "movela", "plan_ap", "step1_shape_constraints"]
