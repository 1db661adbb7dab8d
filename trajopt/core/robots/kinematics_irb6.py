"""Closed-form inverse kinematics of the IRB-6 (appendix C.2; the Fortran's INVKIN).

The derivation follows appendix C.2 with the wrist written in vector form, which avoids INVKIN's
case analysis for theta5 (and the OCR damage there: the lost statement that sets theta5 from S5, C5, and the
swapped names E and F). All eight branches (theta1 or theta1 + pi, the two wrist flips, elbow up or down)
are enumerated, wrapped into the joint limits modulo 2 pi, checked by forward kinematics, and the ones
inside the limits are kept. At a wrist singularity (z5 parallel to z3) theta6 is set to pi/2 as in INVKIN.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import JointLimitError, UnreachablePoseError
from .base import JointLimits

IK_FK_TOLERANCE_M = 1e-9  # [m] a branch is a solution when FK(q) reproduces the pose to this
REACH_TOLERANCE = 1e-12  # |cos theta3| may exceed 1 by round-off only
WRIST_SINGULAR_TOLERANCE = 1e-9  # |sin theta5| below this: wrist singular, theta6 := pi/2 (INVKIN)


@dataclass(frozen=True)
class Irb6Geometry:
    """DH lengths of chain 1 [m]: d1 = L1, a2 = L2, a3 = L3, d5 = L5, a6 = L6 (Table A.2)."""

    L1: float
    L2: float
    L3: float
    L5: float
    L6: float


def wrap_into(theta: float, lower: float, upper: float) -> float | None:
    """The representative of theta modulo 2 pi inside [lower, upper], or None if there is none."""
    two_pi = 2.0 * math.pi
    k = math.ceil((lower - theta) / two_pi - 1e-12)
    t = theta + k * two_pi
    if t < lower - 1e-12:
        t += two_pi
    return t if t <= upper + 1e-12 else None


def _branches(g: Irb6Geometry, p: np.ndarray, R6: np.ndarray):
    """Yield raw joint vectors (unwrapped) of all IK branches for frame 6 at (p, R6)."""
    x6, y6, z6 = R6[:, 0], R6[:, 1], R6[:, 2]
    w = p - g.L6 * x6  # origin of frame 5: in the arm's vertical plane
    if math.hypot(w[0], w[1]) < 1e-12:
        raise UnreachablePoseError("wrist centre on the axis of joint 1 (shoulder singularity)")
    th1_0 = math.atan2(w[1], w[0])
    for th1 in (th1_0, th1_0 + math.pi):
        c1, s1 = math.cos(th1), math.sin(th1)
        h = np.array([c1, s1, 0.0])
        z3 = np.array([s1, -c1, 0.0])
        a6, b6 = float(x6 @ z3), float(-y6 @ z3)  # = s5 c6, s5 s6
        if math.hypot(a6, b6) < WRIST_SINGULAR_TOLERANCE:
            th6_list: tuple[float, ...] = (math.pi / 2,)
        else:
            th6_0 = math.atan2(b6, a6)
            th6_list = (th6_0, th6_0 + math.pi)
        for th6 in th6_list:
            c6, s6 = math.cos(th6), math.sin(th6)
            x5 = c6 * x6 - s6 * y6
            z4 = s6 * x6 + c6 * y6  # = y5
            th5 = math.atan2(float(z3 @ x5), float(-(z3 @ z6)))
            th234 = math.atan2(float(z4 @ h), float(-z4[2]))
            p3 = w - g.L5 * z4  # origin of frame 3 (= frame 4)
            r, zz = float(p3 @ h), float(p3[2] - g.L1)
            c3 = (r * r + zz * zz - g.L2 ** 2 - g.L3 ** 2) / (2.0 * g.L2 * g.L3)
            if abs(c3) > 1.0 + REACH_TOLERANCE:
                continue
            c3 = max(-1.0, min(1.0, c3))
            for s3 in (-math.sqrt(1.0 - c3 * c3), math.sqrt(1.0 - c3 * c3)):
                th3 = math.atan2(s3, c3)
                th2 = math.atan2(zz, r) - math.atan2(g.L3 * s3, g.L2 + g.L3 * c3)
                yield np.array([th1, th2, th3, th234 - th2 - th3, th5, th6])


def inverse_kinematics_irb6(g: Irb6Geometry, p: np.ndarray, R6: np.ndarray, limits: JointLimits, *,
                            point_name: str, q_ref, fk: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Joint vector [rad] inside ``limits`` placing frame 6 at (p [m], R6); see the module docstring."""
    from .irb6 import HAND_IN_FRAME6_ROTATION

    target = np.eye(4)
    target[:3, :3] = R6 @ HAND_IN_FRAME6_ROTATION
    target[:3, 3] = p
    lo, hi = limits.q_lower_rad, limits.q_upper_rad
    found, outside, n_branches = [], [], 0
    try:
        branches = list(_branches(g, p, R6))
    except UnreachablePoseError as exc:
        raise UnreachablePoseError(f"{point_name}: position {p.tolist()} m: {exc}") from None
    for raw in branches:
        n_branches += 1
        wrapped = [wrap_into(raw[i], lo[i], hi[i]) for i in range(6)]
        bad = [i for i in range(6) if wrapped[i] is None]
        if bad:
            outside.append((raw, bad))
            continue
        q = np.array(wrapped)
        X = fk(q)
        if np.max(np.abs(X - target)) < 1e3 * IK_FK_TOLERANCE_M:
            found.append(q)
    if n_branches == 0:
        raise UnreachablePoseError(
            f"{point_name}: position {np.round(p, 4).tolist()} m is out of reach of the arm (no elbow angle "
            f"reaches it); move the point closer to the shoulder")
    if not found:
        desc = "; ".join(
            "branch " + ", ".join(f"theta{i + 1}={math.degrees(raw[i]) % 360:.1f} deg outside "
                                  f"[{math.degrees(lo[i]):.0f}, {math.degrees(hi[i]):.0f}]" for i in bad)
            for raw, bad in outside)
        raise JointLimitError(f"{point_name}: every inverse-kinematics solution of position "
                              f"{np.round(p, 4).tolist()} m violates a joint limit ({desc}); change the pose")
    if q_ref is not None and len(found) > 1:
        q_ref = np.asarray(q_ref, dtype=float)
        found.sort(key=lambda q: float(np.sum((q - q_ref) ** 2)))
    return found[0]


