"""One result type for every planner and baseline."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from .trajectory import Trajectory


class ConstraintSet(StrEnum):
    """Which limits a method keeps: ``torque`` (motor torques + joint positions) or ``torque+speed``."""

    TORQUE = "torque"
    TORQUE_SPEED = "torque+speed"


@dataclass
class PlanResult:
    """What every method returns.

    Attributes:
        method: method name (registry key, e.g. ``"ap"``, ``"ila"``, ``"toppra"``, ``"casadi"``).
        trajectory: the joint trajectory.
        constraint_set: the limits the method enforces.
        status: ``"ok"`` or a solver status.
        build_time_s: time spent building the problem [s].
        solve_time_s: time spent solving it [s].
        stops_at_via_points: True if the joint speed is zero at every via point.
        visits_via_points: True if the method passes exactly through the via points.
        diagnostics: method-specific details (iterations, limiting joints, scaling factors...).
    """

    method: str
    trajectory: Trajectory
    constraint_set: ConstraintSet
    status: str = "ok"
    build_time_s: float = 0.0
    solve_time_s: float = 0.0
    stops_at_via_points: bool = False
    visits_via_points: bool = True
    diagnostics: dict[str, Any] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        """Motion time [s]."""
        return self.trajectory.duration_s

    @property
    def compute_time_s(self) -> float:
        """Build plus solve time [s]."""
        return self.build_time_s + self.solve_time_s
