"""Run the epsilon sweep: ``python experiments/epsilon_sweep/run.py [config.toml] [--out DIR]``."""

import argparse
from pathlib import Path

from trajopt.bench.plotting import plot_time_vs_deviation, save
from trajopt.bench.sweep import SweepConfig, run_epsilon_sweep

HERE = Path(__file__).resolve().parent

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("config", nargs="?", default=HERE / "config.toml")
parser.add_argument("--out", default=HERE / "results")
args = parser.parse_args()
out = Path(args.out)
df = run_epsilon_sweep(SweepConfig.from_toml(args.config), out / "sweep.csv")
ap = df[df.kind == "ap"]
frontier = df[(df.kind == "casadi_frontier") & (df.status == "ok")]
save(plot_time_vs_deviation(ap, frontier), out / "time_vs_deviation.png")
print(f"{len(df)} rows in {out / 'sweep.csv'}; plot in {out / 'time_vs_deviation.png'}")
