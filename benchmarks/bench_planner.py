"""Plan time of the thesis planner (method ap) on the thesis task, cases A and B, both variants.

    python benchmarks/bench_planner.py [--repeat N] [--oracle DIR] [--threads N] [--profile] [--growth]

``--oracle DIR``: the oracle folder (tetreault_asea.F, halo_stubs.f, run.sh's inputs); if gfortran is on the
PATH the Fortran is built there (in a temporary directory) and timed side by side: one run of the program plans
a case through its menus, samples 200 points and writes its outputs (the thesis needed 150 s / 474 s on a 20 MHz
386). Each repeat times one plan and one program run back to back, in alternating order (before 2026-12-24, twentieth
session, all plans were timed first and then all program runs, so a change in the machine's state between the two
blocks moved the ratio). Without gfortran or --oracle only the Python side is timed. ``--profile`` prints where the
time goes. ``--growth`` times the listing on random-walk joint tasks of 3 to 80 via points instead (6 per count, one
plan each): time per segment, and per segment and step-6 pass (a pass is one sweep over every segment).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from trajopt.cli.arguments import existing_folder, int_in
from trajopt.core.errors import TrajoptError
from trajopt.core.robots import irb6
from trajopt.core.robots.arm import MAX_BATCH_THREADS
from trajopt.core.tasks import thesis_task
from trajopt.planner import PlannerOptions, plan_ap

sys.path.insert(0, str(Path(__file__).resolve().parent))
from random_tasks import random_walk_task  # noqa: E402

# run.sh's menu inputs: case A (MOVEA x4, via PARAME option 3) and case B (BLOCK DATA default)
ORACLE_INPUT = {"A": "1\n3\no\n1\n1\n1\n2\n1\n3\n1\n4\n3\nn\nn\n16\n2\n3\n", "B": "2\n3\n"}
FFLAGS = ["-std=legacy", "-O0", "-fno-automatic", "-finit-local-zero"]


CASES = (("listing", "A", "MOVEA"), ("listing", "B", "MOVEL"), ("text", "A", "MOVEA"), ("text", "B", "MOVEL"))


def build_oracle(oracle: Path, tmp: Path) -> dict[str, Path] | None:
    """The compiled Fortran per variant (listing, text: eq. 3.13 via -DVECT_FIX), or None without gfortran."""
    if shutil.which("gfortran") is None or not (oracle / "tetreault_asea.F").exists():
        return None
    exes = {}
    for variant, flags in (("listing", []), ("text", ["-DVECT_FIX"])):
        exe = tmp / f"asea_{variant}"
        objs = []
        for src in ("tetreault_asea.F", "halo_stubs.f"):
            obj = tmp / f"{variant}_{src}.o"
            subprocess.run(["gfortran", *FFLAGS, *flags, "-c", str(oracle / src), "-o", str(obj)], check=True)
            objs.append(str(obj))
        subprocess.run(["gfortran", "-o", str(exe), *objs], check=True)
        exes[variant] = exe
    return exes


def _run_fortran(exe: Path, case: str, run_dir: Path) -> float:
    """Wall time [s] of one run of the program on a case (its menu inputs)."""
    t0 = time.perf_counter()
    subprocess.run([str(exe)], input=ORACLE_INPUT[case], text=True, cwd=run_dir, capture_output=True, check=True)
    return time.perf_counter() - t0


def time_cases(repeat: int, exes: dict[str, Path] | None, tmp: Path, threads: int = 1) -> dict:
    """Per (variant, case): the Python plan times [s], the Fortran run times [s] (empty without it), the last result.

    With the Fortran, each repeat times one plan and one program run back to back, in alternating order, so that
    the two see the same state of a shared machine; the ratio is read per pair. ``threads``: the threads of the
    batched inverse dynamics (``Arm.batch_threads``; the plans are the same to the last bit).
    """
    robot = irb6()
    robot.batch_threads = threads
    out = {}
    for variant, case, cmd in CASES:
        task = thesis_task(cmd)
        opts = PlannerOptions(variant=variant)
        run_dir = tmp / f"{variant}{case}"
        run_dir.mkdir(exist_ok=True)

        exe = exes[variant] if exes else None
        res = plan_ap(robot, task, opts)  # warm-up (imports, caches)
        if exe:
            _run_fortran(exe, case, run_dir)
        py, fo = [], []
        for i in range(repeat):
            if exe and i % 2:
                fo.append(_run_fortran(exe, case, run_dir))
            t0 = time.perf_counter()
            res = plan_ap(robot, task, opts)
            py.append(time.perf_counter() - t0)
            if exe and not i % 2:
                fo.append(_run_fortran(exe, case, run_dir))
        out[(variant, case)] = (py, fo, res)
    return out


GROWTH_COUNTS = (3, 5, 10, 20, 40, 80)  # via points per task
GROWTH_TASKS = 6  # tasks per count
GROWTH_SEED = 2024
def growth() -> None:
    """Print the listing's plan time per segment, and per segment and pass, against the number of via points."""
    robot, rng = irb6(), np.random.default_rng(GROWTH_SEED)
    plan_ap(robot, thesis_task())  # warm-up
    print(f"{'points':>6s} {'planned':>8s} {'per segment [ms]: median (range)':>34s} {'passes':>18s} "
          f"{'per segment and pass [us]: median (range)':>44s}")
    for count in GROWTH_COUNTS:
        per, per_pass, passes = [], [], []
        for _ in range(GROWTH_TASKS):
            task = random_walk_task(robot, rng, count)
            t0 = time.perf_counter()
            try:
                res = plan_ap(robot, task, PlannerOptions(variant="listing"))
            except TrajoptError:
                continue
            t = time.perf_counter() - t0
            n = sum(res.diagnostics.iterations.values())
            per.append(t / (count - 1))
            per_pass.append(t / (count - 1) / n)
            passes.append(n)
        if not per:
            print(f"{count:6d} {0:>5d}/{GROWTH_TASKS}")
            continue
        print(f"{count:6d} {len(per):>5d}/{GROWTH_TASKS} {statistics.median(per) * 1e3:17.2f} "
              f"({min(per) * 1e3:.2f}-{max(per) * 1e3:.2f}) {min(passes):>10d}-{max(passes):<4d} "
              f"{statistics.median(per_pass) * 1e6:22.0f} ({min(per_pass) * 1e6:.0f}-{max(per_pass) * 1e6:.0f})")


