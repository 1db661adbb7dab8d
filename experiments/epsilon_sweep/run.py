"""Run the epsilon sweep: ``python experiments/epsilon_sweep/run.py [config.toml] [--out DIR] [--task T --robot R]``.

``--task FILE`` sweeps that task file instead of the config's task (``--robot`` replaces its robot;
``--planner-acceleration`` gives the planner's initial acceleration bounds, needed by the URDF arms).
"""

import argparse
import dataclasses
import sys
from pathlib import Path

from trajopt.core import interrupts

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":  # the suite engine starts worker processes that re-import this file
    interrupts.install()  # SIGINT and SIGTERM from here on: one line, exit 130 or 143 (not a traceback while importing)
    try:
        from trajopt.bench.plotting import plot_time_vs_deviation, save
        from trajopt.bench.suite.plots import plot_sweep_frontier
        from trajopt.bench.suite.store import load_jobs
        from trajopt.bench.sweep import SweepConfig, run_epsilon_sweep
        from trajopt.core.errors import TrajoptError
    except KeyboardInterrupt:
        print("run.py: interrupted while starting; nothing was written", file=sys.stderr)
        sys.exit(interrupts.exit_code())
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("config", nargs="?", default=HERE / "config.toml")
    parser.add_argument("--out", default=HERE / "results")
    parser.add_argument("--scheduler", default=None, help="a running Dask scheduler (default: local workers)")
    parser.add_argument("--task", default=None, help="a task file (TOML) to sweep instead of the config's")
    parser.add_argument("--robot", default=None, help="robot name (irb6, ur5, panda) replacing the task's")
    parser.add_argument("--planner-acceleration", type=float, default=None, metavar="RAD_S2",
                        help="initial acceleration bounds of the planner [rad/s^2] (required for a URDF arm)")
    args = parser.parse_args()
    out = Path(args.out)
    try:
        config = SweepConfig.from_toml(args.config)
        changes = {k: v for k, v in (("task", args.task), ("robot", args.robot),
                                     ("initial_acceleration_rad_s2", args.planner_acceleration)) if v is not None}
        if args.task is not None:
            changes["suite"] = None
        config = dataclasses.replace(config, **changes)
        df = run_epsilon_sweep(config, out / "sweep.csv", scheduler=args.scheduler)
    except KeyboardInterrupt as exc:
        print(f"run.py: {exc}; run again to resume", file=sys.stderr)
        sys.exit(interrupts.exit_code())
    except TrajoptError as exc:  # a bad config, task or option: one line, exit 2
        print(f"run.py: {exc}", file=sys.stderr)
        sys.exit(2)
    if df["task"].nunique() == 1:
        ap = df[df.kind == "ap"]
        frontier = df[(df.kind == "casadi_frontier") & (df.status == "ok")]
        save(plot_time_vs_deviation(ap, frontier), out / "time_vs_deviation.png")
    else:
        jobs = load_jobs(out / "sweep_store")  # this sweep's jobs only: the store keeps those of earlier configs too
        save(plot_sweep_frontier(jobs[jobs["job_key"].isin(df["job_key"])]), out / "time_vs_deviation.png")
    print(f"{len(df)} rows in {out / 'sweep.csv'}; plot in {out / 'time_vs_deviation.png'}")
