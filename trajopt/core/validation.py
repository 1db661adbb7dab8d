"""The validator shared by every method: continuity, via points, limits on dense sampling, deviation.

One tolerance for everyone: a limit of the constraint set is kept when its peak ratio on dense sampling is at
most :data:`LIMIT_TOLERANCE` (1 % over), whatever the method. :func:`feasible_duration_s` gives the duration
after the smallest uniform time scaling that brings every limit of the set within that tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from numbers import Real

import numpy as np

from .errors import InvalidInputError, fmt_number, fmt_values
from .result import ConstraintSet
from .robots.joints import fmt_joint_change
from .trajectory import DEFAULT_SAMPLE_STEP_S, Trajectory

LIMIT_TOLERANCE = 1.01  # peak |value| / limit allowed for every limit of a constraint set (torque, speed)
FEASIBLE_SCALE_REL = 1e-5  # relative precision of the bisection of feasible_duration_s
FEASIBLE_SCALE_MAX = 1e3  # largest time-scaling factor feasible_duration_s tries
MAX_DEVIATION_BOUND_M = 100.0  # [m] a deviation bound (max_deviation_m) beyond any arm's reach is no bound: refused


@dataclass(frozen=True)
class Tolerances:
    """Named tolerances of the validator.

    Attributes:
        continuity_q_rad: allowed jump of q at a knot [rad].
        continuity_qd_rad_s: allowed jump of q_dot at a knot [rad/s].
        continuity_qdd_rad_s2: allowed jump of q_ddot at a knot [rad/s^2] (only if the method claims it).
        via_joint_rad: allowed joint error at a via time [rad].
        torque_ratio: allowed peak |tau| / tau_max (LIMIT_TOLERANCE, the same for every method).
        speed_ratio: allowed peak |q_dot| / q_dot_max under ``torque+speed`` (LIMIT_TOLERANCE).
        position_rad: allowed excursion beyond a joint position limit [rad].
        rest_rad_s: allowed |q_dot| at start and end [rad/s].
        obstacle_m: allowed depth of the hand inside an obstacle of the task [m] (between samples it can go a
            little deeper than at them).
    """

    continuity_q_rad: float = 1e-9
    continuity_qd_rad_s: float = 1e-7
    continuity_qdd_rad_s2: float = 1e-5
    via_joint_rad: float = 1e-9
    torque_ratio: float = LIMIT_TOLERANCE
    speed_ratio: float = LIMIT_TOLERANCE
    position_rad: float = 1e-9
    rest_rad_s: float = 1e-9
    obstacle_m: float = 1e-4

    def __post_init__(self):
        for name, value in vars(self).items():
            if isinstance(value, bool) or not isinstance(value, Real) or not (math.isfinite(value) and value >= 0):
                raise InvalidInputError(f"Tolerances.{name} must be a finite number >= 0, got {value!r:.40}")
        for name in ("torque_ratio", "speed_ratio"):
            if getattr(self, name) <= 0:
                raise InvalidInputError(f"Tolerances.{name} is a ratio to the limit and must be > 0 (1.01: 1 % over)")


DEFAULT_TOLERANCES = Tolerances()


def is_scalable_failure(failure: str) -> bool:
    """True for a validator failure a uniform time scaling removes (a motor torque or joint speed excess)."""
    return failure.startswith(("motor ", "joint ")) and ("torque" in failure or "speed" in failure)


@dataclass
class ValidationReport:
    """What the validator found; ``passed`` is the verdict, ``failures`` says why not."""

    duration_s: float
    max_jumps: dict[str, float]
    via_joint_error_rad: np.ndarray
    via_cartesian_error_m: np.ndarray
    peak_speed_ratio: np.ndarray
    peak_torque_ratio: np.ndarray
    position_violation_rad: np.ndarray
    deviation_cm: np.ndarray
    rest_speed_rad_s: float
    n_samples: int
    failures: list[str] = field(default_factory=list)
    via_tolerance_rad: float = DEFAULT_TOLERANCES.via_joint_rad
    via_speed_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rest_tolerance_rad_s: float = DEFAULT_TOLERANCES.rest_rad_s
    peak_acceleration_ratio: np.ndarray | None = None
    constraint_set: ConstraintSet = ConstraintSet.TORQUE
    obstacle_clearance_m: np.ndarray = field(default_factory=lambda: np.zeros(0))  # smallest, per obstacle [m]

    @property
    def min_obstacle_clearance_m(self) -> float:
        """Smallest distance [m] of the hand from an obstacle's surface on the samples (inf without obstacles)."""
        return float(np.min(self.obstacle_clearance_m)) if self.obstacle_clearance_m.size else math.inf

    @property
    def limits_failed(self) -> bool:
        """True when a torque or speed check of the set failed (the ones a uniform time scaling can fix)."""
        return any(is_scalable_failure(f) for f in self.failures)

    @property
    def passed(self) -> bool:
        """True when no check failed."""
        return not self.failures

    @property
    def visits_via_points(self) -> bool:
        """True when every via point is reached within the tolerance at its via time."""
        return bool(np.all(self.via_joint_error_rad <= self.via_tolerance_rad))

    @property
    def stops_at_via_points(self) -> bool:
        """True when the joint speed is zero (within the rest tolerance) at every intermediate via time."""
        inner = self.via_speed_rad_s[1:-1]
        return bool(inner.size) and bool(np.all(inner <= self.rest_tolerance_rad_s))

    @property
    def max_deviation_cm(self) -> float:
        """Largest hand deviation from the straight lines between via points [cm]."""
        return float(np.max(self.deviation_cm)) if self.deviation_cm.size else 0.0

    @property
    def verdict(self) -> str:
        """``"pass"`` or ``"FAIL: ..."``."""
        return "pass" if self.passed else "FAIL: " + "; ".join(self.failures)

    def summary(self) -> dict:
        """A JSON-friendly summary."""
        return {"passed": self.passed, "failures": list(self.failures), "duration_s": self.duration_s,
                "max_jumps": self.max_jumps, "via_joint_error_rad": self.via_joint_error_rad.tolist(),
                "via_cartesian_error_m": self.via_cartesian_error_m.tolist(),
                "peak_speed_ratio": self.peak_speed_ratio.tolist(),
                "peak_torque_ratio": self.peak_torque_ratio.tolist(),
                "max_deviation_cm": self.max_deviation_cm, "deviation_cm": self.deviation_cm.tolist(),
                "obstacle_clearance_m": self.obstacle_clearance_m.tolist(), "n_samples": self.n_samples}


