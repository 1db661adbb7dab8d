"""Reproduce's figures, drawn after the rows in worker processes (trajopt.bench.figures)."""

import pickle

import numpy as np
import pytest

from trajopt.bench.figures import FigureJob, draw, draw_all
from trajopt.core.errors import TrajoptError
from trajopt.core.tasks import thesis_task


def _job(res, tmp_path, name):
    return FigureJob(res.trajectory, res.via_points_q, name, tmp_path / f"path_{name}.png",
                     tmp_path / f"torques_{name}.png")


def test_figures_drawn_in_workers_equal_those_drawn_here(robot, tmp_path):
    from trajopt.bench.registry import solve

    res = solve("ila", robot, thesis_task())
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    there.mkdir()
    draw(robot, _job(res, here, "ila_a"))
    draw_all(robot, [_job(res, there, "ila_a"), _job(res, there, "ila_b")], workers=2)
    for name in ("path_ila_a.png", "torques_ila_a.png"):
        assert (here / name).read_bytes() == (there / name).read_bytes()
    assert (there / "torques_ila_b.png").stat().st_size > 0


def test_a_drawing_error_in_a_worker_reaches_the_caller(robot, tmp_path):
    from trajopt.bench.registry import solve

    res = solve("ila", robot, thesis_task())
    broken = FigureJob(None, res.via_points_q, "broken", tmp_path / "p.png", tmp_path / "t.png")
    with pytest.raises(TrajoptError, match="drawing the figures failed: AttributeError: 'NoneType'"):
        draw_all(robot, [_job(res, tmp_path, "ok"), broken], workers=2)
    assert not list(tmp_path.glob(".*.tmp*"))


def test_a_robot_survives_pickling_bit_exactly(robot):
    copy = pickle.loads(pickle.dumps(robot))
    rng = np.random.default_rng(3)
    Q, V, A = (rng.uniform(-1, 1, (5, robot.nq)) for _ in range(3))
    assert np.array_equal(copy.inverse_dynamics_batch(Q, V, A), robot.inverse_dynamics_batch(Q, V, A))
    assert np.array_equal(copy.forward_kinematics(Q[0]), robot.forward_kinematics(Q[0]))
