"""Improvement 2: non-zero accelerations E, F at the ends of the transitions (seed lines 1153-1156).

The thesis gives every transition zero acceleration at both ends (E = F = 0, eqs. 3.3-3.10), so a joint that
limits two consecutive transitions in the same direction decelerates to zero acceleration at their junction.
Here the acceleration at a knot is the mean of the end accelerations of the two cubic transitions that meet there
(the cubics through the same angles and speeds in the same nominal times): the acceleration the motion has there
when it is not forced to zero. At the first and the last knot it is the one cubic's.
"""

from __future__ import annotations

import numpy as np

from .path import Knots, cubic_end_accelerations


def knot_accelerations(knots: Knots, speed_magnitude: np.ndarray, h: np.ndarray, enabled: bool) -> np.ndarray:
    """Accelerations [rad/s^2] at the knots, shape (K + 1, nq): zero (the thesis) or the cubics' mean.

    Args:
        knots: the knots.
        speed_magnitude: K_k [rad/s] per knot.
        h: nominal transition durations [s].
        enabled: improvement 2 on.
    """
    a = np.zeros_like(knots.q)
    if not enabled:
        return a
    K = np.asarray(speed_magnitude, dtype=float).copy()
    K[[0, -1]] = 0.0
    start, end = cubic_end_accelerations(knots.q, K[:, None] * knots.direction, h)
    a[0], a[-1] = start[0], end[-1]
    a[1:-1] = 0.5 * (end[:-1] + start[1:])
    return a
