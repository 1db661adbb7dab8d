"""Step 3 of the thesis planner: the fastest profile of one joint, and the limiting joint (section 3.2.3).

Code STEP4 (``tetreault_asea.F`` lines 1190-1345; the code's step numbers run one ahead of the thesis's). With
the joint's start and end angles A1, A4 [rad] and speeds C1, C4 [rad/s] of the segment, its acceleration
bounds AM1, AM3 (first and last blend) and speed bound VM, the four profile types of fig. 3.6 are

* a: one transition from C1 to C4 (when it covers the distance within 1e-4 rad);
* b: two transitions whose accelerations have the same sign (the distance falls between what a single
  transition covers at AM1 and at AM3);
* c: two transitions through a peak speed C2 below VM;
* d: transition, constant speed VM, transition.

One repair: in case d the plateau speed is at least the end speeds (otherwise the listing computes a negative
duration when a via speed, bounded by the next segment's VMAX, exceeds this segment's; not reached on the
thesis task).

A quartic transition from speed c to speed d at peak acceleration a lasts 2 T with T = 0.75 |d - c| / a and
covers (c + d) T (eqs. 3.3-3.10). The limiting joint of a segment is the one whose profile takes longest
(eqs. 3.20-3.21; MOVELA).
"""

from __future__ import annotations

import math

from ..core.errors import InfeasibleError
from .segment import N_SUB, SegmentModel

SAME_DISTANCE_TOLERANCE_RAD = 1e-4  # STEP4's EPS: case a when one transition ends within this of A4
NEGATIVE_ROUNDOFF_S = 1e-12  # [s] negative half-durations above -this are round-off and set to zero


def _sign(x: float) -> float:
    """SIGNE: -1, 0 or 1."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _div(a: float, b: float) -> float:
    """A / b with IEEE semantics for b = 0 (the Fortran runs on)."""
    if b != 0.0:
        return a / b
    return math.nan if a == 0.0 else math.copysign(math.inf, a) * math.copysign(1.0, b)


def _sqrt(x: float) -> float:
    """Square root, NaN for negative (or NaN) arguments."""
    return math.sqrt(x) if x >= 0.0 else math.nan


def _two_transitions(a1, a4, c1, c4, ad1, ad3, where):
    """Cases b and c: peak speed C2 = +-sqrt(...) and the half-durations of both transitions (STEP4)."""
    c2 = 4.0 * ad1 * ad3 * (a4 - a1) / 3.0 + ad3 * c1 ** 2 - ad1 * c4 ** 2
    c2p = _sqrt(_div(c2, ad3 - ad1))
    t1p = _div(0.75 * (c2p - c1), ad1)
    a2p = a1 + (c2p + c1) * t1p
    t3p = _div(0.75 * (c4 - c2p), ad3)
    ep = abs(a4 - (a2p + (c2p + c4) * t3p))
    c2m = -c2p
    t1m = _div(0.75 * (c2m - c1), ad1)
    a2m = a1 + (c2m + c1) * t1m
    t3m = _div(0.75 * (c4 - c2m), ad3)
    em = abs(a4 - (a2m + (c2m + c4) * t3m))
    plus_ok = t1p >= 0.0 and t3p >= 0.0
    minus_ok = t1m >= 0.0 and t3m >= 0.0
    if plus_ok and (not minus_ok or ep <= em):
        return t1p, 0.0, t3p, c2p
    if minus_ok:
        return t1m, 0.0, t3m, c2m
    raise InfeasibleError(f"{where}: no two-transition profile (STEP4 'erreur 1': C1 = {c1:.6g}, C4 = {c4:.6g} "
                          f"rad/s, distance {a4 - a1:.6g} rad, accelerations {ad1:.6g}, {ad3:.6g} rad/s^2); "
                          "lower the via-point speeds or raise the acceleration bounds")


def fastest_profile(a1: float, a4: float, c1: float, c4: float, am1: float, am3: float, vm: float,
                    where: str = "segment") -> tuple[float, float, float, float, str]:
    """STEP4's profile of one joint: (T1, T2, T3 [s] half-durations, C2 [rad/s] plateau speed, case a-d).

    Raises:
        InfeasibleError: no two-transition profile exists (the listing's ``erreur 1: voir STEP 4``).
    """
    ad = min(am1, am3)
    t1 = 0.75 * abs(c4 - c1) / ad
    if abs(a4 - (a1 + (c1 + c4) * t1)) <= SAME_DISTANCE_TOLERANCE_RAD:
        return t1, 0.0, 0.0, c4, "a"
    t1 = 0.75 * abs(c4 - c1) / am1
    s1 = _sign(a4 - (a1 + (c1 + c4) * t1))
    t3 = 0.75 * abs(c4 - c1) / am3
    s2 = _sign(a4 - (a1 + (c1 + c4) * t3))
    if s1 != s2:
        s = _sign(c4 - c1)
        t1, t2, t3, c2 = _two_transitions(a1, a4, c1, c4, s * am1, s * am3, where)
        return t1, t2, t3, c2, "b"
    s = s1
    # repair: the plateau cannot be slower than the end speeds (STEP2 bounds the via speed by the *next*
    # segment's VMAX, which may exceed this one's; the listing would give a negative duration)
    ad1, ad3, v = s * am1, -s * am3, s * max(vm, abs(c1), abs(c4))
    b = a1 + _div(0.75 * (v ** 2 - c1 ** 2), ad1)
    sa = a4 - _div(0.75 * (c4 ** 2 - v ** 2), ad3)
    if s * sa <= s * b:
        t1, t2, t3, c2 = _two_transitions(a1, a4, c1, c4, ad1, ad3, where)
        return t1, t2, t3, c2, "c"
    return _div(0.75 * (v - c1), ad1), _div(0.5 * (sa - b), v), _div(0.75 * (c4 - v), ad3), v, "d"


def step3_limiting_profile(model: SegmentModel, i: int, j: int) -> str:
    """STEP4 on the model: joint i's fastest profile in segment j, written into sub-segments 0-2 (3-5 empty).

    Returns the profile case ('a'-'d').
    """
    A, C, T = model.A, model.C, model.T
    a1, a4 = float(A[i, j, 0]), float(A[i, j + 1, 0])
    c1, c4 = float(C[i, j, 0]), float(C[i, j + 1, 0])
    where = f"segment {j + 1}, joint {i + 1}"
    t1, t2, t3, c2, case = fastest_profile(a1, a4, c1, c4, float(model.amax[i, j, 0]), float(model.amax[i, j, 2]),
                                           float(model.vmax[i, j, 1]), where)
    t1, t2, t3 = (0.0 if -NEGATIVE_ROUNDOFF_S < x < 0.0 else x for x in (t1, t2, t3))
    if not all(math.isfinite(x) and x >= 0.0 for x in (t1, t2, t3)) or not math.isfinite(c2):
        raise InfeasibleError(f"{where}: STEP4 profile {case} has durations {t1:.6g}, {t2:.6g}, {t3:.6g} s "
                              f"(speeds {c1:.6g} -> {c4:.6g} rad/s over {a4 - a1:.6g} rad)")
    T[i, j, 0], T[i, j, 1], T[i, j, 2] = t1, t2, t3
    C[i, j, 1] = c2
    A[i, j, 1] = a1 + (c1 + c2) * t1
    A[i, j, 2] = A[i, j, 1] + 2.0 * c2 * t2
    C[i, j, 2] = c2
    for k in range(3, N_SUB):
        A[i, j, k], C[i, j, k], T[i, j, k] = a4, c4, 0.0
    return case
