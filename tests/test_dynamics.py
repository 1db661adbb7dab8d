"""The Pinocchio IRB-6 against independent formulations: the thesis's Newton-Euler with Lagrange closure,
and the energy balance."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_state

from tests.reference.thesis_newton_euler import thesis_motor_torques
from trajopt.core.errors import InvalidInputError
from trajopt.core.robots import make_robot
from trajopt.core.robots.irb6 import GRAVITY_M_S2

TORQUE_AGREEMENT_NM = 1e-9  # [N m] Pinocchio tree + coupling vs NEWTON/CHAINE/INIT2 port (both float64)
ENERGY_BALANCE_REL = 1e-6  # d/dt(T + V) vs sum(tau_u * u_dot), relative to the peak power
FD_STEP_S = 1e-3  # [s] step of the 5-point derivative of the energy (error O(h^4))


def test_gravity_is_the_thesis_value(robot):
    assert robot.model.gravity.linear[2] == -GRAVITY_M_S2 == -9.80621


def test_motor_torques_match_thesis_newton_euler(robot, rng):
    for _ in range(50):
        q, v, a = random_state(rng, robot)
        tau_ref, tau_g_ref = thesis_motor_torques(q, v, a)
        tau = robot.inverse_dynamics(q, v, a)
        g, rest = robot.inverse_dynamics_split(q, v, a)
        np.testing.assert_allclose(tau, tau_ref, rtol=0, atol=TORQUE_AGREEMENT_NM)
        np.testing.assert_allclose(g, tau_g_ref, rtol=0, atol=TORQUE_AGREEMENT_NM)
        np.testing.assert_allclose(g + rest, tau, rtol=0, atol=TORQUE_AGREEMENT_NM)


def test_static_torques_at_first_task_point_match_oracle(robot):
    # Oracle (thesis-task/main/caseA/summary.txt, sample 1 at rest): -0.000 -26.167 37.933 10.184 -0.000 -0.000
    q = np.radians([0.0, 97.501, 234.749, 72.750, 270.0, 90.0])
    tau = robot.inverse_dynamics(q, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(tau, [0.0, -26.167, 37.933, 10.184, 0.0, 0.0], atol=2e-3)  # print precision + angles


def test_batch_dynamics_equals_single(robot, rng):
    Q, V, A = (np.array(x) for x in zip(*[random_state(rng, robot) for _ in range(7)], strict=True))
    batch = robot.inverse_dynamics_batch(Q, V, A)
    single = np.array([robot.inverse_dynamics(Q[k], V[k], A[k]) for k in range(7)])
    np.testing.assert_allclose(batch, single, rtol=0, atol=1e-12)
    np.testing.assert_allclose(robot.gravity_torque_batch(Q), [robot.gravity_torque(x) for x in Q], atol=1e-12)


@pytest.mark.parametrize("threads", [0, -2, 65, 100_000, 2.5, "2", True, None])
def test_batch_threads_outside_its_range_is_refused_before_pinocchio(threads):
    """100,000 threads crashed the process in pin.ModelPool (SIGSEGV); 0 and -2 ran on one thread."""
    robot = make_robot("ur5")
    with pytest.raises(InvalidInputError, match=r"ur5: batch_threads must be an integer in \[1, 64\]"):
        robot.batch_threads = threads
    assert robot.batch_threads == 1


def _random_batch(name, n, rng):
    """A robot and n random states inside its joint limits: (robot, Q, V, A), each (n, nq)."""
    robot = make_robot(name)
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    Q = lo + (hi - lo) * rng.uniform(0.05, 0.95, size=(n, robot.nq))
    return robot, Q, rng.uniform(-3.0, 3.0, (n, robot.nq)), rng.uniform(-10.0, 10.0, (n, robot.nq))


@pytest.mark.parametrize("name", ["irb6", "ur5", "panda"])
@pytest.mark.parametrize("n", [1, 7, 33])
def test_split_batch_is_the_two_batches_bit_for_bit(name, n, rng):
    # the planner's step 6 takes (G, M a + C v) from one call of 2N samples: the same numbers as the two calls,
    # so its plans (exact against the listing's oracle) do not move
    robot, Q, V, A = _random_batch(name, n, rng)
    g, rest = robot.inverse_dynamics_split_batch(Q, V, A)
    g_ref = robot.gravity_torque_batch(Q)
    assert np.array_equal(g, g_ref)
    assert np.array_equal(rest, robot.inverse_dynamics_batch(Q, V, A) - g_ref)


@pytest.mark.parametrize("name", ["irb6", "ur5", "panda"])
def test_split_blocks_are_each_block_alone_bit_for_bit(name, rng):
    # step 6 of several segments at once (the planner's second loop): one RNEA call, each block its own numbers
    robot, Q, V, A = _random_batch(name, 7 + 33 + 1 + 26, rng)
    sizes = [7, 33, 0, 1, 26]
    parts = robot.inverse_dynamics_split_blocks(Q, V, A, sizes)
    assert len(parts) == len(sizes)
    start = 0
    for size, (g, rest) in zip(sizes, parts, strict=True):
        block = slice(start, start + size)
        if size:
            g_ref, rest_ref = robot.inverse_dynamics_split_batch(Q[block], V[block], A[block])
            assert np.array_equal(g, g_ref) and np.array_equal(rest, rest_ref)
        else:
            assert g.shape == rest.shape == (0, robot.nq)
        start += size
    with pytest.raises(InvalidInputError, match="block sizes"):
        robot.inverse_dynamics_split_blocks(Q, V, A, [7, 33])


@pytest.mark.parametrize("name", ["irb6", "ur5", "panda"])
@pytest.mark.parametrize("n", [1, 7, 33])
def test_path_coefficients_are_the_three_batches_bit_for_bit(name, n, rng):
    # TOPP-RA's rows take (m, c, g) from one call of 3N samples: the same numbers as the three calls they replace
    robot, Q, dQ, ddQ = _random_batch(name, n, rng)
    m, c, g = robot.path_torque_coefficients_batch(Q, dQ, ddQ)
    zero = np.zeros_like(Q)
    g_ref = robot.inverse_dynamics_batch(Q, zero, zero)
    assert np.array_equal(g, g_ref)
    assert np.array_equal(m, robot.inverse_dynamics_batch(Q, zero, dQ) - g_ref)
    assert np.array_equal(c, robot.inverse_dynamics_batch(Q, dQ, ddQ) - g_ref)


def _smooth_trajectory(rng, robot):
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    mid, amp = (lo + hi) / 2, (hi - lo) / 6
    w = rng.uniform(1.0, 4.0, size=(3, 6))
    ph = rng.uniform(0, 2 * np.pi, size=(3, 6))

    def q(t):
        return mid + amp * np.sum(np.sin(w * t + ph), axis=0) / 3

    def qd(t):
        return amp * np.sum(w * np.cos(w * t + ph), axis=0) / 3

    def qdd(t):
        return -amp * np.sum(w ** 2 * np.sin(w * t + ph), axis=0) / 3

    return q, qd, qdd


def test_energy_balance_along_random_trajectory(robot, rng):
    q, qd, qdd = _smooth_trajectory(rng, robot)
    h = FD_STEP_S

    def energy(t):
        return robot.mechanical_energy(q(t), qd(t))

    ts = np.linspace(0.1, 2.0, 25)
    dE = np.array([(-energy(t + 2 * h) + 8 * energy(t + h) - 8 * energy(t - h) + energy(t - 2 * h)) / (12 * h)
                   for t in ts])
    power = np.array([robot.inverse_dynamics(q(t), qd(t), qdd(t)) @ (robot.motor_from_q @ qd(t)) for t in ts])
    assert np.max(np.abs(power)) > 10.0  # the trajectory does work: the check is not vacuous
    np.testing.assert_allclose(dE, power, rtol=0, atol=ENERGY_BALANCE_REL * np.max(np.abs(power)))


def test_potential_energy_uses_explicit_gravity(robot):
    q = np.radians([0.0, 90.0, 270.0, 90.0, 0.0, 90.0])
    qt = robot.tree_from_q @ q + robot.tree_offset
    total_mass = sum(inertia.mass for inertia in robot.model.inertias)
    com_z = pin.centerOfMass(robot.model, robot.data, qt)[2]
    np.testing.assert_allclose(pin.computePotentialEnergy(robot.model, robot.data, qt),
                               total_mass * GRAVITY_M_S2 * com_z, rtol=1e-12)


def test_parallelogram_is_a_motor_coupling(robot):
    from trajopt.core.errors import InvalidInputError
    from trajopt.core.robots import MotorCoupling

    c = robot.coupling
    assert isinstance(c, MotorCoupling) and (c.n, c.n_tree) == (6, 8) and not c.is_identity
    assert robot.motor_names == ("theta1", "theta2", "theta1'", "theta4", "theta5", "theta6")
    # tau_u = (d q_tree / d u)^T tau_tree with d q_tree / d u = C M^-1 (virtual work)
    np.testing.assert_allclose(c.motor_torque_from_tree, (c.tree_from_q @ np.linalg.inv(c.motor_from_q)).T,
                               rtol=0, atol=1e-15)
    q = np.radians([10.0, 90.0, 260.0, 60.0, -90.0, 90.0])
    theta1p, theta2p = (c.tree_from_q @ q + c.tree_offset)[6:]
    np.testing.assert_allclose([theta1p, theta2p], [q[1] + q[2] - np.pi, 3 * np.pi - q[2]], rtol=0, atol=1e-15)
    assert MotorCoupling.identity(3).is_identity
    with pytest.raises(InvalidInputError, match="invertible"):
        MotorCoupling(np.eye(2), np.zeros(2), np.zeros((2, 2)), np.zeros(2))
    with pytest.raises(InvalidInputError, match="shapes"):
        MotorCoupling(np.eye(2), np.zeros(3), np.eye(2), np.zeros(2))


def test_batch_of_one_sample_keeps_its_shape(robot, rng):
    q, v, a = random_state(rng, robot)
    assert robot.inverse_dynamics_batch(q[None], v[None], a[None]).shape == (1, 6)
    np.testing.assert_allclose(robot.inverse_dynamics_batch(q[None], v[None], a[None])[0],
                               robot.inverse_dynamics(q, v, a), rtol=0, atol=1e-12)
    assert robot.gravity_torque_batch(q).shape == (1, 6) and robot.hand_positions(q).shape == (1, 3)
