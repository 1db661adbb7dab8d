"""``ap_plus``: the thesis planner with the improvements of its conclusion (seed lines 1150-1158), timed exactly.

One module per improvement, each switched by an option of :class:`ApPlusOptions` (an ablation):

* :mod:`.via_speeds`: (1) the knot speed magnitudes chosen to minimise the total time (step 2's heuristic off);
* :mod:`.accelerations`: (2) non-zero accelerations E, F at the ends of the transitions;
* :mod:`.deviation`: (3) rectification points added until the deviation is within ``max_deviation_m``
  (the thesis's step 5 otherwise);
* :mod:`.timing`: the exact final timing, TOPP-RA along the path (replaces step 6's bound scaling);
* :mod:`.knot_states`: (1, with the dynamics in the loop) the knots' speeds, directions, accelerations and the
  transition durations by a nonlinear programme (IPOPT), its path then timed exactly (the driver's step 6);
* :mod:`.path`: the knots and the transitions between them (the quintic of eq. 3.1);
* :mod:`.driver`: :func:`plan_ap_plus`, and (4) free knots out of the task's obstacle spheres (``avoid_obstacles``).
"""

from .driver import ApPlusDiagnostics, plan_ap_plus
from .options import ApPlusOptions

__all__ = ["ApPlusDiagnostics", "ApPlusOptions", "plan_ap_plus"]
