"""Step 4 of the thesis planner: coordination of the other joints with the limiting joint (section 3.2.4).

Code STEP5 (``tetreault_asea.F`` lines 1347-1595, block structure as repaired in the oracle's REPAIRS.md R19).
A non-limiting joint is stretched to the segment time TT by *reducing* its accelerations: one transition
(case a), two transitions through a peak speed C2 (case c), or transition - constant speed - transition
(case d). When it cannot be done within its bounds, in step 4 the error flag is raised (MOVELA then retries the
segment with zero via-point speed); in step 5 (``around_rectification``, the listing's ``LIGNE``: the two
halves around the rectification point) the joint keeps a profile at its bounds and the rectification point is
moved (``moved_point``).

One repair with respect to the listing: in case a with the acceleration above AM1 the listing puts the
transition in the third sub-segment but gives the first two the end speed C4, a speed jump; here they keep the
start speed C1 (the only consistent reading; the branch is not reached on the thesis task).
"""

from __future__ import annotations

import math

from .limiting import _div, _sign
from .segment import SegmentModel

SAME_DISTANCE_TOLERANCE_RAD = 1e-4  # STEP5's EPS


def stretch_profile(a1: float, c1: float, a4: float, c4: float, tt: float, am1: float, am3: float, vm: float,
                    around_rectification: bool):
    """STEP5's profile of one joint over time tt [s]: (T_k, T_k+1, T_k+2, C2, moved_point) or None on error.

    Args:
        a1: start angle [rad].
        c1: start speed [rad/s].
        a4: end angle [rad].
        c4: end speed [rad/s].
        tt: the time to fill [s] (segment time, or half of it in step 5).
        am1: acceleration bound of the first blend [rad/s^2].
        am3: acceleration bound of the last blend [rad/s^2].
        vm: speed bound [rad/s].
        around_rectification: step-5 mode (around a rectification point): never fails, reports
            ``moved_point`` instead (the listing's LCHANG).

    Returns:
        (t_k, t_k1, t_k2, c2, moved_point), half-durations [s] and plateau speed [rad/s]; None when the joint
        cannot be stretched (the listing's ERREUR, only when not ``around_rectification``).
    """
    moved_point = False
    b = a1 + (c1 + c4) * tt / 2.0
    ad = 1.5 * (c4 - c1) / tt
    dist = a4 - b
    if abs(dist) <= SAME_DISTANCE_TOLERANCE_RAD:
        if abs(ad) <= am1:
            return tt / 2.0, 0.0, 0.0, c4, False
        return 0.0, 0.0, tt / 2.0, c1, False  # repaired: the listing's C2 = C4 would jump the speed
    fin = False
    s = _sign(dist)
    sm = s * _sign(c4 - c1)
    if sm > 0.0 and am1 <= abs(ad):
        if not around_rectification:
            return None
        fin, ad1, ad3, c2, moved_point = True, 1.0, ad, c1, True
    elif sm < 0.0 and am3 <= abs(ad):
        if not around_rectification:
            return None
        fin, ad1, ad3, c2, moved_point = True, ad, 1.0, c4, True
    if fin:
        return _div(0.75 * (c2 - c1), ad1), 0.0, _div(0.75 * (c4 - c2), ad3), c2, moved_point

    bb = -2.0 * (a4 - a1) / tt
    cc = (2.0 * (a4 - a1) * (c1 + c4) / tt - c1 ** 2 - c4 ** 2) / 2.0
    root = math.sqrt(max(bb ** 2 - 4.0 * cc, 0.0))
    c2 = (-bb + root) / 2.0 if s > 0.0 else (-bb - root) / 2.0
    ad = 1.5 * s * (2.0 * c2 - c1 - c4) / tt
    ad1 = s * ad
    ad3 = -ad1
    if abs(ad1) > am1 or abs(ad3) > am3:
        if abs(ad1) > am1 and abs(ad3) < am3:
            ad1 = s * am1
            c2s = 2.0 * tt * ad1 / 3.0 + c1
            s2 = _sign(a4 - (a1 + (c1 + c2s) * tt / 2.0))
            if s == s2 or s2 == 0.0:
                if not around_rectification:
                    return None
                moved_point = True
            else:
                temp = _div(c1 - c4, ad1)
                c2 = _div(4.0 * (a4 - a1) / 3.0 - 2.0 * tt * c4 / 3.0 + c1 * temp, 2.0 * tt / 3.0 + temp)
                ad3 = _div(c4 - c2, 2.0 * tt / 3.0 - _div(c2 - c1, ad1))
        elif abs(ad1) < am1 and abs(ad3) > am3:
            ad3 = -s * am3
            c1s = c4 - 2.0 * tt * ad3 / 3.0
            s2 = _sign(a4 - (a1 + (c1s + c4) * tt / 2.0))
            if s == s2 or s2 == 0.0:
                if not around_rectification:
                    return None
                moved_point = True
            else:
                temp = _div(c1 - c4, ad3)
                c2 = _div(4.0 * (a4 - a1) / 3.0 - 2.0 * tt * c1 / 3.0 + c4 * temp, 2.0 * tt / 3.0 + temp)
                ad1 = _div(c2 - c1, 2.0 * tt / 3.0 - _div(c4 - c2, ad3))
        else:
            if not around_rectification:
                return None
            moved_point = True
    if abs(ad1) > am1 or abs(ad3) > am3 or moved_point:
        if not around_rectification:
            return None
        ad1, ad3 = s * am1, -s * am3
        c2 = _div(2.0 * ad1 * ad3 * tt / 3.0 + ad3 * c1 - ad1 * c4, ad3 - ad1)
        moved_point = True

    if abs(c2) <= vm:  # case c: two transitions
        return _div(0.75 * (c2 - c1), ad1), 0.0, _div(0.75 * (c4 - c2), ad3), c2, moved_point
    # case d: transition, constant speed, transition
    c2, ad1, ad3 = s * vm, s * am1, -s * am3
    t1 = _div(0.75 * (c2 - c1), ad1)
    t3 = _div(0.75 * (c4 - c2), ad3)
    t2 = tt / 2.0 - t1 - t3
    a2 = a1 + (c1 + c2) * t1
    b = a2 + 2.0 * c2 * t2 + (c2 + c4) * t3
    if s * a1 <= s * b <= s * a4:
        if not around_rectification:
            return None
        return t1, t2, t3, c2, True
    ad = 3.0 * ((c2 - c1) ** 2 + (c4 - c2) ** 2) / (4.0 * s)
    ad = _div(ad, tt * c2 - (a4 - a1))
    ad1, ad3 = s * ad, -s * ad
    if abs(ad1) > am1:
        ad1 = s * am1
        ad3 = _div(-3.0 * (c4 - c2) ** 2 / 4.0, tt * c2 - (a4 - a1) - _div(3.0 * (c2 - c1) ** 2, 4.0 * ad1))
    if abs(ad3) > am3:
        ad3 = -s * am3
        ad1 = _div(3.0 * (c2 - c1) ** 2 / 4.0, tt * c2 - (a4 - a1) + _div(3.0 * (c4 - c2) ** 2, 4.0 * ad3))
    t1 = _div(0.75 * (c2 - c1), ad1)
    t3 = _div(0.75 * (c4 - c2), ad3)
    return t1, tt / 2.0 - t1 - t3, t3, c2, moved_point