LISTING_EPS = 1e-5  # INVKIN's EPS: |sin theta5| and |(DX, DY)| below this: wrist singular, theta6 := pi/2


def listing_angle(theta: float) -> float:
    """ANGPOS of appendix E: theta [rad] reduced into [0, 2 pi)."""
    return theta % (2.0 * math.pi)


def listing_check(theta: float, lower: float, upper: float) -> bool:
    """CHECK of appendix E: theta inside [lower, upper], or outside [upper, lower] when lower >= upper."""
    if lower < upper:
        return lower <= theta <= upper
    return not (upper <= theta <= lower)


def listing_invkin(g: Irb6Geometry, pose_rad, lower_rad, upper_rad) -> tuple[np.ndarray, list[int]]:
    """INVKIN of appendix E (``tetreault_asea.F`` lines 2239-2389, repairs R24, R25), in float64.

    One branch only: theta1 = atan2 of the wrist point (never theta1 + pi), theta6 = atan2(DY, DX) or that
    plus pi when outside its limits, elbow with sin theta3 < 0; theta2..theta6 reduced into [0, 2 pi) by ANGPOS
    (theta1 stays in (-pi, pi]). ``lower_rad``, ``upper_rad`` are the limits as CONV1 leaves them (theta1 in
    (-pi, pi], the others in [0, 2 pi]).

    Args:
        g: the DH lengths.
        pose_rad: (x, y, z [m], roll, pitch, yaw [rad]) of the hand, the Fortran's X.
        lower_rad: lower joint limits [rad], (6,).
        upper_rad: upper joint limits [rad], (6,).

    Returns:
        (theta [rad] (6,), 0-based joints that fail CHECK; NaN angles fail it, as out of reach does).
    """
    px, py, pz, psi, th, phi = (float(v) for v in pose_rad)
    sps, cps, sph, cph, sth, cth = (math.sin(psi), math.cos(psi), math.sin(phi), math.cos(phi), math.sin(th),
                                    math.cos(th))
    xn, yn, zn = cph * cth, sph * cth, -sth
    ox, oy, oz = cph * sth * sps - sph * cps, sph * sth * sps + cph * cps, cth * sps
    ax, ay, az = cph * sth * cps + sph * sps, sph * sth * cps - cph * sps, cth * cps
    t = [0.0] * 6
    t[0] = math.atan2(py - ay * g.L6, px - ax * g.L6)
    s1, c1 = math.sin(t[0]), math.cos(t[0])
    c5 = yn * c1 - xn * s1
    dy, dx = ox * s1 - oy * c1, ax * s1 - ay * c1
    s5 = math.sqrt(max(0.0, 1.0 - c5 * c5))
    if s5 < LISTING_EPS and math.hypot(dx, dy) < LISTING_EPS:
        t[5] = math.pi / 2.0
    else:
        t[5] = math.atan2(dy, dx)
        if not listing_check(t[5], lower_rad[5], upper_rad[5]):
            t[5] += math.pi
    t[5] = listing_angle(t[5])
    s6, c6 = math.sin(t[5]), math.cos(t[5])
    dx1, dx2, dx3 = ax * c6 + ox * s6, ay * c6 + oy * s6, az * c6 + oz * s6
    with np.errstate(divide="ignore", invalid="ignore"):
        if abs(dx3) > abs(dx1) and abs(dx3) > abs(dx2):
            s5 = float(np.divide(c5 * zn, dx3))
        elif abs(dx1) > abs(dx2):
            s5 = float(np.divide(s1 + c5 * xn, dx1))
        else:
            s5 = float(np.divide(c5 * yn - c1, dx2))
    t[4] = listing_angle(math.atan2(s5, c5)) if math.isfinite(s5) else math.nan
    e = c1 * (-g.L5 * (ax * s6 - ox * c6) - g.L6 * ax + px) + s1 * (-g.L5 * (ay * s6 - oy * c6) - g.L6 * ay + py)
    f = -g.L5 * (az * s6 - oz * c6) - g.L6 * az + pz - g.L1
    c3 = (e * e + f * f - g.L3 ** 2 - g.L2 ** 2) / (2.0 * g.L2 * g.L3)
    if abs(c3) > 1.0:
        t[1] = t[2] = t[3] = math.nan
    else:
        s3 = -math.sqrt(1.0 - c3 * c3)
        t[2] = listing_angle(math.atan2(s3, c3))
        sign = -1.0 if f < 0.0 else 1.0
        beta = math.atan2(g.L3 * c3 + g.L2, g.L3 * s3)
        r2 = g.L2 ** 2 + g.L3 ** 2 + 2.0 * g.L2 * g.L3 * c3
        t[1] = listing_angle(beta - math.atan2(e, sign * math.sqrt(max(0.0, r2 - e * e))))
        s5, c5 = math.sin(t[4]), math.cos(t[4])
        xnx = c1 * (c5 * (ax * c6 + ox * s6) + xn * s5) + s1 * (c5 * (ay * c6 + oy * s6) + yn * s5)
        yny = c5 * (az * c6 + oz * s6) + zn * s5
        t[3] = listing_angle(math.atan2(yny, xnx) - t[1] - t[2])
    bad = [i for i in range(6) if not (math.isfinite(t[i]) and listing_check(t[i], lower_rad[i], upper_rad[i]))]
    return np.array(t), bad


