"""Graceful interrupts: SIGINT, SIGTERM and SIGHUP end a run with what it kept said in one line.

:func:`install` makes SIGTERM and SIGHUP (a closed terminal or ssh session) raise :class:`KeyboardInterrupt` like
SIGINT does, and records which signal came, so the command line can exit with 130 (SIGINT), 143 (SIGTERM) or 129
(SIGHUP). The package's child processes ignore ``CHILD_IGNORED``: those signals reach a terminal's whole process
group, and the parent stops its children itself. Long solver calls that hold the interpreter
(IPOPT) poll :func:`requested` from an iteration callback and stop. What a command kept (a partial table, a
store) is registered with :func:`keep` and printed by the command line.
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass, field


@dataclass
class _State:
    signal_number: int | None = None
    first_at_s: float = 0.0  # time.monotonic() of the first signal
    kept: list[str] = field(default_factory=list)


STATE = _State()
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}  # 128 + the signal's number
STOP_SIGNALS = tuple(EXIT_CODES)
CHILD_IGNORED = (signal.SIGINT, signal.SIGHUP)  # a terminal's signals to its process group; SIGTERM is sent to one


REPEAT_WINDOW_S = 1.0  # [s] a second signal this soon after the first is the same request (a double Ctrl-C)


def _handler(signum, frame):
    now = time.monotonic()
    if STATE.signal_number is not None and now - STATE.first_at_s < REPEAT_WINDOW_S:
        # the run is already stopping: a second KeyboardInterrupt would land in its clean-up (restoring the handlers
        # after the one-line message) and end in a traceback (campaign 5: 1 in 4 double Ctrl-Cs 5-30 ms apart). A
        # later one is raised again, for a stop the first did not reach
        return
    STATE.signal_number, STATE.first_at_s = signum, now
    raise KeyboardInterrupt(signal.Signals(signum).name)


def install() -> dict:
    """Route SIGINT, SIGTERM and SIGHUP to KeyboardInterrupt, remembering which came (main thread only).

    Returns the previous handlers, for :func:`restore`.
    """
    STATE.signal_number = None
    STATE.kept.clear()
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    for s in previous:
        signal.signal(s, _handler)
    return previous


def restore(previous: dict) -> None:
    """Put back the handlers :func:`install` replaced."""
    for s, h in previous.items():
        signal.signal(s, h)


def requested() -> bool:
    """True once SIGINT or SIGTERM was received (for solver callbacks that must stop)."""
    return STATE.signal_number is not None


def note_signal(signum: int) -> None:
    """Record a signal that a solver caught on our behalf (it stopped and returned)."""
    STATE.signal_number = signum


def keep(message: str) -> None:
    """Register what an interrupted command leaves behind (printed in the exit line)."""
    STATE.kept.append(message)


def exit_code() -> int:
    """130 after SIGINT (or an interrupt of unknown origin), 143 after SIGTERM, 129 after SIGHUP."""
    return EXIT_CODES.get(signal.Signals(STATE.signal_number), 130) if STATE.signal_number else 130


def signal_name() -> str:
    """The name of the signal that came (SIGINT for an interrupt of unknown origin)."""
    return signal.Signals(STATE.signal_number).name if STATE.signal_number else "SIGINT"


def ignore_in_child() -> None:
    """In a child process: leave the terminal's signals (``CHILD_IGNORED``) to the parent, which stops it."""
    for s in CHILD_IGNORED:
        signal.signal(s, signal.SIG_IGN)


def summary() -> str:
    """What was kept, in one line."""
    return "; ".join(STATE.kept) if STATE.kept else "nothing was written"

