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


class SolverError(TrajoptError):
    """An external solver (IPOPT, TOPP-RA, a conic solver) failed; the message carries its status."""

    def __init__(self, message: str, status: str | None = None):
        super().__init__(message if status is None else f"{message} [solver status: {status}]")
        self.status = status


def check_vector(name: str, value, size: int):
    """Return ``value`` as a finite float array of shape ``(size,)`` or raise :class:`InvalidInputError`."""
    import numpy as np

    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise InvalidInputError(f"{name} must have shape ({size},), got shape {arr.shape}: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {arr.tolist()}")
    return arr
