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
    f.write_text('[[points]]\nposition_m = [0.7, 0, 0.8]\nrpy_deg = [0, 135, 0]\ncommand = "MOVEX"\n')
    with pytest.raises(InvalidInputError, match="MOVEX"):
        load_task(f)
    with pytest.raises(InvalidInputError, match="either"):
        ViaPoint(position_m=(0.7, 0, 0.8), rpy_deg=(0, 135, 0), q_rad=(0,) * 6)
