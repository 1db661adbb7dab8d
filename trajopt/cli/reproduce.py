"""``trajopt reproduce --out DIR``: the thesis benchmark on the built-in IRB-6 task (the main job)."""

from __future__ import annotations

import sys


def _cmd_reproduce(args) -> int:
    from ..bench.reproduce import MAX_WORKERS, mismatches, run_reproduce
    from ..core.errors import InvalidInputError
    from ..core.files import check_out_dir
    from ..core.robots import make_robot
    from ..core.tasks import load_task
    from . import check_task_on_robot

    check_out_dir(args.out)
    rows = None
    if args.rows is not None:
        rows = [r.strip() for r in args.rows.split(",") if r.strip()]
        if not rows:
            raise InvalidInputError(f"--rows {args.rows!r} names no row; give row names separated by commas (see "
                                    "`trajopt reproduce --help`), or leave --rows out for every row")
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise InvalidInputError(f"--workers must be a number of processes in [1, {MAX_WORKERS}], got {args.workers}")
    task = load_task(args.task) if args.task else None
    robot = None
    if args.robot:
        if task is None:
            raise InvalidInputError("--robot needs --task TASK.toml (the thesis task is the IRB-6's)")
        robot = make_robot(args.robot)
    elif task is not None:
        robot = task.build_robot()
    if task is not None:
        check_task_on_robot(task, robot, args.task)
    df = run_reproduce(args.out, rows=rows, quick=args.quick, figures=not args.no_figures, robot=robot, task=task,
                       planner_acceleration_rad_s2=args.planner_acceleration, workers=args.workers)
    print()
    print(df[["row", "compared_in", "duration_s", "duration_feasible_s", "ratio_to_optimum", "max_deviation_cm",
              "peak_torque_ratio", "expected_verdict", "verdict"]].to_string(index=False))
    bad = mismatches(df)
    if bad:
        print(f"trajopt: {len(bad)} row(s) with a verdict other than expected:", file=sys.stderr)
        for line in bad:
            print(f"  {line[:300]}", file=sys.stderr)
        return 1
    return 0


def register(subparsers) -> None:
    """Add the ``reproduce`` subcommand."""
    p = subparsers.add_parser("reproduce", help="run every method on the thesis task; write table, trajectories, "
                                                "figures")
    p.add_argument("--out", required=True, help="output directory (what an earlier run wrote there is replaced)")
    p.add_argument("--rows", default=None, help="comma-separated row keys (default: all)")
    p.add_argument("--quick", action="store_true", help="short configuration (coarser CasADi nodes), for tests")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--task", default="", help="a task file instead of the thesis task (its cases A and B: every "
                                               "segment MOVEA / MOVEL); its robot unless --robot")
    p.add_argument("--robot", default="", help="robot name (irb6, ur5, panda) for --task")
    p.add_argument("--planner-acceleration", type=float, default=None, metavar="RAD_S2",
                   help="initial acceleration bounds of the thesis planner's rows [rad/s^2] (default: the robot's "
                        "acceleration limits; required for a robot without them, such as a URDF arm)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="rows computed side by side in N processes, one thread each (default: one per core; 1: in "
                        "this process, in table order)")
    p.set_defaults(func=_cmd_reproduce)
