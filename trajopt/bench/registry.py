"""The method registry: every planning method by name, for ``trajopt plan``, ``reproduce``, sweeps and suites.

The specs live next to their code (:mod:`trajopt.planner.method`, :mod:`baselines.methods`); this module only
collects them. ``solve(name, robot, task, options)`` runs one; an unknown name or option is an
:class:`~trajopt.core.errors.InvalidInputError` listing the valid ones.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from baselines.methods import METHODS as BASELINE_METHODS

from ..core.errors import InvalidInputError
from ..core.methods import MethodSpec
from ..core.option_types import describe_value
from ..core.result import Result
from ..planner.method import AP
from ..planner.plus.method import AP_PLUS

METHODS: dict[str, MethodSpec] = {spec.name: spec for spec in (AP, AP_PLUS, *BASELINE_METHODS)}


def get_method(name: str) -> MethodSpec:
    """The spec of the method called ``name``."""
    spec = METHODS.get(name) if isinstance(name, str) else None
    if spec is None:
        shown = f"{name!r:.40}" if isinstance(name, str) else describe_value(name)
        raise InvalidInputError(f"unknown method {shown}; valid methods: {', '.join(METHODS)}")
    return spec


def methods_with_option(option: str) -> list[str]:
    """The names of the methods that have an option called ``option`` (for messages naming where it applies)."""
    return [m.name for m in METHODS.values() if option in {f.name for f in m.option_fields()}]


def make_options(name: str, values: Mapping[str, Any] | None = None) -> Any:
    """The options of method ``name`` with ``values`` (text or Python values) replacing the defaults."""
    return get_method(name).make_options(values)


def solve(name: str, robot, task, options: Any = None) -> Result:
    """Run method ``name`` on ``task`` (``options``: its options dataclass or a mapping of option values)."""
    spec = get_method(name)
    if options is None or isinstance(options, Mapping):
        options = spec.make_options(options)
    return spec.run(robot, task, options)


def describe() -> str:
    """The registry as text: name, constraint sets, options with defaults (``trajopt methods``)."""
    lines = []
    for spec in METHODS.values():
        lines.append(f"{spec.name}: {spec.summary}")
        lines.append(f"  constraint sets: {', '.join(c.value for c in spec.constraint_sets)}")
        defaults = spec.default_options()
        for f in spec.option_fields():
            value = getattr(defaults, f.name)
            shown = value.value if hasattr(value, "value") else value
            lines.append(f"  --option {f.name}={shown}")
    return "\n".join(lines)


__all__ = ["METHODS", "MethodSpec", "describe", "get_method", "make_options", "solve"]
