"""The ASEA IRB-6 of the thesis (appendix B-D) as a Pinocchio model with its parallelogram.

Data: Tables A.2-A.7 of the thesis (seed lines 1497-1691), identical to the Fortran BLOCK DATA (appendix E)
except link 6 Izz = 0.015 kg m^2 (the BLOCK DATA's .615 is an OCR slip, without numerical effect).

The closed chain is modelled as an open tree: chain 1 (six revolute joints, Paul DH of Table A.6) plus the
crank (link 1', angle theta1') and the rod (link 2', angle theta2') hanging on body 1 (Table A.7, as the
Fortran's INITIA and NEWTON do). The loop closure is the linear coupling (appendix C, lines 1684-1690)

    theta1' = theta2 + theta3 - pi,      theta2' = 3 pi - theta3,

so the tree's coordinates are an affine function of the planning coordinates q = (theta1..theta6). The motors
drive u = (theta1, theta2, theta1', theta4, theta5, theta6); the motor torques follow by virtual work,
tau_u = (d q_tree / d u)^T tau_tree, which equals the thesis's Lagrange-multiplier closure (CHAINE/INIT2) to
round-off (tests/test_dynamics.py checks it against a port of NEWTON/CHAINE).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import InvalidInputError
from ..option_types import describe_value, plain_value
from .arm import Arm
from .base import JointLimits
from .coupling import MotorCoupling
from .kinematics_irb6 import Irb6ClosedFormIK, Irb6Geometry
from .urdf import check_gravity_m_s2

GRAVITY_M_S2 = 9.80621  # [m/s^2] the Fortran's VDG (Pinocchio's default is 9.81)

# Table A.2: DH lengths [m] (chain 1: d1 = L1, a2 = L2, a3 = L3, d5 = L5, a6 = L6), and COM lengths Lc [m].
LINK_LENGTHS_M = (0.69, 0.69, 0.67, 0.0, 0.10, 0.20)
COM_LENGTHS_M = (0.345, 0.345, 0.265, 0.0, 0.025, 0.100)
CRANK_LENGTH_M, ROD_LENGTH_M = 0.14, 0.69  # a1', a2'
CRANK_COM_M, ROD_COM_M = 0.35, 0.345  # Lc1', Lc2'
# Table A.3: masses [kg] and principal inertias (Ixx, Iyy, Izz) about the COM in the link's DH frame [kg m^2].
LINK_MASSES_KG = (60.0, 16.0, 12.0, 0.0, 2.75, 4.0)
LINK_INERTIAS_KG_M2 = ((2.2, 2.1, 0.7), (0.06, 0.65, 0.64), (0.05, 0.63, 0.62), (0.0, 0.0, 0.0),
                       (0.006, 0.0015, 0.005), (0.002, 0.015, 0.015))
CRANK_MASS_KG, ROD_MASS_KG = 16.0, 1.75
CRANK_INERTIA_KG_M2, ROD_INERTIA_KG_M2 = (0.05, 0.075, 0.095), (0.0005, 0.07, 0.07)
PAYLOAD_KG = 2.0  # Table A.5: point mass at the tool frame origin (frame 6)
MAX_PAYLOAD_KG = 1000.0  # [kg] beyond it a value is a unit mistake (the arm carries 6 kg)
# Table A.6: DH alpha [rad] of chain 1.
DH_ALPHA_RAD = (math.pi / 2, 0.0, 0.0, math.pi / 2, math.pi / 2, 0.0)
# Table A.4: joint limits.
Q_LOWER_DEG = (-170.0, 50.0, 230.0, 0.0, -180.0, 60.0)
Q_UPPER_DEG = (170.0, 130.0, 295.0, 180.0, 180.0, 120.0)
QD_MAX_RAD_S = (1.75,) * 6
TAU_MAX_NM = (150.0, 300.0, 300.0, 50.0, 25.0, 25.0)
# BLOCK DATA's ADM: the approximation of the maximum joint acceleration the planner starts from [rad/s^2].
QDD_MAX_RAD_S2 = (6.5,) * 6
# The BLOCK DATA's upper limits [rad] (theta5 up to 360 deg there); the listing's STEP1 reads them as a
# Cartesian "point 0" (see trajopt.planner and the oracle README).
BLOCK_DATA_UPPER_LIMITS_RAD = tuple(math.radians(x) for x in (170.0, 130.0, 295.0, 180.0, 360.0, 120.0))
BLOCK_DATA_LOWER_LIMITS_RAD = tuple(math.radians(x) for x in (-170.0, 50.0, 230.0, 0.0, 0.0, 60.0))
MOTOR_NAMES = ("theta1", "theta2", "theta1'", "theta4", "theta5", "theta6")
# G of appendix C: hand frame X = T G.
HAND_IN_FRAME6_ROTATION = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


def _dh_offset(d: float, a: float, alpha: float) -> pin.SE3:
    """Tz(d) Tx(a) Rx(alpha): frame i in the frame of joint i (which is frame i-1 rotated by theta_i)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    R = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    return pin.SE3(R, np.array([a, 0.0, d]))


