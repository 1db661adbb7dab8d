"""The joints of a Pinocchio tree as axes, and batched forward kinematics on them (numpy, no Python loop per sample).

Every joint of a planning model has one coordinate: revolute about a unit axis (Pinocchio's ``RX``, ``RY``,
``RZ``, ``RevoluteUnaligned``) or prismatic along one (``PX``, ``PY``, ``PZ``, ``PrismaticUnaligned``). The
axis is expressed in the joint's frame; the joint's placement (``model.jointPlacements``) gives that frame in
its parent's frame at q = 0, as in Pinocchio. The symbolic RNEA of the CasADi baseline reads the same list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError

REVOLUTE, PRISMATIC = "revolute", "prismatic"
_ALIGNED = {"JointModelRX": (REVOLUTE, 0), "JointModelRY": (REVOLUTE, 1), "JointModelRZ": (REVOLUTE, 2),
            "JointModelPX": (PRISMATIC, 0), "JointModelPY": (PRISMATIC, 1), "JointModelPZ": (PRISMATIC, 2)}
_UNALIGNED = {"JointModelRevoluteUnaligned": REVOLUTE, "JointModelPrismaticUnaligned": PRISMATIC}
SUPPORTED_JOINTS = tuple(sorted((*_ALIGNED, *_UNALIGNED)))
MIN_AXIS_NORM = 1e-12  # a joint axis shorter than this (URDF units) has no direction


def _prismatic(robot, i: int) -> bool:
    kinds = getattr(robot, "joint_kinds", ())
    return i < len(kinds) and kinds[i] == PRISMATIC


def fmt_joint(robot, i: int, x: float, digits: int = 2) -> str:
    """Coordinate x of joint i for a message, in the joint's unit: "12.34 deg" (revolute) or "0.1234 m" (prismatic)."""
    return f"{x:.{digits + 2}f} m" if _prismatic(robot, i) else f"{math.degrees(x):.{digits}f} deg"


def fmt_joint_change(robot, i: int, dx: float) -> str:
    """A change (an excess, a violation) of joint i's coordinate for a message: "0.123 deg" or "0.00456 m"."""
    return f"{dx:.3g} m" if _prismatic(robot, i) else f"{math.degrees(dx):.3g} deg"


def fmt_joint_range(robot, i: int, lo: float, hi: float, digits: int = 1) -> str:
    """The limits [lo, hi] of joint i for a message: "[-170.0, 170.0] deg" or "[0.000, 1.000] m"."""
    if _prismatic(robot, i):
        return f"[{lo:.{digits + 2}f}, {hi:.{digits + 2}f}] m"
    return f"[{math.degrees(lo):.{digits}f}, {math.degrees(hi):.{digits}f}] deg"


@dataclass(frozen=True)
class JointAxis:
    """One joint of the tree.

    Attributes:
        name: the joint's name in the model.
        kind: ``"revolute"`` (coordinate in [rad]) or ``"prismatic"`` (coordinate in [m]).
        axis: unit axis in the joint frame, shape (3,).
        parent: index of the parent joint (0: the base), as ``model.parents``.
        placement_rotation: rotation of the joint frame in the parent joint frame at q = 0, (3, 3).
        placement_translation: origin of the joint frame in the parent joint frame [m], (3,).
    """

    name: str
    kind: str
    axis: np.ndarray
    parent: int
    placement_rotation: np.ndarray
    placement_translation: np.ndarray


