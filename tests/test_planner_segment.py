"""The segment model: quartic transitions (eqs. 3.3-3.10), STEP4 and STEP5 profiles, conversion to a Trajectory."""

import numpy as np
import pytest

from trajopt.core.errors import InfeasibleError
from trajopt.planner.coordination import stretch_profile
from trajopt.planner.limiting import fastest_profile
from trajopt.planner.segment import (
    SegmentModel,
    quartic_coefficients,
    quartic_evaluate,
    to_trajectory,
)

FD_STEP_S = 1e-6
FD_TOL = 1e-5
EXACT = 1e-12
PROFILE_DISTANCE_TOL_RAD = 1e-12  # [rad] the profiles meet the distance to round-off (9e-16 measured)
CONVERSION_TOL = 1e-12  # the trajectory reproduces the segment model's quartics to round-off (4e-17 measured)
BOUND_REL_TOL = 1e-9


def _transition_displacement(c, d, t):
    return (c + d) * t


def test_quartic_boundary_conditions_and_derivatives():
    rng = np.random.default_rng(1)
    for _ in range(50):
        a, c, d = rng.uniform(-2, 2, 3)
        t = rng.uniform(0.01, 0.5)
        b = a + (c + d) * t  # a consistent transition
        co = quartic_coefficients(a, b, c, d, t)
        q0, qd0, qdd0 = quartic_evaluate(co, -t)
        q1, qd1, qdd1 = quartic_evaluate(co, t)
        assert (q0, qd0, qdd0) == pytest.approx((a, c, 0.0), abs=EXACT)
        assert (q1, qd1, qdd1) == pytest.approx((b, d, 0.0), abs=EXACT)
        # peak acceleration at the middle: 0.75 (d - c) / t, so T = 0.75 |dC| / a_max (STEP4's formula)
        assert quartic_evaluate(co, 0.0)[2] == pytest.approx(0.75 * (d - c) / t, rel=1e-12)
        tau = rng.uniform(-t, t)
        qa, _, _ = quartic_evaluate(co, tau - FD_STEP_S)
        qb, _, _ = quartic_evaluate(co, tau + FD_STEP_S)
        assert (qb - qa) / (2 * FD_STEP_S) == pytest.approx(quartic_evaluate(co, tau)[1], abs=FD_TOL)
        # speed is monotone: |q_dot| never exceeds max(|c|, |d|)
        taus = np.linspace(-t, t, 101)
        assert np.max(np.abs(quartic_evaluate(co, taus)[1])) <= max(abs(c), abs(d)) + EXACT


def _check_profile(a1, a4, c1, c4, t1, t2, t3, c2):
    dist = (c1 + c2) * t1 + 2 * c2 * t2 + (c2 + c4) * t3
    assert dist == pytest.approx(a4 - a1, abs=PROFILE_DISTANCE_TOL_RAD)
    assert min(t1, t2, t3) >= -EXACT


def test_fastest_profile_cases_meet_the_distance_and_bounds():
    rng = np.random.default_rng(2)
    seen = set()
    for _ in range(400):
        a1, a4 = rng.uniform(-2, 2, 2)
        c1, c4 = rng.uniform(-1, 1, 2) * rng.choice([0.0, 1.0], 2)
        am1, am3 = rng.uniform(2, 20, 2)
        vm = rng.uniform(1.2, 3.0)
        try:
            t1, t2, t3, c2, case = fastest_profile(a1, a4, c1, c4, am1, am3, vm)
        except InfeasibleError:
            continue
        seen.add(case)
        _check_profile(a1, a4, c1, c4, t1, t2, t3, c2)
        if t1 > 0:
            assert 0.75 * abs(c2 - c1) / t1 <= am1 * (1 + BOUND_REL_TOL)
        if t3 > 0:
            assert 0.75 * abs(c4 - c2) / t3 <= max(am1, am3) * (1 + BOUND_REL_TOL)
        assert abs(c2) <= max(vm, abs(c1), abs(c4)) * (1 + BOUND_REL_TOL)
    assert {"b", "c", "d"} <= seen
    # case a: one transition covers exactly the distance
    t = 0.75 * 1.0 / 6.5
    assert fastest_profile(0.0, (0.2 + 1.2) * t, 0.2, 1.2, 6.5, 8.0, 1.75)[4] == "a"


