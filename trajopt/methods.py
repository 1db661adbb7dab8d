"""Planning methods by name: one registry for the command line and scripts.

Each entry plans a whole :class:`~trajopt.tasks.Task` and returns a :class:`~trajopt.result.PlanResult`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from .errors import InvalidInputError
from .result import ConstraintSet, PlanResult


@dataclass(frozen=True)
class MethodSettings:
    """Settings the command line passes to a method (each method reads the ones it knows).

    Attributes:
        variant: thesis planner step-1 variant (``listing`` or ``text``).
        epsilon: thesis planner shape factor (eq. 3.17), in [0, 1].
        tolerance: thesis planner step-6 convergence tolerance.
        keep_speed_limits: keep Table A.4's joint speed limits (constraint set ``torque+speed``).
        keep_position_limits: thesis planner: stop at via points whose speed overshoots a position limit.
    """

    variant: str = "listing"
    epsilon: float = 0.10
    tolerance: float = 0.05
    keep_speed_limits: bool = False
    keep_position_limits: bool = False

    @property
    def constraint_set(self) -> ConstraintSet:
        """``torque+speed`` when the speed limits are kept, else ``torque``."""
        return ConstraintSet.TORQUE_SPEED if self.keep_speed_limits else ConstraintSet.TORQUE


def _ap(robot, task, s: MethodSettings) -> PlanResult:
    from .planner import PlannerOptions, plan_ap

    return plan_ap(robot, task, PlannerOptions(variant=s.variant, epsilon=s.epsilon, tolerance=s.tolerance,
                                               keep_speed_limits=s.keep_speed_limits,
                                               keep_position_limits=s.keep_position_limits))


def _ila(robot, task, s: MethodSettings) -> PlanResult:
    from baselines.ila import plan_ila

    return plan_ila(robot, task.joint_points(robot))


def _toppra(robot, task, s: MethodSettings) -> PlanResult:
    from baselines.topp import spline_toppra

    return spline_toppra(robot, task.joint_points(robot), constraint_set=s.constraint_set)


def _casadi(robot, task, s: MethodSettings) -> PlanResult:
    from baselines.casadi_optimal import plan_casadi

    return plan_casadi(robot, task.joint_points(robot), constraint_set=s.constraint_set)


METHODS: dict[str, Callable[..., PlanResult]] = {
    "ap": _ap,  # the thesis planner (chapter 3)
    "ila": _ila,  # Paul's linear joint interpolation (annex E), no stop at intermediate points
    "toppra": _toppra,  # cubic spline through the via points + TOPP-RA
    "casadi": _casadi,  # CasADi/IPOPT time-optimal trajectory through the via points, free path
}


def plan(name: str, robot, task, settings: MethodSettings | None = None) -> PlanResult:
    """Plan ``task`` with the method called ``name`` (see :data:`METHODS`)."""
    try:
        method = METHODS[name]
    except KeyError:
        raise InvalidInputError(f"unknown method {name!r}; valid methods: {', '.join(METHODS)}") from None
    return method(robot, task, settings or MethodSettings())