def _link_inertia(mass: float, com_in_link: np.ndarray, diag: tuple[float, float, float]) -> pin.Inertia:
    return pin.Inertia(mass, np.asarray(com_in_link, dtype=float), np.diag(np.asarray(diag, dtype=float)))


def build_model(gravity_m_s2: float = GRAVITY_M_S2, payload_kg: float = PAYLOAD_KG) -> pin.Model:
    """The IRB-6's Pinocchio tree: chain 1 (theta1..theta6, Table A.6), then crank and rod on body 1 (Table A.7).

    Args:
        gravity_m_s2: gravity [m/s^2] along -z (the Fortran's VDG = 9.80621).
        payload_kg: point mass at the origin of frame 6 [kg] (Table A.5: 2 kg).
    """
    model = pin.Model()
    model.name = "asea_irb6"
    model.gravity = pin.Motion(np.array([0.0, 0.0, -float(gravity_m_s2)]), np.zeros(3))
    L = LINK_LENGTHS_M
    d = (L[0], 0.0, 0.0, 0.0, L[4], 0.0)
    a = (0.0, L[1], L[2], 0.0, 0.0, L[5])
    # COM in link frame i (the Fortran's INITIA: (Lc - L) along the link's DH offset direction).
    com_dir = (np.array([0, 1.0, 0]), np.array([1.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]),
               np.array([0, 1.0, 0]), np.array([1.0, 0, 0]))
    parent, placement = 0, pin.SE3.Identity()
    joint_ids = []
    for i in range(6):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"theta{i + 1}")
        offset = _dh_offset(d[i], a[i], DH_ALPHA_RAD[i])
        com = (COM_LENGTHS_M[i] - L[i]) * com_dir[i]
        model.appendBodyToJoint(jid, offset.act(_link_inertia(LINK_MASSES_KG[i], com,
                                                               LINK_INERTIAS_KG_M2[i])), pin.SE3.Identity())
        model.addFrame(pin.Frame(f"link{i + 1}", jid, 0, offset, pin.FrameType.OP_FRAME))
        joint_ids.append(jid)
        parent, placement = jid, offset
    # payload: point mass at the origin of frame 6.
    frame6 = _dh_offset(d[5], a[5], DH_ALPHA_RAD[5])
    model.appendBodyToJoint(joint_ids[5], pin.Inertia(float(payload_kg), frame6.translation.copy(),
                                                      np.zeros((3, 3))), pin.SE3.Identity())
    hand = frame6 * pin.SE3(HAND_IN_FRAME6_ROTATION, np.zeros(3))
    model.addFrame(pin.Frame("hand", joint_ids[5], 0, hand, pin.FrameType.OP_FRAME))
    # chain 2 (Table A.7): crank about the axis of joint 2 (placement = frame 1), rod at the crank's end.
    frame1 = _dh_offset(d[0], a[0], DH_ALPHA_RAD[0])
    crank = model.addJoint(joint_ids[0], pin.JointModelRZ(), frame1, "theta1p")
    crank_end = _dh_offset(0.0, CRANK_LENGTH_M, 0.0)
    model.appendBodyToJoint(crank, crank_end.act(_link_inertia(
        CRANK_MASS_KG, np.array([CRANK_COM_M - CRANK_LENGTH_M, 0, 0]), CRANK_INERTIA_KG_M2)), pin.SE3.Identity())
    rod = model.addJoint(crank, pin.JointModelRZ(), crank_end, "theta2p")
    rod_end = _dh_offset(0.0, ROD_LENGTH_M, 0.0)
    model.appendBodyToJoint(rod, rod_end.act(_link_inertia(
        ROD_MASS_KG, np.array([ROD_COM_M - ROD_LENGTH_M, 0, 0]), ROD_INERTIA_KG_M2)), pin.SE3.Identity())
    model.lowerPositionLimit = np.full(model.nq, -10.0)
    model.upperPositionLimit = np.full(model.nq, 10.0)
    return model


