"""The segment model of the thesis planner and its symmetric quartic transitions (section 3.1, eqs. 3.1-3.11).

Every segment j (via point j -> j + 1) of every joint i is cut into six sub-segments k, each described by its
start angle ``A[i, j, k]`` [rad], start speed ``C[i, j, k]`` [rad/s] and *half*-duration ``T[i, j, k]`` [s]
(the Fortran's ``/DONNEE/ A, C, T``; the end state of sub-segment k is the start of k + 1, and of sub-segment 5
the start of the next segment, ``A[i, j + 1, 0]``). A sub-segment is a symmetric quartic transition (E = F = 0,
eqs. 3.3-3.10, seed lines 702-803) on the local time [-T, T]; with equal end speeds it is the linear part of
eq. 3.11. Sub-segments 0-2 are blend, constant speed, blend; 3-5 the same after the rectification point (step 5).
``vmax[i, j, k]``, ``amax[i, j, k]`` are the speed and acceleration bounds of the sub-segments (``/CSTEP2/``).

Code: COEFFI and SOLVE (``tetreault_asea.F`` lines 2100-2139).

:func:`to_trajectory` converts the model into the shared :class:`~trajopt.core.trajectory.Trajectory`: each
sub-segment of positive duration becomes the quintic matching position and speed at its ends with zero
acceleration there (the quintic of eq. 3.1 with E = F = 0), which *is* COEFFI's quartic whenever the model is
consistent (end angle = start angle + (C + D) T) and otherwise closes the small gaps the listing tolerates
(STEP4's 1e-4 rad test), so that q, q_dot, q_ddot are continuous and the via points are met exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from ..core.errors import TrajoptError
from ..core.trajectory import Trajectory, quintic_hermite_piece

N_SUB = 6  # sub-segments per segment
DURATION_MISMATCH_TOLERANCE = 1e-6  # relative mismatch of a joint's segment duration with the segment's
KNOT_MERGE_S = 1e-12  # [s] sub-segment boundaries of different joints closer than this are one knot


@dataclass
class SegmentModel:
    """The planner's state: A, C, T of shape (nq, m + 1, 6), vmax, amax of shape (nq, m, 6) (m segments)."""

    A: np.ndarray
    C: np.ndarray
    T: np.ndarray
    vmax: np.ndarray
    amax: np.ndarray

    @classmethod
    def initial(cls, joint_points: np.ndarray, vmax0, amax0) -> SegmentModel:
        """The model before planning: via points in A[:, j, 0], zero speeds and durations, initial bounds."""
        n_pts, nq = joint_points.shape
        m = n_pts - 1
        A = np.zeros((nq, m + 1, N_SUB))
        A[:, :, 0] = joint_points.T
        vmax = np.broadcast_to(np.asarray(vmax0, float)[:, None, None], (nq, m, N_SUB)).copy()
        amax = np.broadcast_to(np.asarray(amax0, float)[:, None, None], (nq, m, N_SUB)).copy()
        return cls(A, np.zeros_like(A), np.zeros_like(A), vmax, amax)

    @property
    def nq(self) -> int:
        """Number of joints."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Number of segments."""
        return self.A.shape[1] - 1

    def end_state(self, i: int, j: int, k: int) -> tuple[float, float]:
        """(angle [rad], speed [rad/s]) at the end of sub-segment k of segment j, joint i (COEFFI's B, D)."""
        if k == N_SUB - 1:
            return float(self.A[i, j + 1, 0]), float(self.C[i, j + 1, 0])
        return float(self.A[i, j, k + 1]), float(self.C[i, j, k + 1])

    def segment_durations_s(self, joint: int = 0) -> np.ndarray:
        """Duration [s] of every segment for one joint: sum of 2 T (CTRPL uses joint 1), shape (m,)."""
        return 2.0 * self.T[joint, :-1, :].sum(axis=1)

    def copy(self) -> SegmentModel:
        """A deep copy."""
        return SegmentModel(self.A.copy(), self.C.copy(), self.T.copy(), self.vmax.copy(), self.amax.copy())


def quartic_coefficients(a, b, c, d, t):
    """COEFFI: (a0, a1, a2, a4) of q(tau) = a4 tau^4 + a2 tau^2 + a1 tau + a0 on tau in [-t, t] (eqs. 3.3-3.10).

    From angle a and speed c at tau = -t to angle b and speed d at tau = t, zero acceleration at both ends.
    Works elementwise on arrays; t must be > 0.
    """
    a4 = (c - d) / (16.0 * t ** 3)
    a2 = -3.0 * (c - d) / (8.0 * t)
    a1 = -(15.0 * (a - b) + 7.0 * t * (c + d)) / (16.0 * t)
    a0 = (8.0 * (a + b) + 5.0 * t * (c - d)) / 16.0
    return a0, a1, a2, a4


