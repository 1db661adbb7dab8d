"""A guarded job executor: each Dask worker runs its jobs in one child process it can kill.

A CasADi solve inside IPOPT cannot be interrupted from another thread, and a job that exhausts memory would
take its Dask worker down. So the function Dask runs (:func:`run_guarded`) hands the job to a child process
(``python -m trajopt.bench.suite.executor``, started once per worker process and reused), waits for its row
at most ``timeout_s``, and:

- gives the job's solvers ``SOLVER_BUDGET_FRACTION`` of the timeout (:mod:`trajopt.core.budget`): IPOPT stops at
  it and the method reports ``not_converged``;
- past the timeout, kills the child and returns a ``timeout`` row (the next job starts a new child);
- when the child dies (a segfault, the address-space limit ``memory_limit_mb`` set with ``RLIMIT_AS``, a kill),
  returns a ``crashed`` row with its exit signal or code and the last line of its stderr.

The child ignores SIGINT (a Ctrl-C is the coordinating process's to handle), asks Linux to kill it when its
parent dies (``PR_SET_PDEATHSIG``), and exits when its job pipe closes. Its stdout (IPOPT's banner) is
discarded. Messages are pickled over two pipes (``multiprocessing.connection``).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from multiprocessing.connection import Connection
from typing import Any

from ...core import interrupts
from ...core.processes import SINGLE_THREAD_ENV, last_line, set_parent_death_signal

_LOCK = threading.Lock()
# solvers that can stop themselves (IPOPT) get this share of the job's timeout (trajopt.core.budget); the rest is
# for what follows the solve (the dense validation, the row), so a slow solve ends as its own status, not a kill
SOLVER_BUDGET_FRACTION = 0.9
_CHILD: dict[str, Any] = {}


def child_main(argv: list[str]) -> int:
    """Entry point of the child: read jobs from fd ``argv[0]``, write rows to fd ``argv[1]``."""
    r_fd, w_fd, mem_mb, parent = int(argv[0]), int(argv[1]), int(argv[2]), int(argv[3])
    interrupts.ignore_in_child()
    set_parent_death_signal()
    if os.getppid() != parent:
        return 0
    if mem_mb > 0:
        import resource

        limit = mem_mb * 1024 * 1024
        with contextlib.suppress(ValueError, OSError):
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    from ...core.budget import wall_time_budget
    from .jobs import run_job

    inbox, outbox = Connection(r_fd, writable=False), Connection(w_fd, readable=False)
    while True:
        try:
            job, store_trajectory, budget_s = inbox.recv()
        except (EOFError, OSError):
            return 0
        with wall_time_budget(budget_s):
            row = run_job(job, store_trajectory)
        outbox.send(row)


class _Child:
    def __init__(self, memory_limit_mb: int):
        job_r, self.job_w = os.pipe()
        self.row_r, row_w = os.pipe()
        self.stderr = tempfile.TemporaryFile()
        env = dict(os.environ, **SINGLE_THREAD_ENV)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "trajopt.bench.suite.executor", str(job_r), str(row_w), str(memory_limit_mb),
             str(os.getpid())], pass_fds=(job_r, row_w), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=self.stderr, env=env)
        os.close(job_r)
        os.close(row_w)
        self.out = Connection(self.job_w, readable=False)
        self.inp = Connection(self.row_r, writable=False)
        self.memory_limit_mb = memory_limit_mb

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stderr_tail(self) -> str:
        return last_line(self.stderr)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.out.close()
        with contextlib.suppress(Exception):
            self.inp.close()
        if self.proc.poll() is None:
            self.proc.kill()
        with contextlib.suppress(Exception):
            self.proc.wait(timeout=10)
        with contextlib.suppress(Exception):
            self.stderr.close()


def _child(memory_limit_mb: int) -> _Child:
    c = _CHILD.get("child")
    if c is None or not c.alive() or c.memory_limit_mb != memory_limit_mb:
        if c is not None:
            c.close()
        c = _CHILD["child"] = _Child(memory_limit_mb)
    return c


def _death(code: int | None) -> str:
    if code is None:
        return "still running"
    if code < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-code).name}"
        return f"killed by signal {-code}"
    return f"exit code {code}"


def run_guarded(job: dict[str, Any], timeout_s: float, memory_limit_mb: int,
                store_trajectory: bool = False) -> dict[str, Any]:
    """Run a job in this process's executor child; a timeout or a crash is a row (see the module docstring)."""
    with _LOCK:  # one job at a time per worker process (workers are single-threaded; this makes it certain)
        t0 = time.perf_counter()
        c = _child(memory_limit_mb)
        compared = _compared_in(job)
        try:
            c.out.send((job, store_trajectory, SOLVER_BUDGET_FRACTION * timeout_s if timeout_s > 0 else None))
            ready = c.inp.poll(timeout_s if timeout_s > 0 else None)
            if ready:
                return c.inp.recv()
            c.close()
            _CHILD.pop("child", None)
            return {"status": "timeout", "message": f"no result after {timeout_s:g} s (settings.timeout_s); the "
                                                    "job was stopped", "compared_in": compared,
                    "wall_time_s": time.perf_counter() - t0}
        except (EOFError, OSError, BrokenPipeError):
            with contextlib.suppress(Exception):
                c.proc.wait(timeout=5)
            tail = c.stderr_tail()
            code = c.proc.poll()
            c.close()
            _CHILD.pop("child", None)
            hint = " (memory limit?)" if "MemoryError" in tail or code in (-signal.SIGKILL, -signal.SIGSEGV) else ""
            return {"status": "crashed", "message": f"the job's process died: {_death(code)}{hint}"
                                                    + (f"; {tail}" if tail else ""),
                    "compared_in": compared, "wall_time_s": time.perf_counter() - t0}


def _compared_in(job: dict[str, Any]) -> str:
    from ...core.result import ConstraintSet

    return ConstraintSet(job["constraint_set"]).comparison_set.value


def shutdown() -> None:
    """Stop this process's executor child (if any)."""
    c = _CHILD.pop("child", None)
    if c is not None:
        c.close()


def kill_child() -> None:
    """Kill this process's executor child now, from any thread: a job waiting on it returns a ``crashed`` row.

    Only the kill: the pipes are closed by the thread that waits on them (closing a descriptor another thread
    polls does not wake it).
    """
    c = _CHILD.get("child")
    if c is not None and c.alive():
        with contextlib.suppress(OSError):
            c.proc.kill()


if __name__ == "__main__":  # pragma: no cover - the child process
    sys.exit(child_main(sys.argv[1:]))
