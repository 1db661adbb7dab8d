"""A run's figures drawn after its rows, in worker processes (``reproduce``).

The rows of ``trajopt reproduce`` report their compute time as wall time, so nothing else may run beside them:
a figure thread drawing the previous rows' figures took the GIL and a core from them and made ``ap_plus_b``'s
compute 9.5 s instead of 3.5 s alone (2026-12-22, 2 cores; ``benchmarks/README.md``). The figures are therefore
drawn once every row is done, by one worker process per core (matplotlib's drawing is pure Python for the most
part, so threads would share one core). A worker is ``python -m trajopt.bench.figures``: not forked (MUMPS's OpenMP
runtime is not fork-safe once it has run) and not a ``multiprocessing`` spawn (which imports the caller's script
again, so a script calling ``run_reproduce`` without a ``__main__`` guard would fail). It reads the robot (pickled;
its ``pin.Model`` round-trips bit-exactly) and its share of the jobs from its stdin, ignores SIGINT (an interrupt
is the parent's to handle) and dies with its parent. On an interrupt the parent stops the workers with SIGTERM,
which unwinds a figure being saved (each is written atomically: its temporary file is removed), so no figure is left
half-written. A worker draws all its rows on one hand-path and one torque figure, made once
(:class:`~trajopt.bench.plotting.HandPathFigure`, :class:`~trajopt.bench.plotting.MotorTorqueFigure`): the same
files as new figures per row, in 0.55-0.6 x the time.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import interrupts
from ..core.errors import TrajoptError
from ..core.processes import SINGLE_THREAD_ENV, available_cores, last_line, set_parent_death_signal
from ..core.trajectory import Trajectory


@dataclass(frozen=True)
class FigureJob:
    """One row's two figures: the hand path (3 views) and the motor torques.

    Attributes:
        trajectory: the row's trajectory.
        via_q: the via points it passes [rad], (n_points, nq).
        title: the figures' title.
        path_png, torques_png: where they go.
    """

    trajectory: Trajectory
    via_q: np.ndarray
    title: str
    path_png: Path
    torques_png: Path


def draw(robot, jobs: list[FigureJob]) -> None:
    """Draw and save (atomically) the jobs' figures, every job on the same two figures (made once, drawn again)."""
    import matplotlib.pyplot as plt

    from .plotting import HandPathFigure, MotorTorqueFigure, save

    path, torques = HandPathFigure(), MotorTorqueFigure(robot)
    try:
        for job in jobs:
            save(path.show(robot, job.trajectory, job.via_q, job.title), job.path_png, close=False)
            save(torques.show(robot, job.trajectory, job.title), job.torques_png, close=False)
    finally:
        plt.close(path.fig)
        plt.close(torques.fig)


def _exit_on_sigterm(signum, frame):
    raise SystemExit(128 + signum)  # unwinds an atomic save (its temporary file removed), then the worker ends


def worker_main() -> int:
    """A worker: draw the jobs pickled on stdin as (robot, jobs)."""
    interrupts.ignore_in_child()
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    set_parent_death_signal()
    robot, jobs = pickle.load(sys.stdin.buffer)
    draw(robot, jobs)
    return 0


def draw_all(robot, jobs: list[FigureJob], workers: int | None = None) -> None:
    """Draw every job's figures, in ``workers`` processes (default: one per core; 1: in this process).

    Raises TrajoptError naming a worker's error (its last line of stderr); on KeyboardInterrupt the workers are
    stopped at once.
    """
    n = min(len(jobs), available_cores() if workers is None else int(workers))
    if n <= 1:
        draw(robot, jobs)
        return
    env = dict(os.environ, **SINGLE_THREAD_ENV)
    procs: list[tuple[subprocess.Popen, tempfile._TemporaryFileWrapper]] = []
    try:
        for _ in range(n):
            err = tempfile.NamedTemporaryFile(prefix="trajopt-figures-", suffix=".err")
            proc = subprocess.Popen([sys.executable, "-m", "trajopt.bench.figures"], stdin=subprocess.PIPE,
                                    stdout=subprocess.DEVNULL, stderr=err, env=env)
            procs.append((proc, err))
        for i, (proc, _) in enumerate(procs):  # all started first: each imports its packages meanwhile
            assert proc.stdin is not None
            with proc.stdin:
                pickle.dump((robot, jobs[i::n]), proc.stdin)
        failures = []
        for proc, err in procs:
            if proc.wait() != 0:
                failures.append(last_line(err) or f"exit code {proc.returncode}")
        if failures:
            raise TrajoptError(f"drawing the figures failed: {failures[0]}")
    except BaseException:
        for proc, _ in procs:
            if proc.poll() is None:
                proc.terminate()  # SIGTERM: a figure being saved is unwound, its temporary file removed
        for proc, _ in procs:
            proc.wait()
        raise
    finally:
        for _, err in procs:
            err.close()


if __name__ == "__main__":
    sys.exit(worker_main())
