"""Step 1 of the thesis planner (PLT): the shape constraints (section 3.2.1, eqs. 3.12-3.17, seed lines 820-867).

Two constraints make the Cartesian curve predictable:

* A. the *direction* of the generalised Cartesian velocity at every interior via point (eqs. 3.12-3.14), the
  bisector of the directions of the two adjoining segments, taken separately for the position part and for the
  orientation part (roll, pitch, yaw); mapped to joint space through the inverse Jacobian and normalised, it
  gives the joint unit velocity ``e_w`` of eq. 3.15 (zero at singular points);
* B. a *rectification pseudo-point* per segment (eqs. 3.16-3.17): the mid-point of two points set back by a
  fraction epsilon (the shape factor) of the segment length along the velocity directions at its ends, with
  its inverse kinematics.

Code: STEP1, VECT, LINEAR of appendix E (``tetreault_asea.F`` lines 1037-1124, 1896-1926, 1995-2026).

Variants of the velocity direction (the oracle README and its REPAIRS.md N14 explain them):

``"listing"``
    What appendix E does and what produced Table 4.2: STEP1 calls ``VECT(V(1,2), DELTA(J+1), XYT, J)``, so the
    direction used at point j + 1 is the bisector *at point j*; for j = 1 the listing reads ``XYT(., 0)``, which
    by storage association is the BLOCK DATA's upper joint limits in radians, taken as a Cartesian "point 0"
    (``robot.listing_point_zero_rad``: the IRB-6's BLOCK DATA limits, a URDF arm's upper joint limits, padded with
    zeros or cut to six values, which is what the listing's storage association amounts to).
``"text"``
    Eq. 3.13 as written: the bisector at the point itself (the oracle's ``eqfix`` build, ``-DVECT_FIX``).

Poses are 6-vectors (x, y, z [m], roll, pitch, yaw [rad]) as the Fortran's ``XYT``. Differences of orientation
are taken on the roll-pitch-yaw angles as the task gives them (the Fortran first wraps them into [0, 2 pi) with
ANGPOS, which changes nothing on the thesis task but would make a 350 degree detour on a task whose angles
cross 0); joint-space via points get the roll-pitch-yaw representation closest to the previous point's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.errors import InvalidInputError, JointLimitError, TrajoptError, UnreachablePoseError, fmt_number
from ..core.joint_points import same_point
from ..core.tasks import Command

UNIT_NORM_TOLERANCE = 1e-5  # UNITE's EPS: a vector shorter than this is set to zero (no direction)
SINGULAR_PIVOT_TOLERANCE = 1e-4  # MATINV's EPS: |pivot| below this marks the Jacobian singular (e_w = 0)
HALF_SEGMENT = 0.5  # the 0.5 of BETA = ATAN2(E, .5) in STEP1
VARIANTS = ("listing", "text")


@dataclass(frozen=True)
class ShapeConstraints:
    """Result of step 1 for a task of ``n`` via points (``n - 1`` segments).

    Attributes:
        variant: ``"listing"`` or ``"text"`` (see the module docstring).
        epsilon: shape factor of eq. 3.17 (the Fortran's ``E``).
        beta_rad: ``atan2(epsilon, 0.5)``, the angle bound of VECT's correction factor.
        poses: via-point poses (x, y, z [m], roll, pitch, yaw [rad]), shape (n, 6) (the Fortran's ``XYT``).
        joint_points: via points in joint space [rad], shape (n, nq).
        cartesian_direction: unit Cartesian velocity direction used at every point (position part, orientation
            part, each unit or zero), shape (n, 6); zero at the first and the last point.
        delta: VECT's correction factor at every point (``DELTA``, in [0, 1]; 0 at the ends), shape (n,).
        joint_unit_velocity: ``e_w`` of eq. 3.15 at every point, unit or zero, shape (n, nq) (``EW``).
        singular: True where the Jacobian was singular (``e_w`` set to zero), shape (n,).
        rectification_pose: the pose of eq. 3.17 per segment (x, y, z [m], roll, pitch, yaw [rad]),
            shape (n - 1, 6) (``PLG``).
        rectification_distance_m: distance of the rectification point from the straight line of its segment,
            (position [m], orientation [rad]) per segment, shape (n - 1, 2) (``DLL(1, j)``, ``DLL(4, j)``).
        commands: the command of every segment (MOVEL segments may be rectified).
    """

    variant: str
    epsilon: float
    beta_rad: float
    poses: np.ndarray
    joint_points: np.ndarray
    cartesian_direction: np.ndarray
    delta: np.ndarray
    joint_unit_velocity: np.ndarray
    singular: np.ndarray
    rectification_pose: np.ndarray
    rectification_distance_m: np.ndarray
    commands: tuple[Command, ...]
    _rect_q: np.ndarray | None = field(repr=False, default=None)
    _rect_errors: tuple = field(repr=False, default=())

    @property
    def n_segments(self) -> int:
        """Number of segments."""
        return len(self.rectification_pose)

    @property
    def rectification_q(self) -> np.ndarray:
        """Joint vectors [rad] of the rectification points, shape (n_segments, nq).

        Raises the error of the first segment whose rectification point has no inverse kinematics inside the
        joint limits (:class:`JointLimitError` or :class:`UnreachablePoseError`, naming the segment). Use
        :meth:`rectification_q_of` for one segment.
        """
        for err in self._rect_errors:
            if err is not None:
                raise err
        assert self._rect_q is not None  # set by step 1
        return self._rect_q.copy()

    def rectification_q_of(self, segment: int) -> np.ndarray:
        """Joint vector [rad] of the rectification point of segment ``segment`` (0-based); raises if none."""
        if not 0 <= segment < self.n_segments:
            raise InvalidInputError(f"segment index {segment} outside [0, {self.n_segments - 1}]")
        err = self._rect_errors[segment]
        if err is not None:
            raise err
        assert self._rect_q is not None  # set by step 1
        return self._rect_q[segment].copy()

    def rectification_pose_deg(self, segment: int) -> tuple[np.ndarray, np.ndarray]:
        """(position [m], roll-pitch-yaw [deg]) of the rectification point of segment ``segment`` (0-based)."""
        p = self.rectification_pose[segment]
        return p[:3].copy(), np.degrees(p[3:])

    @property
    def rectifiable(self) -> np.ndarray:
        """True for the segments whose rectification point has a valid inverse kinematics, shape (n_segments,)."""
        return np.array([e is None for e in self._rect_errors])


def _unit(v: np.ndarray) -> np.ndarray:
    """UNITE: v / |v|, or zero when |v| <= UNIT_NORM_TOLERANCE."""
    n = float(np.sqrt(v @ v))
    return v / n if n > UNIT_NORM_TOLERANCE else np.zeros_like(v)


def bisector(x_prev: np.ndarray, x: np.ndarray, x_next: np.ndarray, beta_rad: float) -> tuple[np.ndarray, float]:
    """VECT: unit bisector at pose ``x`` of the directions x_prev -> x and x -> x_next, and its factor DELTA.

    Eqs. 3.13-3.14 (seed lines 838-848) for the position part (0:3) and the orientation part (3:6) separately.
    DELTA = min over both parts of beta / theta where theta = acos(v2 . v) / 2 exceeds beta (else 1).

    Returns:
        (direction (6,), delta).
    """
    v = np.zeros(6)
    delta = 1.0
    for sl in (slice(0, 3), slice(3, 6)):
        v1 = _unit(x[sl] - x_prev[sl])
        v2 = _unit(x_next[sl] - x[sl])
        vv = _unit(v1 + v2)
        theta = math.acos(max(-1.0, min(1.0, float(v2 @ vv)))) / 2.0
        if beta_rad < theta:
            delta = min(delta, beta_rad / theta)
        v[sl] = vv
    return v, delta


TWO_PI = 2.0 * math.pi


def listing_angles(rpy_rad: np.ndarray) -> np.ndarray:
    """CONV2 of appendix E: roll-pitch-yaw [rad] reduced into [0, 2 pi) (ANGPOS), as STEP1 and MOVELA use them."""
    return np.mod(np.asarray(rpy_rad, dtype=float), TWO_PI)


def _closest_rpy(rpy_rad: np.ndarray, ref_rad: np.ndarray) -> np.ndarray:
    """The roll-pitch-yaw triple equivalent to ``rpy_rad`` closest to ``ref_rad`` (2 pi shifts, pitch flip)."""
    r, p, y = rpy_rad
    best, best_d = np.asarray(rpy_rad, dtype=float), np.inf
    for cand in (np.array([r, p, y]), np.array([r + math.pi, math.pi - p, y + math.pi])):
        cand = ref_rad + (cand - ref_rad + math.pi) % TWO_PI - math.pi
        d = float(np.linalg.norm(cand - ref_rad))
        if d < best_d:
            best, best_d = cand, d
    return best


def task_poses(robot, task, joint_points: np.ndarray, faithful: bool = True) -> np.ndarray:
    """Via-point poses (x, y, z [m], roll, pitch, yaw [rad]), shape (n, 6): the Fortran's ``XYT``.

    ``faithful`` (the listing): Cartesian points keep their roll-pitch-yaw as given, reduced into [0, 2 pi) as
    CONV2 does (a task whose angles cross 0 then gets a pseudo-point orientation far from both ends);
    joint-space points take the forward kinematics' roll-pitch-yaw, reduced the same way. Otherwise Cartesian
    points keep their angles as given and joint-space points take the representation closest to the previous
    point's.
    """
    poses = np.zeros((len(task.points), 6))
    for k, p in enumerate(task.points):
        if p.is_cartesian:
            rpy = np.radians(p.rpy_deg)
            poses[k] = np.r_[p.position_m, listing_angles(rpy) if faithful else rpy]
        else:
            pos, rpy_deg = robot.hand_position_rpy(joint_points[k])
            rpy = np.radians(rpy_deg)
            if faithful:
                rpy = listing_angles(rpy)
            elif k > 0:
                rpy = _closest_rpy(rpy, poses[k - 1, 3:])
            poses[k] = np.r_[pos, rpy]
    return poses


def listing_joint_points(robot, task) -> np.ndarray:
    """Via points in joint space [rad] as the listing has them (CINKI), shape (n, nq).

    Cartesian points: the robot's :meth:`listing_inverse_kinematics` of the pose (its branch, its angle
    representation; for the IRB-6 appendix E's INVKIN, theta5 in [0, 2 pi)); joint-space points as given.

    Raises:
        JointLimitError, UnreachablePoseError: naming the point (the listing stops there).
        InvalidInputError: two consecutive points are the same configuration.
    """
    q_task = None
    qs: list[np.ndarray] = []
    for k, p in enumerate(task.points):
        label = p.name or f"point {k + 1}"
        if p.is_cartesian:
            pose = np.r_[p.position_m, listing_angles(np.radians(p.rpy_deg))]
            # nearest the previous point, as Task.joint_points: on a redundant arm the same solution of the pose
            qs.append(np.asarray(robot.listing_inverse_kinematics(pose, point_name=f"via point {k + 1} ({label})",
                                                                  q_ref=qs[-1] if qs else None), dtype=float))
        else:
            if q_task is None:
                q_task = task.joint_points(robot)
            qs.append(q_task[k])
        if k > 0 and same_point(qs[k - 1], qs[k]):
            raise InvalidInputError(f"{label} is identical to the previous point (segment {k} has zero length); "
                                    "remove one of them")
    return np.array(qs)


def whole_turns_into_limits(robot, joint_points: np.ndarray) -> np.ndarray:
    """Every via point [rad], (n, nq), shifted joint by joint by whole turns into the robot's limits where possible."""
    lo, hi = np.asarray(robot.limits.q_lower_rad, float), np.asarray(robot.limits.q_upper_rad, float)
    q = np.array(joint_points, dtype=float)
    k = np.ceil((lo - q) / TWO_PI)
    shifted = q + TWO_PI * k
    return np.where(((q < lo) | (q > hi)) & (shifted <= hi), shifted, q)


def nearest_turn(q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """The joint vector q [rad] shifted joint by joint by whole turns to lie nearest q_ref [rad]."""
    return q + TWO_PI * np.round((q_ref - q) / TWO_PI)


def listing_point_zero(robot) -> np.ndarray:
    """The listing's "point 0" (``XYT(., 0)`` = the upper joint limits by storage association), shape (6,)."""
    p0 = np.asarray(robot.listing_point_zero_rad, dtype=float)[:6]
    return np.r_[p0, np.zeros(6 - len(p0))]


def point_directions(poses: np.ndarray, beta_rad: float, variant: str, point_zero: np.ndarray):
    """Cartesian velocity direction and DELTA at every via point (STEP1's loop over VECT).

    ``text``: bisector at the point itself (eq. 3.13). ``listing``: the bisector at the previous point, with the
    listing's "point 0" before the first point. Zero at the first and the last point.
    """
    n = len(poses)
    dirs, delta = np.zeros((n, 6)), np.zeros(n)
    ext = np.vstack([point_zero[None, :], poses])  # ext[k + 1] = poses[k]; ext[0] = "point 0"
    for p in range(1, n - 1):
        c = p if variant == "text" else p - 1  # point whose bisector is used at point p
        dirs[p], delta[p] = bisector(ext[c], ext[c + 1], ext[c + 2], beta_rad)
    return dirs, delta


def joint_unit_velocity(robot, q: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, bool]:
    """Eq. 3.15: e_w = J^-1 V / |J^-1 V| at configuration q [rad]; zero (and True) at a singular point.

    A square Jacobian is singular when a pivot of its partially pivoted elimination is below
    SINGULAR_PIVOT_TOLERANCE (MATINV); other shapes use the pseudo-inverse.
    """
    import scipy.linalg as sla

    J = np.asarray(robot.hand_jacobian(q), dtype=float)
    if J.shape[0] == J.shape[1]:
        lu, piv = sla.lu_factor(J, check_finite=False)
        if np.min(np.abs(np.diag(lu))) < SINGULAR_PIVOT_TOLERANCE:
            return np.zeros(J.shape[1]), True
        w = sla.lu_solve((lu, piv), direction, check_finite=False)
    else:
        s = np.linalg.svd(J, compute_uv=False)
        if s.min() < SINGULAR_PIVOT_TOLERANCE:
            return np.zeros(J.shape[1]), True
        w = np.linalg.pinv(J) @ direction
    return _unit(w), False


def rectification_pose(pose_a, pose_b, dir_a, dir_b, epsilon: float) -> tuple[np.ndarray, np.ndarray]:
    """LINEAR: eq. 3.17 for the position and the orientation parts, and the distances from the straight line.

    Returns:
        (pose (6,) [m, rad], distances (2,) (position [m], orientation [rad])).
    """
    plg, dist = np.zeros(6), np.zeros(2)
    for k, sl in enumerate((slice(0, 3), slice(3, 6))):
        d = pose_b[sl] - pose_a[sl]
        dle = math.sqrt(float(d @ d)) * epsilon
        p1 = pose_a[sl] + dle * dir_a[sl]
        p2 = pose_b[sl] - dle * dir_b[sl]
        plg[sl] = 0.5 * (p1 + p2)
        dist[k] = float(np.linalg.norm(np.cross(_unit(d), plg[sl] - pose_a[sl])))
    return plg, dist


def step1_shape_constraints(robot, task, joint_points=None, *, epsilon: float = 0.10,
                            variant: str = "listing") -> ShapeConstraints:
    """Thesis step 1 (eqs. 3.12-3.17; code STEP1): velocity directions, joint unit velocities, rectification points.

    Args:
        robot: a :class:`~trajopt.core.robots.SerialRobot`.
        task: the :class:`~trajopt.core.tasks.Task`.
        joint_points: the via points in joint space [rad], (n, nq); default (None): the listing's own
            (:func:`listing_joint_points`), with the rectification points in the listing's representation too;
            when given, each rectification point is shifted by whole turns to lie nearest its segment's mid-point,
            and the task's roll-pitch-yaw are not reduced into [0, 2 pi) (see :func:`task_poses`).
        epsilon: shape factor of eq. 3.17, in [0, 1] (thesis: 0.10).
        variant: ``"listing"`` (appendix E, Table 4.2) or ``"text"`` (eq. 3.13 as written).

    Returns:
        The :class:`ShapeConstraints`. The inverse kinematics of every rectification point is attempted; a MOVEL
        segment whose rectification point has none inside the joint limits raises here (the planner needs it);
        for a MOVEA segment the error is kept and raised by :attr:`ShapeConstraints.rectification_q`.

    Raises:
        InvalidInputError: epsilon outside [0, 1], unknown variant, or a joint_points shape mismatch.
        JointLimitError, UnreachablePoseError: a MOVEL segment's rectification point (the message names it).
    """
    if variant not in VARIANTS:
        raise InvalidInputError(f"unknown step-1 variant {variant!r}; valid: {', '.join(VARIANTS)}")
    if not (isinstance(epsilon, int | float) and math.isfinite(epsilon) and 0.0 <= epsilon <= 1.0):
        raise InvalidInputError(f"shape factor epsilon must be in [0, 1] (thesis: 0.10), got {fmt_number(epsilon)}")
    faithful = joint_points is None
    if faithful:
        joint_points = listing_joint_points(robot, task)
    joint_points = np.asarray(joint_points, dtype=float)
    n = len(task.points)
    if joint_points.shape != (n, robot.nq):
        raise InvalidInputError(f"joint_points must have shape ({n}, {robot.nq}), got {joint_points.shape}")
    beta = math.atan2(epsilon, HALF_SEGMENT)
    poses = task_poses(robot, task, joint_points, faithful)
    dirs, delta = point_directions(poses, beta, variant, listing_point_zero(robot))

    ew = np.zeros((n, robot.nq))
    singular = np.zeros(n, dtype=bool)
    for p in range(1, n - 1):
        ew[p], singular[p] = joint_unit_velocity(robot, joint_points[p], dirs[p])

    m = n - 1
    plg, dll = np.zeros((m, 6)), np.zeros((m, 2))
    rect_q = np.full((m, robot.nq), np.nan)
    errors: list[TrajoptError | None] = []
    commands = task.commands
    for j in range(m):
        plg[j], dll[j] = rectification_pose(poses[j], poses[j + 1], dirs[j], dirs[j + 1], epsilon)
        a = task.points[j].name or f"point {j + 1}"
        b = task.points[j + 1].name or f"point {j + 2}"
        label = f"rectification point of segment {j + 1} ({a} -> {b}, eq. 3.17, epsilon = {epsilon:g})"
        try:
            q_mid = 0.5 * (joint_points[j] + joint_points[j + 1])  # a redundant arm's IK starts there
            q = np.asarray(robot.listing_inverse_kinematics(plg[j], point_name=label, q_ref=q_mid), dtype=float)
            if not faithful:  # the whole turn nearest the segment's mid-point, inside the limits where possible
                q = nearest_turn(q, q_mid)
                q = whole_turns_into_limits(robot, q[None])[0]
            rect_q[j] = q
            errors.append(None)
        except (JointLimitError, UnreachablePoseError) as exc:
            err = type(exc)(f"{exc}; plan segment {j + 1} with MOVEA, choose a smaller epsilon, or move its via "
                            "points")
            if commands[j] is Command.MOVEL:
                raise err from exc
            errors.append(err)
    return ShapeConstraints(variant, float(epsilon), beta, poses, joint_points, dirs, delta, ew, singular, plg,
                            dll, tuple(commands), rect_q, tuple(errors))
