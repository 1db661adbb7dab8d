"""The path of ``ap_plus``: the thesis's transitions through a list of knots, in a nominal time.

The thesis joins two points by transition polynomials: the quintic of eq. 3.1 (seed lines 702-725) between a
start and an end state of angle, speed and acceleration, which the thesis reduces to a quartic by giving zero
accelerations (E = F = 0) at both ends. ``ap_plus`` keeps the quintic (improvement 2 of the conclusion, seed
lines 1153-1156: non-zero E and F) and places one transition between consecutive *knots*: the task's via points
and the rectification points of the segments (step 5 and improvement 3). A knot k has a joint vector ``q_k``
[rad], a speed ``v_k = K_k e_k`` along a joint unit velocity ``e_k`` (step 1's eq. 3.15 at the via points, the
image of the straight line's direction at the rectification points) with a magnitude ``K_k`` [rad/s], and an
acceleration ``a_k`` [rad/s^2]. The nominal duration of a transition is the time of its slowest joint at the
speed limits (the thesis's VECTX); the final timing (:mod:`.timing`) keeps the path, not this time.

The path is a :class:`~trajopt.core.trajectory.Trajectory` in the nominal time s, C2 (the accelerations are
shared by the two transitions of a knot), its via times the nominal times of the task's via points.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ...core.trajectory import Trajectory, quintic_hermite_piece

MIN_NOMINAL_DURATION_S = 1e-3  # [s] floor of a transition's nominal duration (knots one joint step apart)


@dataclass(frozen=True)
class Knots:
    """The knots of a path.

    Attributes:
        q: joint vectors [rad], shape (K + 1, nq).
        direction: joint unit velocities e_k, shape (K + 1, nq) (zero at the first and the last knot).
        segment: the task segment (0-based) each transition k -> k + 1 belongs to, shape (K,).
        is_via: True for the task's via points, shape (K + 1,).
        pose: Cartesian pose of each knot (x, y, z [m], roll, pitch, yaw [rad]), shape (K + 1, 6).
        kind: ``"via"``, ``"thesis"`` (eq. 3.17's rectification point), ``"line"`` (a point on the straight line,
            improvement 3) or ``"free"`` (step 6's knot inside a MOVEA transition) per knot.
    """

    q: np.ndarray
    direction: np.ndarray
    segment: np.ndarray
    is_via: np.ndarray
    pose: np.ndarray
    kind: tuple[str, ...] = field(default=())

    @property
    def n_knots(self) -> int:
        """Number of knots."""
        return len(self.q)

    @property
    def interior(self) -> np.ndarray:
        """Indices of the knots that may move with a non-zero speed (all but the first and the last)."""
        return np.arange(1, self.n_knots - 1)

    def insert(self, after: int, q: np.ndarray, direction: np.ndarray, pose: np.ndarray, kind: str) -> Knots:
        """A copy with a rectification knot inserted after knot ``after`` (inside that knot's transition)."""
        k = after + 1
        seg = int(self.segment[after])
        return replace(self, q=np.insert(self.q, k, q, axis=0), direction=np.insert(self.direction, k, direction,
                                                                                     axis=0),
                       segment=np.insert(self.segment, k, seg), is_via=np.insert(self.is_via, k, False),
                       pose=np.insert(self.pose, k, pose, axis=0), kind=self.kind[:k] + (kind,) + self.kind[k:])

    def rectification_count(self) -> np.ndarray:
        """Number of rectification knots per task segment (step 6's free knots aside), shape (n_segments,)."""
        m = int(self.is_via.sum()) - 1
        counts = np.zeros(m, dtype=int)
        for k in np.flatnonzero(~self.is_via):
            if not self.kind or self.kind[k] != "free":
                counts[int(self.segment[k])] += 1
        return counts


def nominal_durations_s(knots: Knots, speed_rad_s: np.ndarray) -> np.ndarray:
    """Nominal duration [s] of every transition: its slowest joint at the speed bounds (VECTX), shape (K,)."""
    d = np.abs(np.diff(knots.q, axis=0)) / np.asarray(speed_rad_s, dtype=float)
    return np.maximum(d.max(axis=1), MIN_NOMINAL_DURATION_S)


def cubic_end_accelerations(q: np.ndarray, v: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations at the start and the end of the cubic through (q_k, v_k), (q_k+1, v_k+1) in h_k, (K, nq) each."""
    dq = np.diff(q, axis=0)
    v0, v1 = v[:-1], v[1:]
    hh = h[:, None]
    start = 6.0 * dq / hh ** 2 - (4.0 * v0 + 2.0 * v1) / hh
    end = -6.0 * dq / hh ** 2 + (2.0 * v0 + 4.0 * v1) / hh
    return start, end


def build_path(knots: Knots, speed_magnitude: np.ndarray, acceleration: np.ndarray, h: np.ndarray) -> Trajectory:
    """The C2 quintic path through the knots with speeds K_k e_k and accelerations a_k, in nominal time.

    Args:
        knots: the knots.
        speed_magnitude: K_k [rad/s] per knot, shape (K + 1,) (the ends are forced to 0: rest).
        acceleration: a_k [rad/s^2] per knot, shape (K + 1, nq).
        h: nominal transition durations [s], shape (K,).
    """
    K = np.asarray(speed_magnitude, dtype=float).copy()
    K[[0, -1]] = 0.0
    v = K[:, None] * knots.direction
    a = np.asarray(acceleration, dtype=float)
    pieces = np.stack([quintic_hermite_piece(knots.q[k], v[k], a[k], knots.q[k + 1], v[k + 1], a[k + 1], float(h[k]))
                       for k in range(len(h))])
    breaks = np.concatenate([[0.0], np.cumsum(h)])
    return Trajectory(breaks, pieces, breaks[knots.is_via], continuity_order=2)