def joint_axes(model) -> list[JointAxis]:
    """The joints 1..njoints-1 of a ``pin.Model`` as :class:`JointAxis` (index i-1 for joint i).

    Raises:
        InvalidInputError: a joint type other than :data:`SUPPORTED_JOINTS`, or joints not stored in order.
    """
    out = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind_name = jm.shortname()
        if kind_name in _ALIGNED:
            kind, k = _ALIGNED[kind_name]
            axis = np.zeros(3)
            axis[k] = 1.0
        elif kind_name in _UNALIGNED:
            kind, axis = _UNALIGNED[kind_name], np.array(jm.extract().axis, dtype=float)
            norm = float(np.linalg.norm(axis))
            if not np.isfinite(norm) or norm < MIN_AXIS_NORM:
                raise InvalidInputError(f"joint {model.names[j]!r}: its axis ({', '.join(f'{a:g}' for a in axis)}) "
                                        "has no direction; give a non-zero <axis xyz=...> in the URDF")
            axis = axis / norm
        else:
            raise InvalidInputError(f"joint {model.names[j]!r} is a {kind_name}; supported joints: "
                                    f"{', '.join(SUPPORTED_JOINTS)} (lock it, or make it revolute or prismatic)")
        if jm.idx_q != j - 1 or jm.idx_v != j - 1:
            raise InvalidInputError(f"joint {model.names[j]!r}: expected q/v index {j - 1}, got "
                                    f"{jm.idx_q}/{jm.idx_v} (one coordinate per joint, in model order)")
        M = model.jointPlacements[j]
        out.append(JointAxis(str(model.names[j]), kind, axis, int(model.parents[j]), np.array(M.rotation),
                             np.array(M.translation)))
    return out


def frame_positions_batch(joints: list[JointAxis], parent_joint: int, frame_translation: np.ndarray,
                          Q_tree: np.ndarray) -> np.ndarray:
    """Base-frame positions [m] of a frame fixed to joint ``parent_joint`` for stacked tree coordinates.

    Args:
        joints: the tree's joints (:func:`joint_axes`).
        parent_joint: the frame's parent joint (``frame.parentJoint``).
        frame_translation: the frame's origin in the parent joint frame [m] (``frame.placement.translation``).
        Q_tree: tree coordinates, shape (N, nt).

    Returns:
        Positions, shape (N, 3).
    """
    chain, j = [], int(parent_joint)
    while j > 0:
        chain.append(j)
        j = joints[j - 1].parent
    N = Q_tree.shape[0]
    R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
    p = np.zeros((N, 3))

    def times(M):  # R @ M for a constant 3x3 (or 3-vector) M, as one matrix product over all samples
        return (R.reshape(-1, 3) @ M).reshape((N, 3, 3) if np.ndim(M) == 2 else (N, 3))

    for j in reversed(chain):
        jt = joints[j - 1]
        if np.any(jt.placement_translation):
            p = p + times(jt.placement_translation)
        if not np.array_equal(jt.placement_rotation, _EYE3):
            R = times(jt.placement_rotation)
        qj = Q_tree[:, j - 1]
        a = jt.axis
        along = _basis_axis(a)
        if jt.kind == REVOLUTE and along is not None:  # about +-e_i: two columns of R turn, the third stays
            i, sign = along
            u, w = (i + 1) % 3, (i + 2) % 3
            c, s = np.cos(qj)[:, None], sign * np.sin(qj)[:, None]
            Ru = R[:, :, u].copy()
            R[:, :, u] = c * Ru + s * R[:, :, w]
            R[:, :, w] = c * R[:, :, w] - s * Ru
        elif jt.kind == REVOLUTE:  # R Rot(a, q) = c R + s R [a]x + (1 - c) (R a) a^T
            K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
            c3, s3 = np.cos(qj)[:, None, None], np.sin(qj)[:, None, None]
            R = c3 * R + s3 * times(K) + (1.0 - c3) * (times(a)[:, :, None] * a)
        else:
            p = p + times(a) * qj[:, None]
    return p + times(np.asarray(frame_translation, dtype=float))


_EYE3 = np.eye(3)


def _basis_axis(a: np.ndarray) -> tuple[int, float] | None:
    """(i, +-1) when the unit axis ``a`` is exactly +-e_i, else None."""
    nonzero = np.flatnonzero(a)
    if len(nonzero) == 1 and abs(a[nonzero[0]]) == 1.0:
        return int(nonzero[0]), float(np.sign(a[nonzero[0]]))
    return None
