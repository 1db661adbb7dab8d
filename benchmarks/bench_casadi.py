"""Benchmark: CasADi/IPOPT full time-optimal trajectories through the thesis task's via points, in one run.

For each constraint set (``torque``, ``torque+speed``) and N nodes per phase: build time, cold solve (default
quintic guess), warm solve from the thesis planner's AP trajectory (case A) and warm re-solve from the problem's
own solution; the optimum, IPOPT iterations and status, and the dense (1 ms) peak torque / speed ratios and
hand deviation. Then the variants (free path, hand deviation <= delta for each ``--deltas``, stop at every via
point) with the optimum at N and 2N (discretisation convergence), and T_AP / T_casadi.

Run: ``python benchmarks/bench_casadi.py [--nodes 20 40 80] [--table-nodes 40] [--deltas 0.03]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from baselines.casadi_optimal import TimeOptimalProblem
from trajopt.core.errors import TrajoptError
from trajopt.core.result import ConstraintSet
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task
from trajopt.core.validation import Tolerances, validate

DENSE = Tolerances(torque_ratio=1.01)


def ap_trajectories(robot):
    """{case: Result} of the thesis planner (empty when it is unavailable)."""
    try:
        from trajopt.planner import plan_ap
    except ImportError as exc:
        print(f"# AP unavailable: {exc}")
        return {}
    task = thesis_task()
    return {case: plan_ap(robot, task.with_commands(cmd)) for case, cmd in (("A", "MOVEA"), ("B", "MOVEL"))}


def describe(res, robot, points, cs):
    """One line: optimum, iterations, status, solve time, dense ratios."""
    rep = validate(res.trajectory, robot, points, constraint_set=cs, tolerances=DENSE)
    d = res.diagnostics
    return (f"T = {res.duration_s:.4f} s  phases {np.round(d['phase_durations_s'], 4).tolist()}  "
            f"it {d['iterations']:4d}  {res.status:27s}  solve {res.solve_time_s:6.2f} s  "
            f"torque {np.max(rep.peak_torque_ratio):.4f}  speed {np.max(rep.peak_speed_ratio):.2f}  "
            f"dev {rep.max_deviation_cm:.2f} cm  {'pass' if rep.passed else 'FAIL ' + '; '.join(rep.failures)}")


def solve_or_report(problem, warm, label):
    """Solve, printing the error instead of stopping the benchmark."""
    try:
        return problem.solve(warm)
    except TrajoptError as exc:
        print(f"    {label}: {type(exc).__name__}: {exc}")
        return None


def timing(robot, points, aps, nodes):
    """Cold / warm solve times for the free path."""
    print("\n== solve times, free path (build once; cold = quintic guess, warm = AP case A or own solution)")
    for cs in ConstraintSet:
        for N in nodes:
            problem = TimeOptimalProblem(robot, points, constraint_set=cs, n_nodes_per_phase=N)
            print(f"-- {cs.value:13s} N = {N:3d}  build {problem.build_time_s:.2f} s")
            cold = solve_or_report(problem, None, "cold")
            if cold is not None:
                print(f"    cold      {describe(cold, robot, points, cs)}")
            if "A" in aps:
                warm = solve_or_report(problem, aps["A"].trajectory, "warm AP")
                if warm is not None:
                    print(f"    warm AP   {describe(warm, robot, points, cs)}")
            if cold is not None:
                own = solve_or_report(problem, cold.trajectory, "warm own")
                if own is not None:
                    print(f"    warm own  {describe(own, robot, points, cs)}")


def variants(robot, points, aps, N, deltas):
    """Optima of every variant at N and 2N, and T_AP / T_casadi."""
    print(f"\n== variants at N = {N} and 2N = {2 * N} (2N warm-started from N)")
    cases = [("free", {}), ("stop at via", {"stop_at_via": True})]
    cases += [(f"deviation <= {100 * d:g} cm", {"max_deviation_m": d}) for d in deltas]
    for cs in ConstraintSet:
        for name, kw in cases:
            warm = aps["A"].trajectory if "A" in aps else None
            out = []
            for n in (N, 2 * N):
                problem = TimeOptimalProblem(robot, points, constraint_set=cs, n_nodes_per_phase=n, **kw)
                res = solve_or_report(problem, warm, f"{cs.value} {name} N = {n}")
                if res is None:
                    break
                print(f"  {cs.value:13s} {name:22s} N = {n:3d}: {describe(res, robot, points, cs)}")
                out.append(res.duration_s)
                warm = res.trajectory
            if len(out) == 2:
                print(f"  {cs.value:13s} {name:22s} T_N - T_2N = {out[0] - out[1]:.4f} s "
                      f"({100 * (out[0] - out[1]) / out[1]:.2f} %)")
                for case, ap in aps.items() if cs is ConstraintSet.TORQUE else ():  # AP keeps torque only
                    print(f"      T_AP{case} / T_casadi(2N) = {ap.duration_s:.4f} / {out[1]:.4f} = "
                          f"{ap.duration_s / out[1]:.3f}")


def main():
    """Run the benchmark."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[20, 40, 80])
    parser.add_argument("--table-nodes", type=int, default=40)
    parser.add_argument("--deltas", type=float, nargs="+", default=[0.03])
    parser.add_argument("--skip-timing", action="store_true")
    args = parser.parse_args()
    robot = irb6()
    points = thesis_task().joint_points(robot)
    aps = ap_trajectories(robot)
    for case, ap in aps.items():
        print(f"# AP case {case}: T = {ap.duration_s:.4f} s")
    if not args.skip_timing:
        timing(robot, points, aps, args.nodes)
    variants(robot, points, aps, args.table_nodes, args.deltas)


if __name__ == "__main__":
    main()
