"""ILA baseline (thesis annex E): mathematics of the blends, timing structure, the thesis's cases A, B, C."""

import numpy as np
import pytest

from baselines.ila import THESIS_T_ACC_S, ila_thesis_cases, plan_ila, segment_times
from trajopt.bench.thesis_reference import THESIS_TABLE_4_2
from trajopt.core.errors import InvalidInputError, JointLimitError
from trajopt.core.result import ConstraintSet
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task
from trajopt.core.validation import segment_deviation_m, validate
from trajopt.planner.shape import step1_shape_constraints

ROUND_OFF = 1e-9  # [s], [rad], [rad/s]: exact identities up to floating-point sums
STRUCTURE_TOL_S = 1e-3  # [s] the brief's "exact to 1 ms" for the timing structure
FD_STEP_S = 1e-6  # [s] central finite differences
FD_TOL = 1e-5  # [rad/s], [rad/s^2] central-difference error bound for these quartics at FD_STEP_S
# Thesis times are printed to 0.01 s; 1 % covers that rounding plus x1 = 0.715 (BLOCK DATA) vs 0.72 (Table 4.1).
THESIS_TIME_REL_TOL = 0.01
# Deviations in section 4.2.1 are read off figures and printed as "environ 30 / 10 cm" (one significant digit).
THESIS_DEVIATION_REL_TOL = 0.25


@pytest.fixture(scope="module")
def robot():
    return irb6()


@pytest.fixture(scope="module")
def task_q(robot):
    return thesis_task().joint_points(robot)


def rectification_point(robot, variant):
    """The planner's eq. 3.17 rectification point of the last segment (what the table gives ILA B and C)."""
    q = thesis_task().joint_points(robot)
    return step1_shape_constraints(robot, thesis_task(), q, epsilon=0.10, variant=variant).rectification_q_of(2)


@pytest.fixture(scope="module")
def cases(robot):
    return ila_thesis_cases(robot, thesis_task(), added_point=rectification_point(robot, "text"))


def random_points(robot, rng, n):
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    return lo + (hi - lo) * (0.2 + 0.6 * rng.random((n, robot.nq)))


def annex_e_blend(t, t_k, q_k, v_in, v_out, t_acc):
    """Annex E's printed formulas (seed lines 1356-1374), in h, for one blend centred on t_k."""
    h = ((t - t_k) + t_acc) / (2 * t_acc)
    q_star = q_k - v_in * t_acc
    d_star = q_star - q_k
    phi = v_out * t_acc + d_star
    q = (phi * (2 - h) * h ** 2 - 2 * d_star) * h + q_star
    qd = (phi * (1.5 - h) * 2 * h ** 2 - d_star) / t_acc
    qdd = phi * (1 - h) * 3 * h / t_acc ** 2
    return q, qd, qdd


# ----------------------------------------------------------------------------- the algorithm
def test_blends_match_annex_e_formulas(robot, task_q):
    res = plan_ila(robot, task_q)
    d = res.diagnostics
    v = np.array(d.segment_speeds_rad_s)
    t_acc = THESIS_T_ACC_S
    for k in (1, 2):  # the passing blends at points 2 and 3
        t_k = d.nominal_point_times_s[k]
        t = np.linspace(t_k - t_acc, t_k + t_acc, 41)
        q_ref, qd_ref, qdd_ref = annex_e_blend(t[:, None], t_k, task_q[k], v[k - 1], v[k], t_acc)
        traj = res.trajectory
        assert np.max(np.abs(traj.q(t) - q_ref)) < ROUND_OFF
        assert np.max(np.abs(traj.qd(t) - qd_ref)) < ROUND_OFF
        assert np.max(np.abs(traj.qdd(t) - qdd_ref)) < 1e-7