def parallelogram_coupling() -> MotorCoupling:
    """The parallelogram's loop closure (appendix C) as a motor coupling of the 8-joint tree.

    Tree coordinates (theta1..theta6, theta1', theta2') = C q + offset with theta1' = theta2 + theta3 - pi and
    theta2' = 3 pi - theta3; the motors drive u = (theta1, theta2, theta1', theta4, theta5, theta6).
    """
    C = np.zeros((8, 6))
    C[:6, :6] = np.eye(6)
    C[6, 1], C[6, 2] = 1.0, 1.0  # theta1' = theta2 + theta3 - pi
    C[7, 2] = -1.0  # theta2' = 3 pi - theta3
    offset = np.zeros(8)
    offset[6], offset[7] = -math.pi, 3.0 * math.pi
    M = np.eye(6)
    M[2] = [0.0, 1.0, 1.0, 0.0, 0.0, 0.0]  # motor 3 angle theta1' = theta2 + theta3 - pi
    return MotorCoupling(C, offset, M, np.array([0.0, 0.0, -math.pi, 0.0, 0.0, 0.0]), MOTOR_NAMES)


def irb6(gravity_m_s2: float = GRAVITY_M_S2, payload_kg: float = PAYLOAD_KG) -> Arm:
    """The ASEA IRB-6 of the thesis: its tree, the parallelogram coupling, Table A.4's limits, closed-form IK.

    Planning coordinates ``q`` = (theta1..theta6) [rad] of chain 1 (Table A.6); the motors drive
    (theta1, theta2, theta1', theta4, theta5, theta6) with the torque limits of Table A.4.

    Args:
        gravity_m_s2: gravity [m/s^2] (the thesis: 9.80621).
        payload_kg: point mass at the tool frame origin [kg] (Table A.5: 2 kg).
    """
    check_gravity_m_s2(gravity_m_s2)
    m = plain_value(payload_kg, float)
    if not (isinstance(m, float) and math.isfinite(m) and 0.0 <= m <= MAX_PAYLOAD_KG):
        raise InvalidInputError(f"payload_kg must be a mass in [0, {MAX_PAYLOAD_KG:g}] kg (Table A.5: 2 kg), got "
                                f"{describe_value(payload_kg)}")
    limits = JointLimits(np.radians(Q_LOWER_DEG), np.radians(Q_UPPER_DEG), np.array(QD_MAX_RAD_S),
                         np.array(TAU_MAX_NM), np.array(QDD_MAX_RAD_S2))
    geometry = Irb6Geometry(*[LINK_LENGTHS_M[i] for i in (0, 1, 2, 4, 5)])
    description = (f"ASEA IRB-6: chain 1 + crank + rod, payload {float(payload_kg):g} kg")
    return Arm(build_model(gravity_m_s2, payload_kg), name="irb6", end_effector="hand", limits=limits,
               coupling=parallelogram_coupling(), joint_names=tuple(f"theta{i + 1}" for i in range(6)),
               listing_point_zero_rad=np.array(BLOCK_DATA_UPPER_LIMITS_RAD), ik_solver=Irb6ClosedFormIK(geometry),
               description=description)
