"""FK, IK, Jacobian of the IRB-6 against finite differences, round trips and the oracle's joint angles."""

import math

import numpy as np
import pytest
from conftest import random_state

from trajopt.core.errors import InvalidInputError, JointLimitError, TrajoptError, UnreachablePoseError
from trajopt.core.robots.rotations import matrix_to_rpy_deg, rotation_angle_rad, rpy_deg_to_matrix
from trajopt.core.tasks import thesis_task

FK_IK_POSITION_M = 1e-9  # [m]
FK_IK_ROTATION_RAD = 1e-9  # [rad]
JACOBIAN_FD_STEP_RAD = 1e-6
JACOBIAN_FD_TOL = 1e-8  # central differences: error O(h^2) ~ 1e-12, round-off ~ 1e-10
ORACLE_ANGLE_PRINT_DEG = 1e-3  # the oracle prints joint angles to 3 decimals

# Oracle (thesis-task/main/caseA/summary.txt): joint angles at the task points [deg]; theta5 is printed as 270
# (the BLOCK DATA's range 0..360), which is -90 in Table A.4's range [-180, 180].
ORACLE_TASK_JOINTS_DEG = [
    [0.000, 97.501, 234.749, 72.750, -90.0, 90.000],
    [0.000, 97.362, 290.297, 72.841, -90.0, 90.000],
    [0.000, 78.192, 287.525, 39.284, -90.0, 90.000],
    [90.000, 78.192, 287.525, 39.284, -90.0, 90.000],
]


def test_rpy_round_trip(rng):
    for _ in range(20):
        rpy = rng.uniform([-180, -89, -180], [180, 89, 180])
        np.testing.assert_allclose(matrix_to_rpy_deg(rpy_deg_to_matrix(rpy)), rpy, atol=1e-9)


def test_rpy_convention_is_rz_ry_rx():
    R = rpy_deg_to_matrix([30.0, 0.0, 0.0])  # roll about x
    np.testing.assert_allclose(R @ [0, 1, 0], [0, math.cos(math.radians(30)), math.sin(math.radians(30))],
                               atol=1e-15)
    R = rpy_deg_to_matrix([0.0, 0.0, 90.0])  # yaw about z
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_hand_frame_is_t_times_g(robot):
    # At q the frame-6 x axis (link 6 direction) is the hand's approach vector a = X[:, 2] (G's first column).
    q = np.radians(ORACLE_TASK_JOINTS_DEG[0])
    X = robot.forward_kinematics(q)
    wrist = X[:3, 3] - 0.20 * X[:3, 2]  # frame 5 origin = p - L6 a
    assert abs(math.atan2(wrist[1], wrist[0]) - q[0]) < 1e-12  # appendix C.2's theta1 formula


def test_ik_of_task_points_matches_oracle_and_limits(robot):
    task = thesis_task()
    Q = task.joint_points(robot)
    np.testing.assert_allclose(np.degrees(Q), ORACLE_TASK_JOINTS_DEG, atol=ORACLE_ANGLE_PRINT_DEG)
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    assert np.all(Q >= lo) and np.all(Q <= hi)
    for p, q in zip(task.points, Q, strict=True):
        X = robot.forward_kinematics(q)
        assert np.linalg.norm(X[:3, 3] - p.position_m) < FK_IK_POSITION_M
        assert rotation_angle_rad(X[:3, :3], rpy_deg_to_matrix(p.rpy_deg)) < FK_IK_ROTATION_RAD


def test_fk_ik_round_trip_on_random_reachable_poses(robot, rng):
    checked = 0
    for _ in range(200):
        q, _, _ = random_state(rng, robot)
        pos, rpy = robot.hand_position_rpy(q)
        q_ik = robot.inverse_kinematics(pos, rpy, q_ref=q)
        X, X_ik = robot.forward_kinematics(q), robot.forward_kinematics(q_ik)
        assert np.linalg.norm(X_ik[:3, 3] - X[:3, 3]) < FK_IK_POSITION_M
        assert rotation_angle_rad(X_ik[:3, :3], X[:3, :3]) < FK_IK_ROTATION_RAD
        checked += int(np.allclose(q_ik, q, atol=1e-8))
    assert checked >= 190  # with q_ref, the IK returns the sampled configuration itself (other branches rare)


