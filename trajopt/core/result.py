"""One result type for every method, its status, and the constraint sets comparisons are made in."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from .trajectory import Trajectory


class ConstraintSet(StrEnum):
    """Which limits a method enforces (and in which a trajectory is checked).

    ``torque``: motor torques and joint positions (what the thesis planner keeps; its joints reach 4.2 rad/s).
    ``torque+speed``: plus the joint speed limits (Table A.4's 1.75 rad/s on the IRB-6).
    ``speed+acceleration``: joint speeds and accelerations only, no torque (ILA); such a row is compared in
    ``torque+speed`` (see :attr:`comparison_set`). Its accelerations are ILA's blends (a fixed T_acc, Table A.5),
    not a limit: the validator reports ``peak_acceleration_ratio`` against the robot's ``qdd_max_rad_s2`` (on the
    IRB-6 the listing's initial approximation ADM = 6.5 rad/s^2; a URDF has none) and never fails on it. The table's
    rows ``ila_a`` and ``ila_b`` reach 1.08 and 1.20 of it.
    """

    TORQUE = "torque"
    TORQUE_SPEED = "torque+speed"
    SPEED_ACCELERATION = "speed+acceleration"

    @classmethod
    def _missing_(cls, value):
        from .errors import InvalidInputError

        raise InvalidInputError(f"unknown constraint set {value!r:.40}; valid sets: "
                                f"{', '.join(m.value for m in cls)}")

    @property
    def checks_torque(self) -> bool:
        """True when motor torques are part of the set."""
        return self is not ConstraintSet.SPEED_ACCELERATION

    @property
    def checks_speed(self) -> bool:
        """True when joint speeds are part of the set."""
        return self is not ConstraintSet.TORQUE

    @property
    def comparison_set(self) -> ConstraintSet:
        """The set a row is validated and ratioed in: itself, or ``torque+speed`` for ``speed+acceleration``."""
        return ConstraintSet.TORQUE_SPEED if self is ConstraintSet.SPEED_ACCELERATION else self


class Status(StrEnum):
    """How a method ended. Only ``ok`` carries a trajectory the method stands behind."""

    OK = "ok"
    INFEASIBLE = "infeasible"  # the limits admit no motion (e.g. gravity above a torque limit)
    NOT_CONVERGED = "not_converged"  # an iteration cap was reached
    SOLVER_FAILED = "solver_failed"  # an external solver (IPOPT, TOPP-RA, a conic solver) failed
    INVALID_INPUT = "invalid_input"  # the task or the options are wrong (raised, see trajopt.core.errors)
    INTERRUPTED = "interrupted"  # stopped by SIGINT / SIGTERM
    VALIDATION_FAILED = "validation_failed"  # the method claimed its limits but its trajectory fails the validator


@dataclass
class Result:
    """What every method returns.

    Attributes:
        method: registry name of the method (``"ap"``, ``"ila"``, ``"toppra"``, ``"convex_topp"``, ``"casadi"``).
        trajectory: the joint trajectory (None unless ``status`` is ok, or ``validation_failed``, where the
            failing trajectory is kept for inspection).
        constraint_set: the limits the method enforces.
        status: how the method ended.
        build_time_s: time spent building the problem [s].
        solve_time_s: time spent solving it [s].
        visits_via_points: True if the method means to pass exactly through the task's via points at the
            trajectory's via times (ILA without stops does not); the validator then requires it. What the
            trajectory actually does is measured by :func:`trajopt.core.validation.validate`.
        diagnostics: a method-specific dataclass (iterations, limiting joints, solver statistics...).
        message: why the method did not succeed; when ok, what it stopped short of (a CasADi refinement stopped
            by its wall-time budget), else empty.
        via_points_q: the joint points [rad] (n_points, nq) the trajectory refers to (the task's).
        options: the options the method ran with.
        validation: the shared validator's report in ``constraint_set``, when the method boundary checked it
            (methods that hold their limits, see ``MethodSpec.holds_limits``); None otherwise.
        obstacles: the task's obstacles (:class:`~trajopt.core.tasks.Obstacle`) the hand must keep out of; the
            method boundary's check includes them.
    """

    method: str
    trajectory: Trajectory | None
    constraint_set: ConstraintSet
    status: Status = Status.OK
    build_time_s: float = 0.0
    solve_time_s: float = 0.0
    visits_via_points: bool = True
    diagnostics: Any = None
    message: str = ""
    via_points_q: np.ndarray | None = None
    options: Any = None
    validation: Any = None
    obstacles: tuple = ()

    def __post_init__(self):
        self.status = Status(self.status)
        self.constraint_set = ConstraintSet(self.constraint_set)

    @property
    def ok(self) -> bool:
        """True when the method succeeded."""
        return self.status is Status.OK

    @property
    def planned(self) -> bool:
        """True when the method produced a trajectory: ok, or ``validation_failed`` (kept for inspection).

        The thesis planner's faithful listing plans some tasks with a wrist past its position limits (it checks
        them at its via and rectification points only): its verdict is ``validation_failed``, and what it
        planned is still the listing's answer, compared with the thesis's program.
        """
        return self.trajectory is not None and self.status in (Status.OK, Status.VALIDATION_FAILED)

    @property
    def duration_s(self) -> float:
        """Motion time [s] (NaN without a trajectory)."""
        return self.trajectory.duration_s if self.trajectory is not None else float("nan")

    @property
    def compute_time_s(self) -> float:
        """Build plus solve time [s]."""
        return self.build_time_s + self.solve_time_s
