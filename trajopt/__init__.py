"""trajopt: Tetreault's 1989 via-point planner and time-optimal baselines on one Pinocchio model."""

from .core.errors import (
    ConvergenceError,
    InfeasibleError,
    InvalidInputError,
    JointLimitError,
    SolverError,
    TrajoptError,
    UnreachablePoseError,
)
from .core.robots import irb6

__version__ = "0.1.0"

__all__ = ["irb6", "TrajoptError", "InvalidInputError", "UnreachablePoseError", "JointLimitError",
           "InfeasibleError", "ConvergenceError", "SolverError", "__version__"]
