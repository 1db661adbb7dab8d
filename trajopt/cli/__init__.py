"""Command line: ``trajopt info``, ``trajopt plan TASK.toml``, ``trajopt reproduce --out DIR``."""

from __future__ import annotations

import argparse
import contextlib
import errno
import math
import os
import signal
import sys
from typing import NoReturn

from ..core.errors import TrajoptError


def _cmd_info(args) -> int:
    from ..core.robots import irb6
    from ..core.tasks import thesis_task

    robot = irb6()
    print(robot.summary())
    print("\nInverse kinematics of the thesis task (Table 4.1, x1 = 0.715 m as in the BLOCK DATA):")
    task = thesis_task()
    for p, q in zip(task.points, task.joint_points(robot), strict=True):
        print(f"  {p.name}: position {p.position_m} m, rpy {p.rpy_deg} deg -> q = "
              + ", ".join(f"{math.degrees(x):8.3f}" for x in q) + " deg")
    return 0


def _cmd_methods(args) -> int:
    from ..bench.registry import describe

    print(describe())
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse's parser, whose refusals are one line (exit 2) like the package's own.

    argparse printed its usage first, so ``--workers abc`` gave four lines.
    """

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"trajopt: error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``trajopt`` command."""
    parser = _Parser(prog="trajopt", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print the IRB-6 model summary and the IK of the thesis task")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("methods", help="list the planning methods: constraint sets, options and defaults")
    p.set_defaults(func=_cmd_methods)
    try:
        from . import plan as cli_plan

        cli_plan.register(sub)
    except ImportError:  # pragma: no cover - the planner is part of the package
        pass
    try:
        from . import reproduce as cli_reproduce

        cli_reproduce.register(sub)
    except ImportError:  # pragma: no cover
        pass
    from . import suite as cli_suite

    cli_suite.register(sub)
    return parser


# a closed pipe (`trajopt plan ... | head -1`), a full device (/dev/full, a full disk), a vanished terminal
OUTPUT_ERRNOS = (errno.EPIPE, errno.ENOSPC, errno.EIO)
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE  # 141, as a process ended by SIGPIPE


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's last flush does not fail again at exit."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``trajopt`` command.

    Exit codes: 0 success, 1 a result other than expected (a method's failure status, a table row's verdict),
    2 invalid input (one line on stderr), 3 a planned trajectory that fails the validator, 130 / 143 / 129 after
    SIGINT / SIGTERM / SIGHUP (one line saying what was kept).
    """
    from ..core import interrupts

    previous = interrupts.install()  # first: building the parser imports the subcommands' modules (about 1 s)
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except TrajoptError as exc:
        print(f"trajopt: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:  # a path the system refuses, wherever a command first touched it
            from ..core.files import shown_path

            print(f"trajopt: error: {shown_path(exc.filename or '')}: {exc.strerror}; choose a shorter path",
                  file=sys.stderr)
            return 2
        if exc.errno not in OUTPUT_ERRNOS:
            raise
        # the reader of stdout left, or a device is full: what was written to files stays (each whole or absent,
        # trajopt.core.files); no traceback. A closed pipe ends quietly with the shell's code for SIGPIPE
        _silence_stdout()
        if exc.errno == errno.EPIPE:
            return EXIT_BROKEN_PIPE
        where = f" writing {exc.filename}" if exc.filename else " writing the standard output"
        print(f"trajopt: error:{where}: {exc.strerror}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        with contextlib.suppress(OSError):  # after SIGHUP the terminal may be gone
            print(flush=True)  # ends a progress line left open on stdout ("[ 3/34] ap_plus_b ..."); stderr: one line
            print(f"trajopt: interrupted ({interrupts.signal_name()}); {interrupts.summary()}", file=sys.stderr)
        return interrupts.exit_code()
    finally:
        interrupts.restore(previous)


def entry() -> None:
    """The ``trajopt`` command (console script and ``python -m trajopt.cli``): :func:`main`, then exit with its code.

    After SIGINT / SIGTERM, once :func:`main` has printed what it kept (every output is whole or absent by then), the
    process ends at once (``os._exit``) instead of through the interpreter's teardown, which frees CasADi's and
    Pinocchio's objects one by one: measured 2026-12-18 after an interrupted ``plan --method casadi``, 0.27 s idle
    and 1.0-1.8 s with the 2 cores loaded by 6 other processes. An interrupted run has nothing left to release.
    """
    from ..core import interrupts

    code = main()
    if code in interrupts.EXIT_CODES.values():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


MAX_MESSAGE_CHARS = 400  # an error line longer than this is cut (a 200-point task's full list helps no one)


def check_task_on_robot(task, robot, path) -> None:
    """The task's points and obstacles on ``robot`` (IK, joint kinds, limits), checked before any work.

    An error names the task file ``path``, as :func:`~trajopt.core.tasks.load_task`'s own do.
    """
    from ..core.errors import InvalidInputError, JointLimitError, UnreachablePoseError

    try:
        task.joint_points(robot)
        task.check_obstacles(robot)
    except (InvalidInputError, JointLimitError, UnreachablePoseError) as exc:
        raise type(exc)(f"{path}: {exc}") from None


def one_line(message: str) -> str:
    """The message on one line, cut to MAX_MESSAGE_CHARS."""
    text = " ".join(message.split())
    if len(text) <= MAX_MESSAGE_CHARS:
        return text
    cut = text[: MAX_MESSAGE_CHARS - 4]
    return (cut.rsplit(" ", 1)[0] if " " in cut else cut).rstrip(",;:") + " ..."  # at a word's end, not inside it


if __name__ == "__main__":  # pragma: no cover
    entry()
