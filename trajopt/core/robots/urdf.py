"""Any serial arm from its URDF, and the UR5 and Franka Panda that the PyPI package ``example-robot-data`` ships.

A URDF gives the tree, the inertias and, per joint, position limits (``lower``/``upper``), a speed limit
(``velocity``) and an effort limit (``effort``: the torque limit of an open chain's motor). It gives no
acceleration limit; pass ``qdd_max_rad_s2`` when a method needs one (the thesis planner's starting bounds).
Continuous joints become revolute joints with position limits +-``CONTINUOUS_LIMIT_RAD`` unless given.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from importlib import metadata
from numbers import Real
from os import PathLike
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InvalidInputError, TrajoptError, fmt_number
from ..option_types import describe_value, plain_value
from .arm import Arm
from .base import JointLimits
from .coupling import MotorCoupling
from .ik import IkSolver

DEFAULT_GRAVITY_M_S2 = 9.80621  # [m/s^2] the thesis's value (the Fortran's VDG), set explicitly on every model
MAX_GRAVITY_M_S2 = 1000.0  # [m/s^2] about 100 g: beyond it a value is a unit mistake (and 1e300 overflows the torques)
CONTINUOUS_LIMIT_RAD = 2.0 * math.pi  # [rad] position limits given to a continuous joint (one turn each way)
EXAMPLE_ROBOT_DATA = "example-robot-data"
UR5_URDF = "ur_description/urdf/ur5_robot.urdf"
PANDA_URDF = "panda_description/urdf/panda.urdf"
INERTIA_EIGEN_TOLERANCE = 1e-6  # relative: a link's rotational inertia may have eigenvalues down to -1e-6 x its largest
MAX_URDF_NUMBER = 1e9  # magnitude of any URDF number (m, kg, kg m^2, N m, rad/s): beyond, a unit mistake or garbage
SINGULAR_INERTIA_RATIO = 1e-10  # smallest / largest eigenvalue of M(q) below which a joint moves nothing
# (element path under <link> / <joint>, attributes): the numbers urdfdom parses there. On a bad number in <inertial>
# it drops the link's inertia with a message on stderr and goes on (the link becomes massless), so each is checked
# here first; other elements (<gazebo>, <transmission>, ...) are not urdfdom's and are left alone
_NUMBERS = {"link": {"inertial/origin": ("xyz", "rpy"), "inertial/mass": ("value",),
                     "inertial/inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), "visual/origin": ("xyz", "rpy"),
                     "collision/origin": ("xyz", "rpy")},
            "joint": {"origin": ("xyz", "rpy"), "axis": ("xyz",), "limit": ("lower", "upper", "effort", "velocity"),
                      "dynamics": ("damping", "friction")}}
_INERTIA = _NUMBERS["link"]["inertial/inertia"]
_MOVING = ("revolute", "continuous", "prismatic")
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
            # (its axis is not exposed in Python: the angular part of its motion subspace is the axis)
            data = jm.createData()
            jm.calc(data, np.array([1.0, 0.0]))
            jm = pin.JointModelRevoluteUnaligned(*np.asarray(data.S, float).ravel()[3:6])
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


def _numbers_of(root, path: Path):
    """(who, element, attribute, raw text or None) of every number urdfdom reads (``_NUMBERS``)."""
    for kind, paths in _NUMBERS.items():
        for owner in root.findall(kind):
            who = f'URDF {path.name}: {kind} "{owner.get("name")}"'
            for sub, attrs in paths.items():
                for el in owner.findall(sub):
                    for attr in attrs:
                        yield who, el, attr, el.get(attr)


def _number(raw: str | None) -> float:
    """A URDF attribute as a number (NaN when absent or not one: refused by :func:`_check_numbers` first)."""
    try:
        return float(raw) if raw is not None else math.nan
    except ValueError:
        return math.nan


def _check_numbers(path: Path, text: str) -> None:
    """Every number urdfdom reads is finite; masses are >= 0, inertias positive semi-definite, axes non-zero.

    Raises:
        InvalidInputError: naming the link or joint, the element and the value.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InvalidInputError(f"cannot read URDF {path}: not XML ({exc})") from None
    for who, el, attr, raw in _numbers_of(root, path):
        if raw is None:
            if el.tag == "inertia":
                raise InvalidInputError(f"{who}: <inertia> has no {attr}; give all six of ixx, ixy, ixz, iyy, iyz, izz")
            continue
        vector = attr in ("xyz", "rpy")
        try:
            # urdfdom refuses a single number followed by blanks ("1 " is not a float to it; it then drops that link's
            # inertia and goes on), though it takes leading ones
            values = [float(x) for x in raw.split()] if vector or raw == raw.rstrip() else [math.nan]
        except ValueError:
            values = [math.nan]
        if len(values) != (3 if vector else 1) or not all(math.isfinite(v) and abs(v) <= MAX_URDF_NUMBER
                                                          for v in values):
            raise InvalidInputError(f"{who}: <{el.tag} {attr}=\"{raw}\"> is not "
                                    + ("three finite numbers" if vector else "a finite number")
                                    + f" of magnitude at most {MAX_URDF_NUMBER:g}")
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass = inertial.find("mass")
        if mass is not None and float(mass.get("value", "0")) < 0.0:
            raise InvalidInputError(f'URDF {path.name}: link "{link.get("name")}": mass {mass.get("value")} kg is '
                                    "negative")
        inertia = inertial.find("inertia")
        if inertia is not None:
            v = {k: float(inertia.get(k, "nan")) for k in _INERTIA}  # all six present (checked above)
            matrix = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                               [v["ixz"], v["iyz"], v["izz"]]])
            eig = np.linalg.eigvalsh(matrix)
            if eig[0] < -INERTIA_EIGEN_TOLERANCE * max(abs(eig[-1]), abs(eig[0])):
                raise InvalidInputError(f'URDF {path.name}: link "{link.get("name")}": its rotational inertia has a '
                                        f"negative eigenvalue ({fmt_number(float(eig[0]))} kg m^2): not a physical "
                                        "body; correct ixx..izz")
    for joint in root.findall("joint"):
        if joint.get("type") in ("revolute", "prismatic") and joint.find("limit") is None:
            raise InvalidInputError(f'URDF {path.name}: joint "{joint.get("name")}": a {joint.get("type")} joint needs '
                                    '<limit lower="..." upper="..." effort="..." velocity="...">')
        limit = joint.find("limit")
        for attr in ("effort", "velocity"):  # (Pinocchio's own words for a negative one name no joint)
            if limit is not None and _number(limit.get(attr)) < 0.0:
                raise InvalidInputError(f'URDF {path.name}: joint "{joint.get("name")}": <limit {attr}="'
                                        f'{limit.get(attr)}"> is negative; a limit is a magnitude >= 0')
        axis = joint.find("axis")
        if joint.get("type") in _MOVING and axis is not None and axis.get("xyz") is not None:
            if not any(float(x) != 0.0 for x in axis.get("xyz", "").split()):
                raise InvalidInputError(f'URDF {path.name}: joint "{joint.get("name")}": <axis xyz="{axis.get("xyz")}">'
                                        " has zero length; give the joint's direction")


