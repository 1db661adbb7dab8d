"""Robot models: one robot type (:class:`Arm`) for every arm; the thesis's IRB-6 and URDF arms are instances."""

from collections.abc import Callable

from .arm import Arm
from .base import JointLimits, SerialRobot
from .coupling import MotorCoupling
from .ik import IkSolver, NumericalIK
from .irb6 import irb6
from .urdf import example_robot_data_urdf, from_urdf, panda, ur5

ROBOTS: dict[str, Callable[[], Arm]] = {"irb6": irb6, "ur5": ur5, "panda": panda}


def make_robot(name: str) -> Arm:
    """Build a robot by name (see ``ROBOTS``)."""
    from ..errors import InvalidInputError

    factory = ROBOTS.get(name) if isinstance(name, str) else None
    if factory is None:
        shown = f"{name!r:.40}" if isinstance(name, str) else f"a {type(name).__name__}"
        raise InvalidInputError(f"unknown robot {shown}; valid names: {', '.join(sorted(ROBOTS))}")
    return factory()


__all__ = ["Arm", "IkSolver", "JointLimits", "MotorCoupling", "NumericalIK", "SerialRobot", "ROBOTS",
           "example_robot_data_urdf", "from_urdf", "irb6", "make_robot", "panda", "ur5"]
