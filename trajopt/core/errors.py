"""The package's exception hierarchy: every error says what, where, and what to do."""

from __future__ import annotations


class TrajoptError(Exception):
    """Base class of every error raised by trajopt and baselines."""


class InvalidInputError(TrajoptError, ValueError):
    """An argument has the wrong shape, a non-finite value, or a value outside its domain."""


class UnreachablePoseError(TrajoptError):
    """A Cartesian pose has no inverse-kinematics solution (outside the workspace)."""


class JointLimitError(TrajoptError):
    """A joint configuration (or every IK solution of a pose) lies outside the joint position limits."""


class InfeasibleError(TrajoptError):
    """The limits make the problem infeasible (e.g. torque limits below the gravity torque)."""


class ConvergenceError(TrajoptError):
    """An iterative method did not converge within its iteration cap."""


class BudgetSpentError(ConvergenceError):
    """A solver stopped at the wall-time budget of the work in progress (:mod:`trajopt.core.budget`)."""


class SolverError(TrajoptError):
    """An external solver (IPOPT, TOPP-RA, a conic solver) failed; the message carries its status."""

    def __init__(self, message: str, status: str | None = None):
        super().__init__(message if status is None else f"{message} [solver status: {status}]")
        self.status = status


def fmt_number(x) -> str:
    """A number as a user reads it: 4 significant digits, no numpy repr (``1e+308``, ``nan``, ``-0.5``)."""
    if isinstance(x, bool):
        return str(x).lower()
    try:
        v = float(x)
    except (TypeError, ValueError):
        return repr(x) if not isinstance(x, str) else f"'{x}'"
    if v != v or v in (float("inf"), float("-inf")):
        return str(v)
    if v.is_integer() and abs(v) < 1e15:  # counts and sizes in full (100000, not 1e+05)
        return str(int(v))
    return f"{v:.4g}"


def fmt_values(values, limit: int = 8) -> str:
    """A short list of values, ``[1, 2.5, nan]`` (at most ``limit`` shown)."""
    try:
        items = list(values)
    except TypeError:
        return fmt_number(values)
    shown = ", ".join(fmt_number(v) for v in items[:limit])
    return f"[{shown}{', ...' if len(items) > limit else ''}]"


def check_vector(name: str, value, size: int):
    """Return ``value`` as a finite float array of shape ``(size,)`` or raise :class:`InvalidInputError`."""
    import numpy as np

    try:
        if np.iscomplexobj(value):  # numpy would drop the imaginary part with only a warning
            raise TypeError("complex")
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be {size} real numbers, got {value!r:.80}") from None
    if arr.shape != (size,):
        raise InvalidInputError(f"{name} must have {size} values, got shape {arr.shape}: {fmt_values(arr.ravel())}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {fmt_values(arr)}")
    return arr