def main() -> None:
    """Print the table (and the profile)."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int_in(1), default=7)
    ap.add_argument("--oracle", type=existing_folder, default=None, help="the oracle folder (optional, needs gfortran)")
    ap.add_argument("--threads", type=int_in(1, MAX_BATCH_THREADS), default=1,
                    help="threads of the batched inverse dynamics (default 1, as in the suites' worker processes)")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--growth", action="store_true", help="plan time against the number of via points instead")
    args = ap.parse_args()
    if args.growth:
        growth()
        return
    with tempfile.TemporaryDirectory() as tmp:
        exes = build_oracle(args.oracle, Path(tmp)) if args.oracle else None
        timed = time_cases(args.repeat, exes, Path(tmp), args.threads)
    print(f"batched dynamics on {args.threads} thread(s)")
    print(f"{'variant':8s} {'case':4s} {'motion [s]':>10s} {'iter':>8s} {'python [ms]':>12s} {'build':>7s} "
          f"{'solve':>7s} {'fortran [ms]':>13s} {'ratio':>6s} {'pairs: median, range':>22s}")
    for key, (py, fo, res) in timed.items():
        it = res.diagnostics.iterations
        t = statistics.median(py)
        line = (f"{key[0]:8s} {key[1]:4s} {res.duration_s:10.4f} {it['phase1']:>3d}+{it['phase2']:<4d} {t * 1e3:12.1f} "
                f"{res.build_time_s * 1e3:7.1f} {res.solve_time_s * 1e3:7.1f} ")
        if fo:
            pairs = [a / b for a, b in zip(py, fo, strict=True)]
            line += (f"{statistics.median(fo) * 1e3:13.1f} {t / statistics.median(fo):6.2f} "
                     f"{statistics.median(pairs):10.2f}, {min(pairs):.2f}-{max(pairs):.2f}")
        else:
            line += f"{'-':>13s} {'-':>6s}"
        print(line)
    print("Table 4.2 of the thesis: case A 1.71 s, case B 1.60 s (listing). Fortran time: one whole program run "
          "(plan, 200 samples, dynamics, output files), timed back to back with a plan, in alternating order; "
          "`ratio` is the medians', `pairs` the ratio of each plan to its program run.")
    if args.profile:
        robot, task = irb6(), thesis_task("MOVEL")
        prof = cProfile.Profile()
        prof.runcall(plan_ap, robot, task)
        pstats.Stats(prof).sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main()
