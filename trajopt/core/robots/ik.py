"""Numerical inverse kinematics of any arm: Levenberg-Marquardt on SE(3) with Pinocchio frame Jacobians.

The error of a configuration is the twist e = log6(oMhand(q)^-1 oMtarget) in the hand frame (linear [m],
angular [rad]); its Jacobian in planning coordinates is J_e = -Jlog6 J_hand^local tree_from_q. A step solves the
damped normal equations dq = -J_e^T (J_e J_e^T + lambda I)^-1 e with lambda = |e|^2 + LM_DAMPING_FLOOR
(Sugihara's choice: the damping vanishes at the solution, so convergence is quadratic there), is clipped into
the joint limits, and is kept only if it lowers |e| (otherwise lambda grows tenfold).

Seeds: the previous point ``q_ref`` first (consecutive points then stay on one branch), then the middle of the
joint limits, then random configurations inside the limits from a generator with a fixed seed (the answer is
reproducible). When no seed converges within the limits, the same seeds are tried without the limits: a
solution found then is wrapped by multiples of 2 pi into the limits if possible, and otherwise reported in a
:class:`~trajopt.core.errors.JointLimitError`; when none converges at all the pose is out of reach
(:class:`~trajopt.core.errors.UnreachablePoseError`). Both messages name the point and its pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from ..errors import JointLimitError, UnreachablePoseError
from .joints import REVOLUTE
from .rotations import rpy_deg_to_matrix

LM_DAMPING_FLOOR = 1e-12  # lambda's floor [m^2]: keeps J J^T + lambda I invertible at a singularity
LIMIT_SLACK = 1e-12  # [rad] a solution counts as inside the limits up to this


class IkSolver(Protocol):
    """An inverse-kinematics solver a robot delegates to (numerical here; closed form for the IRB-6)."""

    def solve(self, robot, position_m: np.ndarray, rpy_deg: np.ndarray, *, point_name: str, q_ref) -> np.ndarray:
        """Joint vector inside the robot's limits reaching the hand pose; raises a TrajoptError otherwise."""
        ...

    def listing_solve(self, robot, pose_rad: np.ndarray, *, point_name: str, q_ref=None) -> np.ndarray:
        """The thesis program's own IK of a pose (x, y, z [m], roll, pitch, yaw [rad]), or :meth:`solve`'s.

        q_ref [rad] is the configuration the solution should lie nearest (the previous via point); a solver
        with a listing of its own ignores it (the listing takes its one branch).
        """
        ...


