"""Benchmark: batched inverse dynamics and hand positions, against a Python loop over samples, in one run.

For each robot (the IRB-6 with its parallelogram, the UR5, the Panda) and ``--samples`` random states inside the
joint limits: motor torques by ``robot.inverse_dynamics_batch`` (one ``pinocchio.rneaInParallel`` call, the
coupling applied to all samples at once), gravity torques by ``gravity_torque_batch``, hand positions by
``hand_positions`` (numpy forward kinematics), each against a Python loop of ``pinocchio.rnea`` /
``framesForwardKinematics`` per sample. Printed: median wall and CPU time of ``--repeat`` runs [ms] per thread
count of ``rneaInParallel`` (``robot.batch_threads``; the library's default is 1), the loop / batch ratio and the
largest difference between the two (the batch is checked, not only timed). The machine's load average is
printed too: wall times on a shared machine grow with it, the CPU time of a single-threaded call does not.

Run: ``python benchmarks/bench_dynamics.py [--samples 10000] [--repeat 7]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import pinocchio as pin

from trajopt.cli.arguments import int_in
from trajopt.core.robots import make_robot
from trajopt.core.robots.arm import MAX_BATCH_THREADS


def median_time_s(fn, repeat: int) -> tuple[float, float, np.ndarray]:
    """Median wall time [s] and median process CPU time [s] of ``fn()`` over ``repeat`` runs, and its last output.

    On a shared machine the wall time grows with the load; the CPU time of a single-threaded call does not.
    """
    wall, cpu, out = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu), out


def loop_torques(robot, Q, V, A) -> np.ndarray:
    """Motor torques by a Python loop of pinocchio.rnea (the reference the batch replaces)."""
    C, off, B = robot.tree_from_q, robot.tree_offset, robot.motor_torque_from_tree
    return np.array([B @ pin.rnea(robot.model, robot.data, C @ q + off, C @ v, C @ a) for q, v, a in zip(Q, V, A,
                                                                                                         strict=True)])


def loop_hand(robot, Q) -> np.ndarray:
    """Hand positions by a Python loop of framesForwardKinematics."""
    out = np.empty((len(Q), 3))
    for k, q in enumerate(Q):
        pin.framesForwardKinematics(robot.model, robot.data, robot.tree_from_q @ q + robot.tree_offset)
        out[k] = robot.data.oMf[robot.hand_frame_id].translation
    return out


def cases(robot, Q, V, A):
    """(label, batched call, loop call) for the three batched quantities."""
    zero = np.zeros_like(Q)
    return [("inverse dynamics", lambda: robot.inverse_dynamics_batch(Q, V, A), lambda: loop_torques(robot, Q, V, A)),
            ("gravity torques", lambda: robot.gravity_torque_batch(Q), lambda: loop_torques(robot, Q, zero, zero)),
            ("hand positions", lambda: robot.hand_positions(Q), lambda: loop_hand(robot, Q))]


def thread_counts(text: str) -> list[int]:
    """``--threads 1,2``: thread counts of the batched inverse dynamics, each in [1, MAX_BATCH_THREADS]."""
    one = int_in(1, MAX_BATCH_THREADS)
    return [one(x) for x in text.split(",")]


def main(argv=None) -> int:
    """Run the benchmark and print one row per robot and quantity."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int_in(1), default=10_000)
    ap.add_argument("--repeat", type=int_in(1), default=7)
    ap.add_argument("--robots", default="irb6,ur5,panda")
    ap.add_argument("--threads", type=thread_counts, default="1,2",
                    help="rneaInParallel thread counts to measure (1-64)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(2026)
    threads = args.threads
    print(f"# {args.samples} samples, median of {args.repeat} runs, Pinocchio {pin.__version__}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    print(f"{'robot':7s} {'quantity':17s} {'threads':>7s} {'batch [ms]':>10s} {'(CPU)':>7s} {'loop [ms]':>9s} "
          f"{'(CPU)':>7s} {'loop/batch':>10s} {'max diff':>8s}")
    for name in args.robots.split(","):
        robot = make_robot(name)
        lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
        n = robot.nq
        Q = rng.uniform(lo, hi, (args.samples, n))
        V, A = rng.uniform(-2.0, 2.0, (args.samples, n)), rng.uniform(-10.0, 10.0, (args.samples, n))
        for label, batch, loop in cases(robot, Q, V, A):
            t_loop, c_loop, out_loop = median_time_s(loop, max(1, args.repeat // 2))
            for n_threads in threads if label != "hand positions" else [1]:
                robot.batch_threads = n_threads
                t_batch, c_batch, out_batch = median_time_s(batch, args.repeat)
                diff = float(np.max(np.abs(out_batch - out_loop)))
                print(f"{name:7s} {label:17s} {n_threads:7d} {1e3 * t_batch:10.2f} {1e3 * c_batch:7.2f} "
                      f"{1e3 * t_loop:9.2f} {1e3 * c_loop:7.2f} {t_loop / t_batch:10.1f} {diff:8.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