def step4_coordinate(model: SegmentModel, i: int, j: int, k: int, around_rectification: bool,
                     limiting_joint: int, duration_s: float) -> tuple[bool, bool]:
    """STEP5 on the model: stretch joint i over sub-segments k..k+2 of segment j; returns (moved_point, erreur).

    k = 0 without ``around_rectification``: the whole segment (time ``duration_s``); with
    ``around_rectification``: k = 0 from the via point to the rectification point ``A[i, j, 3]``, k = 3 from
    there to the next via point, each in ``duration_s / 2``. The limiting joint ``limiting_joint`` is left alone.
    """
    if i == limiting_joint:
        return False, False
    A, C, T = model.A, model.C, model.T
    # ndarray.item: a Python float, without the numpy scalar of A[i, j, k] (this runs about 1300 times a plan)
    a1, c1 = A.item(i, j, k), C.item(i, j, k)
    if around_rectification and k == 0:
        a4, c4 = A.item(i, j, 3), C.item(i, j, 3)
    else:
        a4, c4 = A.item(i, j + 1, 0), C.item(i, j + 1, 0)
    tt = duration_s / 2.0 if around_rectification else duration_s
    amax = model.amax
    res = stretch_profile(a1, c1, a4, c4, tt, amax.item(i, j, k), amax.item(i, j, k + 2), model.vmax.item(i, j, k + 1),
                          around_rectification)
    if res is None:
        return False, True
    t0, t1, t2, c2, moved_point = res
    T[i, j, k], T[i, j, k + 1], T[i, j, k + 2] = t0, t1, t2
    if k == 0:
        A[i, j, 1] = a2 = a1 + (c1 + c2) * t0
        A[i, j, 2] = a3 = a2 + 2.0 * c2 * t1
        if moved_point:
            A[i, j, 3] = a3 + (c2 + c4) * t2
    else:
        A[i, j, k + 2] = a3 = a4 - (c2 + c4) * t2
        A[i, j, k + 1] = a2 = a3 - 2.0 * c2 * t1
        if moved_point:
            A[i, j, k] = a2 - (c1 + c2) * t0
    C[i, j, k + 1] = c2
    C[i, j, k + 2] = c2
    return moved_point, False
