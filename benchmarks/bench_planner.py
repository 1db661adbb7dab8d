"""Plan time of the thesis planner (method ap) on the thesis task, cases A and B, both variants.

    python benchmarks/bench_planner.py [--repeat N] [--oracle DIR] [--profile]

``--oracle DIR``: the oracle folder (tetreault_asea.F, halo_stubs.f, run.sh's inputs); if gfortran is on the
PATH the Fortran is built there (in a temporary directory) and timed side by side: one run of the program plans
a case through its menus, samples 200 points and writes its outputs (the thesis needed 150 s / 474 s on a 20 MHz
386). Without gfortran or --oracle only the Python side is timed. ``--profile`` prints where the time goes.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task
from trajopt.planner import PlannerOptions, plan_ap

# run.sh's menu inputs: case A (MOVEA x4, via PARAME option 3) and case B (BLOCK DATA default)
ORACLE_INPUT = {"A": "1\n3\no\n1\n1\n1\n2\n1\n3\n1\n4\n3\nn\nn\n16\n2\n3\n", "B": "2\n3\n"}
FFLAGS = ["-std=legacy", "-O0", "-fno-automatic", "-finit-local-zero"]


def time_python(repeat: int) -> dict:
    """Median plan time [s] per (variant, case), with the build/solve split of the last run."""
    robot = irb6()
    out = {}
    for variant in ("listing", "text"):
        for case, cmd in (("A", "MOVEA"), ("B", "MOVEL")):
            task = thesis_task(cmd)
            plan_ap(robot, task, PlannerOptions(variant=variant))  # warm-up (imports, caches)
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                res = plan_ap(robot, task, PlannerOptions(variant=variant))
                times.append(time.perf_counter() - t0)
            times.sort()
            out[(variant, case)] = (times[len(times) // 2], res)
    return out


def time_oracle(oracle: Path, repeat: int) -> dict | None:
    """Median wall time [s] of one run of the compiled Fortran per (variant, case), or None without gfortran."""
    if shutil.which("gfortran") is None or not (oracle / "tetreault_asea.F").exists():
        return None
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for variant, flags in (("listing", []), ("text", ["-DVECT_FIX"])):
            exe = tmp / f"asea_{variant}"
            objs = []
            for src in ("tetreault_asea.F", "halo_stubs.f"):
                obj = tmp / f"{variant}_{src}.o"
                subprocess.run(["gfortran", *FFLAGS, *flags, "-c", str(oracle / src), "-o", str(obj)], check=True)
                objs.append(str(obj))
            subprocess.run(["gfortran", "-o", str(exe), *objs], check=True)
            for case, inp in ORACLE_INPUT.items():
                run_dir = tmp / f"{variant}{case}"
                run_dir.mkdir()
                times = []
                for _ in range(repeat):
                    t0 = time.perf_counter()
                    subprocess.run([str(exe)], input=inp, text=True, cwd=run_dir, capture_output=True, check=True)
                    times.append(time.perf_counter() - t0)
                times.sort()
                out[(variant, case)] = times[len(times) // 2]
    return out


def main() -> None:
    """Print the table (and the profile)."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--oracle", type=Path, default=None, help="the oracle folder (optional, needs gfortran)")
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    py = time_python(args.repeat)
    fo = time_oracle(args.oracle, args.repeat) if args.oracle else None
    print(f"{'variant':8s} {'case':4s} {'motion [s]':>10s} {'iter':>8s} {'python [ms]':>12s} {'build':>7s} "
          f"{'solve':>7s} {'fortran [ms]':>13s} {'ratio':>6s}")
    for key, (t, res) in py.items():
        it = res.diagnostics.iterations
        f = fo.get(key) if fo else None
        print(f"{key[0]:8s} {key[1]:4s} {res.duration_s:10.4f} {it['phase1']:>3d}+{it['phase2']:<4d} {t * 1e3:12.1f} "
              f"{res.build_time_s * 1e3:7.1f} {res.solve_time_s * 1e3:7.1f} "
              + (f"{f * 1e3:13.1f} {t / f:6.2f}" if f else f"{'-':>13s} {'-':>6s}"))
    print("Table 4.2 of the thesis: case A 1.71 s, case B 1.60 s (listing). Fortran time: one whole program run "
          "(plan, 200 samples, dynamics, output files).")
    if args.profile:
        robot, task = irb6(), thesis_task("MOVEL")
        prof = cProfile.Profile()
        prof.runcall(plan_ap, robot, task)
        pstats.Stats(prof).sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main()