def test_fastest_profile_is_the_bang_bang_time_for_rest_to_rest():
    # rest to rest with equal bounds: two transitions to the peak, or with a plateau at vm
    a_max, vm = 6.5, 1.75
    for dist in (0.05, 0.3, 2.0):
        t1, t2, t3, c2, case = fastest_profile(0.0, dist, 0.0, 0.0, a_max, a_max, vm)
        total = 2 * (t1 + t2 + t3)
        peak = np.sqrt(4 * a_max * dist / 3 / 2)  # each half covers dist/2 = 0.75 c^2 / a
        expect = 2 * 2 * 0.75 * peak / a_max if peak <= vm else (2 * 2 * 0.75 * vm / a_max
                                                                  + (dist - 2 * 0.75 * vm ** 2 / a_max) / vm)
        assert total == pytest.approx(expect, rel=1e-12)
        assert case == ("c" if peak <= vm else "d")


def test_stretch_profile_fills_the_time():
    rng = np.random.default_rng(3)
    n_ok = 0
    for _ in range(400):
        a1, a4 = rng.uniform(-1, 1, 2)
        c1, c4 = rng.uniform(-0.5, 0.5, 2)
        tt = rng.uniform(0.3, 2.0)
        am1, am3 = rng.uniform(5, 30, 2)
        res = stretch_profile(a1, c1, a4, c4, tt, am1, am3, 3.0, False)
        if res is None:
            continue
        n_ok += 1
        t1, t2, t3, c2, lchang = res
        assert not lchang
        assert 2 * (t1 + t2 + t3) == pytest.approx(tt, rel=1e-12)
        _check_profile(a1, a4, c1, c4, t1, t2, t3, c2)
    assert n_ok > 200


def _model_one_joint(rng, m=3):
    pts = rng.uniform(-1, 1, (m + 1, 2))
    model = SegmentModel.initial(pts, [1.75, 1.75], [6.5, 6.5])
    durations = []
    for j in range(m):
        for i in range(2):
            c1 = 0.0 if j == 0 else model.C[i, j, 0]
            c4 = 0.0 if j == m - 1 else rng.uniform(-0.3, 0.3)
            model.C[i, j + 1, 0] = c4
            tt = 1.5
            res = stretch_profile(model.A[i, j, 0], c1, model.A[i, j + 1, 0], c4, tt, 50, 50, 10, False)
            t1, t2, t3, c2, _ = res
            model.T[i, j, :3] = (t1, t2, t3)
            model.A[i, j, 1] = model.A[i, j, 0] + (c1 + c2) * t1
            model.A[i, j, 2] = model.A[i, j, 1] + 2 * c2 * t2
            model.C[i, j, 1:3] = c2
            model.A[i, j, 3:], model.C[i, j, 3:] = model.A[i, j + 1, 0], c4
        durations.append(1.5)
    return model, np.array(durations)


def test_to_trajectory_is_c2_and_visits_the_via_points():
    rng = np.random.default_rng(4)
    model, durations = _model_one_joint(rng)
    traj = to_trajectory(model, durations)
    jumps = traj.knot_jumps()
    # measured: 1.2e-15 rad, 7.5e-15 rad/s, 2.9e-14 rad/s^2
    assert jumps[:, 0].max() < 1e-13 and jumps[:, 1].max() < 1e-12 and jumps[:, 2].max() < 1e-11
    via_q = model.A[:, :, 0].T
    assert np.abs(traj.q(traj.via_times_s) - via_q).max() < 1e-12
    assert np.allclose(traj.via_times_s, np.r_[0, np.cumsum(durations)])
    # the conversion reproduces COEFFI's quartic where the model is consistent
    t_mid = model.T[0, 0, 0]  # middle of joint 1's first transition
    q_ref = quartic_evaluate(quartic_coefficients(model.A[0, 0, 0], model.A[0, 0, 1], model.C[0, 0, 0],
                                                  model.C[0, 0, 1], model.T[0, 0, 0]), 0.0)
    assert traj.q(t_mid)[0, 0] == pytest.approx(q_ref[0], abs=CONVERSION_TOL)
    assert traj.qd(t_mid)[0, 0] == pytest.approx(q_ref[1], abs=CONVERSION_TOL)
