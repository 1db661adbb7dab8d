"""TOPP-RA (Pham and Pham, 2018) on the shared discretisation, exploiting that each stage has two variables.

Stage i has the variables (u_i, x_i) and rows lo <= A u + B x + C <= hi (:class:`~baselines.topp_common.
PathDynamics`), 0 <= x_i <= x_max_i (speed limits, rest points), and x_{i+1} = x_i + 2 h_i u_i. Solving each row
for u gives lines: upper bounds u <= p x + q (rows with A != 0, one side) and lower bounds u >= p' x + q'. Then

- the largest x at which stage i admits any u (the "maximum velocity curve") is the smallest crossing of a lower
  and an upper line; it is found for all stages at once by Newton's method on min(upper) - max(lower), which is
  concave (:func:`capped_max_velocity_curve`, a few steps; the same number as the minimum over every pair of rows,
  :func:`max_velocity_curve`, which takes the stages Newton does not settle);
- the backward pass (controllable sets, upper ends beta_i): the largest x with some admissible u and
  0 <= x + 2 h_i u <= beta_{i+1} is the smallest, over the lower lines of positive slope in x + 2 h_i u, of their
  crossing with beta_{i+1}, and over the upper lines of negative slope, of their crossing with 0
  (:func:`stopping_bound`); a scalar recursion;
- the forward pass (greedy): x_{i+1} = min(beta_{i+1}, x_i + 2 h_i min_upper(p x_i + q)).

Each pass's step is the lowest of a stage's lines at the current value. The lines lowest at both ends of the
value's range are found for every stage at once, each with the interval on which it is the lowest
(:func:`certified_intervals`); a step whose value lies in one evaluates that line alone (84-93 % of the steps on
the thesis spline and on random UR5 and Panda paths), the others scan every line, so the passes give the full
scan's numbers to the last bit (``tests/test_topp.py``) in about half its time. These are exactly TOPP-RA's two
LPs per stage solved in closed form (the two-variable LP's optimum lies on a crossing of two of its lines); the
results agree with ``toppra`` on the same rows (``tests/test_topp.py``).
"""

from __future__ import annotations

import numpy as np

from trajopt.core.errors import InfeasibleError

from .topp_common import PathDynamics

# a certified interval (the values where one line is the lowest of its stage) is shrunk by this fraction at its
# ends: within it, the other lines' computed values are above the line's by more than their round-off
CERTIFICATE_SHRINK = 1e-9
UNBOUNDED = 1e300  # an interval end no line bounds (finite, so that its shrinking stays defined)
NEWTON_MAX_STEPS = 30  # capped_max_velocity_curve's steps before a stage takes the pairwise minimum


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


def capped_max_velocity_curve(p_up, q_up, p_lo, q_lo, ceiling: np.ndarray) -> np.ndarray:
    """min(:func:`max_velocity_curve`, ``ceiling``) per stage, by Newton's method from the ceiling down.

    g(x) = min(upper lines) - max(lower lines) is concave and piecewise linear with g(0) >= 0 at a statically
    feasible stage, and the curve is its largest root. From a point right of the root, the crossing of the two
    lines active there is never left of the root and is left of the point: the iterates fall to the root
    monotonically and reach it in finitely many steps (a few here), each of them one evaluation of every line at
    once for all stages. The result is a crossing of two rows, the same number as the pairwise minimum of
    :func:`max_velocity_curve`; the stages where g(0) < 0 or that do not settle in ``NEWTON_MAX_STEPS`` take it
    from there (tested against it).
    """
    x = np.array(ceiling, dtype=float)
    if p_up.shape[1] < 2:
        return x
    if not np.array_equal(p_up, p_lo):  # not the rows of stage_lines (a row's two lines share their slope)
        return np.minimum(max_velocity_curve(p_up, q_up, p_lo, q_lo), x)
    # the pairwise minimum where g(0) < 0 (or NaN) or the start is not a finite x >= 0
    start_ok = (q_lo.max(axis=1) <= q_up.min(axis=1)) & np.isfinite(x) & (x >= 0.0)
    todo, active = np.flatnonzero(~start_ok), np.flatnonzero(start_ok)
    P, QU, QL = p_up[active], q_up[active], q_lo[active]
    for _ in range(NEWTON_MAX_STEPS):
        if not len(active):
            break
        xa = x[active]
        k = np.arange(len(active))
        with np.errstate(invalid="ignore"):
            Px = P * xa[:, None]
            upper, lower = Px + QU, Px + QL
        b = np.argmin(upper, axis=1)  # the active upper line
        a = np.argmax(lower, axis=1)  # the active lower line
        pa, pb = P[k, a], P[k, b]
        with np.errstate(divide="ignore", invalid="ignore"):
            crossing = np.where(pa != pb, (QU[k, b] - QL[k, a]) / np.abs(pa - pb), np.inf)
        # settled where the point is admissible or the crossing makes no progress (round-off at the root)
        keep = (upper[k, b] - lower[k, a] < 0.0) & (crossing < xa)
        x[active[keep]] = crossing[keep]
        active, P, QU, QL = active[keep], P[keep], QU[keep], QL[keep]
    todo = np.concatenate([todo, active])
    if len(todo):
        x[todo] = np.minimum(max_velocity_curve(p_up[todo], q_up[todo], p_lo[todo], q_lo[todo]), x[todo])
    return x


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


