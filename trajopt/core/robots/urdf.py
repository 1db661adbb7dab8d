"""Any serial arm from its URDF, and the UR5 and Franka Panda that the PyPI package ``example-robot-data`` ships.

A URDF gives the tree, the inertias and, per joint, position limits (``lower``/``upper``), a speed limit
(``velocity``) and an effort limit (``effort``: the torque limit of an open chain's motor). It gives no
acceleration limit; pass ``qdd_max_rad_s2`` when a method needs one (the thesis planner's starting bounds).
Continuous joints become revolute joints with position limits +-``CONTINUOUS_LIMIT_RAD`` unless given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InvalidInputError, TrajoptError, fmt_number
from .arm import Arm
from .base import JointLimits
from .coupling import MotorCoupling
from .ik import IkSolver

DEFAULT_GRAVITY_M_S2 = 9.80621  # [m/s^2] the thesis's value (the Fortran's VDG), set explicitly on every model
CONTINUOUS_LIMIT_RAD = 2.0 * math.pi  # [rad] position limits given to a continuous joint (one turn each way)
EXAMPLE_ROBOT_DATA = "example-robot-data"
UR5_URDF = "ur_description/urdf/ur5_robot.urdf"
PANDA_URDF = "panda_description/urdf/panda.urdf"
_UNBOUNDED = {"JointModelRUBX": pin.JointModelRX, "JointModelRUBY": pin.JointModelRY,
              "JointModelRUBZ": pin.JointModelRZ}


def example_robot_data_urdf(relative: str) -> Path:
    """Path of a URDF inside the installed ``example-robot-data`` wheel (``cmeel.prefix/share/...``).

    Raises:
        TrajoptError: the package is not installed or has no such file.
    """
    try:
        dist = metadata.distribution(EXAMPLE_ROBOT_DATA)
    except metadata.PackageNotFoundError:
        raise TrajoptError(f"the URDFs of the UR5 and the Panda come from the PyPI package {EXAMPLE_ROBOT_DATA!r}; "
                           f"install it: pip install {EXAMPLE_ROBOT_DATA}") from None
    path = Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relative}")))
    if not path.is_file():
        raise TrajoptError(f"{EXAMPLE_ROBOT_DATA} {dist.version} has no {relative} (looked at {path})")
    return path


def _bounded(model: pin.Model) -> pin.Model:
    """The model with every continuous (unbounded revolute) joint replaced by a revolute one of the same axis."""
    if all(model.joints[j].shortname() not in (*_UNBOUNDED, "JointModelRevoluteUnboundedUnaligned")
           for j in range(1, model.njoints)):
        return model
    out = pin.Model()
    out.name = model.name
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = jm.shortname()
        if kind in _UNBOUNDED:
            jm = _UNBOUNDED[kind]()
        elif kind == "JointModelRevoluteUnboundedUnaligned":
            jm = pin.JointModelRevoluteUnaligned(*np.asarray(jm.extract().axis, float))
        lo, hi = model.lowerPositionLimit[model.idx_qs[j]], model.upperPositionLimit[model.idx_qs[j]]
        if kind in _UNBOUNDED or kind == "JointModelRevoluteUnboundedUnaligned":
            lo, hi = -CONTINUOUS_LIMIT_RAD, CONTINUOUS_LIMIT_RAD
        jid = out.addJoint(int(model.parents[j]), jm, model.jointPlacements[j], model.names[j],
                           np.atleast_1d(model.effortLimit[model.idx_vs[j]]),
                           np.atleast_1d(model.velocityLimit[model.idx_vs[j]]), np.atleast_1d(lo), np.atleast_1d(hi))
        out.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
    for f in list(model.frames)[1:]:
        out.addFrame(pin.Frame(f.name, f.parentJoint, f.parentFrame, f.placement, f.type, f.inertia))
    return out


def _lock(model: pin.Model, locked_joints: Sequence[str] | Mapping[str, float], path: Path) -> pin.Model:
    if not locked_joints:
        return model
    values = dict(locked_joints) if isinstance(locked_joints, Mapping) else dict.fromkeys(locked_joints, 0.0)
    q_ref = pin.neutral(model)
    ids = []
    for name, value in values.items():
        if not model.existJointName(name):
            raise InvalidInputError(f"{path}: no joint {name!r} to lock; joints: {', '.join(list(model.names)[1:])}")
        jid = int(model.getJointId(name))
        if model.joints[jid].nq != 1:
            raise InvalidInputError(f"{path}: joint {name!r} has {model.joints[jid].nq} coordinates; only "
                                    "one-coordinate joints can be locked at a value")
        q_ref[model.joints[jid].idx_q] = float(value)
        ids.append(jid)
    return pin.buildReducedModel(model, ids, q_ref)


def _limit(name: str, given, from_urdf: np.ndarray | None, n: int, where: str, positive: bool) -> np.ndarray:
    arr = np.array(from_urdf if given is None else given, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InvalidInputError(f"{where}: {name} must have {n} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0.0)):
        bad = int(np.flatnonzero(~np.isfinite(arr) | ((arr <= 0.0) if positive else False))[0])
        raise InvalidInputError(f"{where}: {name}[{bad}] = {fmt_number(arr[bad])} is not a "
                                f"finite{' positive' * positive} "
                                f"limit (the URDF gives none?); pass {name}=")
    return arr


def from_urdf(path: str | Path, *, end_effector: str, name: str | None = None,
              motor_coupling: MotorCoupling | None = None, locked_joints: Sequence[str] | Mapping[str, float] = (),
              gravity_m_s2: float = DEFAULT_GRAVITY_M_S2, q_lower_rad=None, q_upper_rad=None, qd_max_rad_s=None,
              tau_max_nm=None, qdd_max_rad_s2=None, ik_solver: IkSolver | None = None,
              listing_point_zero_rad=None) -> Arm:
    """A serial arm (revolute and prismatic joints) from its URDF file.

    Args:
        path: the URDF file.
        end_effector: name of the hand frame (a URDF link or joint name).
        name: robot name (default: the URDF's robot name).
        motor_coupling: maps from planning coordinates to the tree and the motors of a closed-chain arm
            modelled as a tree (default: identity, an open chain); then every limit must be given.
        locked_joints: joints fixed at 0 (a sequence of names) or at given values (a mapping name -> [rad]/[m]).
        gravity_m_s2: gravity along -z [m/s^2] (default: the thesis's 9.80621; Pinocchio's own default is 9.81).
        q_lower_rad: lower position limits [rad] (or [m]), shape (n,) or a scalar; default: the URDF's.
        q_upper_rad: upper position limits; default: the URDF's.
        qd_max_rad_s: speed limits [rad/s]; default: the URDF's ``velocity``.
        tau_max_nm: motor torque limits [N m]; default: the URDF's ``effort``.
        qdd_max_rad_s2: acceleration limits [rad/s^2]; default: None (a URDF has none).
        ik_solver: an IK solver (default: :class:`~trajopt.core.robots.ik.NumericalIK`).
        listing_point_zero_rad: the planner's listing "point 0" (default: the upper position limits).

    Raises:
        InvalidInputError: unreadable URDF, unknown frame or joint, unsupported joint type, missing limit.
    """
    path = Path(path)
    if not path.is_file():
        what = "is a folder, not a file" if path.is_dir() else "does not exist"
        raise InvalidInputError(f"URDF file {path} {what}")
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise InvalidInputError(f"cannot read URDF {path}: {exc}") from None
    model = _lock(_bounded(model), locked_joints, path)
    if not math.isfinite(gravity_m_s2) or gravity_m_s2 < 0.0:
        raise InvalidInputError(f"gravity_m_s2 must be finite and >= 0, got {gravity_m_s2!r}")
    model.gravity = pin.Motion(np.array([0.0, 0.0, -float(gravity_m_s2)]), np.zeros(3))
    n = model.nv if motor_coupling is None else motor_coupling.n
    where = f"URDF {path.name}"
    given = (q_lower_rad, q_upper_rad, qd_max_rad_s, tau_max_nm)
    if motor_coupling is not None and any(x is None for x in given):
        raise InvalidInputError(f"{where}: with a motor coupling, give q_lower_rad, q_upper_rad, qd_max_rad_s and "
                                "tau_max_nm (the URDF's limits are the tree joints')")
    if model.nq != model.nv:
        raise InvalidInputError(f"{where}: the model has {model.nq} coordinates for {model.nv} speeds; every joint "
                                "must be revolute or prismatic (lock the others)")
    lo = _limit("q_lower_rad", q_lower_rad, model.lowerPositionLimit, n, where, False)
    hi = _limit("q_upper_rad", q_upper_rad, model.upperPositionLimit, n, where, False)
    if np.any(lo >= hi):
        i = int(np.flatnonzero(lo >= hi)[0])
        raise InvalidInputError(f"{where}: joint {i + 1}: lower limit {lo[i]} >= upper limit {hi[i]}")
    qd = _limit("qd_max_rad_s", qd_max_rad_s, model.velocityLimit, n, where, True)
    tau = _limit("tau_max_nm", tau_max_nm, model.effortLimit, n, where, True)
    qdd = None if qdd_max_rad_s2 is None else _limit("qdd_max_rad_s2", qdd_max_rad_s2, None, n, where, True)
    limits = JointLimits(lo, hi, qd, tau, qdd)
    robot_name = name or model.name or path.stem
    return Arm(model, name=robot_name, end_effector=end_effector, limits=limits, coupling=motor_coupling,
               listing_point_zero_rad=listing_point_zero_rad, ik_solver=ik_solver,
               description=f"{robot_name} from {path.name}")


def ur5(**kwargs) -> Arm:
    """The Universal Robots UR5 of ``example-robot-data`` (hand frame ``tool0``; effort 150 x 3 / 28 x 3 N m).

    Keyword arguments go to :func:`from_urdf` (limit overrides, gravity, acceleration limits).
    """
    kwargs.setdefault("end_effector", "tool0")
    return from_urdf(example_robot_data_urdf(UR5_URDF), name="ur5", **kwargs)


def panda(**kwargs) -> Arm:
    """The Franka Emika Panda of ``example-robot-data`` (7 joints, hand frame ``panda_hand_tcp``).

    The two finger joints are locked (closed); effort limits 87 x 4 / 12 x 3 N m.
    Keyword arguments go to :func:`from_urdf` (limit overrides, gravity, acceleration limits).
    """
    kwargs.setdefault("end_effector", "panda_hand_tcp")
    kwargs.setdefault("locked_joints", ("panda_finger_joint1", "panda_finger_joint2"))
    return from_urdf(example_robot_data_urdf(PANDA_URDF), name="panda", **kwargs)
