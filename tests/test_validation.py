"""The shared validator finds what it must: discontinuities, missed via points, limit violations, deviation."""

import numpy as np

from trajopt.core.result import ConstraintSet
from trajopt.core.robots import irb6
from trajopt.core.trajectory import Trajectory, quintic_hermite_piece
from trajopt.core.validation import LIMIT_TOLERANCE, feasible_duration_s, segment_deviation_m, validate


def _rest_to_rest(q0, q1, T):
    z = np.zeros(6)
    return Trajectory.from_pieces([T], quintic_hermite_piece(q0, z, z, q1, z, z, T)[None], [0.0, T])


def test_slow_motion_passes_and_reports_ratios(robot):
    q0 = np.radians([0.0, 97.501, 234.749, 72.75, -90.0, 90.0])
    q1 = np.radians([10.0, 90.0, 250.0, 70.0, -90.0, 90.0])
    rep = validate(_rest_to_rest(q0, q1, 3.0), robot, np.array([q0, q1]), constraint_set=ConstraintSet.TORQUE_SPEED)
    assert rep.passed, rep.failures
    # peak speed of a quintic rest-to-rest: 15/8 * dq / T
    np.testing.assert_allclose(rep.peak_speed_ratio, 15 / 8 * np.abs(q1 - q0) / 3.0 / 1.75, rtol=1e-6)
    assert np.all(rep.peak_torque_ratio < 1.0) and rep.peak_torque_ratio[1] > 0.05


def test_fast_motion_fails_on_torque_and_speed(robot):
    q0 = np.radians([0.0, 97.501, 234.749, 72.75, -90.0, 90.0])
    q1 = np.radians([100.0, 60.0, 280.0, 150.0, -90.0, 90.0])
    rep = validate(_rest_to_rest(q0, q1, 0.3), robot, np.array([q0, q1]), constraint_set="torque+speed")
    assert not rep.passed
    assert any("torque" in f for f in rep.failures) and any("speed" in f for f in rep.failures)
    rep_t = validate(_rest_to_rest(q0, q1, 0.3), robot, np.array([q0, q1]), constraint_set="torque")
    assert not any("speed" in f for f in rep_t.failures)


def test_discontinuity_and_missed_via_point_are_found(robot):
    q0 = np.radians([0.0, 97.5, 234.7, 72.75, -90.0, 90.0])
    q1 = q0 + 0.1
    q2 = q0 + 0.2
    z = np.zeros(6)
    c0 = quintic_hermite_piece(q0, z, z, q1, z, z, 1.0)
    c1 = quintic_hermite_piece(q1 + 1e-3, z, z, q2, z, z, 1.0)  # jumps by 1 mrad
    traj = Trajectory.from_pieces([1.0, 1.0], np.array([c0, c1]), [0.0, 1.0, 2.0])
    rep = validate(traj, robot, np.array([q0, q1 + 0.01, q2]))
    assert any("q jumps" in f for f in rep.failures)
    assert any("via point 2 missed" in f for f in rep.failures)
    np.testing.assert_allclose(rep.via_joint_error_rad[1], 0.01 - 1e-3, atol=1e-12)  # right-continuous at knots