def _check_moves_mass(arm: Arm, where: str) -> None:
    """M(q) in planning coordinates, at the middle of the limits, must be positive definite.

    Otherwise some joint moves no mass or inertia: its torque is zero whatever its speed, and the torque limits do
    not bound its motion (the time-optimal problem has no solution).
    """
    q = 0.5 * (np.asarray(arm.limits.q_lower_rad, float) + np.asarray(arm.limits.q_upper_rad, float))
    qt = arm.tree_from_q @ q + arm.tree_offset
    m_tree = pin.crba(arm.model, arm.model.createData(), qt)
    m_tree = np.triu(m_tree) + np.triu(m_tree, 1).T
    c = np.asarray(arm.tree_from_q, float)
    m_q = c.T @ m_tree @ c
    if not np.all(np.isfinite(m_q)):
        raise InvalidInputError(f"{where}: the joint-space inertia matrix is not finite at the middle of the limits; "
                                "check the magnitudes of the masses, inertias and lengths")
    eig, vec = np.linalg.eigh(m_q)
    if eig[0] <= SINGULAR_INERTIA_RATIO * max(eig[-1], 0.0) or eig[-1] <= 0.0:
        i = int(np.argmax(np.abs(vec[:, 0])))
        raise InvalidInputError(f"{where}: joint {i + 1} ({arm.joint_names[i]}) moves no mass or inertia (the joint-"
                                "space inertia matrix is singular at the middle of the limits), so its torque limit "
                                "does not bound its motion; give its links inertias in the URDF, or lock it")


