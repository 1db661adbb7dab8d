"""Run the epsilon sweep: ``python experiments/epsilon_sweep/run.py [config.toml] [--out DIR]``."""

import argparse
import sys
from pathlib import Path

from trajopt.bench.plotting import plot_time_vs_deviation, save
from trajopt.bench.suite.plots import plot_sweep_frontier
from trajopt.bench.suite.store import load_jobs
from trajopt.bench.sweep import SweepConfig, run_epsilon_sweep

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":  # the suite engine starts worker processes that re-import this file
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("config", nargs="?", default=HERE / "config.toml")
    parser.add_argument("--out", default=HERE / "results")
    parser.add_argument("--scheduler", default=None, help="a running Dask scheduler (default: local workers)")
    args = parser.parse_args()
    out = Path(args.out)
    try:
        df = run_epsilon_sweep(SweepConfig.from_toml(args.config), out / "sweep.csv", scheduler=args.scheduler)
    except KeyboardInterrupt as exc:
        print(f"run.py: {exc}; run again to resume", file=sys.stderr)
        sys.exit(130)
    if df["task"].nunique() == 1:
        ap = df[df.kind == "ap"]
        frontier = df[(df.kind == "casadi_frontier") & (df.status == "ok")]
        save(plot_time_vs_deviation(ap, frontier), out / "time_vs_deviation.png")
    else:
        save(plot_sweep_frontier(load_jobs(out / "sweep_store")), out / "time_vs_deviation.png")
    print(f"{len(df)} rows in {out / 'sweep.csv'}; plot in {out / 'time_vs_deviation.png'}")
