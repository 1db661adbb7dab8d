"""Benchmark: the CasADi transcription's levers and its convergence in N, on the thesis task, in one run.

1. Levers at one N (``--lever-nodes``, warm-started from the TOPP-RA re-timing of the limit-aware spline): IPOPT
   with the exact Hessian (MX graph of one mapped SX stage function), the same expanded to SX, IPOPT with L-BFGS,
   fatrop (stage structure detected); build time, solve time, iterations, T*.
2. Convergence (torque set, free path): N = 10, 20, 40, 80 nodes per phase, each warm-started from the exact split
   of the previous solution; T*, iterations, solve time, peak torque ratio on 0.2 ms sampling; the observed order
   of convergence p = log2((T_N - T_2N) / (T_2N - T_4N)).
3. The refined method (gap below 0.2 %) for the free path, ``torque+speed`` and the 3 cm deviation bound.

Run: ``python benchmarks/bench_casadi.py [--lever-nodes 20] [--max-nodes 80] [--skip-levers] [--skip-refined]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from baselines.casadi_optimal import TimeOptimalProblem, plan_casadi
from baselines.topp import spline_toppra
from trajopt.cli.arguments import int_in
from trajopt.core.errors import TrajoptError
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task
from trajopt.core.validation import validate

DENSE_STEP_S = 2e-4  # [s]


def peak_torque(res, robot, points, cs="torque") -> float:
    """Peak |tau| / tau_max on 0.2 ms sampling."""
    return float(np.max(validate(res.trajectory, robot, points, constraint_set=cs, step_s=DENSE_STEP_S)
                        .peak_torque_ratio))


def levers(robot, points, N: int) -> None:
    """Build/solve time, iterations and T* of each solver configuration at N nodes per phase."""
    warm = spline_toppra(robot, points, constraint_set="torque").trajectory
    print(f"\n== levers at N = {N} (warm start: TOPP-RA on the limit-aware spline, T = {warm.duration_s:.4f} s)")
    print("| configuration | build [s] | solve [s] | iterations | T* [s] | status |\n|---|---|---|---|---|---|")
    for label, kw in (("IPOPT exact Hessian, MX map", {}), ("IPOPT exact Hessian, expand to SX", {"expand": True}),
                      ("IPOPT L-BFGS", {"hessian": "limited-memory"}), ("fatrop exact Hessian", {"solver": "fatrop"})):
        try:
            problem = TimeOptimalProblem(robot, points, n_nodes_per_phase=N, **kw)
            res = problem.solve(warm)
            d = res.diagnostics
            print(f"| {label} | {problem.build_time_s:.2f} | {res.solve_time_s:.2f} | {d.iterations} | "
                  f"{res.duration_s:.5f} | {d.solver_status} |", flush=True)
        except TrajoptError as exc:
            print(f"| {label} | | | | | {type(exc).__name__}: {str(exc)[:80]} |", flush=True)


def convergence(robot, points, max_nodes: int) -> None:
    """T* at N = 10 .. max_nodes, each from the exact split of the previous one; the observed order."""
    print("\n== convergence, torque set, free path (each N warm-started from the split of the previous)")
    print("| N | T* [s] | iterations | build [s] | solve [s] | torque ratio (0.2 ms) |\n|---|---|---|---|---|---|")
    warm = spline_toppra(robot, points, constraint_set="torque").trajectory
    problem, res, T = None, None, []
    N = 10
    while N <= max_nodes:
        fine = TimeOptimalProblem(robot, points, n_nodes_per_phase=N,
                                  symbolic=None if problem is None else problem._sym)
        start = warm if problem is None else fine.refine_from(problem, *res.diagnostics.node_states)
        t0 = time.perf_counter()
        res = fine.solve(start)
        T.append(res.duration_s)
        print(f"| {N} | {res.duration_s:.5f} | {res.diagnostics.iterations} | {fine.build_time_s:.2f} | "
              f"{time.perf_counter() - t0:.2f} | {peak_torque(res, robot, points):.4f} |", flush=True)
        problem, N = fine, 2 * N
    diffs = -np.diff(T)
    for k in range(len(diffs) - 1):
        if diffs[k] > 0 and diffs[k + 1] > 0:
            print(f"order from N = {10 * 2 ** k}, {10 * 2 ** (k + 1)}, {10 * 2 ** (k + 2)}: "
                  f"p = {np.log2(diffs[k] / diffs[k + 1]):.2f}")
        else:
            print(f"gaps {diffs[k]:.2e}, {diffs[k + 1]:.2e}: not monotone (local optima), no order")


def refined(robot, points, max_nodes: int) -> None:
    """The refined method for each variant."""
    print("\n== refined to an N-to-2N gap below 0.2 % (from N = 10, TOPP-RA warm start)")
    print("| variant | N | T_N/2 [s] | T_N [s] | gap | solve of the finest [s] | all solves [s] | torque ratio |"
          "\n|---|---|---|---|---|---|---|---|")
    for label, cs, kw in (("free, torque", "torque", {}), ("free, torque+speed", "torque+speed", {}),
                          ("deviation <= 3 cm, torque", "torque", {"max_deviation_m": 0.03})):
        warm = spline_toppra(robot, points, constraint_set=cs).trajectory
        try:
            res = plan_casadi(robot, points, constraint_set=cs, refine=True, max_nodes_per_phase=max_nodes,
                              warm_start=warm, **kw)
        except TrajoptError as exc:
            print(f"| {label} | failed: {type(exc).__name__}: {str(exc)[:80]} |", flush=True)
            continue
        d = res.diagnostics
        print(f"| {label} | {d.n_nodes_per_phase} | {d.t_star_n_s:.5f} | {d.t_star_2n_s:.5f} | {100 * d.gap:.3f} % | "
              f"{d.refinement[-1][3]:.2f} | {res.solve_time_s:.2f} | {peak_torque(res, robot, points, cs):.4f} |",
              flush=True)


def main(argv=None) -> None:
    """Run the benchmark and print Markdown tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lever-nodes", type=int_in(2), default=20)
    parser.add_argument("--max-nodes", type=int_in(2), default=80)
    parser.add_argument("--skip-levers", action="store_true")
    parser.add_argument("--skip-refined", action="store_true", help="skip part 3 (benchmarks/run.py has it too)")
    args = parser.parse_args(argv)
    robot = irb6()
    points = thesis_task().joint_points(robot)
    if not args.skip_levers:
        levers(robot, points, args.lever_nodes)
    convergence(robot, points, args.max_nodes)
    if not args.skip_refined:
        refined(robot, points, args.max_nodes)


if __name__ == "__main__":
    main()
