"""Seeded random tasks for any robot of the :class:`~trajopt.core.robots.SerialRobot` protocol.

A task's via points are joint configurations drawn uniformly inside the joint limits with a margin, kept only
when the gravity torque at rest of every motor is at most ``max_gravity_ratio`` times its limit and the hand
is at least ``min_hand_distance_m`` from the previous point's hand. Each segment is asked as MOVEL with
probability ``movel_fraction``; a MOVEL whose rectification point (eq. 3.17 at the thesis's epsilon, either
step-1 variant) has no inverse kinematics inside the limits is given as MOVEA instead (the thesis planner
would refuse it, and no other method reads the commands): the task records how many were so downgraded.
With ``obstacles`` > 0, each task gets that many spheres across the straight lines between its hand positions
(:func:`draw_obstacle`), drawn after its points.

The random source is a ``numpy.random.Generator`` passed in; nothing is seeded globally.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...core.errors import InvalidInputError
from ...core.tasks import Command, Obstacle, Task, ViaPoint
from .config import GeneratorConfig

OBSTACLE_POINT_CLEARANCE_M = 0.05  # [m] every via point's hand stays this far outside a generated sphere
OBSTACLE_LINE_FRACTION = (0.25, 0.75)  # where along the segment's line a sphere is centred (fraction of its length)
OBSTACLE_OFFSET_FRACTION = 0.5  # largest distance of a sphere's centre from the line, as a fraction of its radius


@dataclass(frozen=True)
class GeneratedTask:
    """A task drawn by a generator.

    Attributes:
        task_id: ``<generator>-<index>`` (4 digits).
        robot: robot name.
        task: the task.
        movel_downgraded: MOVEL segments given as MOVEA because their rectification point has no IK.
        generator: the generator's name.
    """

    task_id: str
    robot: str
    task: Task
    movel_downgraded: int = 0
    generator: str = ""


def draw_configuration(robot, rng: np.random.Generator, margin: float, max_gravity_ratio: float) -> np.ndarray:
    """One joint configuration [rad] inside the limits with ``margin``, its gravity load within the bound.

    Raises:
        InvalidInputError: no configuration in 10000 draws meets the gravity bound.
    """
    lo, hi = np.asarray(robot.limits.q_lower_rad), np.asarray(robot.limits.q_upper_rad)
    m = margin * (hi - lo)
    tau_max = np.asarray(robot.limits.tau_max_nm)
    for _ in range(10000):
        q = rng.uniform(lo + m, hi - m)
        if np.all(np.abs(robot.gravity_torque(q)) <= max_gravity_ratio * tau_max):
            return q
    raise InvalidInputError(f"robot {robot.name}: no configuration in 10000 draws has its gravity torques within "
                            f"{max_gravity_ratio:g} x the limits; raise max_gravity_ratio")


def generate_tasks(robot, rng: np.random.Generator, config: GeneratorConfig) -> list[GeneratedTask]:
    """``config.n_tasks`` random tasks for ``robot`` drawn from ``rng`` (see the module docstring).

    Raises:
        InvalidInputError: a via point meeting the distance and gravity bounds was not found in
            ``config.max_draws`` draws (the bounds are too tight for this robot).
    """
    out = []
    for index in range(config.n_tasks):
        n_points = int(rng.integers(config.n_points[0], config.n_points[1] + 1))
        qs: list[np.ndarray] = []
        hands: list[np.ndarray] = []
        for k in range(n_points):
            for _ in range(config.max_draws):
                q = draw_configuration(robot, rng, config.margin, config.max_gravity_ratio)
                hand = np.asarray(robot.hand_positions(q[None, :]))[0]
                if not hands or np.linalg.norm(hand - hands[-1]) >= config.min_hand_distance_m:
                    break
            else:
                raise InvalidInputError(f"generator {config.name!r}, task {index}, point {k + 1}: no configuration "
                                        f"in {config.max_draws} draws is {config.min_hand_distance_m} m from the "
                                        "previous hand position; lower min_hand_distance_m")
            qs.append(q)
            hands.append(hand)
        commands = [Command.MOVEL if rng.uniform() < config.movel_fraction else Command.MOVEA
                    for _ in range(n_points - 1)]
        task_id = f"{config.name}-{index:04d}"
        task, downgraded = _build(robot, task_id, qs, commands, config.space)
        if config.obstacles:
            xyz = np.asarray(robot.hand_positions(np.asarray(qs)))
            spheres = tuple(draw_obstacle(rng, xyz, config, f"{task_id}: obstacle {o + 1}", f"O{o + 1}")
                            for o in range(config.obstacles))
            task = Task(task.points, name=task.name, robot=task.robot, obstacles=spheres)
        out.append(GeneratedTask(task_id, config.robot, task, downgraded, config.name))
    return out


def draw_obstacle(rng: np.random.Generator, hands_m: np.ndarray, config: GeneratorConfig, where: str,
                  name: str) -> Obstacle:
    """A sphere across the straight line of a random segment of the hand positions ``hands_m`` (n_points, 3).

    The segment is drawn uniformly, the centre at a fraction in ``OBSTACLE_LINE_FRACTION`` of its line, moved off
    it in a random direction by at most ``OBSTACLE_OFFSET_FRACTION`` of the radius (so the line passes through
    the sphere), the radius uniform in ``config.obstacle_radius_m``; kept when every via point's hand lies at
    least ``OBSTACLE_POINT_CLEARANCE_M`` outside it.

    Raises:
        InvalidInputError: no such sphere in ``config.max_draws`` draws (the radii are too large for the task's
            segments).
    """
    r_lo, r_hi = config.obstacle_radius_m
    for _ in range(config.max_draws):
        j = int(rng.integers(0, len(hands_m) - 1))
        a, b = hands_m[j], hands_m[j + 1]
        radius = float(rng.uniform(r_lo, r_hi))
        direction = rng.normal(size=3)
        direction /= max(float(np.linalg.norm(direction)), 1e-12)
        centre = (a + rng.uniform(*OBSTACLE_LINE_FRACTION) * (b - a)
                  + rng.uniform(0.0, OBSTACLE_OFFSET_FRACTION) * radius * direction)
        if np.min(np.linalg.norm(hands_m - centre, axis=1)) >= radius + OBSTACLE_POINT_CLEARANCE_M:
            return Obstacle((float(centre[0]), float(centre[1]), float(centre[2])), radius, name)
    raise InvalidInputError(f"{where}: no sphere of radius {r_lo:g}-{r_hi:g} m across a segment keeps every via "
                            f"point {OBSTACLE_POINT_CLEARANCE_M:g} m out of it in {config.max_draws} draws; lower "
                            "obstacle_radius_m")


def _points(robot, qs, commands, space: str) -> tuple[ViaPoint, ...]:
    pts = []
    for k, q in enumerate(qs):
        cmd = Command.MOVEA if k == 0 else commands[k - 1]
        if space == "cartesian":
            p, rpy = robot.hand_position_rpy(q)
            pts.append(ViaPoint(position_m=(float(p[0]), float(p[1]), float(p[2])),
                                rpy_deg=(float(rpy[0]), float(rpy[1]), float(rpy[2])), command=cmd,
                                name=f"P{k + 1}"))
        else:
            pts.append(ViaPoint(q_rad=tuple(map(float, q)), command=cmd, name=f"P{k + 1}"))
    return tuple(pts)


def _build(robot, task_id: str, qs, commands, space: str) -> tuple[Task, int]:
    from ...planner.shape import step1_shape_constraints

    commands = list(commands)
    task = Task(_points(robot, qs, commands, space), name=task_id, robot=robot.name)
    joint = task.joint_points(robot)
    downgraded = 0
    probe = task.with_commands(Command.MOVEA)
    for variant in ("listing", "text"):
        ok = step1_shape_constraints(robot, probe, joint, variant=variant).rectifiable
        for j, c in enumerate(commands):
            if c is Command.MOVEL and not ok[j]:
                commands[j] = Command.MOVEA
                downgraded += 1
    if downgraded:
        task = Task(_points(robot, qs, commands, space), name=task_id, robot=robot.name)
    return task, downgraded


def task_to_dict(task: Task) -> dict[str, Any]:
    """A task as plain data (JSON, job keys, worker messages); floats kept exactly."""
    pts = []
    for p in task.points:
        d: dict[str, Any] = {"name": p.name, "command": p.command.value}
        if p.position_m is not None and p.rpy_deg is not None:
            d["position_m"], d["rpy_deg"] = list(p.position_m), list(p.rpy_deg)
        elif p.q_rad is not None:
            d["q_rad"] = list(p.q_rad)
        pts.append(d)
    out: dict[str, Any] = {"name": task.name, "robot": task.robot, "points": pts}
    if task.obstacles:  # only when there are some: the job keys of tasks without obstacles are unchanged
        out["obstacles"] = [{"center_m": list(o.center_m), "radius_m": o.radius_m, "name": o.name}
                            for o in task.obstacles]
    return out


def task_from_dict(data: dict[str, Any]) -> Task:
    """The inverse of :func:`task_to_dict`."""
    pts = tuple(ViaPoint(position_m=tuple(p["position_m"]) if "position_m" in p else None,
                         rpy_deg=tuple(p["rpy_deg"]) if "rpy_deg" in p else None,
                         q_rad=tuple(p["q_rad"]) if "q_rad" in p else None,
                         command=Command(p["command"]), name=p.get("name", "")) for p in data["points"])
    obstacles = tuple(Obstacle(tuple(o["center_m"]), o["radius_m"], o.get("name", ""))
                      for o in data.get("obstacles", ()))
    return Task(pts, name=data.get("name", "task"), robot=data.get("robot", "irb6"), obstacles=obstacles)
