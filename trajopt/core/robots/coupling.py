"""Motor coupling: how the planning coordinates drive a Pinocchio tree and how motor torques follow from it.

An open-chain arm has the identity coupling: the tree's joints are the planning coordinates and the motors.
A closed-chain arm modelled as an open tree (the IRB-6's parallelogram: chain 1 plus crank and rod) supplies
affine maps

    q_tree = tree_from_q @ q + tree_offset,        u = motor_from_q @ q + motor_offset,

with q the planning coordinates [rad] (or [m] for a prismatic joint) and u the motor coordinates. By virtual
work the motor torques are tau_u = (d q_tree / d u)^T tau_tree = motor_torque_from_tree @ tau_tree, with
motor_torque_from_tree = (tree_from_q @ motor_from_q^-1)^T.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidInputError


def _frozen(x) -> np.ndarray:
    arr = np.array(x, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class MotorCoupling:
    """Affine maps between planning coordinates, tree coordinates and motor coordinates.

    Attributes:
        tree_from_q: (nt, n) matrix: tree coordinates per planning coordinate.
        tree_offset: (nt,) offset of the tree coordinates [rad] or [m].
        motor_from_q: (n, n) invertible matrix: motor coordinates per planning coordinate.
        motor_offset: (n,) offset of the motor coordinates [rad] or [m].
        motor_names: name of each motor (n,); empty: the planning coordinates' names.
        motor_torque_from_tree: (n, nt) matrix mapping tree generalized forces to motor torques [N m] (derived).
    """

    tree_from_q: np.ndarray
    tree_offset: np.ndarray
    motor_from_q: np.ndarray
    motor_offset: np.ndarray
    motor_names: tuple[str, ...] = ()
    motor_torque_from_tree: np.ndarray = field(init=False, repr=False)  # (n, nt), derived

    def __post_init__(self):
        C, off = _frozen(self.tree_from_q), _frozen(self.tree_offset)
        M, moff = _frozen(self.motor_from_q), _frozen(self.motor_offset)
        if C.ndim != 2 or off.shape != (C.shape[0],) or M.shape != (C.shape[1],) * 2 or moff.shape != (C.shape[1],):
            raise InvalidInputError(f"motor coupling: shapes tree_from_q {C.shape}, tree_offset {off.shape}, "
                                    f"motor_from_q {M.shape}, motor_offset {moff.shape} do not fit together "
                                    "(expected (nt, n), (nt,), (n, n), (n,))")
        if not np.all(np.isfinite(C)) or not np.all(np.isfinite(off)) or not np.all(np.isfinite(M)):
            raise InvalidInputError("motor coupling: the maps must be finite")
        if abs(np.linalg.det(M)) < 1e-12:
            raise InvalidInputError("motor coupling: motor_from_q must be invertible (one motor per coordinate)")
        if self.motor_names and len(self.motor_names) != C.shape[1]:
            raise InvalidInputError(f"motor coupling: {len(self.motor_names)} motor names for {C.shape[1]} motors")
        for name, value in (("tree_from_q", C), ("tree_offset", off), ("motor_from_q", M), ("motor_offset", moff)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "motor_names", tuple(self.motor_names))
        object.__setattr__(self, "motor_torque_from_tree", _frozen((C @ np.linalg.inv(M)).T))

    @classmethod
    def identity(cls, n: int, motor_names: tuple[str, ...] = ()) -> MotorCoupling:
        """The coupling of an open chain of n joints: tree, planning and motor coordinates coincide."""
        return cls(np.eye(n), np.zeros(n), np.eye(n), np.zeros(n), motor_names)

    @property
    def n(self) -> int:
        """Number of planning coordinates (= motors)."""
        return self.tree_from_q.shape[1]

    @property
    def n_tree(self) -> int:
        """Number of tree coordinates."""
        return self.tree_from_q.shape[0]

    @property
    def is_identity(self) -> bool:
        """True for an open chain (tree = planning = motor coordinates)."""
        n = self.n
        return (self.n_tree == n and np.array_equal(self.tree_from_q, np.eye(n)) and not np.any(self.tree_offset)
                and np.array_equal(self.motor_from_q, np.eye(n)) and not np.any(self.motor_offset))
