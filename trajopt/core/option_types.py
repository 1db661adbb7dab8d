"""The scalar fields of an options dataclass built in Python: each of its annotated type, numpy scalars made plain.

An options class (``PlannerOptions``, ``ApPlusOptions``, ``IlaOptions``, ``ToppOptions``, ``CasadiOptions``) calls
:func:`check_field_types` first in its ``__post_init__``, so that its own range checks compare numbers, not text:
``PlannerOptions(epsilon="0.1")`` is refused naming the option (it raised the ``TypeError`` of ``"0.1" <= 1.0``),
``keep_position_limits="no"`` is refused rather than read as true, and ``np.float64(-1.0)`` becomes ``-1.0`` before
any message shows it. Text is converted only on the way in from a command line or a config file
(:func:`trajopt.core.methods.convert_option`); a Python caller passes numbers.

Each class also lists the options that act only in some configurations (:class:`Inactive` rules, checked by
:func:`check_no_inactive`): ``knot_refinements = 2`` with ``knot_programme = false`` was accepted and ignored.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import types
import typing
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from .errors import InvalidInputError, fmt_number, fmt_values

KINDS: dict[type, str] = {bool: "true or false", int: "an integer", float: "a number", str: "a text"}
_BAD = object()


def optional_of(tp: Any) -> tuple[bool, Any]:
    """(True, X) for a type hint ``X | None``, else (False, the hint)."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) < len(typing.get_args(tp)) and len(args) == 1:
            return True, args[0]
    return False, tp


@functools.cache
def scalar_fields(cls: type) -> tuple[tuple[str, type, bool], ...]:
    """(name, kind, optional) of the fields of ``cls`` annotated bool, int, float, str or a class (or one | None)."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        optional, tp = optional_of(hints.get(f.name))
        if tp in KINDS or (isinstance(tp, type) and tp not in (Any, object) and not issubclass(tp, enum.Enum)):
            out.append((f.name, tp, optional))  # an enum's own constructor reads its text (ConstraintSet("torque"))
    return tuple(out)


def plain_value(value: Any, kind: type) -> Any:
    """``value`` as a plain Python ``kind``, or ``_BAD`` when it is not one (a bool is not a number here)."""
    if kind is bool:
        return bool(value) if isinstance(value, bool | np.bool_) else _BAD
    if isinstance(value, bool | np.bool_):
        return _BAD
    if kind is int:
        if isinstance(value, int | np.integer):
            return int(value)
        if isinstance(value, float | np.floating) and math.isfinite(value) and float(value).is_integer():
            return int(value)
        return _BAD
    if kind is float:
        return float(value) if isinstance(value, int | float | np.integer | np.floating) else _BAD
    if kind is str:
        return str(value) if isinstance(value, str) else _BAD
    return value if isinstance(value, kind) else _BAD  # a class: a Trajectory


def describe_value(value: Any) -> str:
    """A value as a message shows it: numbers plain and rounded, text quoted and short, other objects by type."""
    if value is None:
        return "None"
    if isinstance(value, str):
        return f"the text {value[:40]!r}" + ("..." if len(value) > 40 else "")
    if isinstance(value, bool | np.bool_ | int | float | np.integer | np.floating):
        return fmt_number(value)
    if isinstance(value, list | tuple) or (isinstance(value, np.ndarray) and value.ndim == 1):
        try:
            return fmt_values(value)
        except (TypeError, ValueError):
            pass
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape}"
    return f"a {type(value).__name__}"


def check_field_types(options: Any) -> None:
    """Refuse a scalar field of the wrong type, naming the options class and the option; make numpy scalars plain.

    Raises:
        InvalidInputError: e.g. ``PlannerOptions: option epsilon must be a number, got the text '0.1'``.
    """
    cls: Any = type(options)
    for name, kind, optional in scalar_fields(cls):
        value = getattr(options, name)
        if value is None and optional:
            continue
        plain = plain_value(value, kind)
        if plain is _BAD:
            wanted = KINDS.get(kind) or f"a {kind.__module__}.{kind.__name__}"
            raise InvalidInputError(f"{type(options).__name__}: option {name} must be {wanted}"
                                    f"{' or None' if optional else ''}, got {describe_value(value)}")
        if plain is not value:
            object.__setattr__(options, name, plain)


@dataclasses.dataclass(frozen=True)
class Inactive:
    """Options of a class that act only when ``active(options)`` holds.

    Attributes:
        names: the options.
        active: whether they act, given the options object.
        unless: what makes them act, as the message says it (``"knot_programme = true"``).
        false_is_off: a bool option set to false switches its feature off, which is accepted where the feature
            does not act; False where false chooses a mode instead (``free_orientation``).
    """

    names: tuple[str, ...]
    active: Callable[[Any], bool]
    unless: str
    false_is_off: bool = True  # false switches the option's feature off (accepted where it does not act)


def check_no_inactive(options: Any, rules: tuple[Inactive, ...], given: Iterable[str] | None = None) -> None:
    """Refuse an option set to something it cannot do: a value other than its default where it has no effect.

    Switching off what is already off is accepted (a bool option set to false where it does not act: the ablation
    rows name every improvement they switch off). Called by the options classes after their own checks, and by
    :meth:`~trajopt.core.methods.MethodSpec.make_options` with ``given``, the options a command line or a config
    file named: those are refused where they do not act even at their default value (``knot_programme = true``
    with ``dynamic_via_speeds = false``), which the class alone cannot tell from an option left out.

    Raises:
        InvalidInputError: e.g. ``ApPlusOptions: knot_refinements = 2 has no effect unless knot_programme = true
            and dynamic_via_speeds = true; drop the option or set that``.
    """
    defaults = {f.name: f.default for f in dataclasses.fields(options)}
    named = set(given or ())
    for rule in rules:
        if rule.active(options):
            continue
        for name in rule.names:
            value, default = getattr(options, name), defaults[name]
            if value is False and rule.false_is_off:
                continue
            if name not in named and (value is default or (_is_scalar(value) and value == default)):
                continue
            raise InvalidInputError(f"{type(options).__name__}: {name} = {_as_written(value)} has no effect unless "
                                    f"{rule.unless}; drop the option or set that")


def _is_scalar(value: Any) -> bool:
    return isinstance(value, bool | int | float | str | enum.Enum) or value is None


def _as_written(value: Any) -> str:
    """A value as a task file or ``-o`` writes it: ``true``, ``'fallback'``, ``2``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    return describe_value(value)
