"""Obstacles (improvement 4): spheres in the task file, checked by the validator, planned around by ap_plus."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from trajopt.bench.registry import solve
from trajopt.bench.suite.generators import task_from_dict, task_to_dict
from trajopt.core.errors import InvalidInputError
from trajopt.core.robots import irb6
from trajopt.core.tasks import Obstacle, load_task, thesis_task
from trajopt.core.validation import feasible_duration_s, validate
from trajopt.planner.plus import driver

RADIUS_M = 0.08  # [m] a ball centred on step 5's path, half way through segment 2 (P2 -> P3)
CLEARANCE_ROUND_OFF_M = 1e-12  # [m] the validator's clearance against the same samples computed here
FINE_STEP_S = 2e-4  # [s] the check of the planned trajectories, 5x finer than the planner's own

TASK = """
robot = "irb6"
[[points]]
q_deg = [0.0, 90.0, 270.0, 0.0, 45.0, 0.0]
[[points]]
q_deg = [30.0, 90.0, 270.0, 0.0, 45.0, 0.0]
command = "MOVEA"
"""


@pytest.fixture(scope="module")
def robot():
    return irb6()


def ball_on_step5_path(robot, command: str):
    """The thesis task with a ball centred where step 5's trajectory is half way through segment 2."""
    task = thesis_task(command)
    base = solve("ap_plus", robot, task, {"knot_programme": False}).trajectory
    t = 0.5 * (base.via_times_s[1] + base.via_times_s[2])
    centre = robot.hand_positions(base.q(np.array([t])))[0]
    return dataclasses.replace(task, obstacles=(Obstacle(tuple(centre.tolist()), RADIUS_M, "ball"),)), base


