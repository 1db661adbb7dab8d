"""Tasks: via points (Cartesian pose or joint vector) with the thesis's VAL command for each segment, and the robot.

A task names its robot: ``robot = "irb6" | "ur5" | "panda"`` (:data:`trajopt.core.robots.ROBOTS`), or a URDF file
``urdf = "path/to/arm.urdf"`` with ``end_effector = "frame"`` (a relative path is relative to the task file).

A point's ``command`` is the command that *moves to* that point (the VAL program of the thesis, section 4.1):
MOVEA (joint motion, no rectification point) or MOVEL (rectified: the planner may add a rectification point
in the segment ending there). The first point's command is ignored.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

import numpy as np

from .errors import InvalidInputError, check_vector, fmt_number, fmt_values
from .joint_points import SAME_POINT_TOLERANCE_RAD, outside_limits, same_point
from .option_types import describe_value, plain_value
from .robots.joints import PRISMATIC, fmt_joint, fmt_joint_range


class Command(StrEnum):
    """VAL motion commands of the thesis (BLOCK DATA: 1 = MOVEA, 2 = MOVEL)."""

    MOVEA = "MOVEA"
    MOVEL = "MOVEL"

    @classmethod
    def _missing_(cls, value):
        if isinstance(value, str) and value.strip().upper() in cls.__members__:  # "movel", as a task file may say
            return cls[value.strip().upper()]
        raise InvalidInputError(f"unknown command {value!r:.40}; valid commands: {', '.join(m.value for m in cls)}")


@dataclass(frozen=True)
class ViaPoint:
    """A via point: a Cartesian pose (position [m], roll-pitch-yaw [deg]) or a joint vector [rad]."""

    position_m: tuple[float, float, float] | None = None
    rpy_deg: tuple[float, float, float] | None = None
    q_rad: tuple[float, ...] | None = None
    command: Command = Command.MOVEL
    name: str = ""
    q_key: str = "q_rad"  # how the file gave the joint values (q_deg or q_rad), for messages in its units

    def __post_init__(self):
        cartesian = self.position_m is not None or self.rpy_deg is not None
        if cartesian == (self.q_rad is not None):
            raise InvalidInputError(f"{self.name or 'via point'}: give either position_m and rpy_deg, or q_rad "
                                    f"(got position_m={self.position_m}, rpy_deg={self.rpy_deg}, q={self.q_rad})")
        if cartesian:
            if self.position_m is None or self.rpy_deg is None:
                raise InvalidInputError(f"{self.name or 'via point'}: a Cartesian point needs both position_m "
                                        "and rpy_deg")
            label = self.name or "via point"
            object.__setattr__(self, "position_m",
                               tuple(check_vector(f"{label}: position_m", self.position_m, 3).tolist()))
            object.__setattr__(self, "rpy_deg",
                               tuple(check_vector(f"{label}: rpy_deg", self.rpy_deg, 3).tolist()))
        else:
            try:
                q = np.asarray(self.q_rad, dtype=float)
            except (TypeError, ValueError, OverflowError):
                q = np.full(0, np.nan)
            if q.ndim != 1 or q.size == 0 or not np.all(np.isfinite(q)):
                shown = (f"{self.q_rad!r:.80}" if not q.size else fmt_number(q) if q.ndim == 0
                         else fmt_values(q) if q.ndim == 1 else f"an array of shape {q.shape}")
                raise InvalidInputError(f"{self.name or 'via point'}: q_rad must be a finite vector (one number per "
                                        f"joint), got {shown}")
            object.__setattr__(self, "q_rad", tuple(q.tolist()))
        try:
            object.__setattr__(self, "command", Command(self.command))
        except ValueError:
            raise InvalidInputError(f"{self.name or 'via point'}: unknown command {self.command!r}; valid: "
                                    f"{', '.join(c.value for c in Command)}") from None

    @property
    def is_cartesian(self) -> bool:
        """True when the point is given as a Cartesian pose."""
        return self.position_m is not None


@dataclass(frozen=True)
class Obstacle:
    """A sphere the hand must keep out of (improvement 4 of the thesis's conclusion, seed line 1158).

    Attributes:
        center_m: centre in the robot's base frame [m].
        radius_m: radius [m], > 0.
        name: a label for messages.

    The hand point (the frame the task's poses give) is what is kept out; the links are not checked.
    """

    center_m: tuple[float, float, float]
    radius_m: float
    name: str = ""

    def __post_init__(self):
        label = self.name or "obstacle"
        c = check_vector(f"{label}: center_m", self.center_m, 3)
        object.__setattr__(self, "center_m", tuple(c.tolist()))
        r = plain_value(self.radius_m, float)
        if not (isinstance(r, float) and math.isfinite(r) and r > 0.0):
            raise InvalidInputError(f"{label}: radius_m must be a finite distance > 0 [m], got "
                                    f"{describe_value(self.radius_m)}")
        object.__setattr__(self, "radius_m", r)

    def clearance_m(self, xyz: np.ndarray) -> np.ndarray:
        """Distances [m] of points (N, 3) from the sphere's surface (negative inside)."""
        return np.linalg.norm(np.atleast_2d(xyz) - np.asarray(self.center_m), axis=1) - self.radius_m


@dataclass(frozen=True)
class Task:
    """An ordered list of via points; segment j goes from point j to point j + 1.

    Attributes:
        points: the via points.
        name: task name.
        robot: robot name (``irb6``, ``ur5``, ``panda``), or the robot's name when ``urdf`` is given.
        urdf: path of the robot's URDF file (absolute, or relative to the working directory), or None.
        end_effector: the hand frame of the URDF robot (required with ``urdf``).
        obstacles: spheres the hand must keep out of (:class:`Obstacle`); ``ap_plus`` plans around them, and the
            validator checks every method's trajectory against them.
    """

    points: tuple[ViaPoint, ...]
    name: str = "task"
    robot: str = "irb6"
    urdf: str | None = None
    end_effector: str | None = None
    obstacles: tuple[Obstacle, ...] = ()
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "points", tuple(self.points))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        for kind, items, cls in (("point", self.points, ViaPoint), ("obstacle", self.obstacles, Obstacle)):
            for k, item in enumerate(items):
                if not isinstance(item, cls):
                    raise InvalidInputError(f"task {self.name!r}: {kind} {k + 1} must be {cls.__name__}(...), got "
                                            f"{type(item).__name__}")
        if len(self.points) < 2:
            raise InvalidInputError(f"task {self.name!r} has {len(self.points)} point(s); a trajectory needs at "
                                    "least two via points")
        if (self.urdf is None) != (self.end_effector is None):
            raise InvalidInputError(f"task {self.name!r}: give urdf and end_effector together (the hand frame of "
                                    "the URDF arm)")

    def build_robot(self):
        """The task's robot: :func:`~trajopt.core.robots.make_robot` by name, or :func:`from_urdf` of its URDF."""
        from .robots import from_urdf, make_robot

        if self.urdf is not None:
            return from_urdf(self.urdf, end_effector=str(self.end_effector), name=self.robot)
        return make_robot(self.robot)

    @property
    def n_segments(self) -> int:
        """Number of segments (points - 1)."""
        return len(self.points) - 1

    @property
    def commands(self) -> tuple[Command, ...]:
        """The command of each segment (that of the point it ends at)."""
        return tuple(p.command for p in self.points[1:])

    def with_commands(self, command: Command | str) -> Task:
        """The same points with one command for every segment (case A: MOVEA, case B: MOVEL)."""
        pts = tuple(ViaPoint(p.position_m, p.rpy_deg, p.q_rad, Command(command), p.name, p.q_key)
                    for p in self.points)
        return Task(pts, name=f"{self.name}-{Command(command).value}", robot=self.robot, urdf=self.urdf,
                    end_effector=self.end_effector, obstacles=self.obstacles)

    def check_obstacles(self, robot) -> None:
        """Raise InvalidInputError if a via point's hand position lies inside an obstacle (no motion can pass it)."""
        if not self.obstacles:
            return
        xyz = robot.hand_positions(self.joint_points(robot))
        for o_k, ob in enumerate(self.obstacles):
            inside = np.flatnonzero(ob.clearance_m(xyz) < 0.0)
            if inside.size:
                k = int(inside[0])
                label = self.points[k].name or f"point {k + 1}"
                raise InvalidInputError(f"{label}: the hand is {100 * -ob.clearance_m(xyz[k])[0]:.3g} cm inside "
                                        f"{ob.name or f'obstacle {o_k + 1}'} (radius {ob.radius_m:g} m); move the "
                                        "point or the obstacle")

    def joint_points(self, robot) -> np.ndarray:
        """Via points in joint space [rad], shape (n_points, nq); IK of Cartesian points (cached).

        Raises InvalidInputError if two consecutive points are the same configuration.
        """
        if not hasattr(robot, "inverse_kinematics") or not hasattr(robot, "limits"):
            raise InvalidInputError(f"task {self.name!r}: joint_points needs a trajopt robot (irb6(), "
                                    f"make_robot(NAME), from_urdf(...)), got {type(robot).__name__}")
        key = id(robot)
        if key not in self._cache:
            qs, q_prev = [], None
            for k, p in enumerate(self.points):
                label = p.name or f"point {k + 1}"
                if p.is_cartesian:
                    q = robot.inverse_kinematics(p.position_m, p.rpy_deg, point_name=label, q_ref=q_prev)
                else:
                    values = p.q_rad or ()
                    kinds = getattr(robot, "joint_kinds", ())
                    if p.q_key == "q_deg" and PRISMATIC in kinds:
                        i = kinds.index(PRISMATIC)
                        raise InvalidInputError(f"{label}: q_deg gives degrees, but joint {i + 1} "
                                                f"({robot.joint_names[i]}) of {robot.name!r} is prismatic; give q_rad "
                                                "(revolute joints in rad, prismatic ones in m)")
                    if len(values) != robot.nq:
                        raise InvalidInputError(f"{label}: {p.q_key} has {len(values)} values; robot {robot.name!r} "
                                                f"has {robot.nq} joints ({', '.join(robot.joint_names)})")
                    q = check_vector(f"{label}: {p.q_key}", values, robot.nq)
                    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
                    bad = np.flatnonzero(outside_limits(robot, q))
                    if bad.size:
                        from .errors import JointLimitError

                        i = int(bad[0])
                        raise JointLimitError(f"{label}: {robot.joint_names[i]} = {fmt_joint(robot, i, q[i])} is "
                                              f"outside {fmt_joint_range(robot, i, lo[i], hi[i])}")
                if q_prev is not None and same_point(q_prev, q):
                    raise InvalidInputError(f"{label} is identical to the previous point (every joint within "
                                            f"{SAME_POINT_TOLERANCE_RAD:g} rad: segment {k} has no length); remove one")
                qs.append(q)
                q_prev = q
            self._cache[key] = np.array(qs)
        return self._cache[key].copy()


# Table 4.1 (seed lines 998-1006), with x1 = 0.715 m as in the Fortran's BLOCK DATA (Table 4.1 prints 0.72).
THESIS_POINTS = (
    ((0.715, 0.0, 0.85), (0.0, 135.0, 0.0)),
    ((0.80, 0.0, 1.74), (0.0, 79.5, 0.0)),
    ((1.02, 0.0, 1.22), (0.0, 135.0, 0.0)),
    ((0.0, 1.02, 1.22), (0.0, 135.0, 90.0)),
)


def thesis_task(command: Command | str = Command.MOVEL) -> Task:
    """The built-in task of Table 4.1: case A with MOVEA everywhere, case B (BLOCK DATA default) with MOVEL."""
    pts = tuple(ViaPoint(position_m=p, rpy_deg=r, command=Command(command), name=f"P{k + 1}")
                for k, (p, r) in enumerate(THESIS_POINTS))
    return Task(pts, name="thesis")


def load_task(path: str | Path) -> Task:
    """Read a task from a TOML file (the schema and its messages: :mod:`trajopt.core.task_file`).

    Keys: ``robot`` (a name of :data:`~trajopt.core.robots.ROBOTS`, default ``irb6``) or ``urdf`` (a URDF path,
    relative to the task file) with ``end_effector``; ``[[points]]`` with ``position_m`` + ``rpy_deg`` or ``q_deg``
    (``q_rad``), ``command`` and ``name``; optional ``[[obstacles]]`` with ``center_m``, ``radius_m`` and ``name``.
    Joint points are checked against the robot's number of joints here.

    Raises:
        InvalidInputError: every problem of the file, on one line naming the file, the point and the key.
    """
    from .task_file import check_obstacles, check_point, check_top, parse_toml, read_task_text

    if not isinstance(path, str | os.PathLike):
        raise InvalidInputError(f"load_task: give the task file's path, got {type(path).__name__} {path!r:.40}")
    path = Path(path)
    data = parse_toml(path, read_task_text(path))
    robot_name, urdf, end_effector, raw = check_top(path, data)
    checked = [check_point(path, k + 1, entry) for k, entry in enumerate(raw)]
    pts = tuple(ViaPoint(c.get("position_m"), c.get("rpy_deg"), c.get("q_rad"), Command(c["command"]), c["name"],
                         q_key=c.get("q_key", "q_rad")) for c in checked)
    obstacles = tuple(Obstacle(**o) for o in check_obstacles(path, data))
    task = Task(pts, name=path.stem, robot=robot_name, urdf=urdf, end_effector=end_effector, obstacles=obstacles)
    joint = [(c, p) for c, p in zip(checked, pts, strict=True) if not p.is_cartesian]
    if joint:
        robot = task.build_robot()
        for c, p in joint:
            n = len(p.q_rad or ())
            if n != robot.nq:
                raise InvalidInputError(f"{c['where']}: {p.q_key} has {n} values; robot {robot.name!r} has "
                                        f"{robot.nq} joints ({', '.join(robot.joint_names)})")
    return task
