"""Benchmark: TOPP-RA vs the convex (Verscheure) solver on the thesis paths, in one run.

For each path (cubic spline through the thesis task's joint points; the paths of the thesis planner's AP
trajectories for case A and B and of ILA, when those modules are importable) and each constraint set, both
solvers re-time the path on the same grid. Printed: durations, their relative difference, the dense-sampling
peak torque / speed ratios, T_topp / T_method for re-timed trajectories, and compute times (median of
``--repeat`` runs; ratio convex / toppra).

Run: ``python benchmarks/bench_topp.py [--repeat 5] [--n-grid 400]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

from baselines.path import JointPath
from baselines.topp import DEFAULT_N_GRID, MAX_N_GRID, MIN_N_GRID, retime_path
from trajopt.cli.arguments import int_in
from trajopt.core.result import ConstraintSet
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task
from trajopt.core.validation import Tolerances, validate

DENSE = Tolerances(torque_ratio=1.01)


def thesis_paths(robot):
    """(label, JointPath, source duration [s] or None, via points, require_via) for the thesis task."""
    task = thesis_task()
    points = task.joint_points(robot)
    out = [("spline", JointPath.cubic_spline(points), None, points, True)]
    try:
        from trajopt.planner import plan_ap

        for case, command in (("A", "MOVEA"), ("B", "MOVEL")):
            res = plan_ap(robot, task.with_commands(command))
            out.append((f"AP {case}", JointPath.from_trajectory(res.trajectory), res.duration_s, points, True))
    except Exception as exc:  # the planner may be unavailable or fail; the benchmark reports and goes on
        print(f"# AP paths skipped: {type(exc).__name__}: {exc}")
    try:
        from baselines.ila import plan_ila

        res = plan_ila(robot, points)
        out.append(("ILA", JointPath.from_trajectory(res.trajectory), res.duration_s, points, False))
    except Exception as exc:
        print(f"# ILA path skipped: {type(exc).__name__}: {exc}")
    return out


def timed(robot, path, constraint_set, solver, n_grid, repeat):
    """The result of the last run and the median compute time [s]."""
    times, res = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = retime_path(robot, path, constraint_set=constraint_set, solver=solver, n_grid=n_grid)
        times.append(time.perf_counter() - t0)
    return res, statistics.median(times)


def main(argv=None) -> None:
    """Run the benchmark and print one table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int_in(1), default=5)
    parser.add_argument("--n-grid", type=int_in(MIN_N_GRID, MAX_N_GRID), default=DEFAULT_N_GRID)
    args = parser.parse_args(argv)
    robot = irb6()
    print(f"{'path':8s} {'set':13s} {'N':>5s} {'T_toppra':>9s} {'T_convex':>9s} {'rel.diff':>9s} {'tau_pk':>7s} "
          f"{'qd_pk':>6s} {'T/T_src':>8s} {'t_toppra':>9s} {'t_convex':>9s} {'ratio':>6s} valid")
    for label, path, T_src, points, require_via in thesis_paths(robot):
        for cs in (ConstraintSet.TORQUE, ConstraintSet.TORQUE_SPEED):
            try:
                ra, t_ra = timed(robot, path, cs, "toppra", args.n_grid, args.repeat)
                cv, t_cv = timed(robot, path, cs, "convex", args.n_grid, args.repeat)
            except Exception as exc:
                print(f"{label:8s} {cs.value:13s} failed: {type(exc).__name__}: {exc}")
                continue
            rep = [validate(r.trajectory, robot, points, constraint_set=cs, require_via=require_via, tolerances=DENSE)
                   for r in (ra, cv)]
            ratio = f"{ra.duration_s / T_src:8.4f}" if T_src else f"{'-':>8s}"
            print(f"{label:8s} {cs.value:13s} {ra.diagnostics.n_intervals:5d} {ra.duration_s:9.5f} "
                  f"{cv.duration_s:9.5f} {cv.duration_s / ra.duration_s - 1:9.2e} "
                  f"{max(r.peak_torque_ratio.max() for r in rep):7.4f} "
                  f"{max(r.peak_speed_ratio.max() for r in rep):6.3f} "
                  f"{ratio} {t_ra * 1e3:7.1f}ms {t_cv * 1e3:7.1f}ms {t_cv / t_ra:6.1f} "
                  f"{'pass' if all(r.passed for r in rep) else rep[0].verdict + ' | ' + rep[1].verdict}")


if __name__ == "__main__":
    main()
