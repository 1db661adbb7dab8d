"""Symbolic (CasADi) inverse dynamics and hand position derived from the robot's own ``pin.Model``.

The PyPI ``pin`` wheel has no ``pinocchio.casadi``, so the recursive Newton-Euler algorithm is written here in
CasADi from the same model data Pinocchio uses (``model.parents``, ``model.jointPlacements``, joint axes,
``model.inertias``, ``model.gravity``), with Pinocchio's conventions: spatial vectors (linear; angular) in the
joint's local frame, the base acceleration set to ``-gravity``. The closed chain is applied as in the numeric
model: tau_motor = motor_torque_from_tree @ rnea_tree(tree_from_q @ q + tree_offset, tree_from_q @ v,
tree_from_q @ a). One model, two evaluators (tests/test_casadi.py checks them against each other).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InvalidInputError
from .joints import PRISMATIC, joint_axes


def _axis_rotation(axis: np.ndarray, angle):
    """Rotation matrix (CasADi) about a unit axis (Rodrigues): c I + s [a]x + (1 - c) a a^T."""
    c, s = ca.cos(angle), ca.sin(angle)
    a = axis
    K = ca.DM([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return c * ca.DM.eye(3) + s * K + (1 - c) * ca.DM(np.outer(a, a))


def coupling_maps(robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tree_from_q, tree_offset, motor_torque_from_tree) of a robot (identity maps for an open chain)."""
    nt = robot.model.nq
    C = np.asarray(robot.tree_from_q, dtype=float)
    off = np.asarray(robot.tree_offset, dtype=float)
    B = np.asarray(robot.motor_torque_from_tree, dtype=float)
    if C.shape != (nt, robot.nq) or off.shape != (nt,) or B.shape != (robot.nq, nt):
        raise InvalidInputError(f"{robot.name}: coupling maps of shapes {C.shape}, {off.shape}, {B.shape} do not "
                                f"match a tree of {nt} joints and {robot.nq} planning coordinates")
    return C, off, B


@dataclass(frozen=True)
class _Joint:
    parent: int
    prismatic: bool
    axis: np.ndarray  # (3,) unit axis in the joint frame
    R_placement: np.ndarray  # (3, 3) rotation of the joint frame (q = 0) in the parent joint frame
    p_placement: np.ndarray  # (3,) origin of the joint frame in the parent joint frame [m]
    mass_kg: float
    com_m: np.ndarray  # (3,) centre of mass in the joint frame [m]
    inertia_com_kg_m2: np.ndarray  # (3, 3) rotational inertia about the centre of mass


def _joints_of(model) -> list[_Joint]:
    joints = []
    for j, jt in enumerate(joint_axes(model), start=1):
        inertia = model.inertias[j]
        joints.append(_Joint(jt.parent, jt.kind == PRISMATIC, jt.axis, jt.placement_rotation,
                             jt.placement_translation, float(inertia.mass), np.array(inertia.lever),
                             np.array(inertia.inertia)))
    return joints


def _placements(joints: list[_Joint], q_tree):
    """Placements (R_i, p_i) of each joint frame in its parent's frame at q_tree (joint motion included)."""
    out = []
    for i, jt in enumerate(joints):
        R0, p0 = ca.DM(jt.R_placement), ca.DM(jt.p_placement)
        if jt.prismatic:
            out.append((R0, p0 + ca.mtimes(R0, ca.DM(jt.axis)) * q_tree[i]))
        else:
            out.append((ca.mtimes(R0, _axis_rotation(jt.axis, q_tree[i])), p0))
    return out


