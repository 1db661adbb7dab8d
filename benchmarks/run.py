"""One command measuring every method side by side in one run; writes ``benchmarks/results.md`` and a plot.

1. The thesis task (torque set): each registered method (AP, ILA, TOPP-RA, convex TOPP, CasADi refined to an
   N-to-2N gap below 0.2 %, with local torque margins as in ``trajopt reproduce`` and with the method's default
   uniform margin), plus the ``toppra`` library on the same rows: duration, median compute time per
   solve, per via point and per grid point, the peak torque ratio on 0.2 ms sampling.
2. TOPP-RA on the 400-interval grid: closed form including the batched constraint coefficients, against the
   ``toppra`` library's solve alone with the same coefficients precomputed (same run, same grid).
3. Cost growth with the number of via points (3, 5, 10, 20; seeded random-walk joint tasks, the ones
   ``bench_planner.py --growth`` times): AP, TOPP-RA, CasADi (one solve at ``GROWTH_CASADI_NODES`` nodes per
   phase), the median compute over the tasks each method planned, as a table and a log-log plot.

Run: ``python benchmarks/run.py [--repeat 5] [--casadi-repeat 1] [--growth-tasks 3]`` (a few minutes).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from baselines.methods import CasadiOptions, ToppOptions
from baselines.path import JointPath
from baselines.topp import retime_path, spline_toppra
from baselines.toppra_baseline import TOPPRA_PARAMETER_SCALE, ToppraPath, toppra_constraints
from trajopt.bench.registry import solve
from trajopt.bench.rows import TABLE_CASADI_LOCAL, TABLE_CASADI_RETIMED
from trajopt.cli.arguments import int_in, output_file
from trajopt.core.errors import TrajoptError
from trajopt.core.result import ConstraintSet
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task
from trajopt.core.validation import validate

sys.path.insert(0, str(Path(__file__).resolve().parent))
from random_tasks import random_walk_task  # noqa: E402

HERE = Path(__file__).resolve().parent
DENSE_STEP_S = 2e-4  # [s] validation sampling of the side-by-side table
TOPP_GRID = 400
GROWTH_COUNTS = (3, 5, 10, 20)
GROWTH_CASADI_NODES = 10
GROWTH_SEED = 13
# the CasADi rows as trajopt reproduce runs them: the solution's path re-timed (T*, torque+speed), and local
# margins with a deviation bound (re-timed too)
RETIMED, LOCAL = TABLE_CASADI_RETIMED, TABLE_CASADI_LOCAL


def median_time(fn, repeat: int):
    """(last result, median wall time [s]) of ``repeat`` calls, after one untimed call when ``repeat`` > 1.

    The warm-up call takes a configuration's one-off costs (first imports, caches, allocations): without it, the
    TOPP-RA rows, the first thing a run measures, read 14.5 ms (path given, median of 5) against 9.3-10.3 ms in three
    repeats of the same measurement later in the same process (2026-12-25). A CasADi row (``repeat`` 1) is timed as
    the table runs it, cold.
    """
    times, out = [], None
    if repeat > 1:
        out = fn()
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def side_by_side(robot, repeat: int, casadi_repeat: int) -> list[dict]:
    """Each method on the thesis task: duration, compute times, dense torque ratio."""
    task = thesis_task()
    points = task.joint_points(robot)
    runs = [("ap", "ap", None, repeat), ("ila", "ila", None, repeat),
            ("toppra", "toppra", ToppOptions(), repeat), ("convex_topp", "convex_topp", ToppOptions(), repeat),
            ("casadi", "casadi", CasadiOptions(**RETIMED), casadi_repeat),
            ("casadi, uniform 0.5 % margin, not re-timed (the method's default)", "casadi", CasadiOptions(),
             casadi_repeat),
            ("casadi, local margins, not re-timed", "casadi", CasadiOptions(**LOCAL), casadi_repeat),
            ("casadi, torque+speed", "casadi", CasadiOptions(constraint_set=ConstraintSet.TORQUE_SPEED, **RETIMED),
             casadi_repeat),
            ("casadi, deviation <= 3 cm", "casadi",
             CasadiOptions(max_deviation_m=0.03, local_deviation_margins=True, retime=True, **LOCAL),
             casadi_repeat)]
    rows = []
    for label, name, options, r in runs:
        res, t = median_time(lambda name=name, options=options: solve(name, robot, task, options), r)
        rows.append(_row(label, res, t, points, robot, r))
    res, t = median_time(lambda: spline_toppra(robot, points, constraint_set="torque", solver="toppra_library"),
                         repeat)
    rows.append(_row("toppra (library)", res, t, points, robot, repeat))
    return rows


def _row(label, res, t, points, robot, repeat) -> dict:
    row = {"method": label, "set": res.constraint_set.value, "status": res.status.value, "T_s": res.duration_s,
           "compute_s": t, "repeat": repeat, "per_via_point_ms": 1e3 * t / len(points)}
    d = res.diagnostics
    if hasattr(d, "n_intervals"):
        row["per_grid_point_us"] = 1e6 * t / d.n_intervals
    if hasattr(d, "gap"):
        row.update(N=d.n_nodes_per_phase, T_N_s=d.t_star_n_s, gap=d.gap, iterations=d.iterations,
                   local_rounds=d.local_margin_rounds)
    if res.ok:
        cs = res.constraint_set.comparison_set
        rep = validate(res.trajectory, robot, points, constraint_set=cs, step_s=DENSE_STEP_S,
                       require_via=res.visits_via_points)
        row["torque_ratio"] = float(np.max(rep.peak_torque_ratio))
        row["deviation_cm"] = rep.max_deviation_cm
    return row


def topp_400(robot, repeat: int) -> dict:
    """Closed-form TOPP-RA with coefficients vs the toppra library's solve with precomputed coefficients."""
    import toppra.algorithm

    points = thesis_task().joint_points(robot)
    path = JointPath.cubic_spline(points)
    grid = path.grid(TOPP_GRID)
    out = {"n_intervals": len(grid) - 1}
    for cs in ConstraintSet.TORQUE, ConstraintSet.TORQUE_SPEED:
        res, t_ours = median_time(lambda cs=cs: spline_toppra(robot, points, constraint_set=cs), repeat)
        d = res.diagnostics
        # the same without building the spline (the path given), and with the batched dynamics on two threads
        _, t_path = median_time(lambda cs=cs: retime_path(robot, path, constraint_set=cs), repeat)
        robot.batch_threads = 2
        try:
            _, t_two = median_time(lambda cs=cs: retime_path(robot, path, constraint_set=cs), repeat)
        finally:
            robot.batch_threads = 1
        lib_solve = []
        for k in range(repeat + 1):  # the first solve untimed, as in median_time
            inst = toppra.algorithm.TOPPRA(toppra_constraints(robot, constraint_set=cs, n_sub=d.n_sub,
                                                              torque_margin=0.0, speed_margin=0.0),
                                           ToppraPath(path, TOPPRA_PARAMETER_SCALE),
                                           gridpoints=grid * TOPPRA_PARAMETER_SCALE, solver_wrapper="seidel")
            t0 = time.perf_counter()
            inst.compute_parameterization(0.0, 0.0)  # the coefficients were computed in the constructor
            if k:
                lib_solve.append(time.perf_counter() - t0)
        lib, t_lib_total = median_time(lambda cs=cs: spline_toppra(robot, points, constraint_set=cs,
                                                                    solver="toppra_library"), repeat)
        out[cs.value] = {"ours_total_ms": 1e3 * t_ours, "ours_path_given_ms": 1e3 * t_path,
                         "ours_path_given_2_threads_ms": 1e3 * t_two,
                         "ours_coefficients_ms": 1e3 * d.coefficients_time_s,
                         "ours_parameterisation_ms": 1e3 * d.parameterisation_time_s,
                         "library_solve_only_ms": 1e3 * statistics.median(lib_solve),
                         "library_total_ms": 1e3 * t_lib_total, "T_ours_s": res.duration_s,
                         "T_library_s": lib.duration_s}
    return out


