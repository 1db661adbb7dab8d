"""One joint-trajectory type for every method: piecewise polynomials in time.

Piece k covers [t_k, t_{k+1}] and holds, for every joint, a polynomial in the local time tau = t - t_k:
q_i(t) = sum_m c[k, i, m] tau^m. Evaluation is vectorised over t.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from numbers import Real
from os import PathLike
from pathlib import Path

import numpy as np

from .errors import InvalidInputError, fmt_number, fmt_values
from .option_types import describe_value, plain_value

DEFAULT_SAMPLE_STEP_S = 1e-3  # [s] CSV export and dense validation step
KNOT_MERGE_TOLERANCE_S = 1e-12  # [s] sample times closer than this to a knot are replaced by the knot
MAX_SAMPLES = 2_000_000  # samples :meth:`Trajectory.sample` returns at once (2000 s at 1 ms, about 0.3 GB for 6 joints)
SAMPLE_CHUNK = 200_000  # samples per piece of :meth:`Trajectory.sample_chunks` (the validator's working set)
MAX_TIME_S = 1e9  # [s] (31 years) breakpoints beyond this are refused: 1e308 overflowed the duration
VIA_TIME_SLACK_S = 1e-9  # [s] (per s of motion beyond 1 s) a via time may lie this far outside the breakpoints
MAX_DENSE_SAMPLES = 20_000_000  # sample times at most (5.6 h at 1 ms, 160 MB of times): beyond, refused


def locate_pieces(breakpoints: np.ndarray, x, side: str = "right") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, piece index, local coordinate x - x_k) of values x in a piecewise polynomial's breakpoints.

    At a knot, ``side = "right"`` takes the piece that starts there, ``"left"`` the piece that ends there; values
    outside are given to the first or last piece. The one location code of every piecewise polynomial
    (:class:`Trajectory` in time, :class:`baselines.path.JointPath` in the path parameter).
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    k = np.searchsorted(breakpoints, x, side="left" if side == "left" else "right") - 1
    k = np.clip(k, 0, len(breakpoints) - 2)
    return x, k, x - breakpoints[k]


def evaluate_pieces(breakpoints: np.ndarray, coefficients: np.ndarray, x, derivative: int = 0,
                    side: str = "right") -> np.ndarray:
    """d^derivative / dx^derivative of the piecewise polynomial at x, shape (len(x), n) (Horner, vectorised).

    Args:
        breakpoints: knots, shape (K + 1,), increasing.
        coefficients: shape (K, n, M + 1); coefficients[k, i, m] multiplies (x - x_k)^m.
        x: where to evaluate (not clamped: values outside extrapolate the end pieces).
        derivative: order of the derivative (0: the value).
        side: which piece is used at a knot (see :func:`locate_pieces`).
    """
    x, k, local = locate_pieces(breakpoints, x, side)
    c = coefficients[k]
    for _ in range(derivative):
        c = c[:, :, 1:] * np.arange(1, c.shape[2])[None, None, :]
    return _horner(c, local, coefficients.shape[1])


def _horner(c: np.ndarray, local: np.ndarray, n: int) -> np.ndarray:
    if c.shape[2] == 0:
        return np.zeros((len(local), n))
    out = c[:, :, -1].copy()
    for m in range(c.shape[2] - 2, -1, -1):
        out = out * local[:, None] + c[:, :, m]
    return out


def evaluate_pieces_upto(breakpoints: np.ndarray, coefficients: np.ndarray, x, derivative: int,
                         side: str = "right") -> list[np.ndarray]:
    """The value and every derivative up to ``derivative`` at x, each (len(x), n).

    :func:`evaluate_pieces` of each order, with one location and one gather of the pieces for all of them (the same
    arithmetic, so the same numbers).
    """
    x, k, local = locate_pieces(breakpoints, x, side)
    c = coefficients[k]
    outs = [_horner(c, local, coefficients.shape[1])]
    for _ in range(derivative):
        c = c[:, :, 1:] * np.arange(1, c.shape[2])[None, None, :]
        outs.append(_horner(c, local, coefficients.shape[1]))
    return outs


@dataclass
class Trajectory:
    """Piecewise-polynomial joint trajectory.

    Attributes:
        breakpoints_s: knot times [s], shape (K + 1,), strictly increasing, within +-MAX_TIME_S; every method
            starts its trajectories at 0 (another start is accepted and kept by every operation).
        coefficients: shape (K, n, M + 1), n >= 1; coefficients[k, i, m] multiplies (t - t_k)^m [rad / s^m].
        via_times_s: times [s] at which the via points are (meant to be) visited; a method's are the first and the
            last breakpoint at the ends.
        continuity_order: highest derivative the method claims continuous (1: q and q_dot, 2: also q_ddot).
    """

    breakpoints_s: np.ndarray
    coefficients: np.ndarray
    via_times_s: np.ndarray
    continuity_order: int = 2
    joint_names: tuple[str, ...] = field(default=())

    def __post_init__(self):
        try:
            raw = [np.asarray(x) for x in (self.breakpoints_s, self.coefficients, self.via_times_s)]
            if any(np.iscomplexobj(x) for x in raw):  # float() would drop the imaginary parts with a warning only
                raise TypeError
            self.breakpoints_s, self.coefficients, self.via_times_s = (np.asarray(x, dtype=float) for x in raw)
        except (TypeError, ValueError):
            raise InvalidInputError("trajectory: breakpoints, coefficients and via times must be real "
                                    "numbers") from None
        t, c = self.breakpoints_s, self.coefficients
        if c.ndim != 3 or t.ndim != 1 or len(t) != c.shape[0] + 1 or c.shape[0] == 0 or c.shape[1] == 0:
            raise InvalidInputError(f"trajectory: need K >= 1 pieces with K + 1 breakpoints and at least one joint, "
                                    f"got {len(t)} breakpoints and coefficients of shape {c.shape}")
        if not np.all(np.isfinite(t)) or not np.all(np.isfinite(c)):
            raise InvalidInputError("trajectory: breakpoints and coefficients must be finite")
        if np.max(np.abs(t)) > MAX_TIME_S:  # 1e308 made the duration inf and sampling an OverflowError
            raise InvalidInputError(f"trajectory: breakpoints must lie within +-{MAX_TIME_S:g} s, got "
                                    f"{fmt_number(float(np.max(np.abs(t))))} s")
        if np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0))
            raise InvalidInputError(f"trajectory: breakpoints must increase strictly (piece {k + 1}: "
                                    f"{t[k]:.6g} -> {t[k + 1]:.6g} s)")
        v = self.via_times_s
        slack = VIA_TIME_SLACK_S * max(1.0, float(t[-1] - t[0]))
        if v.ndim != 1 or not np.all(np.isfinite(v)) or np.any(np.diff(v) < 0) or (
                v.size and (v[0] < t[0] - slack or v[-1] > t[-1] + slack)):
            raise InvalidInputError(f"trajectory: via times must be finite, non-decreasing and within "
                                    f"[{fmt_number(t[0])}, {fmt_number(t[-1])}] s, got {fmt_values(v)}")
        if not isinstance(self.continuity_order, int | np.integer) or isinstance(self.continuity_order, bool) or \
                self.continuity_order not in (0, 1, 2):
            raise InvalidInputError(f"trajectory: continuity_order must be 0 (q), 1 (q, q_dot) or 2 (q, q_dot, "
                                    f"q_ddot continuous), got {self.continuity_order!r:.40}")
        if not self.joint_names:
            self.joint_names = tuple(f"q{i + 1}" for i in range(c.shape[1]))
        names = self.joint_names
        if isinstance(names, str) or not all(isinstance(x, str) for x in names) or len(names) != c.shape[1]:
            raise InvalidInputError(f"trajectory: joint_names must be {c.shape[1]} names, one per joint, got "
                                    f"{describe_value(names) if isinstance(names, str) else len(tuple(names))}")
        self.joint_names = tuple(names)
        self.continuity_order = int(self.continuity_order)

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_pieces(cls, durations_s, coefficients, via_times_s, continuity_order: int = 2) -> Trajectory:
        """Build from piece durations [s] and local coefficients (K, n, M + 1)."""
        durations_s = np.asarray(durations_s, dtype=float)
        if np.any(durations_s <= 0):
            raise InvalidInputError(f"trajectory: piece durations must be > 0, got {durations_s.tolist()}")
        return cls(np.concatenate([[0.0], np.cumsum(durations_s)]), coefficients, via_times_s, continuity_order)

    def time_scaled(self, factor: float) -> Trajectory:
        """The same path traversed ``factor`` times slower: q_new(t) = q(t / factor), duration x factor.

        Speeds scale by 1 / factor, accelerations by 1 / factor^2 (Hollerbach's uniform time scaling).
        """
        k = plain_value(factor, float)
        if not (isinstance(k, float) and math.isfinite(k) and k > 0):
            raise InvalidInputError(f"time-scaling factor must be finite and > 0, got {describe_value(factor)}")
        factor = k
        powers = float(factor) ** -np.arange(self.coefficients.shape[2])
        return Trajectory(self.breakpoints_s * factor, self.coefficients * powers, self.via_times_s * factor,
                          self.continuity_order, self.joint_names)

    # ----------------------------------------------------------------- queries
    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return self.coefficients.shape[1]

    @property
    def duration_s(self) -> float:
        """Motion time [s]."""
        return float(self.breakpoints_s[-1] - self.breakpoints_s[0])

    def position_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact (smallest, largest) value of every joint over the whole trajectory [rad], each (n,).

        Per piece and joint, the polynomial at both ends of the piece and at the real roots of its derivative
        inside it (no sampling, so nothing between samples is missed).
        """
        lo, hi = self.piece_position_ranges()
        return lo.min(axis=0), hi.max(axis=0)

    def piece_position_ranges(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact (smallest, largest) value of every joint on every piece [rad], each (pieces, n).

        The same roots as :meth:`position_range`, kept per piece.
        """
        c, h = self.coefficients, np.diff(self.breakpoints_s)
        lo, hi = np.empty(c.shape[:2]), np.empty(c.shape[:2])
        powers = np.arange(c.shape[2])
        for k in range(c.shape[0]):
            for i in range(c.shape[1]):
                coef = c[k, i]
                ts = [0.0, float(h[k])]
                if c.shape[2] > 2:
                    d = (coef[1:] * powers[1:])[::-1]  # derivative, highest power first
                    nz = np.flatnonzero(np.abs(d) > 0.0)
                    if nz.size and nz[0] < len(d) - 1:
                        r = np.roots(d[nz[0]:])
                        r = r.real[(np.abs(r.imag) <= 1e-12 * max(1.0, float(h[k]))) & (r.real > 0.0) & (r.real < h[k])]
                        ts.extend(r.tolist())
                v = np.polynomial.polynomial.polyval(np.asarray(ts), coef)
                lo[k, i], hi[k, i] = float(v.min()), float(v.max())
        return lo, hi

    def evaluate(self, t, derivative: int = 0, side: str = "right") -> np.ndarray:
        """Q (derivative 0), q_dot (1) or q_ddot (2) at times t [s]; shape (len(t), n). t is clamped to the ends.

        At a knot the piece starting there is used (``side = "left"``: the piece ending there). Any derivative order
        >= 0 is evaluated (zero beyond the pieces' degree); a negative or non-integer order is refused.

        Raises:
            InvalidInputError: times that are not finite numbers, or a derivative order that is not an integer >= 0.
        """
        if isinstance(derivative, bool) or not isinstance(derivative, int | np.integer) or derivative < 0:
            raise InvalidInputError(f"trajectory: derivative must be an integer >= 0 (0: q, 1: q_dot, 2: q_ddot), "
                                    f"got {derivative!r}")
        if side not in ("left", "right"):
            raise InvalidInputError(f"trajectory: side must be 'left' or 'right', got {side!r}")
        try:
            t = np.atleast_1d(np.asarray(t, dtype=float))
        except (TypeError, ValueError):
            raise InvalidInputError(f"trajectory: times must be numbers [s], got {t!r:.60}") from None
        if not np.all(np.isfinite(t)):
            raise InvalidInputError(f"trajectory: times must be finite, got {fmt_values(t[~np.isfinite(t)][:3])}")
        t = np.clip(t, self.breakpoints_s[0], self.breakpoints_s[-1])
        return evaluate_pieces(self.breakpoints_s, self.coefficients, t, derivative, side)

    def _states(self, t: np.ndarray) -> list[np.ndarray]:
        """(q, q_dot, q_ddot) at sample times t [s] inside the motion (finite, sorted), one location for all three."""
        t = np.clip(t, self.breakpoints_s[0], self.breakpoints_s[-1])
        return evaluate_pieces_upto(self.breakpoints_s, self.coefficients, t, 2)

    def q(self, t) -> np.ndarray:
        """Joint positions [rad] at t [s], shape (N, n)."""
        return self.evaluate(t, 0)

    def qd(self, t) -> np.ndarray:
        """Joint speeds [rad/s] at t [s], shape (N, n)."""
        return self.evaluate(t, 1)

    def qdd(self, t) -> np.ndarray:
        """Joint accelerations [rad/s^2] at t [s], shape (N, n)."""
        return self.evaluate(t, 2)

    def sample_times(self, step_s: float = DEFAULT_SAMPLE_STEP_S) -> np.ndarray:
        """Times [s] every step_s, with every knot and via-point time included exactly.

        Raises:
            InvalidInputError: step_s not > 0, or more than ``MAX_DENSE_SAMPLES`` times (a near-stop lasting
                days at 1 ms): the message names the duration and the step.
        """
        if isinstance(step_s, bool) or not isinstance(step_s, Real) or not step_s > 0:
            raise InvalidInputError(f"sample step must be a number > 0 [s], got {step_s!r:.40}")
        t0, t1 = self.breakpoints_s[0], self.breakpoints_s[-1]
        n = int(np.floor((t1 - t0) / step_s + 1e-9))
        if n + 1 > MAX_DENSE_SAMPLES:
            raise InvalidInputError(f"sampling {fmt_number(t1 - t0)} s every {fmt_number(step_s)} s takes "
                                    f"{fmt_number(n + 1)} samples, more than {fmt_number(MAX_DENSE_SAMPLES)}; "
                                    "a trajectory this long is a near-stop: give a larger step")
        grid = t0 + step_s * np.arange(n + 1)
        special = np.unique(np.concatenate([self.breakpoints_s, self.via_times_s]))
        # drop grid points within round-off of a knot (nearest special time on either side), then add the knots
        i = np.clip(np.searchsorted(special, grid), 1, len(special) - 1)  # >= 2 knots: breakpoints increase
        nearest = np.minimum(np.abs(grid - special[i - 1]), np.abs(grid - special[i]))
        return np.union1d(grid[nearest >= KNOT_MERGE_TOLERANCE_S], special)

    def sample(self, step_s: float = DEFAULT_SAMPLE_STEP_S):
        """(t, q, q_dot, q_ddot) sampled at :meth:`sample_times` (at most ``MAX_SAMPLES`` at once).

        Raises:
            InvalidInputError: more than ``MAX_SAMPLES`` samples; :meth:`sample_chunks` takes them in pieces.
        """
        t = self.sample_times(step_s)
        if len(t) > MAX_SAMPLES:
            raise InvalidInputError(f"sampling {fmt_number(self.duration_s)} s every {fmt_number(step_s)} s takes "
                                    f"{fmt_number(len(t))} samples, more than {fmt_number(MAX_SAMPLES)} at once: "
                                    "give a larger step or use sample_chunks")
        return (t, *self._states(t))

    def sample_chunks(self, step_s: float = DEFAULT_SAMPLE_STEP_S, chunk: int | None = None):
        """(t, q, q_dot, q_ddot) of :meth:`sample_times` in consecutive pieces of at most ``chunk`` samples."""
        t = self.sample_times(step_s)
        chunk = SAMPLE_CHUNK if chunk is None else int(chunk)
        for i in range(0, len(t), chunk):
            tc = t[i:i + chunk]
            yield (tc, *self._states(tc))

    def to_csv(self, path: str | Path, step_s: float = DEFAULT_SAMPLE_STEP_S) -> Path:
        """Write ``t,q1..qn,v1..vn,a1..an`` (SI units: s, rad, rad/s, rad/s^2), 1 ms steps by default."""
        from .files import atomic_path

        if not isinstance(path, str | PathLike):
            raise InvalidInputError(f"trajectory CSV: the path must be a file name, got {describe_value(path)}")
        path = Path(path)
        if path.is_dir():
            raise InvalidInputError(f"trajectory CSV {path} is a folder; give a file name (e.g. "
                                    f"{path / 'trajectory.csv'})")
        n = self.n_joints
        header = ",".join(["t"] + [f"q{i + 1}" for i in range(n)] + [f"v{i + 1}" for i in range(n)]
                          + [f"a{i + 1}" for i in range(n)])
        chunks = self.sample_chunks(step_s)  # in pieces: a motion of any length the sampler takes (hours at 1 ms)
        with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
            f.write(header + "\n")
            for t, q, v, a in chunks:
                np.savetxt(f, np.column_stack([t, q, v, a]), delimiter=",", fmt="%.10g")
        return path

    def knot_jumps(self) -> np.ndarray:
        """|left - right| of (q, q_dot, q_ddot) at every interior knot, shape (K - 1, 3, n).

        Both sides by :func:`evaluate_pieces` at the interior knots: the left piece at its end, the right at its start.
        """
        t, b, c = self.breakpoints_s[1:-1], self.breakpoints_s, self.coefficients
        return np.stack([np.abs(evaluate_pieces(b, c, t, d, side="left") - evaluate_pieces(b, c, t, d, side="right"))
                         for d in range(3)], axis=1)


def read_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Read a trajectory CSV written by :meth:`Trajectory.to_csv`: (t, q, q_dot, q_ddot).

    Raises:
        InvalidInputError: no such file, or not a trajectory CSV (header ``t,q1..qn,v1..vn,a1..an``, numbers).
    """
    if not isinstance(path, str | PathLike):
        raise InvalidInputError(f"trajectory CSV: the path must be a file name, got {describe_value(path)}")
    path = Path(path)
    try:
        with path.open(encoding="utf-8") as f:
            header = f.readline().strip().split(",")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "input contained no data": refused below
                data = np.loadtxt(f, delimiter=",", ndmin=2)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InvalidInputError(f"cannot read trajectory CSV {path}: {exc}") from None
    n = (len(header) - 1) // 3
    expected = ["t"] + [f"{x}{i + 1}" for x in "qva" for i in range(n)]
    if n < 1 or header != expected or data.shape[0] == 0 or data.shape[1] != len(header):
        raise InvalidInputError(f"{path}: not a trajectory CSV of Trajectory.to_csv (header t,q1..qn,v1..vn,a1..an "
                                f"and one row per sample; got {len(header)} columns, {data.shape[0]} rows)")
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        row, col = bad[0]
        raise InvalidInputError(f"{path}: sample {row + 1}, column {header[col]} is not finite "
                                f"({fmt_number(data[row, col])})")
    if np.any(np.diff(data[:, 0]) <= 0.0):
        row = int(np.flatnonzero(np.diff(data[:, 0]) <= 0.0)[0])
        raise InvalidInputError(f"{path}: the times must increase: sample {row + 2} is at {data[row + 1, 0]:.6g} s, "
                                f"after {data[row, 0]:.6g} s")
    return data[:, 0], data[:, 1:1 + n], data[:, 1 + n:1 + 2 * n], data[:, 1 + 2 * n:]


def quintic_hermite_piece(q0, v0, a0, q1, v1, a1, h: float | np.ndarray) -> np.ndarray:
    """Local coefficients (n, 6) of the quintic matching (q, q_dot, q_ddot) at both ends of a piece of h [s].

    Elementwise: h is one duration, or one per row (n pieces of one joint each).
    """
    q0, v0, a0, q1, v1, a1 = (np.asarray(x, dtype=float) for x in (q0, v0, a0, q1, v1, a1))
    dq = q1 - q0 - v0 * h - 0.5 * a0 * h * h
    dv = v1 - v0 - a0 * h
    da = a1 - a0
    c3 = (10 * dq - 4 * dv * h + 0.5 * da * h * h) / h ** 3
    c4 = (-15 * dq + 7 * dv * h - da * h * h) / h ** 4
    c5 = (6 * dq - 3 * dv * h + 0.5 * da * h * h) / h ** 5
    return np.stack([q0, v0, 0.5 * a0, c3, c4, c5], axis=-1)


def double_integrator_piece(q0, v0, a, h: float | None = None) -> np.ndarray:
    """Local coefficients (n, 3) of constant acceleration a from (q0, v0)."""
    q0, v0, a = (np.asarray(x, dtype=float) for x in (q0, v0, a))
    return np.stack([q0, v0, 0.5 * a], axis=-1)


def _compose_quadratic(pieces: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Coefficients (N, n, 2M + 1) in tau of q(sigma(tau)) for path pieces (N, n, M + 1) and quadratics (N, 3)."""
    N, _, M1 = pieces.shape
    powers = np.zeros((N, M1, 2 * M1 - 1))  # powers[k, m] = coefficients of sigma_k(tau)^m
    powers[:, 0, 0] = 1.0
    for m in range(1, M1):
        prev = powers[:, m - 1]
        for j in range(3):
            powers[:, m, j:] += prev[:, :2 * M1 - 1 - j] * sigma[:, j:j + 1]
    return np.einsum("knm,kml->knl", pieces, powers)


def compose_path_profile(breakpoints: np.ndarray, coefficients: np.ndarray, grid: np.ndarray, x: np.ndarray,
                         via_parameters: np.ndarray, *, name: str = "path") -> Trajectory:
    """The trajectory q(t) = q(s(t)) of a path q(s) and a squared path speed x = s_dot^2 on a grid (exact).

    Between grid points s_dot^2 is linear in s (constant s_ddot), so s(t) is a quadratic in time on each grid
    interval and q(s(t)) a polynomial: the composition is exact (TOPP-RA's and the convex TOPP's reconstruction).

    Args:
        breakpoints: the path's knots in s, (K + 1,).
        coefficients: the path's local coefficients, (K, n, M + 1), in s - breakpoints[k].
        grid: s values, (N + 1,), containing every knot the pieces need and every via parameter.
        x: s_dot^2 at the grid points, (N + 1,), non-negative (zero at rest).
        via_parameters: the path parameters of the via points (their times become the via times).
        name: the path's name, for messages.

    Raises:
        InvalidInputError: shapes, non-finite values, a via parameter missing from the grid.
        InfeasibleError: the path speed is zero over a grid interval (the limits leave no motion there).
    """
    from .errors import InfeasibleError

    grid = np.asarray(grid, dtype=float)
    x = np.clip(np.asarray(x, dtype=float), 0.0, None)
    if x.shape != grid.shape or not np.all(np.isfinite(x)):
        raise InvalidInputError(f"{name}: need a finite squared path speed per grid point, got {x.shape} for "
                                f"{grid.shape}")
    sd = np.sqrt(x)
    ds = np.diff(grid)
    sums = sd[:-1] + sd[1:]
    if np.any(sums <= 0):
        i = int(np.argmax(sums <= 0))
        raise InfeasibleError(f"{name}: the path speed is zero on [{grid[i]:.4f}, {grid[i + 1]:.4f}]: the limits "
                              "leave no motion there")
    h = 2.0 * ds / sums
    u = (x[1:] - x[:-1]) / (2.0 * ds)
    bp = np.asarray(breakpoints, dtype=float)
    k = np.clip(np.searchsorted(bp, grid[:-1], side="right") - 1, 0, len(bp) - 2)
    sigma = np.column_stack([grid[:-1] - bp[k], sd[:-1], 0.5 * u])
    coeffs = _compose_quadratic(np.asarray(coefficients, dtype=float)[k], sigma)
    t = np.concatenate([[0.0], np.cumsum(h)])
    via = np.asarray(via_parameters, dtype=float)
    via_idx = np.clip(np.searchsorted(grid, via - 1e-12), 0, len(grid) - 1)
    if not np.allclose(grid[via_idx], via, rtol=0, atol=1e-9):
        raise InvalidInputError(f"{name}: the grid must contain every via parameter")
    return Trajectory(t, coeffs, t[via_idx], continuity_order=1)
