"""Geometric joint paths q(s), s in [0, 1]: what a time-optimal path parameterisation re-times.

A :class:`JointPath` is piecewise polynomial in the path parameter s: piece k covers [s_k, s_{k+1}] and holds, for
every joint, q_i(s) = sum_m c[k, i, m] (s - s_k)^m [rad]. Two constructors:

- :meth:`JointPath.from_trajectory`: the path a timed :class:`~trajopt.core.trajectory.Trajectory` traces, with
  s = t / T, so q'(s) = T q_dot(t) and q''(s) = T^2 q_ddot(t) (exact: the trajectory's own polynomials, rescaled);
- :meth:`JointPath.cubic_spline`: a cubic spline through via points at chord-length parameters (normalised
  cumulative joint-space distance), so every via point lies exactly on the path at a known s.

The via-point parameters are kept so the time grid of a re-timed trajectory visits them at grid points.
Derivatives may jump at the piece knots (e.g. q'' of a cubic spline is continuous but q''' is not, a trajectory
with continuity order 1 has jumps of q''); :meth:`JointPath.evaluate` takes the side at a knot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from trajopt.core.errors import InvalidInputError, JointLimitError, fmt_number, fmt_values
from trajopt.core.robots.joints import fmt_joint, fmt_joint_change
from trajopt.core.trajectory import Trajectory, evaluate_pieces, evaluate_pieces_upto, locate_pieces

KNOT_SNAP_TOLERANCE = 1e-12  # a via parameter this close to a knot is that knot
ZERO_LENGTH_TOLERANCE_RAD = 1e-9  # [rad] a path whose points all lie within this of the start has zero length
STATIONARY_RELATIVE_TOLERANCE = 1e-9  # |q'| below this times the typical |q'| marks a stationary point
MIN_INTERVALS_PER_SPAN = 2  # grid intervals at least in every span between knots / via parameters
STATIONARY_GRADING = 0.15  # near a stationary point, grid intervals are at most this times their distance to it
STATIONARY_REFINE_LEVELS = 6  # the graded grid stops at 2^-6 times the local spacing from a stationary point
LIMIT_CHECK_SAMPLES = 2001  # samples of s used to check a path against the joint position limits
POSITION_LIMIT_TOLERANCE_RAD = 1e-9  # [rad] allowed excursion of a path beyond a joint position limit
BC_TYPES = ("natural", "clamped")  # the cubic spline's end conditions: q'' = 0 or q' = 0 at both ends


@dataclass
class JointPath:
    """Piecewise-polynomial geometric joint path q(s), s in [breakpoints[0], breakpoints[-1]] = [0, 1].

    Attributes:
        breakpoints: piece knots in s, shape (K + 1,), strictly increasing, 0 first, 1 last.
        coefficients: shape (K, n, M + 1); coefficients[k, i, m] multiplies (s - s_k)^m [rad].
        via_parameters: the values of s at which the via points lie, first 0 and last 1.
        name: a label for messages.
    """

    breakpoints: np.ndarray
    coefficients: np.ndarray
    via_parameters: np.ndarray
    name: str = "path"
    _stationary: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        self.breakpoints = np.asarray(self.breakpoints, dtype=float)
        self.coefficients = np.asarray(self.coefficients, dtype=float)
        self.via_parameters = np.asarray(self.via_parameters, dtype=float)
        s, c = self.breakpoints, self.coefficients
        if c.ndim != 3 or s.ndim != 1 or len(s) != c.shape[0] + 1 or c.shape[0] == 0:
            raise InvalidInputError(f"{self.name}: need K >= 1 pieces with K + 1 breakpoints, got {len(s)} "
                                    f"breakpoints and coefficients of shape {c.shape}")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(c)) and np.all(np.isfinite(self.via_parameters))):
            bad = np.argwhere(~np.isfinite(c))
            where = f" (piece {bad[0][0]}, joint {bad[0][1] + 1})" if bad.size else ""
            raise InvalidInputError(f"{self.name}: non-finite path data{where}; every path point must be finite")
        if np.any(np.diff(s) <= 0) or s[0] != 0.0 or abs(s[-1] - 1.0) > 1e-12:
            raise InvalidInputError(f"{self.name}: breakpoints must increase strictly from 0 to 1, got "
                                    f"{fmt_number(s[0])} .. {fmt_number(s[-1])} (min step "
                                    f"{fmt_number(np.diff(s).min())})")
        self.breakpoints[-1] = 1.0
        v = self.via_parameters
        if len(v) < 2 or v[0] != 0.0 or abs(v[-1] - 1.0) > 1e-12 or np.any(np.diff(v) <= 0):
            raise InvalidInputError(f"{self.name}: via parameters must increase strictly from 0 to 1, got "
                                    f"{fmt_values(v)}")
        self.via_parameters[-1] = 1.0
        k = np.clip(np.searchsorted(s, v), 1, len(s) - 1)  # snap via parameters to knots within round-off
        for nb in (k - 1, k):
            close = np.abs(s[nb] - v) <= KNOT_SNAP_TOLERANCE
            v[close] = s[nb][close]
        if self.length_rad() <= ZERO_LENGTH_TOLERANCE_RAD:
            raise InvalidInputError(f"{self.name}: the path has zero length (every point within "
                                    f"{ZERO_LENGTH_TOLERANCE_RAD:g} rad of the start); nothing to re-time")

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_trajectory(cls, trajectory: Trajectory, name: str = "trajectory path") -> JointPath:
        """The path a trajectory traces, with s = t / T (its knots and via times become path knots and vias).

        Pieces during which the trajectory does not move (dwells) are left out: they are no part of the path.
        """
        if not isinstance(trajectory, Trajectory):
            raise InvalidInputError(f"{name}: need a trajopt.core.trajectory.Trajectory, got "
                                    f"{type(trajectory).__name__}")
        t = trajectory.breakpoints_s - trajectory.breakpoints_s[0]
        h = np.diff(t)
        c = trajectory.coefficients
        motion = np.max(np.sum(np.abs(c[:, :, 1:]) * h[:, None, None] ** np.arange(1, c.shape[2]), axis=2), axis=1)
        keep = motion > ZERO_LENGTH_TOLERANCE_RAD
        if not np.any(keep):
            raise InvalidInputError(f"{name}: the trajectory never moves; the path has zero length, nothing to re-time")
        dwell_before = np.concatenate([[0.0], np.cumsum(np.where(keep, 0.0, h))])  # dwell time before each knot
        via_t = np.asarray(trajectory.via_times_s, dtype=float) - trajectory.breakpoints_s[0]
        via_t = via_t - np.interp(via_t, t, dwell_before)
        t_kept = np.concatenate([[0.0], np.cumsum(h[keep])])
        T = t_kept[-1]
        scale = T ** np.arange(c.shape[2])  # d^m q / ds^m = T^m d^m q / dt^m
        via = np.clip(via_t / T, 0.0, 1.0)
        via[0], via[-1] = 0.0, 1.0
        return cls(t_kept / T, c[keep] * scale, via, name=name)

    @classmethod
    def cubic_spline(cls, points, *, bc_type: str = "natural", name: str = "cubic spline") -> JointPath:
        """Cubic spline through joint points (n_points, n) [rad] at chord-length parameters in [0, 1].

        Args:
            points: via points in joint space [rad], at least two, consecutive points distinct.
            bc_type: scipy CubicSpline end condition (``"natural"``: q'' = 0 at both ends; ``"clamped"``: q' = 0).
            name: a label for messages.
        """
        _check_bc_type(bc_type, name)
        P, s = _chord_parameters(points, name)
        spline = CubicSpline(s, P, bc_type=bc_type, axis=0)
        return cls(s, _ascending(spline.c), s.copy(), name=name)

    @classmethod
    def pchip(cls, points, *, name: str = "PCHIP") -> JointPath:
        """Shape-preserving piecewise cubic Hermite interpolant (Fritsch-Carlson, C1) at chord-length parameters.

        Each joint is monotone between consecutive via points, so the path never leaves the range of its via
        points, hence never leaves joint limits they respect; q'' jumps at the via points.
        """
        P, s = _chord_parameters(points, name)
        return cls(s, _ascending(PchipInterpolator(s, P, axis=0).c), s.copy(), name=name)

    @classmethod
    def limit_aware_spline(cls, points, limits, *, bc_type: str = "natural",
                           name: str = "limit-aware spline") -> JointPath:
        """The cubic spline, with PCHIP for the joints whose spline leaves their position limits.

        Both interpolants share the chord-length parameters and knots, so the mixed path is C1 (C2 where no joint
        is replaced) and stays within the limits. On via points whose spline stays inside, this is the spline.
        """
        _check_bc_type(bc_type, name)
        if not all(hasattr(limits, a) for a in ("q_lower_rad", "q_upper_rad")):
            raise InvalidInputError(f"{name}: limits must be a robot's joint limits (robot.limits), got "
                                    f"{type(limits).__name__}")
        P, s = _chord_parameters(points, name)
        c = _ascending(CubicSpline(s, P, bc_type=bc_type, axis=0).c)
        spline = cls(s, c, s.copy(), name=name)
        q = spline.evaluate(np.union1d(np.linspace(0.0, 1.0, LIMIT_CHECK_SAMPLES), s))
        outside = np.any((q > limits.q_upper_rad + POSITION_LIMIT_TOLERANCE_RAD)
                         | (q < limits.q_lower_rad - POSITION_LIMIT_TOLERANCE_RAD), axis=0)
        if np.any(outside):
            c[:, outside] = _ascending(PchipInterpolator(s, P, axis=0).c)[:, outside]
            spline = cls(s, c, s.copy(), name=f"{name} (PCHIP on joints {(np.flatnonzero(outside) + 1).tolist()})")
        return spline

    # ----------------------------------------------------------------- queries
    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.coefficients.shape[1]

    def evaluate(self, s, derivative: int = 0, side: str = "right") -> np.ndarray:
        """d^derivative q / ds^derivative at s, shape (len(s), n); at a knot, the piece on ``side`` is used."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, 1.0)
        return evaluate_pieces(self.breakpoints, self.coefficients, s, derivative, side)

    def evaluate_upto(self, s, derivative: int, side: str = "right") -> list[np.ndarray]:
        """The path and its derivatives in s up to ``derivative`` at s, each (len(s), n).

        :meth:`evaluate`'s numbers, with the pieces located once for every order.
        """
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, 1.0)
        return evaluate_pieces_upto(self.breakpoints, self.coefficients, s, derivative, side)

    def via_points(self) -> np.ndarray:
        """The path at its via parameters, (n_via, n) [rad]."""
        return self.evaluate(self.via_parameters)

    def length_rad(self, samples: int = 401) -> float:
        """Joint-space length of the path (polygon through ``samples`` points) [rad]."""
        q = self.evaluate(np.union1d(np.linspace(0.0, 1.0, samples), self.breakpoints))
        return float(np.sum(np.linalg.norm(np.diff(q, axis=0), axis=1)))

    def check_position_limits(self, robot, samples: int = LIMIT_CHECK_SAMPLES) -> None:
        """Raise :class:`JointLimitError` if the path leaves the robot's position limits (on dense s samples)."""
        limits = robot.limits
        s = np.union1d(np.linspace(0.0, 1.0, samples), self.breakpoints)
        q = self.evaluate(s)
        over = q - limits.q_upper_rad
        under = limits.q_lower_rad - q
        viol = np.maximum(over, under)
        if np.max(viol) > POSITION_LIMIT_TOLERANCE_RAD:
            j, i = (int(x) for x in np.unravel_index(np.argmax(viol), viol.shape))
            raise JointLimitError(f"{self.name}: joint {i + 1} leaves its position limits by "
                                  f"{fmt_joint_change(robot, i, viol[j, i])} at s = {s[j]:.4f} "
                                  f"(q = {fmt_joint(robot, i, q[j, i])}); choose another path or via points")

    def stationary_parameters(self, mandatory: np.ndarray | None = None) -> np.ndarray:
        """Knots and via parameters where q' = 0 on either side (the path's own rest points, e.g. stops).

        ``mandatory``: the parameters to test (default: the knots and via parameters; that answer is kept, since the
        grid and the rest mask of a solve both ask for it).
        """
        if mandatory is None:
            if self._stationary is None:
                self._stationary = self.stationary_parameters(np.union1d(self.breakpoints, self.via_parameters))
            return self._stationary
        s = mandatory
        speed = np.maximum(np.linalg.norm(self.evaluate(s, 1, "left"), axis=1),
                           np.linalg.norm(self.evaluate(s, 1, "right"), axis=1))
        typical = np.max(np.linalg.norm(self.evaluate(np.linspace(0, 1, 101), 1), axis=1))
        return s[speed <= STATIONARY_RELATIVE_TOLERANCE * typical]

    def grid(self, n_intervals: int, *, grading: float = STATIONARY_GRADING,
             refine_levels: int = STATIONARY_REFINE_LEVELS) -> np.ndarray:
        """A grid of s containing every knot and via parameter, about ``n_intervals`` intervals in all.

        Each span between consecutive mandatory parameters (knots, vias) gets a number of equal intervals
        proportional to its joint-space length (at least one). Around a stationary parameter s0 (q' = 0, e.g.
        the rest at both ends of a trajectory's path, or its stops) the path's coefficients change on the scale
        of the distance to s0 and the optimal s_dot grows without bound when q'' = 0 there too; the grid is graded
        there: points at distances d_k = (h / grading) (1 - grading)^k from s0, h the local spacing, down to
        h 2^-refine_levels, so that every interval is at most ``grading`` times its distance to s0.
        """
        if int(n_intervals) < 1:
            raise InvalidInputError(f"{self.name}: the grid needs at least 1 interval, got {n_intervals}")
        if not 0.0 < grading < 1.0:
            raise InvalidInputError(f"{self.name}: grid grading must be in (0, 1), got {grading}")
        mandatory = np.union1d(self.breakpoints, self.via_parameters)
        # share of the intervals: the mean of the span's share of joint-space length, of s, and of the turning
        # of the tangent (integral of |q''| ds), so that short, sharply curved pieces (blends) are resolved too
        span_len, turn = self._span_lengths(mandatory)
        shares = [x / x.sum() for x in (span_len, np.diff(mandatory), turn) if x.sum() > 0]
        weight = np.mean(shares, axis=0)
        counts = np.maximum(MIN_INTERVALS_PER_SPAN, np.round(weight * int(n_intervals)).astype(int))
        parts = [np.linspace(mandatory[j], mandatory[j + 1], counts[j] + 1)[:-1] for j in range(len(counts))]
        grid = np.concatenate(parts + [[1.0]])
        for s0 in self.stationary_parameters():  # of the mandatory parameters
            k = int(np.searchsorted(grid, s0))
            j = int(np.searchsorted(mandatory, s0))
            for side in (-1, 1):
                if not (0 <= k + side < len(grid) and 0 <= j + side < len(mandatory)):
                    continue
                h = abs(grid[k + side] - s0)
                reach = min(abs(mandatory[j + side] - s0), h / grading)
                d = h / grading * (1.0 - grading) ** np.arange(int(np.ceil(np.log(0.5 ** refine_levels * grading)
                                                                           / np.log(1.0 - grading))) + 1)
                d = d[(d >= h * 0.5 ** refine_levels) & (d < reach * (1.0 - 0.5 * grading))]
                dist = side * (grid - s0)
                inside = (dist > 0) & (dist < reach) & ~np.isin(grid, mandatory)
                grid = np.union1d(grid[~inside], s0 + side * d)
        return grid

    def _span_lengths(self, mandatory: np.ndarray, samples: int = 33) -> tuple[np.ndarray, np.ndarray]:
        """Lengths of the polygons of ``samples`` points of each span's q and of its q', in two evaluations.

        The span's last point is taken on the left side of a knot, the others on the right (a span is one side).
        """
        s = np.linspace(mandatory[:-1], mandatory[1:], samples, axis=1)  # (spans, samples)
        s[:, -1] = mandatory[1:]
        inner = self.evaluate_upto(s[:, :-1].ravel(), 1, side="right")
        last = self.evaluate_upto(mandatory[1:], 1, side="left")
        lengths = []
        for q, end in zip(inner, last, strict=True):
            q = np.concatenate([q.reshape(len(s), samples - 1, -1), end[:, None, :]], axis=1)
            lengths.append(np.sum(np.linalg.norm(np.diff(q, axis=1), axis=2), axis=1))
        return lengths[0], lengths[1]

    def piece_index(self, s: np.ndarray) -> np.ndarray:
        """Index of the piece holding [s_j, s_{j+1}) for each grid value s_j (right side at knots)."""
        return locate_pieces(self.breakpoints, s)[1]