def growth(robot, n_tasks: int) -> list[dict]:
    """Compute time of AP, TOPP-RA and CasADi against the number of via points (random-walk joint tasks).

    The median is over the tasks the method planned (``ok``): the time a method takes to refuse a task is not the
    cost of planning it. Until 2026-12-25 the tasks were joints drawn anywhere in 90 % of their ranges, and AP
    planned neither 20-point task, so its 20-point median was the time to its failures.
    """
    rows = []
    for count in GROWTH_COUNTS:
        rng = np.random.default_rng(GROWTH_SEED + count)
        tasks = [random_walk_task(robot, rng, count) for _ in range(n_tasks)]
        for name, options in (("ap", None), ("toppra", ToppOptions()),
                              ("casadi", CasadiOptions(n_nodes_per_phase=GROWTH_CASADI_NODES, refine=False))):
            times = []
            for task in tasks:
                t0 = time.perf_counter()
                try:
                    ok = solve(name, robot, task, options).ok
                except TrajoptError:
                    ok = False
                if ok:
                    times.append(time.perf_counter() - t0)
            rows.append({"method": name, "via_points": count,
                         "median_s": statistics.median(times) if times else float("nan"),
                         "planned": len(times), "tasks": len(tasks)})
    return rows


def plot_growth(rows: list[dict], path: Path) -> None:
    """Log-log plot of compute time against the number of via points."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.6))
    for method in dict.fromkeys(r["method"] for r in rows):
        pts = [(r["via_points"], r["median_s"]) for r in rows if r["method"] == method and r["planned"]]
        ax.loglog(*zip(*pts, strict=True), "o-", label=method)
    ax.set_xlabel("via points")
    ax.set_ylabel("compute time per task [s]")
    ax.set_xticks(GROWTH_COUNTS, [str(c) for c in GROWTH_COUNTS])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt(v) -> str:
    if isinstance(v, float):
        return "nan" if not np.isfinite(v) else (f"{v:.4g}" if abs(v) < 1e4 else f"{v:.3e}")
    return str(v)


def _table(rows: list[dict]) -> str:
    cols = list(dict.fromkeys(k for r in rows for k in r))
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(r.get(c, "")) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def main(argv=None) -> None:
    """Run everything and write ``benchmarks/results.md`` and ``benchmarks/growth.png``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int_in(1), default=5, help="runs per fast method (median)")
    parser.add_argument("--casadi-repeat", type=int_in(1), default=1, help="runs per CasADi row (median)")
    parser.add_argument("--growth-tasks", type=int_in(1), default=3, help="random tasks per via-point count")
    parser.add_argument("--out", type=output_file, default=HERE / "results.md")
    args = parser.parse_args(argv)
    robot = irb6()
    t0 = time.perf_counter()
    topp = topp_400(robot, args.repeat)
    print("TOPP-RA 400:", topp, flush=True)
    side = side_by_side(robot, args.repeat, args.casadi_repeat)
    print(_table(side), flush=True)
    grow = growth(robot, args.growth_tasks)
    print(_table(grow), flush=True)
    plot_growth(grow, args.out.parent / "growth.png")
    topp_rows = [{"set": k, **v} for k, v in topp.items() if isinstance(v, dict)]
    text = [f"# Benchmark results ({time.strftime('%Y-%m-%d')}, {platform.processor() or platform.machine()}, "
            f"Python {platform.python_version()}; written by `python benchmarks/run.py`, "
            f"{time.perf_counter() - t0:.0f} s)", "",
            "## Methods side by side on the thesis task", "",
            f"Median of {args.repeat} runs ({args.casadi_repeat} for CasADi); torque ratio on "
            f"{DENSE_STEP_S * 1e3:g} ms sampling; CasADi refined from N = 10 until the N-to-2N gap is below 0.2 % "
            "(N is the finest solved; `T_N_s` and `gap` are the transcription's), with the CasADi options of "
            "`trajopt reproduce`: the method's uniform 0.5 % torque margin and the finest solution's path re-timed "
            "time-optimally (`retime`; `T_s` is the re-timed motion when it is shorter and valid), and under the "
            "deviation bound local margins (`local_rounds` re-solves of the finest N, the intervals whose torque or "
            "deviation bulges past its limit between the check points tightened) before the re-timing. Two rows "
            "for comparison: the method's defaults (not re-timed) and local margins without a re-timing (the "
            "table's T* rows until 2026-12-25).", "",
            _table(side), "", f"## TOPP-RA on the {topp['n_intervals']}-interval grid (thesis spline)", "",
            "`ours_total_ms`: the spline through the via points, then closed-form TOPP-RA with the batched "
            "coefficients and the reconstruction (`library_total_ms`: the same with the `toppra` library's solve); "
            "`ours_path_given_ms`: the same without building the spline (grid, coefficients, passes, "
            "reconstruction), on one thread and, `ours_path_given_2_threads_ms`, with the batched inverse dynamics "
            "on two (`Arm.batch_threads`); `library_solve_only_ms`: toppra's `compute_parameterization` alone, "
            "coefficients precomputed.", "",
            _table(topp_rows), "", "## Cost growth with the number of via points", "",
            f"Seeded random-walk joint tasks (`benchmarks/random_tasks.py`, case A), {args.growth_tasks} per count; "
            f"`median_s` over the tasks the method planned (`planned`); CasADi one solve at N = {GROWTH_CASADI_NODES} "
            "per phase (no refinement). Plot: `growth.png`.", "",
            _table(grow), ""]
    args.out.write_text("\n".join(text))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