def test_derivatives_are_consistent_and_continuous(robot):
    rng = np.random.default_rng(4)
    q = random_points(robot, rng, 5)
    res = plan_ila(robot, q, stop_at=[2])
    traj = res.trajectory
    t = np.linspace(FD_STEP_S, traj.duration_s - FD_STEP_S, 2001)
    fd_v = (traj.q(t + FD_STEP_S) - traj.q(t - FD_STEP_S)) / (2 * FD_STEP_S)
    fd_a = (traj.qd(t + FD_STEP_S) - traj.qd(t - FD_STEP_S)) / (2 * FD_STEP_S)
    assert np.max(np.abs(fd_v - traj.qd(t))) < FD_TOL
    assert np.max(np.abs(fd_a - traj.qdd(t))) < FD_TOL * 10
    jumps = traj.knot_jumps()
    assert jumps[:, 0].max() < ROUND_OFF and jumps[:, 1].max() < ROUND_OFF and jumps[:, 2].max() < 1e-7


def test_segment_times_and_speed_limits(robot):
    rng = np.random.default_rng(7)
    q = random_points(robot, rng, 6)
    qd_max = np.array([1.0, 1.5, 1.75, 2.0, 2.5, 3.0])
    res = plan_ila(robot, q, qd_max_rad_s=qd_max, t_acc_s=0.15)
    seg_t = np.array(res.diagnostics.segment_times_s)
    expected = np.maximum(np.max(np.abs(np.diff(q, axis=0)) / qd_max, axis=1), 0.3)
    assert np.allclose(seg_t, expected, rtol=0, atol=ROUND_OFF)
    _, qd, _ = res.trajectory.sample(1e-3)[1:]
    assert np.all(np.abs(qd) <= qd_max + ROUND_OFF)
    # the limiting joint (or the 2 T_acc floor) runs at its limit on the constant-speed part
    v = np.array(res.diagnostics.segment_speeds_rad_s)
    for j, lim in enumerate(res.diagnostics.limiting_joint):
        if lim:
            assert abs(abs(v[j, lim - 1]) - qd_max[lim - 1]) < ROUND_OFF
        else:
            assert seg_t[j] == pytest.approx(0.3, abs=ROUND_OFF)


def test_stops_rest_and_misses(robot):
    rng = np.random.default_rng(11)
    q = random_points(robot, rng, 5)
    t_acc = 0.25
    res = plan_ila(robot, q, t_acc_s=t_acc, stop_at=[1, 3])
    traj, d = res.trajectory, res.diagnostics
    seg_t = np.array(d.segment_times_s)
    assert traj.duration_s == pytest.approx(seg_t.sum() + 2 * t_acc * 3, abs=ROUND_OFF)
    vt = traj.via_times_s
    assert np.max(np.abs(traj.q(vt)[[0, 1, 3, 4]] - q[[0, 1, 3, 4]])) < ROUND_OFF
    assert np.max(np.abs(traj.qd(vt)[[0, 1, 3, 4]])) < ROUND_OFF
    # a point passed by is missed by 3/16 (v_out - v_in) T_acc at its nominal time (the blend centre)
    v = np.array(d.segment_speeds_rad_s)
    assert np.allclose(traj.q(vt[2])[0] - q[2], 3 / 16 * (v[2] - v[1]) * t_acc, atol=ROUND_OFF)
    assert res.visits_via_points is False
    assert not validate(traj, robot, q, require_via=False).stops_at_via_points
    assert plan_ila(robot, q, stop_at=[1, 2, 3]).visits_via_points is True