def segment_deviation_m(hand_xyz: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Distances [m] of hand positions (N, 3) from the straight segment start -> end."""
    d = end - start
    L2 = float(d @ d)
    s = np.clip(((hand_xyz - start) @ d) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(hand_xyz))
    return np.linalg.norm(hand_xyz - (start + s[:, None] * d), axis=1)


def validate(trajectory: Trajectory, robot, via_points_q: np.ndarray, *,
             constraint_set: ConstraintSet | str = ConstraintSet.TORQUE, require_via: bool = True,
             require_rest: bool = True, step_s: float = DEFAULT_SAMPLE_STEP_S,
             tolerances: Tolerances = DEFAULT_TOLERANCES, obstacles=()) -> ValidationReport:
    """Check a trajectory against the robot's limits on dense sampling (every knot included).

    Args:
        trajectory: the trajectory to check.
        robot: a :class:`~trajopt.core.robots.SerialRobot`.
        via_points_q: the via points in joint space [rad], (n_points, nq).
        constraint_set: ``torque`` checks torques and positions; ``torque+speed`` checks joint speeds too
            (speed ratios are reported in both cases); ``speed+acceleration`` is checked as ``torque+speed``, its
            acceleration ratios reported, not limits (see :class:`~trajopt.core.result.ConstraintSet`).
        require_via: fail if the via points are not visited at the via times (ILA case A does not visit them).
        require_rest: fail if q_dot is not zero at start and end.
        step_s: sampling step [s].
        tolerances: the named tolerances.
        obstacles: the task's :class:`~trajopt.core.tasks.Obstacle` spheres: the hand must keep out of each, on
            the samples, within ``tolerances.obstacle_m``.
    """
    constraint_set = ConstraintSet(constraint_set)
    if constraint_set is ConstraintSet.SPEED_ACCELERATION:
        constraint_set = constraint_set.comparison_set
    tol = tolerances
    if not isinstance(trajectory, Trajectory):
        raise InvalidInputError(f"validate: expected a Trajectory, got {type(trajectory).__name__}")
    if not hasattr(robot, "limits") or not hasattr(robot, "inverse_dynamics_batch"):
        raise InvalidInputError(f"validate: expected a robot, got {type(robot).__name__}")
    if not isinstance(tolerances, Tolerances):
        raise InvalidInputError(f"validate: tolerances must be a Tolerances, got {type(tolerances).__name__}")
    try:
        via_points_q = np.asarray(via_points_q, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError("validate: the via points must be numbers, (n_points, nq) [rad]") from None
    if via_points_q.ndim != 2 or via_points_q.shape[1] != robot.nq or trajectory.n_joints != robot.nq:
        raise InvalidInputError(f"validate: via points of shape {via_points_q.shape} and a trajectory of "
                                f"{trajectory.n_joints} joints for a robot of {robot.nq}")
    if not np.all(np.isfinite(via_points_q)):
        k = int(np.flatnonzero(~np.isfinite(via_points_q).all(axis=1))[0])
        raise InvalidInputError(f"validate: via point {k + 1} is not finite ({fmt_values(via_points_q[k])}); give "
                                "the task's joint points [rad]")
    obstacles = _check_obstacles(obstacles)
    failures: list[str] = []
    lim = robot.limits

    jumps = trajectory.knot_jumps()
    max_jumps = {name: float(jumps[:, d].max()) if jumps.size else 0.0
                 for d, name in enumerate(("q_rad", "qd_rad_s", "qdd_rad_s2"))}
    if max_jumps["q_rad"] > tol.continuity_q_rad:
        failures.append(f"q jumps by {max_jumps['q_rad']:.3g} rad at a knot")
    if max_jumps["qd_rad_s"] > tol.continuity_qd_rad_s:
        failures.append(f"q_dot jumps by {max_jumps['qd_rad_s']:.3g} rad/s at a knot")
    if trajectory.continuity_order >= 2 and max_jumps["qdd_rad_s2"] > tol.continuity_qdd_rad_s2:
        failures.append(f"q_ddot jumps by {max_jumps['qdd_rad_s2']:.3g} rad/s^2 at a knot (claimed continuous)")

    vt = trajectory.via_times_s
    via_speed = np.max(np.abs(trajectory.qd(vt)), axis=1) if len(vt) else np.zeros(0)
    if len(vt) != len(via_points_q):
        failures.append(f"{len(vt)} via times for {len(via_points_q)} via points")
        via_err = np.full(len(via_points_q), np.inf)
        cart_err = np.full(len(via_points_q), np.inf)
    else:
        qv = trajectory.q(vt)
        via_err = np.max(np.abs(qv - via_points_q), axis=1)
        cart_err = np.linalg.norm(robot.hand_positions(qv) - robot.hand_positions(via_points_q), axis=1)
        if require_via and np.any(via_err > tol.via_joint_rad):
            k = int(np.argmax(via_err))
            failures.append(f"via point {k + 1} missed by {via_err[k]:.3g} rad ({cart_err[k] * 100:.3g} cm)")

    # the motion joins the task's first and last points, whatever it claims of its via times (with require_via off,
    # ILA without stops, a re-timed reference, nothing tied a trajectory 10 deg away from them to the task)
    q_ends = trajectory.q(trajectory.breakpoints_s[[0, -1]])
    for k, (label, q_end) in enumerate((("starts", q_ends[0]), ("ends", q_ends[1]))):
        point = 0 if k == 0 else len(via_points_q) - 1
        err = float(np.max(np.abs(q_end - via_points_q[point])))
        if err > tol.via_joint_rad:
            cm = 100 * float(np.linalg.norm(robot.hand_positions(q_end[None])[0]
                                            - robot.hand_positions(via_points_q[point:point + 1])[0]))
            failures.append(f"the motion {label} {err:.3g} rad ({cm:.3g} cm) from via point {point + 1}")

    via_xyz = robot.hand_positions(via_points_q)
    peaks = _DensePeaks(trajectory, robot, step_s, via_xyz if len(vt) == len(via_points_q) else None, obstacles)
    speed_ratio, torque_ratio = peaks.speed / lim.qd_max_rad_s, peaks.torque / lim.tau_max_nm
    accel_ratio = (peaks.accel / lim.qdd_max_rad_s2) if lim.qdd_max_rad_s2 is not None else None
    pos_viol = np.maximum(peaks.above_upper, peaks.below_lower).clip(0.0)
    # a non-finite peak (the dynamics of a model with non-finite data) is a failure, never a pass: not (x <= limit)
    if np.any(~(torque_ratio <= tol.torque_ratio)):
        i = int(np.argmax(np.where(np.isfinite(torque_ratio), torque_ratio, np.inf)))
        failures.append(f"motor {i + 1} torque reaches {_ratio_text(torque_ratio[i])} x its limit "
                        f"{lim.tau_max_nm[i]:g} N m (t = {peaks.torque_time_s[i]:.3f} s)")
    if constraint_set is ConstraintSet.TORQUE_SPEED and np.any(~(speed_ratio <= tol.speed_ratio)):
        i = int(np.argmax(np.where(np.isfinite(speed_ratio), speed_ratio, np.inf)))
        failures.append(f"joint {i + 1} speed reaches {_ratio_text(speed_ratio[i])} x its limit "
                        f"{lim.qd_max_rad_s[i]:g} rad/s")
    if np.any(pos_viol > tol.position_rad):
        i = int(np.argmax(pos_viol))
        failures.append(f"joint {i + 1} leaves its position limits by {fmt_joint_change(robot, i, pos_viol[i])}")
    rest = float(max(np.max(np.abs(peaks.qd_first)), np.max(np.abs(peaks.qd_last))))
    if require_rest and rest > tol.rest_rad_s:
        failures.append(f"not at rest at start/end (|q_dot| = {rest:.3g} rad/s)")
    for k, ob in enumerate(obstacles):
        if peaks.clearance_m[k] < -tol.obstacle_m:
            failures.append(f"the hand enters {ob.name or f'obstacle {k + 1}'} by {-100 * peaks.clearance_m[k]:.3g} cm "
                            f"(t = {peaks.clearance_time_s[k]:.3f} s)")
    dev = 100.0 * peaks.deviation_m if len(vt) == len(via_points_q) else np.zeros(max(len(via_points_q) - 1, 0))
    return ValidationReport(trajectory.duration_s, max_jumps, via_err, cart_err, speed_ratio, torque_ratio,
                            pos_viol, dev, rest, peaks.n_samples, failures, tol.via_joint_rad, via_speed,
                            tol.rest_rad_s, accel_ratio, constraint_set, peaks.clearance_m)


def _ratio_text(x: float) -> str:
    """A peak ratio as a message shows it: 3 decimals, or 4 significant digits when large (1.883e+100)."""
    return f"{x:.3f}" if abs(x) < 1e4 else fmt_number(x)


def _check_obstacles(obstacles) -> tuple:
    """The validator's obstacles as a tuple of :class:`~trajopt.core.tasks.Obstacle`, or InvalidInputError."""
    from .tasks import Obstacle

    if isinstance(obstacles, Obstacle):
        obstacles = (obstacles,)
    try:
        items = tuple(obstacles)
    except TypeError:
        raise InvalidInputError(f"validate: obstacles must be a sequence of trajopt.core.tasks.Obstacle (the task's "
                                f"obstacles), got {type(obstacles).__name__}") from None
    for k, ob in enumerate(items):
        if not isinstance(ob, Obstacle):
            raise InvalidInputError(f"validate: obstacle {k + 1} must be a trajopt.core.tasks.Obstacle(center_m, "
                                    f"radius_m), got {type(ob).__name__}")
    return items


class _DensePeaks:
    """Peaks of a trajectory on its dense sampling, taken in chunks (bounded memory for long trajectories).

    Attributes (per joint unless said): speed [rad/s], accel [rad/s^2], torque [N m] peaks of |value|;
    torque_time_s: when each torque peak occurs [s]; above_upper / below_lower: largest q - q_upper and
    q_lower - q [rad]; qd_first / qd_last: joint speeds at the first and last sample; deviation_m: per segment,
    the largest hand distance [m] from the straight line between its via points (when ``via_xyz`` is given);
    n_samples: samples taken; clearance_m / clearance_time_s: per obstacle, the hand's smallest distance from its
    surface [m] and when [s].
    """

    def __init__(self, trajectory: Trajectory, robot, step_s: float, via_xyz: np.ndarray | None = None,
                 obstacles=()):
        lim, n = robot.limits, trajectory.n_joints
        self.speed, self.accel, self.torque = np.zeros(n), np.zeros(n), np.zeros(n)
        self.torque_time_s = np.zeros(n)
        self.above_upper, self.below_lower = np.full(n, -np.inf), np.full(n, -np.inf)
        self.qd_first = self.qd_last = np.zeros(n)
        vt = trajectory.via_times_s
        self.deviation_m = np.zeros(max(len(vt) - 1, 0))
        self.n_samples = 0
        self.clearance_m, self.clearance_time_s = np.full(len(obstacles), np.inf), np.zeros(len(obstacles))
        for t, q, qd, qdd in trajectory.sample_chunks(step_s):
            if self.n_samples == 0:
                self.qd_first = qd[0].copy()
            self.qd_last = qd[-1].copy()
            self.n_samples += len(t)
            tau = np.abs(robot.inverse_dynamics_batch(q, qd, qdd))
            k = np.argmax(tau, axis=0)
            peak = tau[k, np.arange(n)]
            better = peak > self.torque
            self.torque_time_s = np.where(better, t[k], self.torque_time_s)
            self.torque = np.maximum(self.torque, peak)
            self.speed = np.maximum(self.speed, np.max(np.abs(qd), axis=0))
            self.accel = np.maximum(self.accel, np.max(np.abs(qdd), axis=0))
            self.above_upper = np.maximum(self.above_upper, np.max(q - lim.q_upper_rad, axis=0))
            self.below_lower = np.maximum(self.below_lower, np.max(lim.q_lower_rad - q, axis=0))
            deviations = via_xyz is not None and len(self.deviation_m) > 0
            if not (deviations or obstacles):
                continue
            hand = robot.hand_positions(q)
            for k, ob in enumerate(obstacles):
                c = ob.clearance_m(hand)
                i = int(np.argmin(c))
                if c[i] < self.clearance_m[k]:
                    self.clearance_m[k], self.clearance_time_s[k] = float(c[i]), float(t[i])
            if deviations:
                assert via_xyz is not None
                for j in range(len(self.deviation_m)):
                    sel = (t >= vt[j]) & (t <= vt[j + 1])
                    if np.any(sel):
                        d = float(np.max(segment_deviation_m(hand[sel], via_xyz[j], via_xyz[j + 1])))
                        self.deviation_m[j] = max(self.deviation_m[j], d)


def dense_peak_ratios(trajectory: Trajectory, robot,
                      step_s: float = DEFAULT_SAMPLE_STEP_S) -> tuple[np.ndarray, np.ndarray]:
    """Peak |motor torque| / limit and peak |joint speed| / limit (nq,) each, on the validator's dense sampling."""
    peaks = _DensePeaks(trajectory, robot, step_s)
    return peaks.torque / robot.limits.tau_max_nm, peaks.speed / robot.limits.qd_max_rad_s


def _limits_hold(trajectory: Trajectory, robot, constraint_set: ConstraintSet, step_s: float,
                 tolerances: Tolerances) -> bool:
    torque, speed = dense_peak_ratios(trajectory, robot, step_s)
    ok = bool(np.all(torque <= tolerances.torque_ratio))
    if constraint_set.checks_speed:
        ok = ok and bool(np.all(speed <= tolerances.speed_ratio))
    return ok


def feasible_duration_s(trajectory: Trajectory, robot, *, constraint_set: ConstraintSet | str,
                        step_s: float = DEFAULT_SAMPLE_STEP_S, tolerances: Tolerances = DEFAULT_TOLERANCES,
                        report: ValidationReport | None = None) -> float:
    """Duration [s] after the smallest uniform time scaling that keeps every torque and speed limit of the set.

    The trajectory is slowed by a factor k >= 1 (q(t / k)); the smallest k with every peak ratio within the
    tolerance, on dense sampling of the scaled trajectory (every knot included), is found by bisection on
    that check, to a relative precision FEASIBLE_SCALE_REL (rounded up, so the returned duration passes).
    Gravity torques do not scale, so a motion whose gravity load alone exceeds a limit has no feasible
    scaling, and neither has one that leaves a joint position limit or enters an obstacle: NaN.

    Args:
        trajectory: the trajectory.
        robot: the robot.
        constraint_set: the set whose limits must hold (``speed+acceleration`` is checked as ``torque+speed``).
        step_s: sampling step [s].
        tolerances: the validator's tolerances.
        report: the validator's report of ``trajectory`` (same step and tolerances), if already computed.
    """
    if not isinstance(trajectory, Trajectory):
        raise InvalidInputError(f"feasible_duration_s: expected a Trajectory, got {type(trajectory).__name__}")
    if report is not None and not isinstance(report, ValidationReport):
        raise InvalidInputError(f"feasible_duration_s: report must be the ValidationReport of validate(trajectory, "
                                f"...) or None, got {type(report).__name__}")
    cs = ConstraintSet(constraint_set).comparison_set
    if report is None:
        report = validate(trajectory, robot, np.asarray(trajectory.q(trajectory.via_times_s)), constraint_set=cs,
                          require_via=False, require_rest=False, step_s=step_s, tolerances=tolerances)
    if np.any(report.position_violation_rad > tolerances.position_rad) or np.any(
            report.obstacle_clearance_m < -tolerances.obstacle_m):  # no time scaling changes the path
        return float("nan")
    # k = 1: the report's peaks are those of this trajectory on this sampling (no second dynamics pass)
    holds = bool(np.all(report.peak_torque_ratio <= tolerances.torque_ratio))
    if cs.checks_speed:
        holds = holds and bool(np.all(report.peak_speed_ratio <= tolerances.speed_ratio))
    if holds:
        return trajectory.duration_s
    gravity = np.max([np.max(np.abs(robot.gravity_torque_batch(q)), axis=0)
                      for _, q, _, _ in trajectory.sample_chunks(step_s)], axis=0) / robot.limits.tau_max_nm
    if np.any(gravity > tolerances.torque_ratio):  # slowing down leaves tau -> G(q): no scaling helps
        return float("nan")
    lo, hi = 1.0, 1.0
    while True:
        hi *= 1.25
        if hi > FEASIBLE_SCALE_MAX:
            return float("nan")
        if _limits_hold(trajectory.time_scaled(hi), robot, cs, step_s, tolerances):
            break
        lo = hi
    while hi - lo > FEASIBLE_SCALE_REL * lo:
        mid = 0.5 * (lo + hi)
        if _limits_hold(trajectory.time_scaled(mid), robot, cs, step_s, tolerances):
            hi = mid
        else:
            lo = mid
    return trajectory.duration_s * hi


__all__ = ["DEFAULT_TOLERANCES", "LIMIT_TOLERANCE", "Tolerances", "ValidationReport", "dense_peak_ratios",
           "feasible_duration_s", "segment_deviation_m", "validate"]


def slowed_to_pass(trajectory: Trajectory, robot, via_points_q: np.ndarray, *,
                   constraint_set: ConstraintSet | str, require_via: bool = True,
                   step_s: float = DEFAULT_SAMPLE_STEP_S,
                   tolerances: Tolerances = DEFAULT_TOLERANCES) -> tuple[Trajectory, float, ValidationReport]:
    """A method's own check of its result: the trajectory, slowed uniformly just enough to pass the validator.

    Used by the methods whose discretisation keeps the limits at its nodes or grid points only (CasADi, the
    path parameterisations): where a torque or speed bulges past its limit in between, the result is slowed by
    the smallest factor that passes (:func:`feasible_duration_s`); a trajectory that passes is returned as it
    is. Returns (trajectory, factor >= 1, or NaN when no scaling mends it, report of the returned trajectory).
    """
    rep = validate(trajectory, robot, via_points_q, constraint_set=constraint_set, require_via=require_via,
                   step_s=step_s, tolerances=tolerances)
    if rep.passed or not rep.limits_failed:
        return trajectory, 1.0 if rep.passed else float("nan"), rep
    duration = feasible_duration_s(trajectory, robot, constraint_set=constraint_set, step_s=step_s,
                                   tolerances=tolerances, report=rep)
    if not np.isfinite(duration):
        return trajectory, float("nan"), rep
    factor = duration / trajectory.duration_s
    scaled = trajectory.time_scaled(factor)
    return scaled, factor, validate(scaled, robot, via_points_q, constraint_set=constraint_set,
                                    require_via=require_via, step_s=step_s, tolerances=tolerances)
