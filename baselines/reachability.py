"""TOPP-RA (Pham and Pham, 2018) on the shared discretisation, exploiting that each stage has two variables.

Stage i has the variables (u_i, x_i) and rows lo <= A u + B x + C <= hi (:class:`~baselines.topp_common.
PathDynamics`), 0 <= x_i <= x_max_i (speed limits, rest points), and x_{i+1} = x_i + 2 h_i u_i. Solving each row
for u gives lines: upper bounds u <= p x + q (rows with A != 0, one side) and lower bounds u >= p' x + q'. Then

- the largest x at which stage i admits any u (the "maximum velocity curve") is the smallest crossing of a lower
  and an upper line, computed for all stages at once (numpy, shape (N, rows, rows));
- the backward pass (controllable sets, upper ends beta_i): the largest x with some admissible u and
  0 <= x + 2 h_i u <= beta_{i+1} is the smallest, over the lower lines of positive slope in x + 2 h_i u, of their
  crossing with beta_{i+1}, and over the upper lines of negative slope, of their crossing with 0
  (:func:`stopping_bound`); a scalar recursion;
- the forward pass (greedy): x_{i+1} = min(beta_{i+1}, x_i + 2 h_i min_upper(p x_i + q)).

Both passes are short loops over precomputed coefficient lists. These are exactly TOPP-RA's two LPs per
stage solved in closed form (the two-variable LP's optimum lies on a crossing of two of its lines); the
results agree with ``toppra`` on the same rows (``tests/test_topp.py``).
"""

from __future__ import annotations

import numpy as np

from trajopt.core.errors import InfeasibleError

from .topp_common import PathDynamics

SLOPE_TOLERANCE = 1e-14  # |slope| below this (relative) is a horizontal line in (x, u)


def stage_lines(dyn: PathDynamics, tau_lim_nm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                                   np.ndarray]:
    """Upper and lower bound lines u <= p x + q / u >= p' x + q' per stage, and the x bound of rows without u.

    Returns (p_up, q_up, p_lo, q_lo, x_cap), the first four of shape (N, R n) (rows with A = 0 give p = 0,
    q = +-inf), x_cap (N,) the largest x allowed by the rows with A = 0.
    """
    N = dyn.A.shape[0]
    A, B, C = (X.reshape(N, -1) for X in (dyn.A, dyn.B, dyn.C))
    hi = np.tile(tau_lim_nm, dyn.A.shape[1])[None, :]
    lo = -hi
    with np.errstate(divide="ignore", invalid="ignore"):
        pa, qa = -B / A, (hi - C) / A  # from A u + B x + C <= hi
        pb, qb = -B / A, (lo - C) / A  # from A u + B x + C >= lo
    pos, neg = A > 0, A < 0
    p_up = np.where(pos, pa, np.where(neg, pb, 0.0))
    q_up = np.where(pos, qa, np.where(neg, qb, np.inf))
    p_lo = np.where(pos, pb, np.where(neg, pa, 0.0))
    q_lo = np.where(pos, qb, np.where(neg, qa, -np.inf))
    # rows with A = 0: lo <= B x + C <= hi, a bound on x alone (x >= 0)
    zero = ~(pos | neg)
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = np.where(zero & (B > 0), (hi - C) / B, np.where(zero & (B < 0), (lo - C) / B, np.inf))
    bad = zero & (B == 0) & ((C > hi) | (C < lo))
    cap[bad] = -np.inf
    return p_up, q_up, p_lo, q_lo, cap.min(axis=1)


def max_velocity_curve(p_up, q_up, p_lo, q_lo) -> np.ndarray:
    """Largest x per stage at which max(lower lines) <= min(upper lines), (N,).

    x = 0 must be admissible at every stage (u = 0 leaves the gravity torque, checked beforehand by
    :func:`~baselines.topp_common.check_statically_feasible`), so the admissible x form an interval [0, ceiling]:
    only pairs whose difference grows with x (p_lo > p_up) bound it. A row's two lines have the same slope (both
    are -B/A), so of two rows r, r' only one order can bound x, and the pair of a row with itself never does:
    the unordered pairs of rows (L (L - 1) / 2 of them) are enough, half the ordered ones.
    """
    L = p_up.shape[1]
    if L < 2:
        return np.full(len(p_up), np.inf)
    if not np.array_equal(p_up, p_lo):  # not the rows of stage_lines: every ordered pair
        dp = p_lo[:, :, None] - p_up[:, None, :]  # (N, lower, upper): (p_lo - p_up) x <= q_up - q_lo
        dq = q_up[:, None, :] - q_lo[:, :, None]
        bound = np.divide(dq, dp, out=np.full(dp.shape, np.inf), where=dp > 0)
        return bound.reshape(len(bound), -1).min(axis=1)
    i, j = np.triu_indices(L, 1)
    P, QU, QL = p_up.T.copy(), q_up.T.copy(), q_lo.T.copy()  # (L, N): a pair's rows are whole rows here
    dp = P[i] - P[j]  # > 0: row i's lower line rises against row j's upper line; < 0: the reverse
    num = np.where(dp > 0, QU[j] - QL[i], QU[i] - QL[j])
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(dp != 0, num / np.abs(dp), np.inf)
    return bound.min(axis=0)