# ----------------------------------------------------------------------------- the thesis's cases
def test_case_structure(cases):
    a, b, c = (cases[k] for k in "ABC")
    t_acc = THESIS_T_ACC_S
    for res in (a, b, c):
        assert res.method == "ila" and len(res.trajectory.via_times_s) == 4
        d = res.diagnostics
        n_stops = len(d.stop_at)
        assert res.duration_s == pytest.approx(d.sum_segment_times_s + 2 * t_acc * (n_stops + 1),
                                               abs=STRUCTURE_TOL_S)
    assert c.duration_s - b.duration_s == pytest.approx(2 * t_acc, abs=STRUCTURE_TOL_S)
    assert b.diagnostics.n_transitions - a.diagnostics.n_transitions == 3
    assert c.diagnostics.n_transitions - b.diagnostics.n_transitions == 1
    # B over A: two stops at 2 T_acc each plus what splitting the last segment changes in sum T_j
    split = b.diagnostics.sum_segment_times_s - a.diagnostics.sum_segment_times_s
    assert split >= -ROUND_OFF
    assert b.duration_s - a.duration_s == pytest.approx(2 * 2 * t_acc + split, abs=STRUCTURE_TOL_S)
    assert (a.visits_via_points, b.visits_via_points, c.visits_via_points) == (False, True, True)


def test_case_times_beside_table_4_2(cases):
    ref = THESIS_TABLE_4_2
    t_acc = THESIS_T_ACC_S
    assert cases["B"].duration_s == pytest.approx(ref["ila_b"]["time_s"], rel=THESIS_TIME_REL_TOL)
    assert cases["C"].duration_s == pytest.approx(ref["ila_c"]["time_s"], rel=THESIS_TIME_REL_TOL)
    # Case A: the thesis's 1.83 s is sum T_j alone; annex E's rest-to-rest motion adds half a blend (T_acc) at
    # each end, as B and C's printed times do. See baselines/ila.py and the report.
    a = cases["A"]
    assert a.diagnostics.sum_segment_times_s == pytest.approx(ref["ila_a"]["time_s"], rel=2 * THESIS_TIME_REL_TOL)
    assert a.duration_s == pytest.approx(a.diagnostics.sum_segment_times_s + 2 * t_acc, abs=ROUND_OFF)


def test_case_deviations_beside_table_4_2(robot, task_q, cases):
    hand_pts = robot.hand_positions(task_q)
    for name, key in (("A", "ila_a"), ("B", "ila_b"), ("C", "ila_c")):
        traj = cases[name].trajectory
        t, q, _, _ = traj.sample(1e-3)
        sel = t >= traj.via_times_s[2]
        dev_cm = 100 * segment_deviation_m(robot.hand_positions(q[sel]), hand_pts[2], hand_pts[3]).max()
        assert dev_cm == pytest.approx(THESIS_TABLE_4_2[key]["deviation_cm"], rel=THESIS_DEVIATION_REL_TOL)


def test_validator_on_all_cases(robot, task_q, cases):
    for name, res in cases.items():
        assert res.constraint_set is ConstraintSet.SPEED_ACCELERATION
        assert res.diagnostics.enforces_torque_limits is False
        rep = validate(res.trajectory, robot, task_q, constraint_set=res.constraint_set.comparison_set,
                       require_via=name != "A")
        assert np.all(np.isfinite(rep.peak_torque_ratio))
        assert np.max(rep.peak_speed_ratio) <= 1 + ROUND_OFF
        # ILA keeps no torque limit; on the shared model with T_acc = 0.2 s its torques happen to stay below them
        assert rep.passed, rep.verdict
    rep_a = validate(cases["A"].trajectory, robot, task_q, require_via=True)
    assert not rep_a.passed and "via point" in rep_a.verdict


