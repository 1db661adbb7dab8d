"""A wall-time budget for the work in progress: solvers with a time limit of their own stop at it.

The suite's executor runs every job under :func:`wall_time_budget` (the job's ``settings.timeout_s`` less a
margin for what follows the solve). A solver that can stop itself (IPOPT's ``max_wall_time``) reads
:func:`remaining_s` when it is built and ends with its own status before the runner would have to kill the job;
the method then reports ``not_converged`` with the budget named, not a ``timeout`` row with nothing in it.
Outside a budget (the command line, the Python API) :func:`remaining_s` is None and nothing is limited.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

_STATE: dict[str, float | None] = {"deadline": None}
MIN_SOLVER_TIME_S = 1.0  # a solver is never given less than this, even when the budget is spent


@contextlib.contextmanager
def wall_time_budget(seconds: float | None) -> Iterator[None]:
    """Run the block with ``seconds`` [s] of wall time for its solvers (None or <= 0: no budget)."""
    previous = _STATE["deadline"]
    _STATE["deadline"] = time.monotonic() + float(seconds) if seconds is not None and seconds > 0 else None
    try:
        yield
    finally:
        _STATE["deadline"] = previous


def remaining_s() -> float | None:
    """Wall time left in the current budget [s] (at least ``MIN_SOLVER_TIME_S``), or None without one."""
    deadline = _STATE["deadline"]
    if deadline is None:
        return None
    return max(deadline - time.monotonic(), MIN_SOLVER_TIME_S)
