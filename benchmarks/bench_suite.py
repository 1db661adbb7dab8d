"""Suite throughput: jobs per second at 1 and 2 local Dask workers on CPU-bound jobs.

    python benchmarks/bench_suite.py [--tasks 8]

The suite is the smoke suite's generator with two CPU-bound methods (CasADi free path at 10 nodes per phase in
one solve, no refinement, as in the robot suites; TOPP-RA on a spline); each worker count runs it from scratch
(``force``) into a temporary folder. The wall
time includes starting the cluster and each worker's executor (a few seconds), so the ratio approaches the
worker count as the suite grows.
"""

import argparse
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from trajopt.bench.suite import MethodEntry, SuiteConfig, load_jobs, run_suite
from trajopt.cli.arguments import int_in

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":  # Dask's worker processes re-import this file
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tasks", type=int_in(1), default=24)
    args = parser.parse_args()
    smoke = SuiteConfig.from_toml(ROOT / "experiments" / "suites" / "smoke.toml")
    methods = (MethodEntry("casadi_free", "casadi", {"n_nodes_per_phase": 10, "refine": False}, optimum=True),
               MethodEntry("toppra_spline", "toppra", {"n_grid": 200}))
    cfg = replace(smoke, name="bench", methods=methods,
                  generators=(replace(smoke.generators[0], n_tasks=args.tasks),))
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            t0 = time.perf_counter()
            run = run_suite(cfg, Path(tmp) / f"w{workers}", workers=workers, force=True, progress=lambda *a, **k: None,
                            progress_bar=False)
            wall = time.perf_counter() - t0
            rates[workers] = run.n_run / wall
            busy = float(load_jobs(Path(tmp) / f"w{workers}")["wall_time_s"].sum())
            # concurrency: job time summed over the run's wall time (2 when both workers are always busy); a
            # mean job time that grows with the workers means the cores are shared with other processes
            print(f"{workers} worker(s): {run.n_run} jobs in {wall:.1f} s: {rates[workers]:.3f} jobs/s "
                  f"({run.n_failed} not ok); mean job {busy / run.n_run:.2f} s, concurrency {busy / wall:.2f}")
    print(f"speed-up at 2 workers: {rates[2] / rates[1]:.2f} x (load average now: {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores)")
