"""Seeded random joint-space tasks for the benchmarks: via points drawn uniformly inside the joint limits.

A task is ``n_points`` (3 to 6) joint configurations, each joint uniform in the middle ``RANGE_FRACTION`` of its
position range, consecutive points distinct. Seeds make every run draw the same tasks.
"""

from __future__ import annotations

import numpy as np

RANGE_FRACTION = 0.9  # joints drawn in the middle 90 % of their range
MIN_POINTS, MAX_POINTS = 3, 6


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
