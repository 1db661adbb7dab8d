"""Seeded random joint-space tasks for the benchmarks.

:func:`random_walk_task`: a random walk of bounded steps in the middle half of every joint's range, case A
(``run.py``'s growth table, 3 to 20 points; ``bench_planner.py --growth``, 3 to 80). Seeds make every run draw the
same tasks. (Until 2026-12-25 the growth table drew every joint anywhere in the middle 90 % of its range,
``random_joint_tasks``: AP planned neither of its 20-point tasks.)
"""

from __future__ import annotations

import numpy as np

from trajopt.core.tasks import Task, ViaPoint

WALK_STEP_RAD = 0.6  # largest joint step between consecutive via points [rad]
WALK_MIN_STEP_RAD = 0.2  # smallest largest-joint step (distinct points) [rad]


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