def stopping_bound(p_up, q_up, h: np.ndarray) -> np.ndarray:
    """Largest x per stage from which the next stage's x_(i+1) = x + 2 h u >= 0 is within the upper lines, (N,).

    The next controllable set's lower end is 0 (rest is admissible everywhere), so a stage's x needs some u with
    u >= -x / 2 h, below every upper line: p x + q >= -x / 2 h. A line with p + 1 / 2 h < 0 (the torque grows
    with x faster than a stop within the interval can relieve, as near a stationary point of the path, where
    m = M q' is small and c is not) bounds x by -q / (p + 1 / 2 h); the others never do (q >= 0, x = 0 being
    admissible). Without it the forward pass reached such a stage too fast and clipped x_(i+1) at 0, over the
    limits (``tests/test_topp.py``).
    """
    slope = p_up + 1.0 / (2.0 * h[:, None])
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(slope < 0.0, -q_up / np.where(slope < 0.0, slope, -1.0), np.inf)
    return bound.min(axis=1) if bound.shape[1] else np.full(len(h), np.inf)


def toppra_profile(dyn: PathDynamics, tau_lim_nm: np.ndarray, x_max: np.ndarray, name: str = "path") -> np.ndarray:
    """The TOPP-RA squared path speed x (N + 1,) on the grid of ``dyn``, rest at both ends.

    Args:
        dyn: the torque rows of the path on its grid.
        tau_lim_nm: motor torque limits [N m] (symmetric).
        x_max: upper bound of x at every grid point (speed limits, rest points), (N + 1,).
        name: the path's name for messages.

    Raises:
        InfeasibleError: a controllable set is empty (no rest-to-rest motion respects the limits).
    """
    h = np.diff(dyn.grid)
    p_up, q_up, p_lo, q_lo, cap = stage_lines(dyn, tau_lim_nm)
    N = len(h)
    mvc = np.minimum(np.minimum(max_velocity_curve(p_up, q_up, p_lo, q_lo), cap), x_max[:-1])
    mvc = np.minimum(mvc, stopping_bound(p_up, q_up, h))
    # backward pass: beta_i = max x <= mvc_i with some lower line admissible: p' x + q' <= (beta_{i+1} - x) / 2h
    s_lo = p_lo + 1.0 / (2.0 * h[:, None])  # slope of (lower line + x / 2h); crossing at (beta / 2h - q') / s
    beta = np.empty(N + 1)
    beta[N] = x_max[N]
    inv2h = (1.0 / (2.0 * h)).tolist()
    rows_s, rows_q = s_lo.tolist(), q_lo.tolist()
    mvc_l = mvc.tolist()
    b = float(beta[N])
    for i in range(N - 1, -1, -1):
        c = b * inv2h[i]
        best = mvc_l[i]
        for s, q in zip(rows_s[i], rows_q[i], strict=True):
            if s > 0.0:
                v = (c - q) / s
                if v < best:
                    best = v
        if best < -1e-12 or not best == best:
            raise InfeasibleError(f"TOPP-RA: {name} is not controllable (controllable set empty at s = "
                                  f"{dyn.grid[i]:.4f}): no rest-to-rest motion along it respects the limits; raise "
                                  "the limits or change the path")
        b = max(best, 0.0)
        beta[i] = b
    # forward pass: greedy largest u, clipped to the controllable set
    x = np.empty(N + 1)
    x[0] = xi = 0.0
    up_p, up_q, beta_l, h_l = p_up.tolist(), q_up.tolist(), beta.tolist(), h.tolist()
    for i in range(N):
        u = np.inf
        for p, q in zip(up_p[i], up_q[i], strict=True):
            v = p * xi + q
            if v < u:
                u = v
        xi = min(beta_l[i + 1], xi + 2.0 * h_l[i] * u)
        xi = max(xi, 0.0)
        x[i + 1] = xi
    return x
