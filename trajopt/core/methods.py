"""The method interface: what every planning method declares, and how its options are read.

A method is a :class:`MethodSpec`: a name, an options dataclass (documented defaults and units, one field
``constraint_set``), the constraint sets it honours, and one call ``solve(robot, task, options) -> Result``.
Each method package declares its own specs (``trajopt.planner.method``, ``baselines.methods``); the bench layer
(:mod:`trajopt.bench.registry`) collects them. The core never imports a method.
"""

from __future__ import annotations

import dataclasses
import math
import time
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import interrupts
from .errors import (
    ConvergenceError,
    InfeasibleError,
    InvalidInputError,
    JointLimitError,
    TrajoptError,
    UnreachablePoseError,
)
from .option_types import check_no_inactive, describe_value, optional_of
from .result import ConstraintSet, Result, Status

SolveFn = Callable[[Any, Any, Any], Result]


def _check_claim(robot, result: Result, holds_limits: bool) -> None:
    """The shared validator on an ``ok`` result; a failure of what the method claims changes the status.

    A method that holds its limits claims every check of its set. One compared after the uniform time scaling
    (AP, ILA) claims what no such scaling changes: via points, position limits, continuity, rest at both ends;
    its torque and speed excesses are the table's to scale away.
    """
    from .validation import is_scalable_failure, validate

    assert result.trajectory is not None and result.via_points_q is not None  # run() checks both
    rep = result.validation  # the method's own check of this trajectory (CasADi, TOPP), when it made one
    if (rep is None or rep.constraint_set is not result.constraint_set or rep.duration_s != result.duration_s
            or len(rep.obstacle_clearance_m) != len(result.obstacles)):
        rep = validate(result.trajectory, robot, result.via_points_q, constraint_set=result.constraint_set,
                       require_via=result.visits_via_points, obstacles=result.obstacles)
    result.validation = rep
    failed = rep.failures if holds_limits else [f for f in rep.failures if not is_scalable_failure(f)]
    if failed:
        what = "fails the validator" if holds_limits else "no uniform time scaling makes valid"
        result.status = Status.VALIDATION_FAILED
        result.message = (f"{result.method} returned a trajectory that {what} "
                          f"({result.constraint_set.comparison_set.value}, 1 % tolerance): "
                          f"{'; '.join(failed)}")[:1000]


