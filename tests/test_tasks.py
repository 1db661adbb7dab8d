"""Tasks: the thesis task, TOML files, bad input."""

import numpy as np
import pytest

from trajopt.core.errors import InvalidInputError, JointLimitError
from trajopt.core.tasks import Command, Task, ViaPoint, load_task, thesis_task


def test_thesis_task_is_table_4_1_with_block_data_x1():
    task = thesis_task()
    assert task.points[0].position_m == (0.715, 0.0, 0.85)
    assert [p.rpy_deg[1] for p in task.points] == [135.0, 79.5, 135.0, 135.0]
    assert task.points[3].rpy_deg[2] == 90.0
    assert task.commands == (Command.MOVEL,) * 3
    assert thesis_task("MOVEA").commands == (Command.MOVEA,) * 3


def test_toml_task_cartesian_and_joint_points(tmp_path, robot):
    f = tmp_path / "t.toml"
    f.write_text('robot = "irb6"\n[[points]]\nposition_m = [0.715, 0.0, 0.85]\nrpy_deg = [0.0, 135.0, 0.0]\n'
                 'command = "MOVEA"\n[[points]]\nq_deg = [10.0, 90.0, 260.0, 60.0, -90.0, 90.0]\ncommand = "MOVEL"\n')
    task = load_task(f)
    assert task.commands == (Command.MOVEL,)
    Q = task.joint_points(robot)
    np.testing.assert_allclose(np.degrees(Q[1]), [10.0, 90.0, 260.0, 60.0, -90.0, 90.0], atol=1e-12)
    np.testing.assert_allclose(np.degrees(Q[0][1]), 97.501, atol=1e-3)


def test_bad_tasks(tmp_path, robot):
    with pytest.raises(InvalidInputError, match="at least two"):
        Task((ViaPoint(q_rad=(0, 1.5, 4.5, 1, 0, 1.5)),))
    same = ViaPoint(q_rad=(0, 1.5, 4.5, 1, 0, 1.5))
    with pytest.raises(InvalidInputError, match="identical"):
        Task((same, same)).joint_points(robot)
    with pytest.raises(JointLimitError, match="theta2"):
        Task((same, ViaPoint(q_rad=(0, 0.1, 4.5, 1, 0, 1.5), name="low"))).joint_points(robot)
    f = tmp_path / "bad.toml"
    f.write_text('[[points]]\nposition_m = [0.7, 0, 0.8]\nrpy_deg = [0, 135, 0]\n'
                 '[[points]]\nposition_m = [0.8, 0, 1.7]\nrpy_deg = [0, 80, 0]\ncommand = "MOVEX"\n')
    with pytest.raises(InvalidInputError, match="MOVEX"):
        load_task(f)
    with pytest.raises(InvalidInputError, match="either"):
        ViaPoint(position_m=(0.7, 0, 0.8), rpy_deg=(0, 135, 0), q_rad=(0,) * 6)


def test_task_file_names_a_urdf_robot(tmp_path):
    f = tmp_path / "ur5.toml"
    f.write_text('robot = "ur5"\n[[points]]\nq_deg = [0, -90, 90, -90, -90, 0]\n'
                 '[[points]]\nq_deg = [30, -60, 60, -90, -90, 10]\n')
    task = load_task(f)
    robot = task.build_robot()
    assert (robot.name, robot.nq) == ("ur5", 6)
    np.testing.assert_allclose(np.degrees(task.joint_points(robot)[1]), [30, -60, 60, -90, -90, 10], atol=1e-12)
    # a Cartesian point through the numerical IK
    f.write_text('robot = "panda"\n[[points]]\nq_deg = [0, 0, 0, -90, 0, 90, 45]\n'
                 '[[points]]\nposition_m = [0.4, 0.1, 0.5]\nrpy_deg = [180, 0, 0]\n')
    task = load_task(f)
    panda = task.build_robot()
    q = task.joint_points(panda)
    X = panda.forward_kinematics(q[1])
    np.testing.assert_allclose(X[:3, 3], [0.4, 0.1, 0.5], rtol=0, atol=1e-9)
    assert np.max(np.abs(q[1] - q[0])) < 1.5  # seeded from the previous point: a nearby configuration


def test_task_file_with_a_urdf_path_relative_to_the_task_file(tmp_path):
    from trajopt.core.robots.urdf import UR5_URDF, example_robot_data_urdf

    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "my_ur5.urdf").write_text(example_robot_data_urdf(UR5_URDF).read_text())
    (tmp_path / "tasks").mkdir()
    f = tmp_path / "tasks" / "t.toml"
    f.write_text('urdf = "../arms/my_ur5.urdf"\nend_effector = "tool0"\n[[points]]\nq_deg = [0, -90, 90, -90, -90, 0]\n'
                 '[[points]]\nq_deg = [30, -60, 60, -90, -90, 10]\n')
    task = load_task(f)
    robot = task.build_robot()
    assert robot.name == "my_ur5" and robot.end_effector == "tool0"
    assert task.with_commands("MOVEA").urdf == task.urdf
    np.testing.assert_array_equal(robot.limits.tau_max_nm, [150, 150, 150, 28, 28, 28])


@pytest.mark.parametrize("text, match", [
    ('robot = "kuka"\n', r"unknown robot 'kuka'; valid: irb6, panda, ur5"),
    ('urdf = "arm.urdf"\n', "needs end_effector"),
    ('end_effector = "tool0"\n', "only read with urdf"),
    ('robots = "ur5"\n', r"unknown key 'robots'; valid keys: robot, urdf, end_effector, points"),
    ('robot = "ur5"\n', r"point 2: q_deg has 5 values; robot 'ur5' has 6 joints \(shoulder_pan_joint"),
])
def test_bad_robot_in_task_file(tmp_path, text, match):
    f = tmp_path / "t.toml"
    f.write_text(text + '[[points]]\nq_deg = [0, -90, 90, -90, -90, 0]\n[[points]]\nq_deg = [30, -60, 60, -90, -90]\n')
    with pytest.raises(InvalidInputError, match=match):
        load_task(f)


def test_joint_count_checked_against_the_robot(robot):
    task = Task((ViaPoint(q_rad=(0, 1.5, 4.5, 1, 0, 1.5)), ViaPoint(q_rad=(0, 1.5, 4.5, 1, 0), name="short")))
    with pytest.raises(InvalidInputError, match="short: q_rad has 5 values; robot 'irb6' has 6 joints"):
        task.joint_points(robot)


def test_api_misuse_raises_the_package_error(robot):
    """Python API calls a researcher might get wrong (a foreign TypeError, ValueError or AttributeError before)."""
    with pytest.raises(InvalidInputError, match="unknown command 'MOVEZ'; valid commands: MOVEA, MOVEL"):
        thesis_task("MOVEZ")
    with pytest.raises(InvalidInputError, match="unknown command 'movex'"):
        ViaPoint(q_rad=(0.0,) * 6, command="movex")
    for path in (None, 3):
        with pytest.raises(InvalidInputError, match="load_task: give the task file's path, got"):
            load_task(path)
    with pytest.raises(InvalidInputError, match="joint_points needs a trajopt robot .*, got NoneType"):
        thesis_task().joint_points(None)
