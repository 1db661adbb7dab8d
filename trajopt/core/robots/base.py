"""What a planner needs from a robot: the interface every arm (the IRB-6, a URDF arm) implements.

Planning coordinates ``q`` are the robot's independent joint angles [rad] (for the IRB-6: the chain-1 angles
theta1..theta6 of Table A.6). Torques are *motor* torques [N m], which may differ from the generalized
forces in ``q`` when actuators sit on a closed chain (the IRB-6 drives theta1' instead of theta3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class JointLimits:
    """Joint position, speed and motor-torque limits.

    Attributes:
        q_lower_rad: lower joint position limits [rad], shape (n,).
        q_upper_rad: upper joint position limits [rad], shape (n,).
        qd_max_rad_s: joint speed limits |q_dot| <= qd_max [rad/s], shape (n,).
        tau_max_nm: motor torque limits |tau| <= tau_max [N m], shape (n,).
        qdd_max_rad_s2: joint acceleration limits [rad/s^2], shape (n,), or None when the robot has none (a URDF
            gives none). The IRB-6 carries the listing's ``ADM`` = 6.5 rad/s^2, the thesis's approximation of
            the maximum joint acceleration, which its planner starts from.
    """

    q_lower_rad: np.ndarray
    q_upper_rad: np.ndarray
    qd_max_rad_s: np.ndarray
    tau_max_nm: np.ndarray
    qdd_max_rad_s2: np.ndarray | None = None

    def __post_init__(self):
        for name in ("q_lower_rad", "q_upper_rad", "qd_max_rad_s", "tau_max_nm", "qdd_max_rad_s2"):
            if getattr(self, name) is None:
                continue
            arr = np.asarray(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.q_lower_rad)

    def with_speed(self, qd_max_rad_s) -> JointLimits:
        """Return a copy with other joint speed limits [rad/s]."""
        return JointLimits(self.q_lower_rad, self.q_upper_rad, np.broadcast_to(qd_max_rad_s, (self.n,)),
                           self.tau_max_nm, self.qdd_max_rad_s2)

    def with_torque(self, tau_max_nm) -> JointLimits:
        """Return a copy with other motor torque limits [N m]."""
        return JointLimits(self.q_lower_rad, self.q_upper_rad, self.qd_max_rad_s,
                           np.broadcast_to(tau_max_nm, (self.n,)), self.qdd_max_rad_s2)


@runtime_checkable
class SerialRobot(Protocol):
    """The robot interface used by planners, baselines and the validator.

    All arrays are float64; ``q``, ``v``, ``a`` are planning coordinates [rad], [rad/s], [rad/s^2] ([m], [m/s],
    [m/s^2] for a prismatic joint). :class:`trajopt.core.robots.arm.Arm` implements it for every arm.

    The CasADi baseline derives its symbolic dynamics from the Pinocchio model: ``model`` (``pin.Model``),
    ``hand_frame_id``, and the affine maps ``tree_from_q``, ``tree_offset`` and ``motor_torque_from_tree`` of
    the motor coupling (identity for an open chain, which is what a URDF arm gives).

    Attributes:
        name: robot name (``irb6``, ``ur5``, ...).
        nq: number of planning coordinates.
        joint_names: name of each planning coordinate (error messages, plots).
        motor_names: name of each motor (plots).
        limits: joint position, speed, acceleration and motor torque limits.
        listing_point_zero_rad: the joint vector the planner's ``listing`` variant reads as a Cartesian "point 0"
            (appendix E's STEP1 reads ``XYT(., 0)``, by storage association the BLOCK DATA's upper joint limits;
            see :mod:`trajopt.planner.shape`). The IRB-6: BLOCK DATA's limits; other arms: upper position limits.
        model: the Pinocchio tree (``pin.Model``), gravity set explicitly.
        hand_frame_id: id of the hand (end-effector) frame in ``model``.
        tree_from_q: (nt, nq) map from planning to tree coordinates.
        tree_offset: (nt,) offset of the tree coordinates.
        motor_torque_from_tree: (nq, nt) map from tree generalized forces to motor torques.
    """

    name: str
    nq: int
    joint_names: tuple[str, ...]
    motor_names: tuple[str, ...]
    limits: JointLimits
    listing_point_zero_rad: np.ndarray
    model: Any
    hand_frame_id: int
    tree_from_q: np.ndarray
    tree_offset: np.ndarray
    motor_torque_from_tree: np.ndarray

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """Motor torques [N m], shape (nq,)."""
        ...

    def inverse_dynamics_split(self, q, v, a) -> tuple[np.ndarray, np.ndarray]:
        """Motor torques split as (gravity part G(q), the rest M(q) a + C(q, v) v) [N m]."""
        ...

    def inverse_dynamics_batch(self, Q, V, A) -> np.ndarray:
        """Motor torques [N m] for stacked states, shape (N, nq)."""
        ...

    def gravity_torque(self, q) -> np.ndarray:
        """Gravity part of the motor torques [N m], shape (nq,)."""
        ...

    def gravity_torque_batch(self, Q) -> np.ndarray:
        """Gravity motor torques [N m] for stacked configurations, shape (N, nq)."""
        ...

    def inverse_dynamics_split_batch(self, Q, V, A) -> tuple[np.ndarray, np.ndarray]:
        """Motor torques for stacked states split as (G(q), M(q) a + C(q, v) v) [N m], each (N, nq)."""
        ...

    def path_torque_coefficients_batch(self, Q, dQ, ddQ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(m, c, g) [N m] of tau = m s_ddot + c s_dot^2 + g at path states (q, q', q''), each (N, nq)."""
        ...

    def forward_kinematics(self, q) -> np.ndarray:
        """Hand pose in the base frame, 4x4 homogeneous matrix [m]."""
        ...

    def hand_positions(self, Q) -> np.ndarray:
        """Hand positions [m] in the base frame for stacked configurations, shape (N, 3)."""
        ...

    def hand_position_rpy(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Hand position [m] and roll-pitch-yaw [deg] (R = Rz(yaw) Ry(pitch) Rx(roll))."""
        ...

    def inverse_kinematics(self, position_m, rpy_deg, *, point_name: str = "pose", q_ref=None) -> np.ndarray:
        """Joint vector [rad] inside the joint limits reaching the pose; raises a TrajoptError otherwise."""
        ...

    def listing_inverse_kinematics(self, pose_rad, *, point_name: str = "pose", q_ref=None) -> np.ndarray:
        """The thesis program's own inverse kinematics of a pose (x, y, z [m], roll, pitch, yaw [rad]) [rad].

        Used by the planner's faithful variants (the branch and angle representation the listing takes); an arm
        without a listing of its own returns :meth:`inverse_kinematics`'s solution nearest q_ref [rad].
        """
        ...

    def hand_jacobian(self, q) -> np.ndarray:
        """6 x nq Jacobian mapping q_dot to (linear [m/s], angular [rad/s]) hand velocity in the base frame."""
        ...

    def hand_jacobian_dot(self, q, v) -> np.ndarray:
        """Time derivative of :meth:`hand_jacobian` along velocity v, 6 x nq."""
        ...
