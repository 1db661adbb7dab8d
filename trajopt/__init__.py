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

__version__ = "0.1.0"

__all__ = ["irb6", "TrajoptError", "InvalidInputError", "UnreachablePoseError", "JointLimitError",
           "InfeasibleError", "ConvergenceError", "SolverError", "__version__"]


def __getattr__(name: str):
    # ``trajopt.irb6`` on first use: importing the package stays light (no numpy, no Pinocchio), so the command line
    # installs its signal handlers, and its spawned workers ignore SIGINT, within milliseconds of their start
    if name == "irb6":
        from .core.robots import irb6

        return irb6
    raise AttributeError(f"module 'trajopt' has no attribute {name!r}")
