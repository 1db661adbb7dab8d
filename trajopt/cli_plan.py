"""``trajopt plan TASK.toml --method ap --variant listing|text --out DIR``: plan one task from a file.

Writes ``DIR/trajectory.csv`` (the shared CSV format of :meth:`~trajopt.trajectory.Trajectory.to_csv`) and
``DIR/summary.json`` (duration_s, via_times_s, limiting_joints, iterations, peak_torque_ratio and
peak_speed_ratio (the largest over motors / joints; per motor and joint in ``*_per_motor``, ``*_per_joint``),
and the validator's verdict).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def _cmd_plan(args) -> int:
    from .methods import MethodSettings, plan
    from .robots import make_robot
    from .tasks import load_task
    from .validation import validate

    task = load_task(args.task)
    robot = make_robot(task.robot)
    settings = MethodSettings(variant=args.variant, epsilon=args.epsilon, tolerance=args.tolerance,
                              keep_speed_limits=args.keep_speed_limits,
                              keep_position_limits=args.keep_position_limits)
    result = plan(args.method, robot, task, settings)
    report = validate(result.trajectory, robot, task.joint_points(robot), constraint_set=result.constraint_set,
                      require_via=result.visits_via_points)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result.trajectory.to_csv(out / "trajectory.csv")
    d = result.diagnostics
    summary = {
        "task": str(args.task),
        "method": result.method,
        "variant": args.variant,
        "constraint_set": str(result.constraint_set),
        "duration_s": result.duration_s,
        "via_times_s": [float(x) for x in result.trajectory.via_times_s],
        "segment_durations_s": [float(x) for x in
                                (d.get("segment_durations_s") or np.diff(result.trajectory.via_times_s))],
        "limiting_joints": d.get("limiting_joints"),
        "iterations": d.get("iterations"),
        "rectified_segments": d.get("rectified_segments"),
        "scaling_factors": d.get("scaling_factors"),
        "peak_torque_ratio": float(report.peak_torque_ratio.max()),
        "peak_speed_ratio": float(report.peak_speed_ratio.max()),
        "peak_torque_ratio_per_motor": report.peak_torque_ratio.tolist(),
        "peak_speed_ratio_per_joint": report.peak_speed_ratio.tolist(),
        "max_deviation_cm": report.max_deviation_cm,
        "deviation_cm": report.deviation_cm.tolist(),
        "validation": {"passed": report.passed, "failures": report.failures},
        "build_time_s": result.build_time_s,
        "solve_time_s": result.solve_time_s,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"{task.name}: {result.method} ({args.variant}) {result.duration_s:.4f} s, via times "
          + ", ".join(f"{t:.4f}" for t in result.trajectory.via_times_s[1:])
          + f" s, limiting joints {d.get('limiting_joints')}, iterations {d.get('iterations')}; validator: "
          + report.verdict + f"; wrote {out / 'trajectory.csv'} and {out / 'summary.json'}")
    return 0


def register(subparsers) -> None:
    """Add the ``plan`` subcommand to the ``trajopt`` argument parser."""
    from .methods import METHODS

    p = subparsers.add_parser("plan", help="plan one task file (default: the thesis planner, method ap)")
    p.add_argument("task", help="task file (TOML: robot, [[points]] with position_m/rpy_deg or q_deg, command)")
    p.add_argument("--method", default="ap",
                   help=f"planning method, one of {', '.join(METHODS)} (ap: the thesis planner)")
    p.add_argument("--variant", default="listing", choices=("listing", "text"),
                   help="step-1 velocity directions: listing (appendix E, Table 4.2) or text (eq. 3.13)")
    p.add_argument("--out", required=True, help="output directory (trajectory.csv, summary.json)")
    p.add_argument("--epsilon", type=float, default=0.10, help="shape factor of eq. 3.17 (default 0.10)")
    p.add_argument("--tolerance", type=float, default=0.05, help="step-6 convergence tolerance (default 0.05)")
    p.add_argument("--keep-speed-limits", action="store_true",
                   help="keep the joint speed limits of Table A.4 (constraint set torque+speed)")
    p.add_argument("--keep-position-limits", action="store_true",
                   help="stop at via points whose speed makes a joint overshoot its position limits")
    p.set_defaults(func=_cmd_plan)