def _check_bc_type(bc_type, name: str) -> None:
    if not (isinstance(bc_type, str) and bc_type in BC_TYPES):
        raise InvalidInputError(f"{name}: bc_type must be one of {', '.join(BC_TYPES)} (the spline's end condition), "
                                f"got {bc_type!r:.40}")


def _chord_parameters(points, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Validated joint points (n_points, n) [rad] and their chord-length parameters in [0, 1]."""
    try:
        P = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name}: need an (n_points >= 2, n) array of joint points [rad], got "
                                f"{type(points).__name__} {points!r:.40}") from None
    if P.ndim != 2 or P.shape[0] < 2:
        raise InvalidInputError(f"{name}: need an (n_points >= 2, n) array of joint points, got shape {P.shape}")
    bad = np.argwhere(~np.isfinite(P))
    if bad.size:
        k, i = bad[0]
        raise InvalidInputError(f"{name}: via point {k + 1}, joint {i + 1} is not finite ({fmt_number(P[k, i])})")
    chord = np.linalg.norm(np.diff(P, axis=0), axis=1)
    if np.all(chord <= ZERO_LENGTH_TOLERANCE_RAD):
        raise InvalidInputError(f"{name}: all via points are the same configuration; the path has zero length")
    if np.any(chord <= ZERO_LENGTH_TOLERANCE_RAD):
        k = int(np.argmax(chord <= ZERO_LENGTH_TOLERANCE_RAD))
        raise InvalidInputError(f"{name}: via points {k + 1} and {k + 2} coincide (segment {k + 1} has zero "
                                "length); remove one of them")
    s = np.concatenate([[0.0], np.cumsum(chord)]) / chord.sum()
    s[-1] = 1.0
    return P, s


def _ascending(c: np.ndarray) -> np.ndarray:
    """Coefficients of a scipy piecewise polynomial, (M + 1, K, n) highest power first, as (K, n, M + 1) ascending."""
    return np.transpose(c[::-1], (1, 2, 0)).copy()
