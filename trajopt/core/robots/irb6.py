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

from ..errors import check_vector
from .base import JointLimits
from .kinematics_irb6 import Irb6Geometry, inverse_kinematics_irb6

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
# G of appendix C: hand frame X = T G.
HAND_IN_FRAME6_ROTATION = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


def _dh_offset(d: float, a: float, alpha: float) -> pin.SE3:
    """Tz(d) Tx(a) Rx(alpha): frame i in the frame of joint i (which is frame i-1 rotated by theta_i)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    R = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    return pin.SE3(R, np.array([a, 0.0, d]))


def _link_inertia(mass: float, com_in_link: np.ndarray, diag: tuple[float, float, float]) -> pin.Inertia:
    return pin.Inertia(mass, np.asarray(com_in_link, dtype=float), np.diag(np.asarray(diag, dtype=float)))


class Irb6:
    """The ASEA IRB-6 robot: one owner of the ``pin.Model``/``pin.Data``.

    Planning coordinates ``q`` = (theta1..theta6) [rad] of chain 1 (Table A.6); motors drive
    (theta1, theta2, theta1', theta4, theta5, theta6) with the torque limits of Table A.4.
    """

    name = "irb6"
    nq = 6
    motor_names = ("theta1", "theta2", "theta1'", "theta4", "theta5", "theta6")

    def __init__(self, gravity_m_s2: float = GRAVITY_M_S2, payload_kg: float = PAYLOAD_KG):
        self.gravity_m_s2 = float(gravity_m_s2)
        self.payload_kg = float(payload_kg)
        self.geometry = Irb6Geometry(*[LINK_LENGTHS_M[i] for i in (0, 1, 2, 4, 5)])
        self.limits = JointLimits(np.radians(Q_LOWER_DEG), np.radians(Q_UPPER_DEG),
                                  np.array(QD_MAX_RAD_S), np.array(TAU_MAX_NM), np.array(QDD_MAX_RAD_S2))
        self.listing_point_zero_rad = np.array(BLOCK_DATA_UPPER_LIMITS_RAD)
        self.model = self._build_model()
        self.data = self.model.createData()
        self.hand_frame_id = self.model.getFrameId("hand")
        # q_tree = TREE_FROM_Q @ q + TREE_OFFSET ; u = MOTOR_FROM_Q @ q + MOTOR_OFFSET
        C = np.zeros((8, 6))
        C[:6, :6] = np.eye(6)
        C[6, 1], C[6, 2] = 1.0, 1.0  # theta1' = theta2 + theta3 - pi
        C[7, 2] = -1.0  # theta2' = 3 pi - theta3
        self.tree_from_q = C
        self.tree_offset = np.zeros(8)
        self.tree_offset[6], self.tree_offset[7] = -math.pi, 3.0 * math.pi
        M = np.eye(6)
        M[2] = [0.0, 1.0, 1.0, 0.0, 0.0, 0.0]  # motor 3 angle theta1' = theta2 + theta3 - pi
        self.motor_from_q = M
        self.motor_offset = np.array([0.0, 0.0, -math.pi, 0.0, 0.0, 0.0])
        # tau_u = (d q_tree / d u)^T tau_tree,  d q_tree / d u = C M^-1.
        self.motor_torque_from_tree = (C @ np.linalg.inv(M)).T  # (6, 8)

    # ------------------------------------------------------------------ model
    def _build_model(self) -> pin.Model:
        model = pin.Model()
        model.name = "asea_irb6"
        model.gravity = pin.Motion(np.array([0.0, 0.0, -self.gravity_m_s2]), np.zeros(3))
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
        model.appendBodyToJoint(joint_ids[5], pin.Inertia(self.payload_kg, frame6.translation.copy(),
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

    # ------------------------------------------------------------------ coordinates
    def tree_state(self, q, v, a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tree coordinates (theta1..6, theta1', theta2') and their rates from planning coordinates."""
        C = self.tree_from_q
        return C @ q + self.tree_offset, C @ v, C @ a

    def motor_angles(self, q) -> np.ndarray:
        """Motor angles u = (theta1, theta2, theta1', theta4, theta5, theta6) [rad]."""
        return self.motor_from_q @ np.asarray(q, dtype=float) + self.motor_offset

    # ------------------------------------------------------------------ dynamics
    def _tree_rnea(self, q, v, a) -> np.ndarray:
        qt, vt, at = self.tree_state(q, v, a)
        return pin.rnea(self.model, self.data, qt, vt, at)

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """Motor torques [N m], shape (6,), for q [rad], v [rad/s], a [rad/s^2] (planning coordinates)."""
        q, v, a = check_vector("q", q, 6), check_vector("v", v, 6), check_vector("a", a, 6)
        return self.motor_torque_from_tree @ self._tree_rnea(q, v, a)

    def gravity_torque(self, q) -> np.ndarray:
        """Gravity part G(q) of the motor torques [N m] (the Fortran's TG through CHAINE)."""
        q = check_vector("q", q, 6)
        qt = self.tree_from_q @ q + self.tree_offset
        return self.motor_torque_from_tree @ pin.computeGeneralizedGravity(self.model, self.data, qt)

    def inverse_dynamics_split(self, q, v, a) -> tuple[np.ndarray, np.ndarray]:
        """Motor torques as (G(q), M(q) a + C(q, v) v) [N m]: the split of annex B.3, eq. B.1."""
        tau_g = self.gravity_torque(q)
        return tau_g, self.inverse_dynamics(q, v, a) - tau_g

    def inverse_dynamics_batch(self, Q, V, A) -> np.ndarray:
        """Motor torques [N m] for stacked states (N, 6) -> (N, 6)."""
        Q, V, A = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (Q, V, A))
        C = self.tree_from_q.T
        Qt, Vt, At = Q @ C + self.tree_offset, V @ C, A @ C
        model, data = self.model, self.data
        tau_tree = np.array([pin.rnea(model, data, Qt[k], Vt[k], At[k]) for k in range(Qt.shape[0])])
        return tau_tree.reshape(-1, 8) @ self.motor_torque_from_tree.T

    def gravity_torque_batch(self, Q) -> np.ndarray:
        """Gravity motor torques [N m] for stacked configurations (N, 6) -> (N, 6)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        Qt = Q @ self.tree_from_q.T + self.tree_offset
        model, data = self.model, self.data
        tau_tree = np.array([pin.computeGeneralizedGravity(model, data, qt) for qt in Qt])
        return tau_tree.reshape(-1, 8) @ self.motor_torque_from_tree.T

    def mechanical_energy(self, q, v) -> float:
        """Kinetic plus potential energy [J] (potential zero at base height)."""
        qt, vt, _ = self.tree_state(np.asarray(q, float), np.asarray(v, float), np.zeros(6))
        return float(pin.computeKineticEnergy(self.model, self.data, qt, vt)
                     + pin.computePotentialEnergy(self.model, self.data, qt))

    # ------------------------------------------------------------------ kinematics
    def forward_kinematics(self, q) -> np.ndarray:
        """Hand pose X = T G in the base frame (appendix C), 4x4 homogeneous matrix [m]."""
        q = check_vector("q", q, 6)
        qt = self.tree_from_q @ q + self.tree_offset
        pin.framesForwardKinematics(self.model, self.data, qt)
        return self.data.oMf[self.hand_frame_id].homogeneous.copy()

    def hand_position_rpy(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Hand position [m] and roll-pitch-yaw [deg] in the base frame."""
        from .rotations import matrix_to_rpy_deg

        X = self.forward_kinematics(q)
        return X[:3, 3].copy(), matrix_to_rpy_deg(X[:3, :3])

    def hand_positions(self, Q) -> np.ndarray:
        """Hand positions [m] for stacked configurations (N, 6) -> (N, 3)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        out = np.empty((Q.shape[0], 3))
        for k in range(Q.shape[0]):
            pin.framesForwardKinematics(self.model, self.data, self.tree_from_q @ Q[k] + self.tree_offset)
            out[k] = self.data.oMf[self.hand_frame_id].translation
        return out

    def inverse_kinematics(self, position_m, rpy_deg, *, point_name: str = "pose", q_ref=None) -> np.ndarray:
        """Joint vector [rad] inside the joint limits of Table A.4 for a hand pose (appendix C.2, closed form).

        Args:
            position_m: hand position in the base frame [m].
            rpy_deg: roll, pitch, yaw [deg] (R = Rz(yaw) Ry(pitch) Rx(roll)).
            point_name: name of the point, used in error messages.
            q_ref: when several solutions lie inside the limits, the one closest to q_ref [rad] is returned
                (default: the first in the thesis's branch order).

        Raises:
            UnreachablePoseError: the pose is outside the workspace.
            JointLimitError: every solution violates a joint limit (the message lists them).
        """
        from .rotations import rpy_deg_to_matrix

        p = check_vector(f"{point_name}: position_m", position_m, 3)
        rpy = check_vector(f"{point_name}: rpy_deg", rpy_deg, 3)
        R6 = rpy_deg_to_matrix(rpy) @ HAND_IN_FRAME6_ROTATION.T
        return inverse_kinematics_irb6(self.geometry, p, R6, self.limits, point_name=point_name,
                                       q_ref=q_ref, fk=self.forward_kinematics)

    def listing_inverse_kinematics(self, pose_rad, *, point_name: str = "pose") -> np.ndarray:
        """Appendix E's own inverse kinematics (INVKIN): its one branch, angles as the listing represents them.

        The planner's faithful variants use it (a pose has up to eight solutions; the listing takes one and
        stops when that one is outside its limits, "Le point suivant n'est pas accessible"). theta1 in
        (-pi, pi], theta2..theta6 in [0, 2 pi) (ANGPOS), limits of the BLOCK DATA (theta5 in [0, 360] deg).

        Args:
            pose_rad: hand pose (x, y, z [m], roll, pitch, yaw [rad]), R = Rz(yaw) Ry(pitch) Rx(roll).
            point_name: name of the point, used in error messages.

        Raises:
            JointLimitError: the listing's solution violates a joint limit (the listing stops there).
        """
        from ..errors import JointLimitError
        from .kinematics_irb6 import listing_invkin

        pose = check_vector(f"{point_name}: pose", pose_rad, 6)
        lo = [math.remainder(x, 2.0 * math.pi) if i == 0 else x % (2.0 * math.pi) or 0.0
              for i, x in enumerate(BLOCK_DATA_LOWER_LIMITS_RAD)]
        hi = [math.remainder(x, 2.0 * math.pi) if i == 0 else x for i, x in enumerate(BLOCK_DATA_UPPER_LIMITS_RAD)]
        q, bad = listing_invkin(self.geometry, pose, lo, hi)
        if bad:
            desc = ", ".join(f"theta{i + 1} = {math.degrees(q[i]):.2f} deg outside [{math.degrees(lo[i]):.0f}, "
                             f"{math.degrees(hi[i]):.0f}]" if math.isfinite(q[i]) else
                             f"theta{i + 1} out of reach" for i in bad)
            raise JointLimitError(f"{point_name}: the listing's inverse kinematics (INVKIN, one branch) of position "
                                  f"{np.round(pose[:3], 4).tolist()} m gives {desc} (the thesis program stops: "
                                  "'Le point suivant n'est pas accessible')")
        return q

    def hand_jacobian(self, q) -> np.ndarray:
        """6x6 Jacobian: q_dot -> (linear [m/s], angular [rad/s]) velocity of the hand in the base frame."""
        q = check_vector("q", q, 6)
        qt = self.tree_from_q @ q + self.tree_offset
        J = pin.computeFrameJacobian(self.model, self.data, qt, self.hand_frame_id,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return J @ self.tree_from_q

    def hand_jacobian_dot(self, q, v) -> np.ndarray:
        """Time derivative of :meth:`hand_jacobian` along v [rad/s] (appendix D.2), 6x6."""
        q, v = check_vector("q", q, 6), check_vector("v", v, 6)
        qt, vt, _ = self.tree_state(q, v, np.zeros(6))
        pin.computeJointJacobiansTimeVariation(self.model, self.data, qt, vt)
        pin.updateFramePlacements(self.model, self.data)
        Jd = pin.getFrameJacobianTimeVariation(self.model, self.data, self.hand_frame_id,
                                               pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return Jd @ self.tree_from_q

    def summary(self) -> str:
        """A human-readable summary of the model (masses, limits, gravity)."""
        lim = self.limits
        lines = [f"ASEA IRB-6 (Pinocchio {pin.__version__}): tree of {self.model.njoints - 1} revolute joints "
                 f"(chain 1 + crank + rod), gravity {self.gravity_m_s2} m/s^2, payload {self.payload_kg} kg",
                 f"total mass {sum(i.mass for i in self.model.inertias):.2f} kg",
                 "joint  q_min[deg]  q_max[deg]  qd_max[rad/s]  motor   tau_max[N m]"]
        for i in range(6):
            lo, hi = math.degrees(lim.q_lower_rad[i]), math.degrees(lim.q_upper_rad[i])
            lines.append(f"  {i + 1}    {lo:8.1f}    {hi:8.1f}       {lim.qd_max_rad_s[i]:5.2f}      "
                         f"{self.motor_names[i]:7s} {lim.tau_max_nm[i]:7.1f}")
        return "\n".join(lines)


def irb6(**kwargs) -> Irb6:
    """Build the ASEA IRB-6 of the thesis (see :class:`Irb6`)."""
    return Irb6(**kwargs)
