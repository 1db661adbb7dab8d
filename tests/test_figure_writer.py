"""Reproduce's figures, drawn after the rows in worker processes (trajopt.bench.figures)."""

import pickle
import re

import numpy as np
import pytest

from trajopt.bench.figures import FigureJob, draw, draw_all
from trajopt.core.errors import TrajoptError
from trajopt.core.tasks import Task, thesis_task


def _job(res, tmp_path, name):
    return FigureJob(res.trajectory, res.via_points_q, name, tmp_path / f"path_{name}.png",
                     tmp_path / f"torques_{name}.png")


def test_figures_drawn_in_workers_equal_those_drawn_here(robot, tmp_path):
    from trajopt.bench.registry import solve

    res = solve("ila", robot, thesis_task())
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    there.mkdir()
    draw(robot, [_job(res, here, "ila_a")])
    draw_all(robot, [_job(res, there, "ila_a"), _job(res, there, "ila_b")], workers=2)
    for name in ("path_ila_a.png", "torques_ila_a.png"):
        assert (here / name).read_bytes() == (there / name).read_bytes()
    assert (there / "torques_ila_b.png").stat().st_size > 0


def test_a_figure_drawn_again_equals_one_drawn_on_a_new_figure(robot, tmp_path):
    """A batch draws every job on the same two figures: a job's PNG files are byte for byte those of the job drawn
    alone, after a job with other via points, other via times and other axis ranges."""
    from trajopt.bench.registry import solve

    task = thesis_task()
    first = solve("ila", robot, Task(task.points[:3], name="three points"), {"stop_at_points": True})
    second = solve("ap", robot, task)
    assert len(first.via_points_q) != len(second.via_points_q)
    alone, batch = tmp_path / "alone", tmp_path / "batch"
    alone.mkdir()
    batch.mkdir()
    draw(robot, [_job(second, alone, "ap")])
    draw(robot, [_job(first, batch, "ila"), _job(second, batch, "ap")])
    for name in ("path_ap.png", "torques_ap.png"):
        assert (alone / name).read_bytes() == (batch / name).read_bytes(), name
    assert (batch / "path_ila.png").read_bytes() != (batch / "path_ap.png").read_bytes()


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


def test_the_notebooks_plot_helpers_name_a_failed_result_instead_of_an_attribute_error(robot):
    """A failed result has no trajectory: plot_hand_path / plot_motor_torques raised AttributeError on None, and
    plot_methods_joints lost every method's figure for one failed method; a UR5 context got the IRB-6's Table 4.2."""
    import matplotlib.pyplot as plt

    from trajopt.bench.plotting import plot_hand_path, plot_methods_joints, plot_motor_torques
    from trajopt.bench.registry import solve
    from trajopt.bench.reproduce import Context
    from trajopt.core.errors import InvalidInputError
    from trajopt.core.robots import ur5
    from trajopt.core.tasks import ViaPoint

    with pytest.raises(InvalidInputError, match="no trajectory to plot"):
        plot_hand_path(robot, None, None)
    with pytest.raises(InvalidInputError, match="no trajectory to plot"):
        plot_motor_torques(robot, None)
    res = solve("ila", robot, thesis_task())
    with pytest.raises(InvalidInputError, match="the trajectory has 6 joints, the robot panda has 7"):
        from trajopt.core.robots import panda

        plot_motor_torques(panda(), res.trajectory)
    fig = plot_methods_joints(robot, {"ila": res.trajectory, "casadi": None}, "position")
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels[0].startswith("ila (") and labels[1] == "casadi: no trajectory"
    plt.close(fig)
    two = Task((ViaPoint(q_rad=(0.0,) * 6), ViaPoint(q_rad=(0.5,) * 6)), name="two")
    assert Context(robot, thesis_task()).thesis and not Context(ur5(), two).thesis
    with pytest.raises(InvalidInputError, match="is not the thesis task on the IRB-6"):
        Context(ur5(), two, thesis=True)
    with pytest.raises(InvalidInputError, match="case must be 'A'"):
        Context(robot, thesis_task()).task("Z")


def test_the_suboptimality_breakdown_refuses_what_it_cannot_divide():
    import pandas as pd

    from trajopt.bench.metrics import suboptimality_breakdown
    from trajopt.core.errors import InvalidInputError

    rows = {"row": ["ap_b", "toppra_ap_b", "casadi_ap_b_via", "casadi_free"], "duration_s": [1.59, 1.35, 1.2, 0.97]}
    out = suboptimality_breakdown(pd.DataFrame(rows))
    assert out and out[0]["ratio_ap_to_optimum"] == pytest.approx(1.59 / 0.97, rel=1e-12)
    # a table with feasible durations and ratios: AP's plan slowed to keep its limits, T* the ratios' divisor
    table = pd.DataFrame({**rows, "duration_feasible_s": [1.62, 1.35, 1.2, 0.97],
                          "ratio_to_optimum": [1.62 / 0.96, 1.35 / 0.96, 1.2 / 0.96, 0.97 / 0.96]})
    b = suboptimality_breakdown(table)[0]
    assert b["ratio_ap_to_optimum"] == pytest.approx(table["ratio_to_optimum"][0], rel=1e-12)
    assert b["time_scaling_loss_s"] + b["path_loss_s"] + b["via_speed_loss_s"] == pytest.approx(1.62 - 0.96, rel=1e-12)
    zero = pd.DataFrame({**rows, "duration_s": [1.59, 1.35, 1.2, 0.0]})
    for table, needle in ((zero, "'casadi_free' has duration 0"),
                          (pd.concat([pd.DataFrame(rows)] * 2), "appears twice"),
                          ([1, 2], "suboptimality_breakdown (the table trajopt reproduce writes): expected a pandas "
                                   "DataFrame"),
                          (pd.DataFrame({"row": ["x"]}), "the table has no column duration_s")):
        with pytest.raises(InvalidInputError, match=re.escape(needle)):
            suboptimality_breakdown(table)


def test_save_refuses_an_unknown_format_or_a_folder_before_drawing(tmp_path):
    import matplotlib.pyplot as plt

    from trajopt.bench.plotting import save
    from trajopt.core.errors import InvalidInputError

    for target, needle in ((tmp_path / "x.xyz", "matplotlib writes .*not 'xyz'"), (tmp_path, "a folder; give a file")):
        fig = plt.figure()
        with pytest.raises(InvalidInputError, match=needle):
            save(fig, target)
        assert not plt.fignum_exists(fig.number)  # closed all the same
    assert save(plt.figure(), tmp_path / "ok.png").stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.png"]