def test_task_file_obstacles_are_read(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text(TASK + '[[obstacles]]\ncenter_m = [0.5, 0.2, 1.0]\nradius_m = 0.1\nname = "post"\n'
                 "[[obstacles]]\ncenter_m = [0, 0, 3]\nradius_m = 1\n")
    task = load_task(f)
    assert task.obstacles == (Obstacle((0.5, 0.2, 1.0), 0.1, "post"), Obstacle((0.0, 0.0, 3.0), 1.0, "obstacle 2"))
    assert task_from_dict(task_to_dict(task)).obstacles == task.obstacles
    # a task without obstacles keeps its plain-data form (and so its suite job keys)
    assert "obstacles" not in task_to_dict(thesis_task())


OB = "[[obstacles]]\ncenter_m = [0.5, 0.2, 1.0]\n"


@pytest.mark.parametrize("body,message", [
    ("[[obstacles]]\ncenter_m = [0.5, 0.2]\nradius_m = 0.1\n", "obstacle 1: center_m must have 3 values, got 2"),
    (OB + "radius_m = -0.1\n", "obstacle 1: radius_m must be a finite distance > 0"),
    (OB + "radius_m = nan\n", "obstacle 1: radius_m must be a finite distance > 0"),
    (OB + 'radius_m = "big"\n', "obstacle 1: radius_m must be a number [m], got 'big'"),
    (OB, "obstacle 1: missing radius_m"),
    (OB + 'radius_m = 0.1\ncolour = "red"\n', "obstacle 1: unknown key 'colour'"),
    ("TOP obstacles = 3\n", "obstacles must be [[obstacles]] tables, got 3"),
    ('[[obstacles]]\nname = "post"\ncenter_m = [1, inf, 0]\nradius_m = 0.1\n', "obstacle 1 (post): center_m holds inf"),
])
def test_bad_obstacles_are_one_line_errors(tmp_path, body, message):
    f = tmp_path / "t.toml"
    f.write_text(body[4:] + TASK if body.startswith("TOP ") else TASK + body)  # TOP: a top-level key, before the points
    with pytest.raises(InvalidInputError) as exc:
        load_task(f)
    assert message in str(exc.value) and str(f) in str(exc.value) and "\n" not in str(exc.value)


def test_a_via_point_inside_an_obstacle_is_invalid_input(robot):
    task = thesis_task()
    p2 = robot.hand_positions(task.joint_points(robot))[1]
    inside = dataclasses.replace(task, obstacles=(Obstacle(tuple((p2 + [0.01, 0.0, 0.0]).tolist()), 0.05, "ball"),))
    with pytest.raises(InvalidInputError, match=r"^P2: the hand is 4 cm inside ball \(radius 0.05 m\)"):
        solve("toppra", robot, inside, {})


def test_validator_measures_the_clearance_on_its_samples(robot):
    task, base = ball_on_step5_path(robot, "MOVEL")
    rep = validate(base, robot, task.joint_points(robot), obstacles=task.obstacles)
    t = base.sample_times(1e-3)
    expected = float(np.min(np.linalg.norm(robot.hand_positions(base.q(t)) - task.obstacles[0].center_m, axis=1))
                     ) - RADIUS_M
    assert rep.obstacle_clearance_m[0] == pytest.approx(expected, abs=CLEARANCE_ROUND_OFF_M)
    assert expected < -0.99 * RADIUS_M  # the ball is centred on the path
    assert not rep.passed and rep.failures[-1].startswith(f"the hand enters ball by {-100 * expected:.3g} cm (t = ")
    # no uniform time scaling takes a path out of an obstacle
    assert np.isnan(feasible_duration_s(base, robot, constraint_set="torque", report=rep))
    # without the obstacle the same trajectory passes
    assert validate(base, robot, task.joint_points(robot)).passed


@pytest.mark.parametrize("command,options", [("MOVEA", {"knot_programme": False}), ("MOVEL", {})])
def test_ap_plus_plans_around_an_obstacle_on_its_path(robot, command, options):
    """The ball sits on step 5's path: ap_plus adds a free knot out of it, plans steps 3-5 again (and step 6, whose
    programme keeps the hand out of it at its samples), and the trajectory keeps out of it on 0.2 ms samples,
    passing every other check too."""
    task, _ = ball_on_step5_path(robot, command)
    res = solve("ap_plus", robot, task, options)
    assert res.ok, res.message
    assert "free" in res.diagnostics.knot_kinds
    rep = validate(res.trajectory, robot, task.joint_points(robot), obstacles=task.obstacles, step_s=FINE_STEP_S)
    assert rep.passed, rep.failures
    assert rep.min_obstacle_clearance_m > 0.0
    # the method boundary checked it with the obstacle too
    assert res.validation.obstacle_clearance_m.size == 1 and res.validation.passed


def test_an_obstacle_ap_plus_cannot_clear_is_a_status(robot, monkeypatch):
    task, _ = ball_on_step5_path(robot, "MOVEA")
    monkeypatch.setattr(driver, "MAX_OBSTACLE_ROUNDS", 0)
    res = solve("ap_plus", robot, task, {"knot_programme": False})
    assert res.status.value == "not_converged" and res.trajectory is None
    assert res.message.startswith("ap_plus: the hand still enters ball by 7.99 cm (t = 0.5"), res.message


def test_free_knots_that_push_a_movel_segment_past_its_bound_are_named_not_the_rectification_points(robot):
    """A 5 cm ball on the line P2 -> P3 under a 6 cm bound (room exists, so no up-front refusal): the free knot out
    of the ball leaves the hand 7.29 cm from the line. The message blamed the rectification points (0 were added)
    and advised raising max_rectification_points, which changed nothing."""
    base = thesis_task("MOVEL")
    task = dataclasses.replace(base, obstacles=(Obstacle((0.91, 0.0, 1.48), 0.05, name="online"),))
    res = solve("ap_plus", robot, task, {"max_deviation_m": 0.06})
    assert res.status.value == "not_converged", res.status
    assert res.message.startswith("ap_plus: segment 2 (P2 -> P3) keeps the hand 7.29 cm from its line, over the 6 cm "
                                  "bound: its 1 free knot(s) around the obstacles (online) leave the bound; raise "
                                  "max_deviation_m, move the obstacle, or plan the segment with MOVEA"), res.message


def test_with_avoid_obstacles_off_the_method_boundary_refuses_the_path(robot):
    """The ablation switch: ap_plus ignores the ball, and its trajectory, through it, is validation_failed."""
    task, _ = ball_on_step5_path(robot, "MOVEA")
    res = solve("ap_plus", robot, task, {"knot_programme": False, "avoid_obstacles": False})
    assert res.status.value == "validation_failed" and "the hand enters ball by 7.99 cm" in res.message
    assert res.diagnostics.improvements["obstacles"] == 0


def test_plan_command_reads_the_obstacles_of_the_task_file(tmp_path, capsys):
    """experiments/tasks/thesis_ball.toml: ap_plus plans around the ball (exit 0, its clearance in summary.json);
    the thesis planner's path goes through it, which its validator line says (exit 3)."""
    import json
    from pathlib import Path

    from trajopt.cli import main

    task = Path(__file__).resolve().parents[1] / "experiments" / "tasks" / "thesis_ball.toml"
    out = tmp_path / "plus"
    assert main(["plan", str(task), "--method", "ap_plus", "-o", "knot_programme=false", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["validation"]["passed"] and len(s["obstacle_clearance_m"]) == 1 and s["obstacle_clearance_m"][0] > 0
    assert main(["plan", str(task), "--method", "ap", "--out", str(tmp_path / "ap")]) == 3
    assert "the hand enters ball by 4.5 cm" in capsys.readouterr().out


BALL_TASK = Path(__file__).resolve().parents[1] / "experiments" / "tasks" / "thesis_ball.toml"


def _distance_to_line_m(a, b, c) -> float:
    d = b - a
    return float(np.linalg.norm(c - (a + (c - a) @ d / (d @ d) * d)))


def test_a_bound_an_obstacle_covers_is_refused_before_planning(robot):
    """thesis_ball.toml: the line P2 -> P3 passes 3.03 cm from the 8 cm ball's centre, so with a 3 cm bound every
    admissible path crosses the ball's mid-plane inside it: refused at once (infeasible), with the bound that would
    leave room (radius - distance), rather than after rounds of free knots."""
    task = load_task(BALL_TASK)
    xyz = robot.hand_positions(task.joint_points(robot))
    ob = task.obstacles[0]
    d = _distance_to_line_m(xyz[1], xyz[2], np.asarray(ob.center_m))
    res = solve("ap_plus", robot, task, {"max_deviation_m": 0.03})
    assert res.status.value == "infeasible" and res.trajectory is None
    assert res.message == (f"segment 2 (P2 -> P3, MOVEL): ball (radius 8 cm) lies {100 * d:.3g} cm from the line and "
                           f"covers its 3 cm bound: no path within the bound passes it; raise max_deviation_m above "
                           f"{100 * (ob.radius_m - d):.3g} cm, move the obstacle, or plan the segment with MOVEA")


@pytest.mark.parametrize("excess_m,refused", [(1e-4, True), (-1e-4, False)])
def test_the_covering_test_is_radius_against_distance_plus_bound(robot, excess_m, refused):
    """The refusal is exact geometry: a sphere whose radius is 0.1 mm more than its distance from the line plus the
    bound covers the bound's disk; 0.1 mm less leaves a gap, and the check lets the planner try."""
    task = thesis_task()
    q = task.joint_points(robot)
    shape = driver.step1_shape_constraints(robot, task, q, epsilon=0.1, variant="listing")
    a, b = shape.poses[1, :3], shape.poses[2, :3]
    normal = np.cross(b - a, [0.0, 1.0, 0.0])
    centre = 0.5 * (a + b) + 0.02 * normal / np.linalg.norm(normal)  # 2 cm off the middle of segment 2
    bound = 0.03
    ob = Obstacle(tuple(centre.tolist()), 0.02 + bound + excess_m, "ball")
    if refused:
        with pytest.raises(driver.InfeasibleError,
                           match=r"^segment 2 \(P2 -> P3, MOVEL\): ball \(radius 5.01 cm\) lies 2 cm from the line"):
            driver._check_bound_passable(task, shape, (ob,), bound)
    else:
        driver._check_bound_passable(task, shape, (ob,), bound)


def test_ap_plus_plans_around_an_obstacle_within_a_bound(robot):
    """thesis_ball.toml with a 6 cm bound (1.03 cm of room between the ball and the bound, across the line), steps
    1-5: the free knot goes across the line from the ball's centre, within the bound, and the trajectory keeps out
    of the ball and within the bound on 0.2 ms samples (before, the knot went radially out, 12.8 cm from the line,
    and the task was refused after its rounds)."""
    task = load_task(BALL_TASK)
    bound = 0.06
    res = solve("ap_plus", robot, task, {"max_deviation_m": bound, "knot_programme": False})
    assert res.ok, res.message
    kinds = res.diagnostics.knot_kinds
    assert kinds.count("free") == 1
    rep = validate(res.trajectory, robot, task.joint_points(robot), obstacles=task.obstacles, step_s=FINE_STEP_S)
    assert rep.passed, rep.failures
    assert rep.min_obstacle_clearance_m > 0.0 and rep.max_deviation_cm <= 100 * bound
    # the free knot's hand: outside the ball, across the line from its centre, within the bound
    xyz = robot.hand_positions(task.joint_points(robot))
    path = res.diagnostics.path
    t_knots = path.breakpoints_s
    hand = robot.hand_positions(path.q(t_knots[[kinds.index("free")]]))[0]
    centre = np.asarray(task.obstacles[0].center_m)
    assert np.linalg.norm(hand - centre) > task.obstacles[0].radius_m
    assert _distance_to_line_m(xyz[1], xyz[2], hand) <= bound
    side = np.cross(xyz[2] - xyz[1], hand - xyz[1]) @ np.cross(xyz[2] - xyz[1], centre - xyz[1])
    assert side < 0.0


@pytest.mark.parametrize("velocity, radial", [((0.3, -0.2, 0.1), (0.0, 0.1, 0.0)),  # moving: across the motion
                                              ((0.0, 0.0, 0.0), (0.05, 0.02, -0.01)),  # at rest: across the radius
                                              ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),  # at rest at the centre
                                              ((0.0, 0.0, 2.0), (0.0, 0.0, 0.0))])  # along the vertical
def test_free_knot_sides_are_orthonormal_even_where_the_hand_rests(velocity, radial):
    # a hand at rest gave NaN sides (0 / 0), and a NaN target reached position_ik as "invalid input"
    n1, n2 = driver.side_directions(np.array(velocity), np.array(radial))
    axis = np.array(velocity) if np.any(velocity) else np.array(radial) if np.any(radial) else np.array([0, 0, 1.0])
    basis = np.stack([n1, n2, axis / np.linalg.norm(axis)])
    np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-15)