def test_jacobian_against_finite_differences_of_fk(robot, rng):
    h = JACOBIAN_FD_STEP_RAD
    for _ in range(10):
        q, v, _ = random_state(rng, robot)
        J = robot.hand_jacobian(q)
        J_fd = np.zeros((6, 6))
        for i in range(6):
            e = np.zeros(6)
            e[i] = h
            Xp, Xm = robot.forward_kinematics(q + e), robot.forward_kinematics(q - e)
            J_fd[:3, i] = (Xp[:3, 3] - Xm[:3, 3]) / (2 * h)
            dR = (Xp[:3, :3] - Xm[:3, :3]) / (2 * h) @ robot.forward_kinematics(q)[:3, :3].T
            J_fd[3:, i] = [dR[2, 1], dR[0, 2], dR[1, 0]]
        np.testing.assert_allclose(J, J_fd, atol=JACOBIAN_FD_TOL)


def test_jacobian_derivative_against_finite_differences(robot, rng):
    h = 1e-6
    for _ in range(5):
        q, v, _ = random_state(rng, robot)
        Jd_fd = (robot.hand_jacobian(q + h * v) - robot.hand_jacobian(q - h * v)) / (2 * h)
        np.testing.assert_allclose(robot.hand_jacobian_dot(q, v), Jd_fd, atol=1e-7)


def test_unreachable_pose_names_the_point(robot):
    with pytest.raises(UnreachablePoseError, match="far point"):
        robot.inverse_kinematics([3.0, 0.0, 1.0], [0.0, 135.0, 0.0], point_name="far point")


def test_pose_outside_joint_limits(robot):
    # reachable, but only with theta1 = 180 deg (outside [-170, 170])
    q = np.radians([0.0, 97.501, 234.749, 72.750, -90.0, 90.0])
    pos, rpy = robot.hand_position_rpy(q)
    pos_back, rpy_back = np.array([-pos[0], -pos[1], pos[2]]), rpy + np.array([0.0, 0.0, 180.0])
    with pytest.raises(JointLimitError, match=r"behind.*theta1="):
        robot.inverse_kinematics(pos_back, rpy_back, point_name="behind")


@pytest.mark.parametrize("bad", [[np.nan, 0, 1], [0.5, 0.5], [[0.5, 0, 1]]])
def test_bad_position_input(robot, bad):
    with pytest.raises(InvalidInputError, match="position_m"):
        robot.inverse_kinematics(bad, [0, 135, 0])


def test_bad_joint_vector(robot):
    with pytest.raises(InvalidInputError, match="shape"):
        robot.inverse_dynamics(np.zeros(5), np.zeros(6), np.zeros(6))
    with pytest.raises(TrajoptError, match="finite"):
        robot.forward_kinematics([0, 1, 4, 1, 0, np.inf])


def test_irb6_implements_the_robot_interface(robot):
    from trajopt.core.robots import SerialRobot

    assert isinstance(robot, SerialRobot)


NUMERICAL_IK_AGREEMENT_RAD = 1e-9  # [rad] numerical IK (LM) vs the closed form, same branch


def test_numerical_ik_agrees_with_the_closed_form(robot, rng):
    # The IRB-6 is one instance of the robot type: the generic numerical IK, run on its model and coupling,
    # finds the closed form's solution when seeded nearby (the specialised solver is a faster, exact shortcut).
    from trajopt.core.robots import NumericalIK

    numerical = NumericalIK()
    for _ in range(30):
        q, _, _ = random_state(rng, robot)
        pos, rpy = robot.hand_position_rpy(q)
        q_closed = robot.inverse_kinematics(pos, rpy, q_ref=q)
        q_num = numerical.solve(robot, pos, rpy, point_name="sample", q_ref=q_closed + rng.uniform(-0.05, 0.05, 6))
        np.testing.assert_allclose(q_num, q_closed, rtol=0, atol=NUMERICAL_IK_AGREEMENT_RAD)


def test_batched_hand_positions_match_forward_kinematics(robot, rng):
    Q = np.array([random_state(rng, robot)[0] for _ in range(20)])
    np.testing.assert_allclose(robot.hand_positions(Q), [robot.forward_kinematics(q)[:3, 3] for q in Q], rtol=0,
                               atol=1e-12)