def _lock(model: pin.Model, locked_joints: Sequence[str] | Mapping[str, float], path: Path) -> pin.Model:
    if not locked_joints:
        return model
    if isinstance(locked_joints, str):
        locked_joints = (locked_joints,)
    values = dict(locked_joints) if isinstance(locked_joints, Mapping) else dict.fromkeys(locked_joints, 0.0)
    q_ref = pin.neutral(model)
    ids: list[int] = []
    for name, value in values.items():
        if not isinstance(name, str):
            raise InvalidInputError(f"{path}: locked_joints holds {name!r}; give joint names (or a mapping of joint "
                                    "names to values [rad] or [m])")
        if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
            raise InvalidInputError(f"{path}: joint {name!r} locked at {value!r}: give a finite number [rad] or [m]")
        if not model.existJointName(name):
            raise InvalidInputError(f"{path}: no joint {name!r} to lock; joints: {', '.join(list(model.names)[1:])}")
        jid = int(model.getJointId(name))
        if model.joints[jid].nq != 1:
            raise InvalidInputError(f"{path}: joint {name!r} has {model.joints[jid].nq} coordinates; only "
                                    "one-coordinate joints can be locked at a value")
        iq = model.joints[jid].idx_q
        lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        if not lo <= float(value) <= hi:
            raise InvalidInputError(f"{path}: joint {name!r} locked at {fmt_number(float(value))}, outside its limits "
                                    f"[{fmt_number(lo)}, {fmt_number(hi)}]")
        q_ref[iq] = float(value)
        ids.append(jid)
    return pin.buildReducedModel(model, ids, q_ref)


URDF_LIMIT_ATTRIBUTES = {"q_lower_rad": "lower", "q_upper_rad": "upper", "qd_max_rad_s": "velocity",
                         "tau_max_nm": "effort"}  # the <limit> attribute each limit comes from