@dataclass(frozen=True)
class MethodSpec:
    """A planning method as the registry knows it.

    Attributes:
        name: registry name (``trajopt plan --method NAME``).
        summary: one line saying what the method is.
        options_type: a frozen dataclass of options; every field has a default and a docstring entry with units.
        constraint_sets: the constraint sets the method can enforce (its options' ``constraint_set`` values).
        solve: ``solve(robot, task, options) -> Result``; raises only for invalid input.
        holds_limits: True when the method keeps every limit of its set exactly (TOPP-RA, convex TOPP, CasADi,
            ap_plus): an ``ok`` result is then checked by the shared validator at the method boundary, and one
            that fails becomes ``validation_failed``. False for the methods that keep them only approximately
            and are compared after the table's uniform time scaling (the thesis planner at its 5 % convergence
            tolerance, ILA which keeps joint speeds only): their ``ok`` results are held to what no scaling
            changes (via points, position limits), and one that leaves a position limit (the listing checks
            them at its via and rectification points only) becomes ``validation_failed`` too.
    """

    name: str
    summary: str
    options_type: type
    constraint_sets: tuple[ConstraintSet, ...]
    solve: SolveFn
    holds_limits: bool = True

    def run(self, robot, task, options: Any = None) -> Result:
        """Solve ``task`` with these options; a method failure is a Result with its status, never an exception.

        The task's joint points are resolved first: an unreachable or out-of-limit point is invalid input and
        raises. Inside the method, :class:`~trajopt.core.errors.InvalidInputError` raises too; every other
        package error (infeasible limits, no convergence, a solver failure, a path leaving the joint limits)
        becomes a Result with that status and the error's message.

        Raises:
            InvalidInputError, JointLimitError, UnreachablePoseError: the task or the options are wrong.
        """
        from .tasks import Task

        if not isinstance(task, Task):
            raise InvalidInputError(f"method {self.name!r}: the task must be a trajopt.core.tasks.Task "
                                    f"(load_task(FILE), thesis_task()), got {type(task).__name__}")
        if not all(hasattr(robot, a) for a in ("nq", "limits", "inverse_kinematics")):
            raise InvalidInputError(f"method {self.name!r}: the robot must be a trajopt robot (irb6(), "
                                    f"make_robot(NAME), from_urdf(...)), got {type(robot).__name__}")
        options = self.default_options() if options is None else options
        if not isinstance(options, self.options_type):
            raise InvalidInputError(f"method {self.name!r} takes {self.options_type.__name__}, got "
                                    f"{type(options).__name__}")
        cs = ConstraintSet(getattr(options, "constraint_set", self.constraint_sets[0]))
        if cs not in self.constraint_sets:
            raise InvalidInputError(f"method {self.name!r} does not enforce constraint set {cs.value!r}; valid: "
                                    f"{', '.join(c.value for c in self.constraint_sets)}")
        via_q = task.joint_points(robot)
        task.check_obstacles(robot)
        t0 = time.perf_counter()
        try:
            result = self.solve(robot, task, options)
        except InvalidInputError:
            raise
        except TrajoptError as exc:
            if interrupts.requested():  # a solver (IPOPT) caught SIGINT / SIGTERM and gave up: not its failure
                raise KeyboardInterrupt(str(exc)) from exc
            result = Result(self.name, None, cs, status_of(exc), 0.0, time.perf_counter() - t0,
                            message=str(exc), via_points_q=via_q, options=options)
        if interrupts.requested():
            raise KeyboardInterrupt(f"method {self.name} interrupted")
        if result.via_points_q is None:
            result.via_points_q = via_q
        result.obstacles = tuple(task.obstacles)
        if result.options is None:
            result.options = options
        if result.ok and result.trajectory is not None:
            _check_claim(robot, result, self.holds_limits)
        return result

    def default_options(self) -> Any:
        """The options dataclass with every default."""
        return self.options_type()

    def option_fields(self) -> list[dataclasses.Field]:
        """The options that can be set by name (not the internal ones whose name starts with ``_``)."""
        return [f for f in dataclasses.fields(self.options_type) if not f.name.startswith("_") and f.init]

    def make_options(self, values: Mapping[str, Any] | None = None, base: Any = None) -> Any:
        """Options from ``base`` (default: the defaults) with ``values`` replaced, converting strings.

        Raises:
            InvalidInputError: an unknown option name (the message lists the valid ones) or a value that does
                not convert to the option's type.
        """
        base = self.default_options() if base is None else base
        if not values:
            return base
        fields = {f.name: f for f in self.option_fields()}
        unknown = sorted(set(values) - set(fields))
        if unknown:
            raise InvalidInputError(f"method {self.name!r} has no option {', '.join(map(repr, unknown))}; "
                                    f"valid options: {', '.join(fields) or 'none'}")
        hints = typing.get_type_hints(self.options_type)
        converted = {k: convert_option(self.name, k, v, hints[k]) for k, v in values.items()}
        options = dataclasses.replace(base, **converted)
        # the options named here are refused where they do not act, even at their default value
        check_no_inactive(options, getattr(self.options_type, "INACTIVE_RULES", ()), given=converted)
        return options


def status_of(exc: BaseException) -> Status:
    """The status a method's error stands for."""
    if isinstance(exc, InvalidInputError):
        return Status.INVALID_INPUT
    if isinstance(exc, InfeasibleError | JointLimitError | UnreachablePoseError):
        return Status.INFEASIBLE
    if isinstance(exc, ConvergenceError):
        return Status.NOT_CONVERGED
    return Status.SOLVER_FAILED


def convert_option(method: str, name: str, value: Any, tp: Any) -> Any:
    """Convert a value given as text (command line, config file) or Python object to an option's type."""
    optional, inner = optional_of(tp)
    where = f"method {method!r}, option {name!r}"
    if isinstance(value, str) and optional and value.strip().lower() in ("none", ""):
        return None
    if value is None:
        if optional:
            return None
        raise InvalidInputError(f"{where}: a value is required")
    try:
        if inner is bool:
            if isinstance(value, bool):
                return value
            text = str(value).strip().lower()
            if text in ("true", "yes", "1", "on"):
                return True
            if text in ("false", "no", "0", "off"):
                return False
            raise ValueError("not a boolean")
        if inner is int:
            if isinstance(value, bool) or not isinstance(value, int | float | str | np.integer) or (
                    isinstance(value, float) and not value.is_integer()):
                raise ValueError("not an integer")
            return int(value)
        if inner is float:
            if isinstance(value, bool) or not isinstance(value, int | float | str | np.number):
                raise ValueError("not a number")
            x = float(value)
            if not math.isfinite(x):
                raise ValueError("not finite")
            return x
        if isinstance(inner, type) and issubclass(inner, ConstraintSet):
            return ConstraintSet(str(value))
        if inner is str:
            if not isinstance(value, str):
                raise ValueError("not a string")
            return value
    except ValueError as exc:
        shown = (repr(value[:57]) + ("..." if len(value) > 57 else "")) if isinstance(value, str) \
            else describe_value(value)
        reason = str(exc) if len(str(exc)) <= 80 else str(exc)[:77] + "..."
        raise InvalidInputError(f"{where}: cannot read {shown} as {getattr(inner, '__name__', inner)} "
                                f"({reason})") from None
    return value  # arrays, trajectories: passed from Python as they are