def rnea_tree_expr(model, q_tree, v_tree, a_tree):
    """Generalized forces of the tree (CasADi column, nq_tree) by RNEA in Pinocchio's conventions."""
    joints = _joints_of(model)
    g = np.array(model.gravity.linear)
    n = len(joints)
    X = _placements(joints, q_tree)
    v_lin, v_ang, a_lin, a_ang = [None] * (n + 1), [None] * (n + 1), [None] * (n + 1), [None] * (n + 1)
    v_lin[0], v_ang[0] = ca.DM.zeros(3), ca.DM.zeros(3)
    a_lin[0], a_ang[0] = ca.DM(-g), ca.DM.zeros(3)
    f_lin, f_ang = [None] * (n + 1), [None] * (n + 1)
    for i, jt in enumerate(joints):
        k, p = i + 1, jt.parent
        R, t = X[i]
        Rt = R.T
        S = ca.DM(jt.axis)
        # motion transform parent -> child: w' = R^T w, v' = R^T (v - t x w)
        w_p = ca.mtimes(Rt, v_ang[p])
        vl_p = ca.mtimes(Rt, v_lin[p] - ca.cross(t, v_ang[p]))
        aw_p = ca.mtimes(Rt, a_ang[p])
        al_p = ca.mtimes(Rt, a_lin[p] - ca.cross(t, a_ang[p]))
        # v = X v_parent + S qd; a = X a_parent + S qdd + v x (S qd), motion cross (vl, w) x (sl, sw) =
        # (w x sl + vl x sw, w x sw); revolute: S = (0; axis), prismatic: S = (axis; 0)
        sq = S * v_tree[i]
        if jt.prismatic:
            w, vl = w_p, vl_p + sq
            a_ang[k] = aw_p
            a_lin[k] = al_p + S * a_tree[i] + ca.cross(w, sq)
        else:
            w, vl = w_p + sq, vl_p
            a_ang[k] = aw_p + S * a_tree[i] + ca.cross(w, sq)
            a_lin[k] = al_p + ca.cross(vl, sq)
        v_lin[k], v_ang[k] = vl, w
        m, c, Ic = jt.mass_kg, ca.DM(jt.com_m), ca.DM(jt.inertia_com_kg_m2)
        # I * motion: lin = m (v - c x w), ang = Ic w + c x lin
        hl = m * (vl - ca.cross(c, w))
        ha = ca.mtimes(Ic, w) + ca.cross(c, hl)
        fl = m * (a_lin[k] - ca.cross(c, a_ang[k]))
        fa = ca.mtimes(Ic, a_ang[k]) + ca.cross(c, fl)
        # f = I a + v x* (I v); force cross (vl, w) x* (hl, ha) = (w x hl, w x ha + vl x hl)
        f_lin[k] = fl + ca.cross(w, hl)
        f_ang[k] = fa + ca.cross(w, ha) + ca.cross(vl, hl)
    tau = [None] * n
    for i in range(n - 1, -1, -1):
        k, jt = i + 1, joints[i]
        tau[i] = ca.dot(ca.DM(jt.axis), f_lin[k] if jt.prismatic else f_ang[k])
        p = jt.parent
        if p > 0:
            R, t = X[i]
            fl_p = ca.mtimes(R, f_lin[k])
            fa_p = ca.mtimes(R, f_ang[k]) + ca.cross(t, fl_p)
            f_lin[p] = f_lin[p] + fl_p
            f_ang[p] = f_ang[p] + fa_p
    return ca.vertcat(*tau)


def frame_position_expr(model, frame_id: int, q_tree):
    """Position [m] in the base frame of a model frame (CasADi column 3)."""
    joints = _joints_of(model)
    X = _placements(joints, q_tree)
    frame = model.frames[frame_id]
    chain, j = [], int(frame.parentJoint)
    while j > 0:
        chain.append(j)
        j = joints[j - 1].parent
    R, p = ca.DM.eye(3), ca.DM.zeros(3)
    for j in reversed(chain):
        Rj, tj = X[j - 1]
        p = p + ca.mtimes(R, tj)
        R = ca.mtimes(R, Rj)
    return p + ca.mtimes(R, ca.DM(np.array(frame.placement.translation)))


class SymbolicRobot:
    """CasADi functions of a robot, built from its ``pin.Model`` and coupling maps.

    Attributes:
        inverse_dynamics: ``casadi.Function`` (q, v, a) -> motor torques [N m] in planning coordinates.
        hand_position: ``casadi.Function`` q -> position [m] of the hand frame (``hand_frame_id``) in the base frame.
    """

    def __init__(self, robot, symbol=ca.SX):
        C, off, B = coupling_maps(robot)
        n = robot.nq
        q, v, a = symbol.sym("q", n), symbol.sym("v", n), symbol.sym("a", n)
        qt = ca.mtimes(ca.DM(C), q) + ca.DM(off)
        tau_tree = rnea_tree_expr(robot.model, qt, ca.mtimes(ca.DM(C), v), ca.mtimes(ca.DM(C), a))
        self.inverse_dynamics = ca.Function("inverse_dynamics", [q, v, a], [ca.mtimes(ca.DM(B), tau_tree)],
                                            ["q", "v", "a"], ["tau"])
        pos = frame_position_expr(robot.model, int(robot.hand_frame_id), qt)
        self.hand_position = ca.Function("hand_position", [q], [pos], ["q"], ["p"])
