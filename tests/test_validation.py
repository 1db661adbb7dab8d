"""The shared validator finds what it must: discontinuities, missed via points, limit violations, deviation."""

import numpy as np

from trajopt.core.result import ConstraintSet
from trajopt.core.trajectory import Trajectory, quintic_hermite_piece
from trajopt.core.validation import segment_deviation_m, validate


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