def _limit(name: str, given, from_urdf: np.ndarray | None, n: int, where: str, positive: bool,
           joint_names: Sequence[str] = ()) -> np.ndarray:
    try:
        arr = np.array(from_urdf if given is None else given, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{where}: {name} must be numbers, got {given!r:.80}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InvalidInputError(f"{where}: {name} must have {n} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0.0)):
        bad = int(np.flatnonzero(~np.isfinite(arr) | ((arr <= 0.0) if positive else False))[0])
        joint = f"joint {bad + 1}" + (f" ({joint_names[bad]})" if len(joint_names) == n else "")
        kind = f"finite{' positive' * positive}"
        if given is None:
            raise InvalidInputError(f"{where}: {joint}: its <limit {URDF_LIMIT_ATTRIBUTES.get(name, name)}> is "
                                    f"{fmt_number(arr[bad])}, not a {kind} limit; give one in the URDF (or {name} "
                                    f"to from_urdf)")
        raise InvalidInputError(f"{where}: {name} of {joint} is {fmt_number(arr[bad])}, not a {kind} limit")
    return arr


def _check_serial(model: pin.Model, end_effector: str, where: str) -> None:
    """Every movable joint lies on the chain from the base to the hand frame (a serial arm, not a tree).

    A joint of another branch (a second arm, a gripper finger) does not move the hand: its coordinate would be planned
    and its torques checked, but no via pose fixes it. Locking it (``locked_joints``) keeps the arm. Without a hand
    frame of that name, :class:`~trajopt.core.robots.arm.Arm` says so.
    """
    if not model.existFrame(end_effector):
        return
    chain, j = set(), int(model.frames[model.getFrameId(end_effector)].parentJoint)
    while j > 0:
        chain.add(j)
        j = int(model.parents[j])
    off = [str(model.names[j]) for j in range(1, model.njoints) if j not in chain]
    if off:
        raise InvalidInputError(f"{where}: joint{'s' * (len(off) > 1)} {', '.join(off[:6])}"
                                f"{' ...' if len(off) > 6 else ''} not on the chain from the base to "
                                f"{end_effector!r}: a serial arm is planned; lock {'them' if len(off) > 1 else 'it'} "
                                "(from_urdf's locked_joints) or remove the branch from the URDF")


def check_gravity_m_s2(gravity_m_s2) -> None:
    """Refuse a gravity [m/s^2] that is not a finite number in [0, MAX_GRAVITY_M_S2]."""
    g = plain_value(gravity_m_s2, float)
    if not (isinstance(g, float) and math.isfinite(g) and 0.0 <= g <= MAX_GRAVITY_M_S2):
        raise InvalidInputError(f"gravity_m_s2 must be a number in [0, {MAX_GRAVITY_M_S2:g}] m/s^2 (along -z), got "
                                f"{describe_value(gravity_m_s2)}")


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
    if not isinstance(path, (str, PathLike)):
        raise InvalidInputError(f"URDF path must be a file name, got {path!r:.80}")
    if not isinstance(end_effector, str) or (name is not None and not isinstance(name, str)):
        raise InvalidInputError(f"end_effector and name must be strings, got {end_effector!r:.40} and {name!r:.40}")
    check_gravity_m_s2(gravity_m_s2)
    if motor_coupling is not None and not isinstance(motor_coupling, MotorCoupling):
        raise InvalidInputError(f"motor_coupling must be a trajopt.core.robots.MotorCoupling or None, got "
                                f"{type(motor_coupling).__name__}")
    if not isinstance(locked_joints, str | Sequence | Mapping):
        raise InvalidInputError(f"locked_joints must be joint names or a mapping of joint names to values [rad] or "
                                f"[m], got {type(locked_joints).__name__}")
    if ik_solver is not None and not all(callable(getattr(ik_solver, a, None)) for a in ("solve", "listing_solve")):
        raise InvalidInputError(f"ik_solver must be an IK solver (solve and listing_solve methods, e.g. "
                                f"trajopt.core.robots.NumericalIK()) or None, got {type(ik_solver).__name__}")
    path = Path(path)
    if not path.is_file():
        what = "is a folder, not a file" if path.is_dir() else "does not exist"
        raise InvalidInputError(f"URDF file {path} {what}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"cannot read URDF {path}: {exc}") from None
    _check_numbers(path, text)
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise InvalidInputError(f"cannot read URDF {path}: {exc}") from None
    model = _lock(_bounded(model), locked_joints, path)
    model.gravity = pin.Motion(np.array([0.0, 0.0, -float(gravity_m_s2)]), np.zeros(3))
    n = model.nv if motor_coupling is None else motor_coupling.n
    where = f"URDF {path.name}"
    given = (q_lower_rad, q_upper_rad, qd_max_rad_s, tau_max_nm)
    if motor_coupling is not None and any(x is None for x in given):
        raise InvalidInputError(f"{where}: with a motor coupling, give q_lower_rad, q_upper_rad, qd_max_rad_s and "
                                "tau_max_nm (the URDF's limits are the tree joints')")
    if model.nv == 0:
        raise InvalidInputError(f"{where}: no movable joint (every joint is fixed or locked)")
    if model.nq != model.nv:
        raise InvalidInputError(f"{where}: the model has {model.nq} coordinates for {model.nv} speeds; every joint "
                                "must be revolute or prismatic (lock the others)")
    if motor_coupling is None:
        _check_serial(model, end_effector, where)
    names = [str(model.names[j]) for j in range(1, model.njoints)] if motor_coupling is None else []
    lo = _limit("q_lower_rad", q_lower_rad, model.lowerPositionLimit, n, where, False, names)
    hi = _limit("q_upper_rad", q_upper_rad, model.upperPositionLimit, n, where, False, names)
    if np.any(lo >= hi):
        i = int(np.flatnonzero(lo >= hi)[0])
        raise InvalidInputError(f"{where}: joint {i + 1}: lower limit {fmt_number(lo[i])} >= upper limit "
                                f"{fmt_number(hi[i])}")
    qd = _limit("qd_max_rad_s", qd_max_rad_s, model.velocityLimit, n, where, True, names)
    tau = _limit("tau_max_nm", tau_max_nm, model.effortLimit, n, where, True, names)
    qdd = None if qdd_max_rad_s2 is None else _limit("qdd_max_rad_s2", qdd_max_rad_s2, None, n, where, True, names)
    limits = JointLimits(lo, hi, qd, tau, qdd)
    robot_name = name or model.name or path.stem
    arm = Arm(model, name=robot_name, end_effector=end_effector, limits=limits, coupling=motor_coupling,
              listing_point_zero_rad=listing_point_zero_rad, ik_solver=ik_solver,
              description=f"{robot_name} from {path.name}")
    _check_moves_mass(arm, where)
    return arm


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
