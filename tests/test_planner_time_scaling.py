"""Step 6: Table A.1, the time-scaling law it rests on, and STEP7's sampling."""

import numpy as np
import pytest

from trajopt.core.errors import InfeasibleError
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task
from trajopt.planner import PlannerOptions, plan_ap
from trajopt.planner.time_scaling import UNBOUNDED_SCALE, admissible_scale, sample_times

EXACT = 1e-12


def _k2(g, rest, tmax=10.0):
    return admissible_scale(np.array([[g]]), np.array([[rest]]), np.array([tmax]), np.array([0.0]), "test")[0, 0]


def test_table_a1_case_1_hits_the_limit():
    for g, rest in ((3.0, 5.0), (3.0, -5.0), (-4.0, 2.0), (-4.0, -20.0)):
        k2 = _k2(g, rest)
        assert max(abs(g + k2 * rest) - 10.0, 0.0) == pytest.approx(0.0, abs=EXACT)
        assert abs(g + k2 * rest) == pytest.approx(10.0, rel=EXACT)
    assert _k2(3.0, 0.0) == UNBOUNDED_SCALE


def test_table_a1_cases_2_and_3_and_infeasible():
    assert _k2(-12.0, 4.0) == pytest.approx((10.0 + 12.0) / 4.0)  # case 2: gravity below -N_max
    assert _k2(12.0, -4.0) == pytest.approx((-10.0 - 12.0) / -4.0)  # case 3: gravity above N_max
    with pytest.raises(InfeasibleError, match="motor 1"):
        _k2(-12.0, -4.0)
    with pytest.raises(InfeasibleError, match="Table A.1"):
        _k2(12.0, 4.0)


def test_scaling_law_of_the_dynamics():
    # slowing down by 1/k multiplies M q_ddot + C q_dot by k^2 and leaves G: the premise of annex B.3
    robot = irb6()
    rng = np.random.default_rng(5)
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    for _ in range(5):
        q = rng.uniform(lo, hi)
        v, a = rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
        k = rng.uniform(0.3, 2.0)
        g1, r1 = robot.inverse_dynamics_split(q, v, a)
        g2, r2 = robot.inverse_dynamics_split(q, k * v, k * k * a)
        assert np.allclose(g1, g2, atol=1e-12)
        assert np.allclose(r2, k * k * r1, rtol=1e-9, atol=1e-9)


def test_sample_times_cover_the_segment_in_steps_of_the_tolerance():
    robot = irb6()
    res = plan_ap(robot, thesis_task("MOVEA"))
    model = res.diagnostics.segment_model
    for j, tl in enumerate(res.diagnostics.segment_durations_s):
        ts = sample_times(model, j, 0.05 * tl)
        assert np.all(np.diff(ts) > 0) and ts[0] > 0 and ts[-1] < tl
        assert np.max(np.diff(np.r_[0.0, ts, tl])) <= 0.05 * tl * (1 + 1e-9) * 2  # refined gaps, end dropped
        mids = [2 * model.T[i, j, :k].sum() + model.T[i, j, k] for i in range(6) for k in range(6)
                if model.T[i, j, k] > 0]
        assert all(np.min(np.abs(ts - m)) < 1e-12 for m in mids if m < tl - 1e-12)


def test_tolerance_controls_the_torque_margin():
    # a tighter convergence tolerance brings the peak torques closer to the limits (never much above)
    from trajopt.core.validation import validate

    robot = irb6()
    task = thesis_task("MOVEA")
    peaks = []
    for tol in (0.05, 0.01):
        res = plan_ap(robot, task, PlannerOptions(tolerance=tol))
        peaks.append(validate(res.trajectory, robot, task.joint_points(robot)).peak_torque_ratio.max())
    assert peaks[1] <= 1.05 and abs(peaks[1] - 1.0) <= abs(peaks[0] - 1.0) + 0.01
