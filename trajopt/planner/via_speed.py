"""Step 2 of the thesis planner: the joint speed at the via points (section 3.2.2, eqs. 3.18-3.19).

Code STEP2, VECTX, STEP3, CALCUL (``tetreault_asea.F`` lines 1126-1188, 2044-2080). The speed at via point
j + 1 is ``C = K e_w`` along the joint unit velocity of step 1, with the magnitude of eq. 3.19

    K = DELTA_{j+1} e_w . (X_j + X_{j+1}) / 2,

X_j being the coordinated joint velocity of segment j (VECTX: its displacement over the time of its slowest
joint at the speed bounds). K is then reduced so that no joint exceeds its speed bound in the next segment
(STEP2) and, when at least ``decoupling_count`` joints could not stop within the next segment, so that all can
(STEP3, "decouplement"; with the listing's NOMBRE = 7 on a six-joint arm this never happens). The listing takes
the smallest reduced K of the three arm joints (``AMIN1(RK2(1), RK2(2), RK2(3))``); this port takes the
smallest over all joints (identical whenever only the arm joints trigger, and robot-independent).
"""

from __future__ import annotations

import math

import numpy as np

from .limiting import _sign
from .segment import SegmentModel


def coordinated_velocity(model: SegmentModel, j: int) -> np.ndarray:
    """VECTX: joint velocity [rad/s] of segment j at its slowest joint's speed bound, shape (nq,)."""
    d = model.A[:, j + 1, 0] - model.A[:, j, 0]
    t_slowest = float(np.max(np.abs(d / model.vmax[:, j, 1])))
    return d / t_slowest if t_slowest > 0.0 else np.zeros_like(d)


def step2_via_speed(model: SegmentModel, j: int, ew: np.ndarray, delta: np.ndarray) -> float:
    """STEP2: magnitude K [rad/s] of the speed at via point j + 1 (0-based segment j), eq. 3.19, then reduced.

    Args:
        model: the segment model (angles, bounds).
        j: segment index (0-based); the via point is j + 1.
        ew: joint unit velocities e_w at the points, (n_points, nq).
        delta: VECT's factors at the points, (n_points,).
    """
    m = model.m
    if j == m - 1:
        return 0.0
    x1 = coordinated_velocity(model, j)
    x2 = coordinated_velocity(model, j + 1)
    rk = float(ew[j + 1] @ (x2 + x1)) / 2.0 * float(delta[j + 1])
    for i in range(model.nq):
        c1 = abs(rk * ew[j + 1, i])
        vm = float(model.vmax[i, j + 1, 1])
        if c1 > vm:
            rk = rk * vm / c1
    return rk


def step2_decouple(model: SegmentModel, j: int, rk: float, ew: np.ndarray, decoupling_count: int) -> float:
    """STEP3 + CALCUL: reduce K when at least ``decoupling_count`` joints cannot stop within segment j + 1."""
    if j == model.m - 1:
        return rk
    reduced, count = [], 0
    for i in range(model.nq):
        dist = float(model.A[i, j + 2, 0] - model.A[i, j + 1, 0])
        s = _sign(dist)
        c1 = s * math.sqrt(4.0 * float(model.amax[i, j + 1, 0]) * dist * s / 3.0)
        v = rk * float(ew[j + 1, i])
        r = rk
        if s * v > s * c1:
            r = rk * abs(c1 / v)
            count += 1
        reduced.append(r)
    if count >= decoupling_count:
        rk = min(reduced)
    return rk