@dataclass(frozen=True)
class Irb6ClosedFormIK:
    """The IRB-6's closed-form IK (appendix C.2) as the robot's IK solver.

    Attributes:
        geometry: DH lengths of chain 1 [m].
    """

    geometry: Irb6Geometry

    def solve(self, robot, position_m: np.ndarray, rpy_deg: np.ndarray, *, point_name: str, q_ref) -> np.ndarray:
        """Joint vector [rad] inside ``robot.limits`` for a hand pose (position [m], roll-pitch-yaw [deg]).

        When several branches lie inside the limits, the one closest to ``q_ref`` [rad] is returned (default: the
        first in the thesis's branch order).

        Raises:
            UnreachablePoseError: the pose is outside the workspace.
            JointLimitError: every solution violates a joint limit (the message lists them).
        """
        from .irb6 import HAND_IN_FRAME6_ROTATION
        from .rotations import rpy_deg_to_matrix

        R6 = rpy_deg_to_matrix(rpy_deg) @ HAND_IN_FRAME6_ROTATION.T
        return inverse_kinematics_irb6(self.geometry, np.asarray(position_m, float), R6, robot.limits,
                                       point_name=point_name, q_ref=q_ref, fk=robot.forward_kinematics)

    def listing_solve(self, robot, pose_rad: np.ndarray, *, point_name: str, q_ref=None) -> np.ndarray:
        """Appendix E's own inverse kinematics (INVKIN): its one branch, angles as the listing represents them.

        The planner's faithful variants use it (a pose has up to eight solutions; the listing takes one and
        stops when that one is outside its limits, "Le point suivant n'est pas accessible"). theta1 in
        (-pi, pi], theta2..theta6 in [0, 2 pi) (ANGPOS), limits of the BLOCK DATA (theta5 in [0, 360] deg).

        Args:
            robot: the IRB-6 (unused: the listing's limits are the BLOCK DATA's).
            pose_rad: hand pose (x, y, z [m], roll, pitch, yaw [rad]), R = Rz(yaw) Ry(pitch) Rx(roll).
            point_name: name of the point, used in error messages.
            q_ref: unused (the listing takes its one branch, whatever the previous point).

        Raises:
            JointLimitError: the listing's solution violates a joint limit (the listing stops there).
        """
        from .irb6 import BLOCK_DATA_LOWER_LIMITS_RAD, BLOCK_DATA_UPPER_LIMITS_RAD

        pose = np.asarray(pose_rad, dtype=float)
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
