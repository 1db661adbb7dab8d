"""Improvement 1: speeds at the knots chosen with the dynamics to minimise the total time (seed lines 1150-1153).

Step 2 of the thesis sets the speed at a via point to ``K e_w`` with the heuristic magnitude of eq. 3.19,
``K = DELTA e_w . (X_j + X_j+1) / 2``, X the coordinated velocities of the adjoining segments at the speed
bounds; :func:`heuristic_speeds` keeps it (and gives a rectification point the coordinated speed of its
segment along its own direction, DELTA = 1). The conclusion asks for magnitudes "chosen to minimise the global
time of the trajectory": :func:`optimise_speeds` searches the magnitudes of every interior knot (Nelder-Mead from
the heuristic, directions kept: the shape constraint of step 1) with, as the objective, the duration of the
time-optimal timing of the path (TOPP-RA on a coarse grid, :mod:`.timing`), plus a penalty for a deviation above
the bound and for a joint leaving its position limits.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize

from ...core.errors import TrajoptError
from .path import Knots

SIMPLEX_STEP_RAD_S = 0.5  # [rad/s] initial simplex edge of the search on the magnitudes
SEARCH_XATOL_RAD_S = 1e-3  # [rad/s] the search stops when the simplex is this small ...
SEARCH_FATOL_S = 1e-4  # [s] ... and its durations differ by less than this
PENALTY_S_PER_M = 100.0  # [s/m] duration added per metre of deviation over the bound (or of position excess)
FAILED_DURATION_S = 1e3  # [s] objective of a path the timing cannot parameterise


def heuristic_speeds(knots: Knots, h: np.ndarray, delta: np.ndarray, speed_max_rad_s: np.ndarray) -> np.ndarray:
    """Step 2: K [rad/s] per knot, shape (K + 1,); eq. 3.19, reduced to the speed bounds (STEP2).

    DELTA = 1 at the rectification points.

    Args:
        knots: the knots.
        h: nominal transition durations [s] (the coordinated velocities are the displacements over them).
        delta: VECT's factor at every task via point, shape (n_points,).
        speed_max_rad_s: joint speed bounds [rad/s].
    """
    X = np.diff(knots.q, axis=0) / h[:, None]
    K = np.zeros(knots.n_knots)
    via_index = np.cumsum(knots.is_via) - 1
    for p in knots.interior:
        d = float(delta[via_index[p]]) if knots.is_via[p] else 1.0
        e = knots.direction[p]
        K[p] = d * float(e @ (X[p - 1] + X[p])) / 2.0
        peak = np.abs(K[p] * e) / speed_max_rad_s
        if peak.max() > 1.0:
            K[p] /= peak.max()
    return K


def optimise_speeds(objective: Callable[[np.ndarray], float], K0: np.ndarray, interior: np.ndarray,
                    max_evaluations: int) -> tuple[np.ndarray, float, int]:
    """Nelder-Mead on the interior magnitudes from K0; returns (K, objective value, evaluations).

    ``objective(K)`` is the duration [s] (with penalties) of the path with magnitudes K; an evaluation that
    raises a package error counts as FAILED_DURATION_S. The heuristic is kept when nothing better is found.
    """
    count = 0

    def f(z):
        nonlocal count
        count += 1
        K = K0.copy()
        K[interior] = K0[interior] + z
        try:
            return float(objective(K))
        except TrajoptError:
            return FAILED_DURATION_S

    f0 = f(np.zeros(len(interior)))
    if max_evaluations <= 1 or len(interior) == 0:
        return K0.copy(), f0, count
    nz = len(interior)
    simplex = np.vstack([np.zeros(nz), SIMPLEX_STEP_RAD_S * np.eye(nz)])
    res = minimize(f, np.zeros(nz), method="Nelder-Mead",
                   options={"maxfev": max_evaluations - 1, "initial_simplex": simplex,
                            "xatol": SEARCH_XATOL_RAD_S, "fatol": SEARCH_FATOL_S})
    if not res.fun < f0:
        return K0.copy(), f0, count
    K = K0.copy()
    K[interior] = K0[interior] + res.x
    return K, float(res.fun), count
