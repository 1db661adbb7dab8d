"""Step 6: Table A.1, the time-scaling law it rests on, and STEP7's sampling."""

import numpy as np
import pytest

from trajopt.core.errors import InfeasibleError
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task
from trajopt.planner import PlannerOptions, plan_ap
from trajopt.planner.time_scaling import (
    UNBOUNDED_SCALE,
    admissible_scale,
    sample_times,
    step6_time_scaling,
    step6_time_scaling_segments,
)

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


def _step6_settings():
    opts = PlannerOptions()
    return dict(tolerance=opts.tolerance, jerk=opts.jerk, speed_cap=None, scale_last=opts.scale_last_blend)


def test_step6_on_several_segments_is_each_segment_in_turn_bit_for_bit():
    """The second loop's step 6 on its rectified segments at once: the bounds and details of one call per segment, in
    order, to the last bit (thesis task, case B: every segment rectified, from the planned model)."""
    robot = irb6()
    res = plan_ap(robot, thesis_task("MOVEL"))
    d = res.diagnostics
    segments = [j for j in range(len(d.segment_durations_s)) if j + 1 in d.rectified_segments]
    assert len(segments) >= 3
    durations = [float(d.segment_durations_s[j]) for j in segments]
    one, many = d.segment_model.copy(), d.segment_model.copy()
    for monotone in (False, True):
        alone = [step6_time_scaling(one, robot, j, t, monotone=monotone, **_step6_settings())
                 for j, t in zip(segments, durations, strict=True)]
        together = step6_time_scaling_segments(many, robot, segments, durations, monotone=monotone,
                                               **_step6_settings())
        assert together == alone
        for name in ("A", "C", "T", "vmax", "amax"):
            assert np.array_equal(getattr(one, name), getattr(many, name)), name


def test_step6_on_several_segments_raises_the_first_error_after_the_earlier_segments():
    """A segment coordinated with a negative duration stops step 6 where one call per segment would: the segments
    before it are scaled, it and the later ones are not."""
    robot = irb6()
    d = plan_ap(robot, thesis_task("MOVEL")).diagnostics
    durations = [float(t) for t in d.segment_durations_s]
    segments = list(range(len(durations)))
    base = d.segment_model.copy()
    base.T[2, 1, 4] = base.T[4, 3, 1] = -1e-3  # segments 2 and 4 (1-based)
    one, many = base.copy(), base.copy()
    with pytest.raises(InfeasibleError) as err_one:
        for j in segments:
            step6_time_scaling(one, robot, j, durations[j], **_step6_settings())
    with pytest.raises(InfeasibleError) as err_many:
        step6_time_scaling_segments(many, robot, segments, durations, **_step6_settings())
    assert str(err_many.value) == str(err_one.value) and str(err_one.value).startswith("segment 2: joint 3")
    for name in ("vmax", "amax"):
        assert np.array_equal(getattr(one, name), getattr(many, name))
        assert np.array_equal(getattr(many, name)[:, 1:], getattr(base, name)[:, 1:])  # segments 2-4 not scaled
    assert not np.array_equal(many.amax[:, 0], base.amax[:, 0])  # segment 1 was


@pytest.mark.parametrize("loop", [1, 2])
def test_both_loops_scale_the_segments_before_an_error_of_the_steps_before_6(monkeypatch, loop):
    """Each pass of MOVELA's loops runs the earlier steps of every segment, then step 6 of all of them: an error of
    step 3 in segment 3 comes after step 6 of segments 1 and 2 (the listing's segment by segment order) and is the
    error raised; in the first loop at its second pass, in the second at its first (thesis task, case B: 3
    segments, all rectified)."""
    from trajopt.planner import driver

    calls, rectified = [], []
    real_step6, real_step3, real_step5 = (driver.step6_time_scaling_segments, driver.step3_limiting_profile,
                                          driver.step5_add_rectification_point)

    def spy(model, robot, segments, durations_s, **kw):
        calls.append(list(segments))
        return real_step6(model, robot, segments, durations_s, **kw)

    def step5_spy(model, j, *args):
        rectified.append(j)  # only the second loop adds rectification points
        return real_step5(model, j, *args)

    def failing_step3(model, i, j):
        if j == 2 and ((loop == 1 and len(calls) == 1) or (loop == 2 and rectified)):
            raise InfeasibleError("step 3 of segment 3")
        return real_step3(model, i, j)

    monkeypatch.setattr(driver, "step6_time_scaling_segments", spy)
    monkeypatch.setattr(driver, "step3_limiting_profile", failing_step3)
    monkeypatch.setattr(driver, "step5_add_rectification_point", step5_spy)
    with pytest.raises(InfeasibleError, match="step 3 of segment 3"):
        plan_ap(irb6(), thesis_task("MOVEL"))
    assert calls[-2:] == [[0, 1, 2], [0, 1]]
    assert (loop == 1) == (rectified == []) and (loop == 1 or len(calls) > 2)