def certified_intervals(P: np.ndarray, Q: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per stage, the interval of x on which line ``k`` is the lowest of the lines y = P x + Q, (N,) and (N,).

    P is finite; Q is finite, or +inf for a line that never binds (a line k with a non-finite slope, as an
    overflowing -B/A would give, is certified nowhere: its steps scan every line, as before). Line r is at or
    above line k where (P_r - P_k) x >= Q_k - Q_r: from their crossing on for a steeper line, up to it for a
    flatter one, everywhere or nowhere for a parallel one. The interval is shrunk by ``CERTIFICATE_SHRINK``
    (relative) at its ends, so that inside it the computed values of the other lines are not below line k's by
    round-off. An empty interval has lo > hi; an end may be NaN (an overflowing crossing), which no value is
    certified against.
    """
    n = np.arange(len(k))
    pk, qk = P[n, k], Q[n, k]
    dp = P - pk[:, None]
    binding = Q < np.inf
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        xc = (qk[:, None] - Q) / dp
        lo = np.max(np.where(binding & (dp > 0.0), xc, -UNBOUNDED), axis=1)
        hi = np.min(np.where(binding & (dp < 0.0), xc, UNBOUNDED), axis=1)
        lo += CERTIFICATE_SHRINK * np.abs(lo)
        hi -= CERTIFICATE_SHRINK * np.abs(hi)
    never = ~(qk < np.inf) | ~np.isfinite(pk) | np.any(binding & (dp == 0.0) & (Q < qk[:, None]), axis=1)
    lo[never], hi[never] = np.inf, -np.inf
    return lo, hi


def _candidates(P: np.ndarray, Q: np.ndarray, x_lo: np.ndarray, x_hi: np.ndarray) -> list:
    """For each stage: the lines lowest at x_hi and at x_lo (finite, >= 0), with the intervals where they are.

    Lines as in :func:`certified_intervals`. Returns [lo1, hi1, k1, lo0, hi0, k0]: the interval (lists) and the
    line's index (an array) of the line lowest at x_hi, then of the line lowest at x_lo.
    """
    out: list = []
    for x in (x_hi, x_lo):
        k = np.argmin(P * x[:, None] + Q, axis=1)
        lo, hi = certified_intervals(P, Q, k)
        out += [lo.tolist(), hi.tolist(), k]
    return out


def toppra_profile(dyn: PathDynamics, tau_lim_nm: np.ndarray, x_max: np.ndarray, name: str = "path") -> np.ndarray:
    """The TOPP-RA squared path speed x (N + 1,) on the grid of ``dyn``, rest at both ends.

    Each pass is a scalar recursion whose step is the lowest of a stage's lines at the current value. The lines
    lowest at both ends of the value's range (0 and the maximum velocity curve for the backward pass, 0 and the
    controllable set's upper end for the forward one) are found for every stage at once, with the interval on
    which each is the lowest (:func:`certified_intervals`); a step whose value lies in one of them evaluates that
    line alone, the others scan every line. The result is the full scan's (``tests/test_topp.py``).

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
    ceiling = np.minimum(np.minimum(cap, x_max[:-1]), stopping_bound(p_up, q_up, h))
    mvc = capped_max_velocity_curve(p_up, q_up, p_lo, q_lo, ceiling)
    beta = _backward_pass(dyn.grid, h, p_lo, q_lo, mvc, float(x_max[N]), name)
    return _forward_pass(h, p_up, q_up, beta)


def _backward_pass(grid, h, p_lo, q_lo, mvc, beta_end, name) -> np.ndarray:
    """beta_i = max x <= mvc_i with some lower line admissible: p' x + q' <= (beta_(i+1) - x) / 2h.

    In beta_(i+1) = b the step's candidates are (b / 2h - q') / s, s = p' + 1 / 2h > 0: lines of slope 1 / (2h s).
    """
    N = len(h)
    inv2h_a = 1.0 / (2.0 * h)
    s_lo = p_lo + inv2h_a[:, None]  # slope of (lower line + x / 2h); crossing at (beta / 2h - q') / s
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(s_lo > 0.0, inv2h_a[:, None] / s_lo, 0.0)  # the candidate's slope in b
        offset = np.where(s_lo > 0.0, -q_lo / s_lo, np.inf)  # (+inf: the row bounds no beta)
    b_top = np.append(mvc[1:], beta_end)  # beta_(i+1) <= this
    # the candidates as lines in b, for their intervals; a step evaluates (b / 2h - q') / s, the full scan's
    # arithmetic
    lo1, hi1, k1, lo0, hi0, k0 = _candidates(slope, offset, np.zeros(N), np.maximum(b_top, 0.0))
    n = np.arange(N)
    s1, q1, s0, q0 = (X[n, k].tolist() for k in (k1, k0) for X in (s_lo, q_lo))
    inv2h = inv2h_a.tolist()
    mvc_l = mvc.tolist()
    out = [0.0] * (N + 1)
    out[N] = b = beta_end
    for i in range(N - 1, -1, -1):
        c = b * inv2h[i]
        if lo1[i] <= b <= hi1[i]:
            v = (c - q1[i]) / s1[i]
            best = v if v < mvc_l[i] else mvc_l[i]
        elif lo0[i] <= b <= hi0[i]:
            v = (c - q0[i]) / s0[i]
            best = v if v < mvc_l[i] else mvc_l[i]
        else:
            best = mvc_l[i]
            for s, q in zip(s_lo[i].tolist(), q_lo[i].tolist(), strict=True):
                if s > 0.0:
                    v = (c - q) / s
                    if v < best:
                        best = v
        if best < -1e-12 or not best == best:
            raise InfeasibleError(f"TOPP-RA: {name} is not controllable (controllable set empty at s = "
                                  f"{grid[i]:.4f}): no rest-to-rest motion along it respects the limits; raise "
                                  "the limits or change the path")
        b = max(best, 0.0)
        out[i] = b
    return np.array(out)


def _forward_pass(h, p_up, q_up, beta) -> np.ndarray:
    """Greedy: x_(i+1) = min(beta_(i+1), x_i + 2 h_i min_upper(p x_i + q)), from rest."""
    N = len(h)
    lo1, hi1, k1, lo0, hi0, k0 = _candidates(p_up, q_up, np.zeros(N), beta[:-1])
    n = np.arange(N)
    p1, q1, p0, q0 = (X[n, k].tolist() for k in (k1, k0) for X in (p_up, q_up))
    beta_l, h_l = beta.tolist(), h.tolist()
    out = [0.0] * (N + 1)
    xi = 0.0
    for i in range(N):
        if lo1[i] <= xi <= hi1[i]:
            u = p1[i] * xi + q1[i]
        elif lo0[i] <= xi <= hi0[i]:
            u = p0[i] * xi + q0[i]
        else:
            u = np.inf
            for p, q in zip(p_up[i].tolist(), q_up[i].tolist(), strict=True):
                v = p * xi + q
                if v < u:
                    u = v
        xi = min(beta_l[i + 1], xi + 2.0 * h_l[i] * u)
        xi = max(xi, 0.0)
        out[i + 1] = xi
    return np.array(out)