def test_added_point_eq_3_17(robot, task_q, cases):
    shape = step1_shape_constraints(robot, thesis_task(), task_q, epsilon=0.10, variant="text")
    q_add = np.array(cases["B"].diagnostics.added_point_q_rad)
    assert np.allclose(q_add, shape.rectification_q_of(2), atol=ROUND_OFF)
    pos, rpy = robot.hand_position_rpy(q_add)
    assert np.allclose(pos, shape.rectification_pose[2, :3], atol=1e-9)
    # B passes the added point without stopping; C stops there, at rest, exactly on it
    d_c = cases["C"].diagnostics
    t_add = d_c.point_times_s[3]
    assert np.max(np.abs(cases["C"].trajectory.q(t_add)[0] - q_add)) < ROUND_OFF
    assert np.max(np.abs(cases["C"].trajectory.qd(t_add)[0])) < ROUND_OFF
    d_b = cases["B"].diagnostics
    assert np.max(np.abs(cases["B"].trajectory.q(d_b.point_times_s[3])[0] - q_add)) > 1e-3
    # the same added point, either variant: only the last segment's halves change, not sum T_j (joint 1 limits)
    listing = ila_thesis_cases(robot, thesis_task(), added_point=rectification_point(robot, "listing"))
    assert listing["B"].diagnostics.limiting_joint[2:] == [1, 1]
    assert listing["B"].duration_s == pytest.approx(cases["B"].duration_s, abs=ROUND_OFF)


def test_added_point_options(robot, task_q):
    task = thesis_task()
    mid = ila_thesis_cases(robot, task, added_point="midpoint")
    assert mid["B"].diagnostics.added_point_source.startswith("IK of the Cartesian midpoint")
    q_add = np.array(mid["B"].diagnostics.added_point_q_rad)
    p = robot.hand_positions(np.vstack([task_q[2], q_add, task_q[3]]))
    assert np.allclose(p[1], 0.5 * (p[0] + p[2]), atol=1e-9)
    given = ila_thesis_cases(robot, task, added_point=q_add)
    assert given["C"].duration_s == pytest.approx(mid["C"].duration_s, abs=ROUND_OFF)
    with pytest.raises(InvalidInputError):
        ila_thesis_cases(robot, task, added_point="centre")
    with pytest.raises(InvalidInputError):
        ila_thesis_cases(robot, task, added_point=[0.0, np.nan, 4.5, 1.0, 0.0, 1.5])


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, match", [
    ({"t_acc_s": 0.0}, "t_acc_s"),
    ({"t_acc_s": -0.2}, "-0.2"),
    ({"t_acc_s": float("nan")}, "t_acc_s"),
    ({"qd_max_rad_s": 0.0}, "speed limit"),
    ({"qd_max_rad_s": [1.75, 1.75, -1.0, 1.75, 1.75, 1.75]}, "joint 3"),
    ({"qd_max_rad_s": [1.75, 1.75]}, "shape"),
    ({"stop_at": [0]}, "stop_at index 0"),
    ({"stop_at": [3]}, "stop_at index 3"),
    ({"added_points_at": [5]}, "added_points_at"),
])
def test_bad_arguments(robot, task_q, kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        plan_ila(robot, task_q, **kwargs)


def test_bad_points(robot, task_q):
    with pytest.raises(InvalidInputError, match="at least 2 via points, got 1"):
        plan_ila(robot, task_q[:1])
    with pytest.raises(InvalidInputError, match=r"shape \(n_points, 6\)"):
        plan_ila(robot, task_q[:, :5])
    bad = task_q.copy()
    bad[2, 1] = np.inf
    with pytest.raises(InvalidInputError, match="ILA: point 3, joint 2 is inf"):
        plan_ila(robot, bad)
    bad = task_q.copy()
    bad[1, 0] = np.radians(171.0)  # joint 1 is limited to +-170 deg
    with pytest.raises(JointLimitError, match=r"ILA: point 2: joint 1 = 171.00 deg is outside \[-170.0, 170.0\]"):
        plan_ila(robot, bad)
    with pytest.raises(InvalidInputError, match="point 3 is identical to point 2"):
        plan_ila(robot, np.vstack([task_q[:2], task_q[1:]]))


def test_segment_times_floor(task_q):
    seg_t, limiting = segment_times(task_q, np.full(6, 1.75), THESIS_T_ACC_S)
    assert seg_t[1] == 2 * THESIS_T_ACC_S and limiting[1] == 0
