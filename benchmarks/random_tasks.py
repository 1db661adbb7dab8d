"""Seeded random joint-space tasks for the benchmarks.

:func:`random_joint_tasks`: ``n_points`` (3 to 6) joint configurations, each joint uniform in the middle
``RANGE_FRACTION`` of its position range (``run.py``'s growth table). :func:`random_walk_task`: a random walk of
bounded steps in the middle half of every range, for long tasks (``bench_planner.py --growth``, 3 to 80 points).
Seeds make every run draw the same tasks.
"""

from __future__ import annotations

import numpy as np

from trajopt.core.tasks import Task, ViaPoint

RANGE_FRACTION = 0.9  # joints drawn in the middle 90 % of their range
MIN_POINTS, MAX_POINTS = 3, 6
WALK_STEP_RAD = 0.6  # largest joint step between consecutive via points [rad]
WALK_MIN_STEP_RAD = 0.2  # smallest largest-joint step (distinct points) [rad]


def random_joint_tasks(robot, n_tasks: int, seed: int = 0, n_points: int | None = None) -> list[np.ndarray]:
    """``n_tasks`` arrays of via points (n_points, nq) [rad], drawn from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    mid, half = 0.5 * (lo + hi), 0.5 * RANGE_FRACTION * (hi - lo)
    tasks = []
    for _ in range(n_tasks):
        k = n_points if n_points is not None else int(rng.integers(MIN_POINTS, MAX_POINTS + 1))
        tasks.append(mid + half * rng.uniform(-1.0, 1.0, size=(k, robot.nq)))
    return tasks


def random_walk_task(robot, rng: np.random.Generator, count: int) -> Task:
    """``count`` via points (case A), a random walk in the middle half of every joint's range."""
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    mid, half = 0.5 * (lo + hi), 0.25 * (hi - lo)
    q = [mid + half * rng.uniform(-1.0, 1.0, robot.nq)]
    while len(q) < count:
        nxt = np.clip(q[-1] + rng.uniform(-WALK_STEP_RAD, WALK_STEP_RAD, robot.nq), mid - half, mid + half)
        if np.max(np.abs(nxt - q[-1])) > WALK_MIN_STEP_RAD:
            q.append(nxt)
    return Task(tuple(ViaPoint(q_rad=tuple(p), command="MOVEA", name=f"P{i + 1}") for i, p in enumerate(q)),
                name=f"walk {count}")