def test_segment_deviation_of_known_points():
    pts = np.array([[0.5, 0.1, 0.0], [-1.0, 0.0, 0.0], [1.5, 0.0, 0.2]])
    d = segment_deviation_m(pts, np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(d, [0.1, 1.0, np.hypot(0.5, 0.2)], atol=1e-15)


FEASIBLE_REL = 2e-5  # feasible_duration_s bisects the factor to 1e-5 relative


def test_torque_of_a_slowed_motion_is_gravity_plus_the_rest_over_k_squared(robot):
    # the identity the uniform time scaling rests on (Hollerbach; annex B.3): tau(k) = G + (tau - G) / k^2
    q0 = np.radians([0.0, 97.501, 234.749, 72.75, -90.0, 90.0])
    q1 = np.radians([100.0, 60.0, 280.0, 150.0, -90.0, 90.0])
    traj, k = _rest_to_rest(q0, q1, 0.4), 1.8
    slow = traj.time_scaled(k)
    t = np.linspace(0.0, traj.duration_s, 17)
    tau = robot.inverse_dynamics_batch(traj.q(t), traj.qd(t), traj.qdd(t))
    tau_slow = robot.inverse_dynamics_batch(slow.q(k * t), slow.qd(k * t), slow.qdd(k * t))
    g = robot.gravity_torque_batch(traj.q(t))
    np.testing.assert_allclose(tau_slow, g + (tau - g) / k**2, atol=1e-9)


def test_feasible_duration_is_the_smallest_scaling_that_passes(robot):
    q0 = np.radians([0.0, 97.501, 234.749, 72.75, -90.0, 90.0])
    q1 = np.radians([100.0, 60.0, 280.0, 150.0, -90.0, 90.0])
    fast = _rest_to_rest(q0, q1, 0.3)
    pts = np.array([q0, q1])
    for cs in ("torque", "torque+speed"):
        rep = validate(fast, robot, pts, constraint_set=cs)
        assert not rep.passed and rep.limits_failed
        t_feasible = feasible_duration_s(fast, robot, constraint_set=cs, report=rep)
        k = t_feasible / fast.duration_s
        assert validate(fast.time_scaled(k), robot, pts, constraint_set=cs).passed
        assert not validate(fast.time_scaled(k * (1 - FEASIBLE_REL)), robot, pts, constraint_set=cs).passed
    # speed limits alone: the peak speed 15/8 dq/T must come down to 1.01 x 1.75 rad/s, so k = max ratio / 1.01
    speed_k = np.max(15 / 8 * np.abs(q1 - q0) / 0.3 / 1.75) / LIMIT_TOLERANCE
    assert feasible_duration_s(fast, robot, constraint_set="torque+speed") >= 0.3 * speed_k * (1 - FEASIBLE_REL)


def test_no_time_scaling_makes_gravity_or_a_position_limit_feasible(robot):
    q0 = np.radians([0.0, 97.501, 234.749, 72.75, -90.0, 90.0])
    q1 = np.radians([10.0, 90.0, 250.0, 70.0, -90.0, 90.0])
    slow = _rest_to_rest(q0, q1, 3.0)
    weak = irb6()  # a fresh IRB-6 (the session's robot keeps its limits)
    weak.limits = weak.limits.with_torque([150.0, 20.0, 300.0, 50.0, 25.0, 25.0])  # gravity on motor 2: 26 N m
    assert np.isnan(feasible_duration_s(slow, weak, constraint_set="torque"))
    beyond = q1.copy()
    beyond[2] = robot.limits.q_upper_rad[2] + 0.05
    assert np.isnan(feasible_duration_s(_rest_to_rest(q0, beyond, 3.0), robot, constraint_set="torque"))


def test_chunked_dense_check_equals_the_one_pass_check(robot, monkeypatch):
    # the validator takes its samples in chunks (bounded memory for long trajectories); the chunk size changes
    # nothing: same peaks, the same peak times, the same deviation, to the last bit
    import trajopt.core.trajectory as trajectory_mod

    q0 = np.radians([0.0, 97.5, 234.7, 72.75, -90.0, 90.0])
    q1, q2 = q0 + np.radians([40.0, -20.0, 25.0, 60.0, 30.0, 20.0]), q0 + np.radians([-30, 10, 10, -40, 20, 0])
    z = np.zeros(6)
    pieces = np.array([quintic_hermite_piece(q0, z, z, q1, z, z, 0.4), quintic_hermite_piece(q1, z, z, q2, z, z, 0.5)])
    traj = Trajectory.from_pieces([0.4, 0.5], pieces, [0.0, 0.4, 0.9])
    via = np.array([q0, q1, q2])
    whole = validate(traj, robot, via, constraint_set="torque+speed")
    monkeypatch.setattr(trajectory_mod, "SAMPLE_CHUNK", 97)
    assert len(list(traj.sample_chunks())) == -(-whole.n_samples // 97)
    chunked = validate(traj, robot, via, constraint_set="torque+speed")
    assert chunked.summary() == whole.summary() and chunked.failures == whole.failures
    assert any("torque" in f and "t = " in f for f in whole.failures)  # a failing, timed peak was compared
    assert np.all(whole.deviation_cm > 1.0)  # and a real deviation on both segments
    assert feasible_duration_s(traj, robot, constraint_set="torque") > traj.duration_s


def test_a_trajectory_too_long_to_sample_is_refused_with_its_duration(robot, monkeypatch):
    import pytest

    import trajopt.core.trajectory as trajectory_mod
    from trajopt.core.errors import InvalidInputError

    q0 = np.radians([0.0, 97.5, 234.7, 72.75, -90.0, 90.0])
    traj = _rest_to_rest(q0, q0 + 0.1, 3.0)  # 3001 samples at 1 ms
    monkeypatch.setattr(trajectory_mod, "MAX_SAMPLES", 3000)
    with pytest.raises(InvalidInputError, match="3 s every 0.001 s takes 3001 samples, more than 3000 at once"):
        traj.sample()
    assert validate(traj, robot, np.array([q0, q0 + 0.1])).n_samples == 3001  # the validator takes chunks
    monkeypatch.setattr(trajectory_mod, "MAX_DENSE_SAMPLES", 3000)
    with pytest.raises(InvalidInputError, match="near-stop"):
        validate(traj, robot, np.array([q0, q0 + 0.1]))


def test_bad_arguments_raise_the_package_error(robot):
    import pytest

    from trajopt.core.errors import InvalidInputError
    from trajopt.core.validation import Tolerances

    q0, q1 = np.array([0.0, 1.5, 4.5, 0.5, -1.5, 1.5]), np.array([0.2, 1.6, 4.6, 0.6, -1.4, 1.6])
    traj, pts = _rest_to_rest(q0, q1, 2.0), np.array([q0, q1])
    with pytest.raises(InvalidInputError, match="via points of shape \\(2, 3\\)"):
        validate(traj, robot, pts[:, :3])
    with pytest.raises(InvalidInputError, match="unknown constraint set 'fast'; valid sets: torque, torque\\+speed"):
        validate(traj, robot, pts, constraint_set="fast")
    with pytest.raises(InvalidInputError, match="expected a Trajectory, got str"):
        validate("traj", robot, pts)
    with pytest.raises(InvalidInputError, match="expected a robot, got NoneType"):
        validate(traj, None, pts)
    for bad in (-1.0, np.nan, np.inf, "1.01", 0.0):
        with pytest.raises(InvalidInputError, match="Tolerances.torque_ratio"):
            Tolerances(torque_ratio=bad)
    with pytest.raises(InvalidInputError, match="Tolerances.obstacle_m must be a finite number >= 0"):
        Tolerances(obstacle_m=np.nan)


def test_via_points_that_are_not_finite_are_refused(robot):
    """NaN via points gave a report (every via check false) instead of an error naming the point."""
    import pytest

    from trajopt.core.errors import InvalidInputError

    q0 = np.radians([0.0, 97.501, 234.749, 72.75, -90.0, 90.0])
    q1 = np.radians([10.0, 90.0, 250.0, 70.0, -90.0, 90.0])
    bad = np.array([q0, q1])
    bad[1, 2] = np.nan
    with pytest.raises(InvalidInputError, match=r"validate: via point 2 is not finite \(.*nan"):
        validate(_rest_to_rest(q0, q1, 3.0), robot, bad)


def test_the_motion_must_start_and_end_on_the_tasks_first_and_last_points(robot):
    """With the via check off (ILA without stops, a re-timed reference) nothing tied the trajectory to the task: a
    motion 10 deg from both ends passed; with it on, one that reached via point 1 only at t = 1 s (via times
    [1, 2, 3]) passed too."""
    q0 = np.radians([0.0, 97.5, 234.7, 72.75, -90.0, 90.0])
    q1, q2 = q0 + 0.1, q0 + 0.2
    away = q0 + np.radians([10.0, 0, 0, 0, 0, 0])
    z = np.zeros(6)
    shifted = _rest_to_rest(away, q2 + np.radians([10.0, 0, 0, 0, 0, 0]), 3.0)
    rep = validate(shifted, robot, np.array([q0, q2]), require_via=False)
    assert not rep.passed
    assert rep.failures[0].startswith("the motion starts 0.175 rad (") and "from via point 1" in rep.failures[0]
    assert rep.failures[1].startswith("the motion ends 0.175 rad (") and "from via point 2" in rep.failures[1]
    pieces = np.array([quintic_hermite_piece(a, z, z, b, z, z, 1.0) for a, b in ((away, q0), (q0, q1), (q1, q2))])
    late = Trajectory.from_pieces([1.0, 1.0, 1.0], pieces, [1.0, 2.0, 3.0])
    rep = validate(late, robot, np.array([q0, q1, q2]))
    assert [f for f in rep.failures if f.startswith("the motion")] == [rep.failures[0]]
    assert "starts 0.175 rad" in rep.failures[0]
    # the same motions that start and end on the points pass
    assert validate(_rest_to_rest(q0, q2, 3.0), robot, np.array([q0, q2]), require_via=False).passed
