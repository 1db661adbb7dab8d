"""What the package's worker processes share (reproduce's row and figure workers, the suite's job executor).

Also how a tool is run as a child (the C compiler of :mod:`trajopt.core.codegen`): :func:`run_as_group`.

Each is a plain ``python -m trajopt...`` child: one thread of OpenMP / BLAS each (``SINGLE_THREAD_ENV``), killed
with its parent (:func:`set_parent_death_signal`), its stderr kept in a file whose last line names what ended it
(:func:`last_line`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import IO

SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
MAX_LINE_CHARS = 300  # of a child's last stderr line in a message


def set_parent_death_signal() -> None:
    """Ask Linux to kill this (child) process when its parent dies (``PR_SET_PDEATHSIG``); nothing elsewhere."""
    with contextlib.suppress(Exception):
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def run_as_group(args: Sequence[str], *, cwd: str | Path, timeout_s: float) -> subprocess.CompletedProcess[str]:
    """``subprocess.run(args, capture_output=True, text=True)`` in a process group killed whole if the call ends early.

    A timeout (``subprocess.TimeoutExpired``), SIGINT / SIGTERM (``KeyboardInterrupt``) or any other exception kills
    the child and every process it started, then is raised again. ``subprocess.run`` kills the child alone: a C
    compiler's driver died and its ``cc1`` went on for a minute, orphaned, after an interrupted plan had exited.
    """
    proc = subprocess.Popen(list(args), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except BaseException:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()  # reaps the child; its pipes close with the group
        raise
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def last_line(stream: IO[bytes]) -> str:
    """The last non-blank line of a child's stderr file (cut to ``MAX_LINE_CHARS``), or ""."""
    with contextlib.suppress(Exception):
        stream.seek(0)
        lines = [ln for ln in stream.read().decode(errors="replace").splitlines() if ln.strip()]
        return lines[-1][:MAX_LINE_CHARS] if lines else ""
    return ""
