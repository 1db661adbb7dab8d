"""``trajopt plan TASK.toml --method NAME [--option KEY=VALUE ...] --out DIR``: plan one task from a file.

Writes ``DIR/trajectory.csv`` (the shared CSV format of :meth:`~trajopt.core.trajectory.Trajectory.to_csv`) and
``DIR/summary.json`` (method, options, constraint set, duration_s, via_times_s, the method's diagnostics,
peak_torque_ratio and peak_speed_ratio (the largest over motors / joints; per motor and joint in
``*_per_motor``, ``*_per_joint``), and the validator's verdict).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

OWNED_OUTPUTS = ("trajectory.csv", "summary.json")
VALIDATOR_FAILED = 3  # exit code when the planned trajectory fails the validator
METHOD_FAILED = 1  # exit code when the method did not converge or its solver failed (its status is printed)
SHOWN_VIA_TIMES = 8  # via times printed on the summary line


# shortcuts for common options: flag -> option name (given only when the user sets them)
SHORTCUTS = {"variant": "variant", "epsilon": "epsilon", "tolerance": "tolerance",
             "constraint_set": "constraint_set", "keep_position_limits": "keep_position_limits"}


def _option_values(args, spec) -> dict[str, Any]:
    """The method options of the command line: ``-o KEY=VALUE`` and the shortcut flags, each given once.

    An option given twice (``-o epsilon=0.1 -o epsilon=0.2``, or ``--epsilon 0.2 -o epsilon=0.3``) is refused
    rather than one value silently winning. A shortcut flag for a method without its option is refused naming the
    flag as written and the methods that have it (the option list alone named ``max_deviation_m`` for
    ``--max-deviation-cm``); an unknown ``-o`` key is left to the method's own message.
    """
    from ..bench.registry import methods_with_option
    from ..core.errors import InvalidInputError

    values: dict[str, Any] = {}
    given_as: dict[str, str] = {}
    fields = {f.name for f in spec.option_fields()}

    def put(name: str, value: Any, spelled: str, flag: str | None = None) -> None:
        if flag is not None and name not in fields:
            raise InvalidInputError(f"{flag} is an option of {', '.join(methods_with_option(name))}; method "
                                    f"{spec.name!r} has none (its options: trajopt methods)")
        if name in values:
            raise InvalidInputError(f"option {name!r} is given twice ({given_as[name]} and {spelled}); give it once")
        values[name], given_as[name] = value, spelled

    for item in args.option or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InvalidInputError(f"--option expects KEY=VALUE, got {item!r}")
        put(key.strip(), value.strip(), f"-o {item}")
    for flag, name in SHORTCUTS.items():
        v = getattr(args, flag, None)
        if v is not None and v is not False:
            spelled = f"--{flag.replace('_', '-')}"
            put(name, v, spelled + ("" if v is True else f" {v}"), spelled)
    if args.keep_speed_limits:
        put("constraint_set", "torque+speed", "--keep-speed-limits", "--keep-speed-limits")
    d = getattr(args, "max_deviation_cm", None)
    if d is not None:
        from ..core.validation import MAX_DEVIATION_BOUND_M

        if not (math.isfinite(d) and 0.0 < d <= 100.0 * MAX_DEVIATION_BOUND_M):
            raise InvalidInputError(f"--max-deviation-cm must be a distance in (0, {100.0 * MAX_DEVIATION_BOUND_M:g}] "
                                    f"cm, got {d:g}")
        put("max_deviation_m", d / 100.0, f"--max-deviation-cm {d:g}", "--max-deviation-cm")
    return values


def _jsonable(x: Any) -> Any:
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _jsonable(getattr(x, f.name)) for f in dataclasses.fields(x) if not f.name.startswith("_")}
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist() if x.size <= 10_000 else f"array of shape {x.shape}"
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, str | int | float | bool) or x is None:
        return x
    if hasattr(x, "value") and isinstance(x.value, str):
        return x.value
    return repr(x) if len(repr(x)) < 200 else type(x).__name__


def _cmd_plan(args) -> int:
    from ..bench.registry import get_method
    from ..core.errors import InvalidInputError
    from ..core.files import atomic_write_text, check_out_dir, claim_out_dir
    from ..core.result import Status
    from ..core.tasks import load_task
    from ..core.validation import validate
    from . import check_task_on_robot, one_line

    spec = get_method(args.method)
    options = spec.make_options(_option_values(args, spec))
    out = Path(args.out)
    check_out_dir(args.out)
    task = load_task(args.task)
    try:
        robot = task.build_robot()
    except InvalidInputError as exc:  # a joint kind the file's points cannot give (q_deg on a prismatic joint)
        raise InvalidInputError(f"{args.task}: {exc}") from None
    check_task_on_robot(task, robot, args.task)
    print(f"{task.name}: planning with {spec.name} ({options.constraint_set.value}) ...", flush=True)
    result = spec.run(robot, task, options)
    with claim_out_dir(out, OWNED_OUTPUTS) as out:  # held to the last write: a second run into it is refused
        summary: dict[str, Any] = {"task": str(args.task), "method": result.method, "options": _jsonable(options),
                                   "constraint_set": result.constraint_set.value, "status": result.status.value,
                                   "message": result.message}
        if not result.ok and result.status is not Status.VALIDATION_FAILED:  # that one keeps its trajectory: exit 3
            atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
            if result.status is Status.INFEASIBLE:  # the limits admit no motion: a problem of the input
                raise InvalidInputError(f"{task.name}: {result.method}: {result.message}")
            print(f"{task.name}: {result.method} {result.status.value}: {one_line(result.message)}")
            return METHOD_FAILED
        assert result.trajectory is not None and result.via_points_q is not None
        report = validate(result.trajectory, robot, result.via_points_q,
                          constraint_set=result.constraint_set.comparison_set, require_via=result.visits_via_points,
                          obstacles=task.obstacles)
        result.trajectory.to_csv(out / "trajectory.csv")
        summary |= {
            "duration_s": result.duration_s,
            "via_times_s": [float(x) for x in result.trajectory.via_times_s],
            "segment_durations_s": [float(x) for x in np.diff(result.trajectory.via_times_s)],
            "diagnostics": _jsonable(result.diagnostics),
            "peak_torque_ratio": float(report.peak_torque_ratio.max()),
            "peak_speed_ratio": float(report.peak_speed_ratio.max()),
            "peak_torque_ratio_per_motor": report.peak_torque_ratio.tolist(),
            "peak_speed_ratio_per_joint": report.peak_speed_ratio.tolist(),
            "max_deviation_cm": report.max_deviation_cm,
            "deviation_cm": report.deviation_cm.tolist(),
            "obstacle_clearance_m": report.obstacle_clearance_m.tolist(),
            "validation": {"passed": report.passed, "failures": report.failures,
                           "checked_in": result.constraint_set.comparison_set.value},
            "build_time_s": result.build_time_s,
            "solve_time_s": result.solve_time_s,
        }
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
        vt = result.trajectory.via_times_s[1:]
        shown = ", ".join(f"{t:.4f}" for t in vt[:SHOWN_VIA_TIMES]) + (f", ... ({len(vt)} in all)"
                                                                         if len(vt) > SHOWN_VIA_TIMES else "")
        print(f"{task.name}: {result.method} {result.duration_s:.4f} s ({result.constraint_set.value}), via times "
              f"{shown} s; validator: {one_line(report.verdict)}; wrote {out / 'trajectory.csv'} and "
              f"{out / 'summary.json'}")
        return 0 if report.passed else VALIDATOR_FAILED


def register(subparsers) -> None:
    """Add the ``plan`` subcommand to the ``trajopt`` argument parser."""
    from ..bench.registry import METHODS

    p = subparsers.add_parser("plan", help="plan one task file (default: the thesis planner, method ap)")
    p.add_argument("task", help="task file (TOML: robot, [[points]] with position_m/rpy_deg or q_deg, command)")
    p.add_argument("--method", default="ap",
                   help=f"planning method, one of {', '.join(METHODS)} (ap: the thesis planner; see trajopt methods)")
    p.add_argument("--out", required=True, help="output directory (trajectory.csv, summary.json)")
    p.add_argument("-o", "--option", action="append", metavar="KEY=VALUE",
                   help="a method option (repeatable; trajopt methods lists them with their defaults)")
    p.add_argument("--variant", choices=("listing", "text"),
                   help="ap: step-1 velocity directions, listing (appendix E, Table 4.2) or text (eq. 3.13)")
    p.add_argument("--epsilon", type=float, help="ap: shape factor of eq. 3.17 (default 0.10)")
    p.add_argument("--tolerance", type=float, help="ap: step-6 convergence tolerance (default 0.05)")
    p.add_argument("--constraint-set", dest="constraint_set", choices=("torque", "torque+speed"),
                   help="the limits the method enforces (default: the method's)")
    p.add_argument("--keep-speed-limits", action="store_true",
                   help="same as --constraint-set torque+speed")
    p.add_argument("--keep-position-limits", action="store_true",
                   help="ap: stop at via points whose speed makes a joint overshoot its position limits")
    p.add_argument("--max-deviation-cm", dest="max_deviation_cm", type=float, metavar="D",
                   help="ap_plus, casadi: bound on the hand's distance from the straight lines between the via "
                        "points [cm] (option max_deviation_m = D / 100)")
    p.set_defaults(func=_cmd_plan)
