"""Robot models: the interface planners need, and the thesis's ASEA IRB-6."""

from .base import JointLimits, SerialRobot
from .irb6 import Irb6, irb6

ROBOTS = {"irb6": irb6}


def make_robot(name: str):
    """Build a robot by name (see ``ROBOTS``)."""
    from ..errors import InvalidInputError

    try:
        return ROBOTS[name]()
    except KeyError:
        raise InvalidInputError(f"unknown robot {name!r}; valid names: {sorted(ROBOTS)}") from None


__all__ = ["JointLimits", "SerialRobot", "Irb6", "irb6", "make_robot", "ROBOTS"]