@dataclass(frozen=True)
class NumericalIK:
    """Damped least squares (Levenberg-Marquardt) IK on SE(3), within the joint limits.

    Attributes:
        position_tolerance_m: a configuration solves the pose when the hand is this close [m].
        rotation_tolerance_rad: ... and its orientation this close [rad].
        max_iterations: iteration cap per seed.
        n_random_seeds: random seeds tried after q_ref and the middle of the limits.
        random_seed: seed of the generator drawing the random seeds (fixed: the IK is deterministic).
    """

    position_tolerance_m: float = 1e-12
    rotation_tolerance_rad: float = 1e-12
    max_iterations: int = 100
    n_random_seeds: int = 24
    random_seed: int = 12

    def solve(self, robot, position_m: np.ndarray, rpy_deg: np.ndarray, *, point_name: str, q_ref) -> np.ndarray:
        """Joint vector [rad] inside ``robot.limits`` placing the hand at (position [m], rpy [deg]).

        Raises:
            JointLimitError: a solution exists, but none inside the joint limits was found.
            UnreachablePoseError: no seed converged (the pose is out of reach, or at least not found).
        """
        target = pin.SE3(rpy_deg_to_matrix(rpy_deg), np.asarray(position_m, dtype=float))
        lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
        seeds = self._seeds(robot, q_ref)
        best: tuple[float, np.ndarray | None] = (math.inf, None)
        for q0 in seeds:
            q, err = self._descend(robot, target, q0, lo, hi)
            if self._converged(err):
                return q
            best = min(best, (float(np.linalg.norm(err)), q), key=lambda x: x[0])
        outside = []
        for q0 in seeds:  # no limits: is there a solution at all?
            q, err = self._descend(robot, target, q0, None, None)
            if not self._converged(err):
                continue
            wrapped = _wrap_revolute(robot, q, lo, hi)
            if wrapped is not None:
                q, err = self._descend(robot, target, wrapped, lo, hi)
                if self._converged(err):
                    return q
            outside.append(q)
        pose = (f"pose (position {np.round(position_m, 4).tolist()} m, rpy {np.round(rpy_deg, 2).tolist()} deg)")
        names = robot.joint_names
        if outside:
            q = outside[0]
            bad = np.flatnonzero((q < lo - LIMIT_SLACK) | (q > hi + LIMIT_SLACK))
            desc = ", ".join(f"{names[i]} = {_show(robot, int(i), q[i])} outside [{_show(robot, int(i), lo[i])}, "
                             f"{_show(robot, int(i), hi[i])}]" for i in bad)
            raise JointLimitError(f"{point_name}: the inverse-kinematics solutions found for {pose} violate a joint "
                                  f"limit ({desc}); change the pose")
        raise UnreachablePoseError(f"{point_name}: no inverse-kinematics solution for {pose} from {len(seeds)} "
                                   f"seeds (closest residual {best[0]:.3g}); the pose is probably out of reach of "
                                   f"{robot.name}: move the point")

    def listing_solve(self, robot, pose_rad: np.ndarray, *, point_name: str, q_ref=None) -> np.ndarray:
        """An arm without a listing of its own: :meth:`solve` of the pose (x, y, z [m], roll, pitch, yaw [rad]).

        With the same q_ref [rad] it is the same solution as :meth:`solve`'s (the same seeds in the same order),
        so the planner's via points are :meth:`Task.joint_points`' on a redundant arm too.
        """
        pose = np.asarray(pose_rad, dtype=float)
        return self.solve(robot, pose[:3], np.degrees(pose[3:]), point_name=point_name, q_ref=q_ref)

    def _converged(self, err: np.ndarray) -> bool:
        return bool(np.linalg.norm(err[:3]) <= self.position_tolerance_m
                    and np.linalg.norm(err[3:]) <= self.rotation_tolerance_rad)

    def _seeds(self, robot, q_ref) -> list[np.ndarray]:
        lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
        seeds = [] if q_ref is None else [np.clip(np.asarray(q_ref, dtype=float), lo, hi)]
        seeds.append(0.5 * (lo + hi))
        rng = np.random.default_rng(self.random_seed)
        seeds.extend(rng.uniform(lo, hi) for _ in range(self.n_random_seeds))
        return seeds

    def _error(self, robot, target: pin.SE3, q: np.ndarray, jacobian: bool):
        qt = robot.tree_from_q @ q + robot.tree_offset
        model, data, fid = robot.model, robot.data, robot.hand_frame_id
        if jacobian:
            pin.computeJointJacobians(model, data, qt)  # forward kinematics included
        else:
            pin.forwardKinematics(model, data, qt)
        iMd = pin.updateFramePlacement(model, data, fid).actInv(target)
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL) if jacobian else None
        err = pin.log6(iMd).vector
        if J is not None:
            # (Pinocchio returns a 6 x 1 Jacobian as a vector: a one-joint arm)
            J = -pin.Jlog6(iMd.inverse()) @ np.reshape(J, (6, model.nv)) @ robot.tree_from_q
        return err, J

    def _descend(self, robot, target: pin.SE3, q0: np.ndarray, lo, hi) -> tuple[np.ndarray, np.ndarray]:
        """Levenberg-Marquardt from q0, clipped into [lo, hi] when given; returns (q, final error twist)."""
        q = q0.copy() if lo is None else np.clip(q0, lo, hi)
        err, J = self._error(robot, target, q, True)
        e2 = float(err @ err)
        boost = 1.0
        for _ in range(self.max_iterations):
            if self._converged(err):
                break
            lam = boost * (e2 + LM_DAMPING_FLOOR)
            dq = -J.T @ np.linalg.solve(J @ J.T + lam * np.eye(6), err)
            q_new = q + dq if lo is None else np.clip(q + dq, lo, hi)
            err_new, _ = self._error(robot, target, q_new, False)
            e2_new = float(err_new @ err_new)
            if e2_new < e2:
                q, boost = q_new, max(boost / 10.0, 1.0)
                err, J = self._error(robot, target, q, True)
                e2 = e2_new
            else:
                boost *= 10.0
                if boost > 1e12:
                    break
        return q, err


def _wrap_revolute(robot, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """The joint vector with revolute coordinates moved by multiples of 2 pi into [lo, hi] (None if one cannot be)."""
    out = q.copy()
    two_pi = 2.0 * math.pi
    for i in range(len(q)):
        if lo[i] - LIMIT_SLACK <= out[i] <= hi[i] + LIMIT_SLACK:
            continue
        if robot.joint_kinds[i] != REVOLUTE:
            return None
        k = math.ceil((lo[i] - out[i]) / two_pi)
        out[i] += k * two_pi
        if out[i] > hi[i] + LIMIT_SLACK:
            return None
    return out


def _show(robot, i: int, x: float) -> str:
    return f"{math.degrees(x):.1f} deg" if robot.joint_kinds[i] == REVOLUTE else f"{x:.4f} m"