def quartic_evaluate(coeffs, tau):
    """SOLVE: (q, q_dot, q_ddot) of the quartic at local time tau (elementwise)."""
    a0, a1, a2, a4 = coeffs
    q = ((a4 * tau * tau + a2) * tau + a1) * tau + a0
    qd = (4.0 * a4 * tau * tau + 2.0 * a2) * tau + a1
    qdd = 12.0 * a4 * tau * tau + 2.0 * a2
    return q, qd, qdd


def sub_segment_state(model: SegmentModel, i: int, j: int, k: int, tau: float) -> tuple[float, float, float]:
    """(q, q_dot, q_ddot) of joint i in sub-segment k of segment j at local time tau in [-T, T]."""
    t = float(model.T[i, j, k])
    b, d = model.end_state(i, j, k)
    if t <= 0.0:
        return b, d, 0.0
    q, qd, qdd = quartic_evaluate(quartic_coefficients(float(model.A[i, j, k]), b, float(model.C[i, j, k]), d, t),
                                  tau)
    return float(q), float(qd), float(qdd)


def _shift_matrix(h: np.ndarray, degree: int) -> np.ndarray:
    """S[p, l, m] with c_new[m] = sum_l S[p, l, m] c[l]: re-expansion of monomials about a point h[p] later."""
    S = np.zeros((len(h), degree + 1, degree + 1))
    for src in range(degree + 1):
        for m in range(src + 1):
            S[:, src, m] = comb(src, m) * h ** (src - m)
    return S


def joint_pieces(model: SegmentModel, i: int, segment_ends_s: np.ndarray):
    """Pieces of joint i: (start times [s], end times [s], local quintic coefficients (P, 6)).

    The sub-segments of positive duration of every segment, scaled to end exactly at the segment's end time;
    each is the quintic from its start state to the next piece's start state (the via point at the segment's
    end), with zero acceleration at both ends.
    """
    starts, ends, q_a, v_a, q_b, v_b, hs = [], [], [], [], [], [], []
    t0 = 0.0
    for j in range(model.m):
        ks = [k for k in range(N_SUB) if model.T[i, j, k] > 0.0]
        if not ks:
            raise TrajoptError(f"internal: joint {i + 1} has no motion time in segment {j + 1}")
        durations = np.array([2.0 * model.T[i, j, k] for k in ks])
        total, target = float(durations.sum()), float(segment_ends_s[j] - t0)
        if abs(total - target) > DURATION_MISMATCH_TOLERANCE * max(target, 1e-9):
            raise TrajoptError(f"internal: joint {i + 1} takes {total:.9f} s in segment {j + 1}, the segment "
                               f"{target:.9f} s (coordination failed)")
        cum = np.concatenate([[0.0], np.cumsum(durations)]) * (target / total)
        bounds = t0 + cum
        bounds[-1] = segment_ends_s[j]
        states = [(model.A[i, j, 0], model.C[i, j, 0])]
        states += [(model.A[i, j, k], model.C[i, j, k]) for k in ks[1:]]
        states.append((model.A[i, j + 1, 0], model.C[i, j + 1, 0]))
        for p in range(len(ks)):
            hs.append(bounds[p + 1] - bounds[p])
            (qa, va), (qb, vb) = states[p], states[p + 1]
            q_a.append(qa)
            v_a.append(va)
            q_b.append(qb)
            v_b.append(vb)
            starts.append(bounds[p])
            ends.append(bounds[p + 1])
        t0 = float(segment_ends_s[j])
    zero = np.zeros(len(hs))
    # every piece in one call (elementwise: the same numbers as one call per piece)
    coefs = quintic_hermite_piece(q_a, v_a, zero, q_b, v_b, zero, np.array(hs))
    return np.array(starts), np.array(ends), coefs


def to_trajectory(model: SegmentModel, segment_durations_s) -> Trajectory:
    """The shared trajectory of the segment model (see the module docstring); via times = segment ends."""
    seg_ends = np.cumsum(np.asarray(segment_durations_s, dtype=float))
    pieces = [joint_pieces(model, i, seg_ends) for i in range(model.nq)]
    parts: list[np.ndarray] = [np.zeros(1), seg_ends] + [np.asarray(p[0]) for p in pieces] + [np.asarray(p[1]) for p in
                                                                                          pieces]
    knots = np.unique(np.concatenate(parts))
    keep = np.concatenate([[True], np.diff(knots) > KNOT_MERGE_S])
    knots = knots[keep]
    knots[-1] = seg_ends[-1]
    for t in seg_ends:  # via times exactly
        knots[np.argmin(np.abs(knots - t))] = t
    mids = 0.5 * (knots[:-1] + knots[1:])
    K, deg = len(mids), 5
    coeffs = np.zeros((K, model.nq, deg + 1))
    for i, (st, en, cf) in enumerate(pieces):
        idx = np.clip(np.searchsorted(en, mids), 0, len(en) - 1)
        S = _shift_matrix(knots[:-1] - st[idx], deg)
        coeffs[:, i, :] = np.einsum("pl,plm->pm", cf[idx], S)
    via = np.concatenate([[0.0], seg_ends])
    return Trajectory(knots, coeffs, via, continuity_order=2)
