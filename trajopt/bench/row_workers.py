"""A run's rows computed side by side in worker processes, one row per process at a time (``reproduce``).

Each worker is ``python -m trajopt.bench.row_workers`` (a plain child process: not forked, since MUMPS's OpenMP
runtime is not fork-safe once it has run, and not a ``multiprocessing`` spawn, which imports the caller's script
again). It builds its own :class:`~trajopt.bench.reproduce.Context` from the run's settings (pickled), then
evaluates the rows it is sent one by one (the method, then the dense validation) and sends each table entry back
with its result. A row's sources (``ap_a``, ``ap_b``, ``ila_b``: a fraction of a second each) are computed again in
every worker that needs them, so each row's result is what a single process computes. The workers run with one
thread each (``OMP_NUM_THREADS=1``: MUMPS's two threads gave the same solve times, ``benchmarks/README.md``), so
with one worker per core a row's compute time is measured on a core of its own. The most expensive rows (the CasADi
optima, then the other CasADi and ``ap_plus`` rows) are sent first, which shortens the run.

A worker ignores SIGINT (the parent handles interrupts) and dies with its parent; the parent kills the workers when
it is interrupted or when one of them fails. Workers write no file: the parent writes every output.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterable
from multiprocessing.connection import Connection, wait
from typing import Any

from ..core import interrupts
from ..core.errors import TrajoptError
from ..core.processes import SINGLE_THREAD_ENV, last_line, set_parent_death_signal


def worker_main(argv: list[str]) -> int:
    """A worker: read the run's settings, then row keys, from fd ``argv[0]``; write entries to fd ``argv[1]``."""
    interrupts.ignore_in_child()
    set_parent_death_signal()
    inbox, outbox = Connection(int(argv[0]), writable=False), Connection(int(argv[1]), readable=False)
    from .reproduce import Context, evaluate_row

    try:
        settings = inbox.recv()
    except (EOFError, OSError):
        return 0
    ctx = Context(**settings)
    while True:
        try:
            key = inbox.recv()
        except (EOFError, OSError):
            return 0
        entry = evaluate_row(ctx, ctx.rows[key])
        outbox.send((key, entry))


class _Worker:
    def __init__(self, settings: dict[str, Any]):
        job_r, job_w = os.pipe()
        row_r, row_w = os.pipe()
        self.stderr = tempfile.TemporaryFile()
        self.proc = subprocess.Popen([sys.executable, "-m", "trajopt.bench.row_workers", str(job_r), str(row_w)],
                                     pass_fds=(job_r, row_w), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=self.stderr, env=dict(os.environ, **SINGLE_THREAD_ENV))
        os.close(job_r)
        os.close(row_w)
        self.out = Connection(job_w, readable=False)
        self.inp = Connection(row_r, writable=False)
        self.key: str | None = None
        self._send(settings)

    def send(self, key: str) -> None:
        self.key = key
        self._send(key)

    def _send(self, message) -> None:
        try:
            self.out.send(message)
        except OSError:  # the worker died (a broken pipe)
            what = f"row {self.key}" if self.key is not None else "a row worker"
            raise TrajoptError(f"{what}: its worker process died ({self.failure()})") from None

    def failure(self) -> str:
        """What ended the worker: the last line of its stderr, or its exit status."""
        code = self.proc.wait()
        status = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
        line = last_line(self.stderr)
        return f"{status}: {line}" if line else status

    def close(self, kill: bool) -> None:
        for conn in (self.out, self.inp):
            with contextlib.suppress(Exception):
                conn.close()
        if kill and self.proc.poll() is None:
            self.proc.kill()
        with contextlib.suppress(Exception):
            self.proc.wait(timeout=30)
        self.stderr.close()


def run_rows(settings: dict[str, Any], keys: Iterable[str], workers: int,
             on_entry: Callable[[str, dict], None]) -> None:
    """Evaluate the rows ``keys`` in ``workers`` processes; ``on_entry(key, entry)`` as each one finishes.

    ``settings`` are :class:`~trajopt.bench.reproduce.Context`'s keyword arguments (picklable). Raises TrajoptError
    when a worker dies (naming the row and the worker's last error line); on any exception, KeyboardInterrupt
    included, the workers are killed.
    """
    queue = list(keys)
    pool = [_Worker(settings) for _ in range(min(workers, len(queue)))]
    failed = True
    try:
        for w in pool:
            if queue:
                w.send(queue.pop(0))
        busy = [w for w in pool if w.key is not None]
        while busy:
            ready = wait([w.inp for w in busy])
            for w in [w for w in busy if w.inp in ready]:
                try:
                    key, entry = w.inp.recv()
                except (EOFError, OSError):
                    raise TrajoptError(f"row {w.key}: its worker process died ({w.failure()})") from None
                on_entry(key, entry)
                if queue:
                    w.send(queue.pop(0))
                else:
                    busy.remove(w)
        failed = False
    finally:
        for w in pool:
            w.close(kill=failed)


if __name__ == "__main__":
    sys.exit(worker_main(sys.argv[1:]))
