"""Bad input and failures: the package's own errors, naming the segment, joint and value."""

import numpy as np
import pytest

from trajopt.core.errors import ConvergenceError, InfeasibleError, InvalidInputError, JointLimitError
from trajopt.core.robots import irb6
from trajopt.core.tasks import Task, ViaPoint, thesis_task
from trajopt.planner import PlannerOptions, plan_ap, step1_shape_constraints


@pytest.fixture()
def robot():
    return irb6()


def test_fewer_than_two_points():
    with pytest.raises(InvalidInputError, match="at least two"):
        Task((ViaPoint(q_rad=(0, 1.7, 4.1, 1.2, 0, 1.5)),))


def test_identical_consecutive_points(robot):
    q = (0.0, 1.7, 4.1, 1.2, 0.0, 1.5)
    task = Task((ViaPoint(q_rad=q, name="A"), ViaPoint(q_rad=q, name="B"), ViaPoint(q_rad=(0.2,) + q[1:])))
    with pytest.raises(InvalidInputError, match="B is identical"):
        plan_ap(robot, task)


@pytest.mark.parametrize("eps", [-0.1, 1.5, float("nan")])
def test_epsilon_outside_unit_interval(robot, eps):
    with pytest.raises(InvalidInputError, match="epsilon"):
        PlannerOptions(epsilon=eps)
    with pytest.raises(InvalidInputError, match="epsilon"):
        step1_shape_constraints(robot, thesis_task(), epsilon=eps)


def test_unknown_variant():
    with pytest.raises(InvalidInputError, match="variant"):
        PlannerOptions(variant="paper")


def test_rectification_point_outside_joint_limits(robot):
    # eq. 3.13 with epsilon = 0.3 puts segment 2's rectification point out of reach of the joint limits
    with pytest.raises(JointLimitError, match="segment 2"):
        plan_ap(robot, thesis_task("MOVEL"), PlannerOptions(variant="text", epsilon=0.3))
    shape = step1_shape_constraints(robot, thesis_task("MOVEA"), epsilon=0.3, variant="text")
    assert shape.rectifiable.tolist() == [True, False, True]
    with pytest.raises(JointLimitError, match="segment 2"):
        _ = shape.rectification_q  # the accessor raises
    assert np.all(np.isfinite(shape.rectification_q_of(0)))
    # MOVEA segments do not need it: planning goes on
    assert plan_ap(robot, thesis_task("MOVEA"), PlannerOptions(variant="text", epsilon=0.3)).duration_s > 0


def test_torque_limit_below_gravity(robot):
    robot.limits = robot.limits.with_torque([150.0, 20.0, 300.0, 50.0, 25.0, 25.0])  # gravity at P1 is 26 N m
    with pytest.raises(InfeasibleError, match=r"motor 2 gravity torque -26.\d+ N m exceeds its limit 20"):
        plan_ap(robot, thesis_task("MOVEA"))


def test_no_convergence_within_the_caps(robot):
    with pytest.raises(ConvergenceError, match="phase 1.*3 passes"):
        plan_ap(robot, thesis_task("MOVEA"), PlannerOptions(max_iterations_phase1=3))
    with pytest.raises(ConvergenceError, match="phase 2.*5 passes.*segments \\[1, 2, 3\\]"):
        plan_ap(robot, thesis_task("MOVEL"), PlannerOptions(max_iterations_phase2=5))


def test_fixed_durations(robot):
    task = thesis_task("MOVEA")
    free = plan_ap(robot, task)
    longer = tuple(1.2 * np.array(free.diagnostics.segment_durations_s))
    res = plan_ap(robot, task, PlannerOptions(fixed_durations_s=longer))
    assert np.allclose(res.diagnostics.segment_durations_s, longer, rtol=1e-12)
    from trajopt.core.validation import validate

    rep = validate(res.trajectory, robot, task.joint_points(robot))
    assert rep.passed, rep.failures
    with pytest.raises(InfeasibleError, match="segment 1: the fixed duration 0.3000 s is shorter"):
        plan_ap(robot, task, PlannerOptions(fixed_durations_s=(0.3, 1.0, 1.0)))
    with pytest.raises(InvalidInputError, match="2 values for 3 segments"):
        plan_ap(robot, task, PlannerOptions(fixed_durations_s=(1.0, 1.0)))
