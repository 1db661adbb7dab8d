"""Step 6 of ap_plus, the knot-state programme: its Hermite basis, its symbolic dynamics against Pinocchio, its
constraints at a solution, and which knots it may move."""

import numpy as np
import pytest

from trajopt.core.result import ConstraintSet
from trajopt.core.robots import irb6
from trajopt.core.tasks import Obstacle, thesis_task
from trajopt.core.trajectory import quintic_hermite_piece
from trajopt.planner.plus import ApPlusOptions, plan_ap_plus
from trajopt.planner.plus.deviation import knot_times_s
from trajopt.planner.plus.knot_states import (
    KnotStateProgramme,
    KnotStates,
    displacement_basis,
    hermite_basis,
    path_states,
    sample_function,
    states_on,
)
from trajopt.planner.plus.path import Knots
from trajopt.planner.plus.timing import time_grid

BASIS_TOL = 1e-12  # the basis against the piece's monomial coefficients (round-off)
DYNAMICS_TOL_NM = 1e-9  # [N m] symbolic RNEA against pinocchio.rnea (round-off)
SOLUTION_TOL = 1e-6  # IPOPT's constraint violation at a converged solution (its tol is 1e-6)
BOUND_M = 0.03
ORTHOGONAL_TOL = 1e-12  # a free point's move along its direction, relative to its largest move (round-off)
PATH_TOL = 1e-12  # [rad, rad/s] the quintics through path_states against the path's own pieces (round-off)
HESSIAN_TOL = 1e-13  # the structured Hessian against CasADi's own, relative to its largest entry (round-off)


@pytest.fixture(scope="module")
def robot():
    return irb6()


@pytest.fixture(scope="module")
def searched(robot):
    """The thesis task, case B, 3 cm: step 5's result and its knots (step 6 off), the start of the programme."""
    task = thesis_task()
    res = plan_ap_plus(robot, task, ApPlusOptions(max_deviation_m=BOUND_M, knot_programme=False))
    d = res.diagnostics
    path = d.path
    q = path.q(path.breakpoints_s)
    n = len(q)
    kinds = d.knot_kinds
    is_via = np.array([k == "via" for k in kinds])
    segment = np.cumsum(is_via)[:-1] - 1
    direction = path.qd(path.breakpoints_s)
    norms = np.linalg.norm(direction, axis=1)
    direction = np.where(norms[:, None] > 0, direction / np.where(norms > 0, norms, 1.0)[:, None], 0.0)
    knots = Knots(q, direction, segment, is_via, np.zeros((n, 6)), kinds)
    return res, knots, d


def test_hermite_basis_is_the_quintic_piece():
    rng = np.random.default_rng(3)
    theta = np.linspace(0.0, 1.0, 9)
    H, dH, ddH = hermite_basis(theta)
    for _ in range(5):
        q0, v0, a0, q1, v1, a1 = rng.normal(size=(6, 3))
        T = float(rng.uniform(0.1, 2.0))
        c = quintic_hermite_piece(q0, v0, a0, q1, v1, a1, T)  # (3, 6) monomials in t
        t = theta * T
        pw = np.stack([t ** k for k in range(6)])
        q = c @ pw
        qd = (c[:, 1:] * np.arange(1, 6)) @ pw[:5]
        qdd = (c[:, 2:] * (np.arange(2, 6) * np.arange(1, 5))) @ pw[:4]
        for B, ref, f in ((H, q, (1, T, T * T)), (dH, qd * T, (1, T, T * T)), (ddH, qdd * T * T, (1, T, T * T))):
            mine = (np.outer(q0, B[0]) + np.outer(v0, B[1]) * f[1] + np.outer(a0, B[2]) * f[2]
                    + np.outer(q1, B[3]) + np.outer(v1, B[4]) * f[1] + np.outer(a1, B[5]) * f[2])
            np.testing.assert_allclose(mine, ref, rtol=0, atol=BASIS_TOL * (1 + np.abs(ref).max()))


def test_sample_function_is_the_robots_dynamics_and_hand(robot):
    rng = np.random.default_rng(4)
    f = sample_function(robot, "vm")
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    Q = lo + (hi - lo) * rng.uniform(0.1, 0.9, (6, robot.nq))
    V, A = rng.normal(size=Q.shape), 5.0 * rng.normal(size=Q.shape)
    out = np.asarray(f.map(len(Q))(Q.T, V.T, A.T)).T
    np.testing.assert_allclose(out[:, :robot.nq], robot.inverse_dynamics_batch(Q, V, A), rtol=0,
                               atol=DYNAMICS_TOL_NM)
    np.testing.assert_allclose(out[:, robot.nq:], robot.hand_positions(Q), rtol=0, atol=1e-12)


def test_a_converged_programme_keeps_its_rows_at_its_samples(robot, searched):
    res, knots, d = searched
    shape = d.shape
    movel = np.ones(len(shape.poses) - 1, dtype=bool)
    prog = KnotStateProgramme(robot, knots, ConstraintSet.TORQUE, torque_margin=0.005, free_directions=True,
                              accelerations=True, bound_m=0.95 * BOUND_M, via_xyz=shape.poses[:, :3], movel=movel,
                              code="vm")
    start = states_on(knots, res.trajectory, knot_times_s(knots, res.trajectory))
    sol = prog.solve(start)
    assert sol.solved, sol.status
    assert sol.duration_s < res.trajectory.duration_s  # the sampled time, below step 5's
    assert prog.violation(sol.states) <= SOLUTION_TOL
    # its samples, evaluated numerically (Pinocchio), keep the tightened torque limits and the bound
    pos, vel, acc = prog.sample_states(sol.states)
    tau = robot.inverse_dynamics_batch(pos, vel, acc)
    assert np.max(np.abs(tau) / prog.tau_bound) <= 1.0 + SOLUTION_TOL
    # rest at both ends, the knots where they were (positions are not variables here)
    assert np.all(sol.states.v[[0, -1]] == 0.0) and np.all(sol.states.a[[0, -1]] == 0.0)
    np.testing.assert_array_equal(sol.states.q, knots.q)


@pytest.mark.parametrize("constraint_set", [ConstraintSet.TORQUE, ConstraintSet.TORQUE_SPEED])
def test_the_structured_hessian_is_casadis_own(robot, searched, constraint_set):
    """J' H_w J + mu . Hess P (KnotStateProgramme._hessian) against CasADi's Hessian of lam' g, on every kind of row
    (torque, position, speed, deviation, obstacle) with moving knots, at a random point with random multipliers."""
    import casadi as ca

    res, knots, d = searched
    shape = d.shape
    prog = KnotStateProgramme(robot, knots, constraint_set, torque_margin=0.005, free_directions=True,
                              accelerations=True, free_positions=True, bound_m=BOUND_M, via_xyz=shape.poses[:, :3],
                              movel=np.ones(len(shape.poses) - 1, dtype=bool), code="vm",
                              obstacles=(Obstacle((0.9, 0.1, 0.8), 0.1),))
    rng = np.random.default_rng(5)
    scale = rng.uniform(0.5, 2.0, prog.nz)
    y = ca.MX.sym("y", prog.nz)
    g = ca.substitute([prog._g], [prog._z], [y * ca.DM(scale)])[0]
    lam = ca.MX.sym("lam", g.numel())
    own = ca.Function("own", [y, lam], [ca.triu(ca.hessian(ca.dot(lam, g), y)[0])])
    mine = prog._hessian(y, scale)
    yv, lv = rng.uniform(0.5, 1.5, prog.nz), rng.normal(size=g.numel())
    a = np.asarray(ca.densify(own(yv, lv)))
    b = np.asarray(ca.densify(mine(yv, [], 1.0, lv)))
    assert np.abs(a).max() > 0.0
    assert np.abs(a - b).max() <= HESSIAN_TOL * np.abs(a).max()
    assert mine.sparsity_out(0) == own.sparsity_out(0)


def test_free_positions_move_the_rectification_points_only(robot, searched):
    res, knots, d = searched
    shape = d.shape
    prog = KnotStateProgramme(robot, knots, ConstraintSet.TORQUE, torque_margin=0.005, free_directions=True,
                              accelerations=True, free_positions=True, bound_m=0.95 * BOUND_M,
                              via_xyz=shape.poses[:, :3], movel=np.ones(len(shape.poses) - 1, dtype=bool),
                              code="vm")
    start = states_on(knots, res.trajectory, knot_times_s(knots, res.trajectory))
    sol = prog.solve(start, {"max_iter": 15})
    step = sol.states.q - knots.q
    moved = np.abs(step).max(axis=1)
    assert np.all(moved[knots.is_via] == 0.0)
    assert np.all(moved[~knots.is_via] > 0.0)
    # a point moves orthogonally to its direction (displacement_basis): it cannot slide along the path
    along = np.einsum("kj,kj->k", step, knots.direction)[~knots.is_via]
    assert np.abs(along).max() <= ORTHOGONAL_TOL * moved[~knots.is_via].max()


@pytest.mark.parametrize("n", [2, 6, 7])
def test_displacement_basis_is_the_orthonormal_complement(n):
    rng = np.random.default_rng(n)
    e = rng.normal(size=n)
    B = displacement_basis(e)
    assert B.shape == (n, n - 1)
    np.testing.assert_allclose(B.T @ B, np.eye(n - 1), rtol=0, atol=BASIS_TOL)
    np.testing.assert_allclose(e @ B, 0.0, rtol=0, atol=BASIS_TOL * np.linalg.norm(e))
    np.testing.assert_array_equal(displacement_basis(np.zeros(n)), np.eye(n))  # no direction: every move


def test_feasible_scaling_meets_the_torque_rows(robot, searched):
    res, knots, d = searched
    prog = KnotStateProgramme(robot, knots, ConstraintSet.TORQUE, torque_margin=0.005, free_directions=False,
                              accelerations=True, code="vm")
    start = states_on(knots, res.trajectory, knot_times_s(knots, res.trajectory))
    assert prog.violation(start) > 0.01  # the timed path's knot states, as quintics, are over the limits
    slow = prog.feasible_scaling(start)
    assert prog.violation(slow) <= 1e-12
    c = start.T.sum() / slow.T.sum()
    np.testing.assert_allclose(slow.v, start.v * c, rtol=1e-12)
    np.testing.assert_allclose(slow.a, start.a * c * c, rtol=1e-12)
    assert isinstance(slow, KnotStates)


def test_a_recorded_signal_stops_the_programme_before_its_first_iteration(robot, searched):
    """SIGINT / SIGTERM already received (trajopt.core.interrupts): step 6's IPOPT stops at once (its iteration
    callback, trajopt.core.solver_stop) and the solve raises KeyboardInterrupt instead of returning a path."""
    import signal

    from trajopt.core import interrupts

    res, knots, d = searched
    prog = KnotStateProgramme(robot, knots, ConstraintSet.TORQUE, torque_margin=0.005, free_directions=False,
                              accelerations=True, code="vm")
    start = states_on(knots, res.trajectory, knot_times_s(knots, res.trajectory))
    interrupts.STATE.signal_number = signal.SIGTERM
    try:
        with pytest.raises(KeyboardInterrupt, match="ap_plus step 6 .*: interrupted"):
            prog.solve(start)
    finally:
        interrupts.STATE.signal_number = None
    sol = prog.solve(start)  # the flag cleared: the same programme converges
    assert sol.solved and sol.iterations > 1, sol.status


def test_path_states_are_the_paths_own_pieces(robot, searched):
    """The path start: the quintics through the path's nominal states at its knots are its pieces, and with a knot
    added inside a transition (at a breakpoint of the timed trajectory, as the moving stage adds one) the two
    quintics either side are that piece split, so the start keeps the path's geometry; but for the first and last
    transitions, since the programme's ends are at rest with zero acceleration (the path's are not: 23 and 29
    rad/s^2 here)."""
    res, knots, d = searched
    timed = res.trajectory
    grid = time_grid(d.path, ApPlusOptions().n_grid * 2 ** d.timing.refinements)
    times = knot_times_s(knots, timed)
    b = timed.breakpoints_s
    t_mid = b[(b > times[1]) & (b < times[2])][3]
    q_mid = timed.q(np.array([t_mid]))[0]
    split = knots.insert(1, q_mid, knots.direction[1], np.zeros(6), "free")
    for kn, ts in ((knots, times), (split, np.insert(times, 2, t_mid))):
        st = path_states(kn, d.path, timed, ts, grid)
        own = st.path(kn)
        np.testing.assert_allclose(own.breakpoints_s[[0, -1]], d.path.breakpoints_s[[0, -1]], rtol=0, atol=1e-12)
        inner = d.path.breakpoints_s[[1, -2]]  # the interior transitions
        tau = np.linspace(inner[0], inner[1], 2001)
        np.testing.assert_allclose(own.q(tau), d.path.q(tau), rtol=0, atol=PATH_TOL)
        np.testing.assert_allclose(own.qd(tau), d.path.qd(tau), rtol=0, atol=PATH_TOL)
    # the other start, the timed trajectory's states at the knots, is not the path: its quintics leave it
    timed_start = states_on(knots, timed, times).path(knots)
    u = np.linspace(0.0, 1.0, 201)[1:-1]
    k = 1  # the second transition, compared at the same fraction of each one's duration
    on_timed = timed_start.q(timed_start.breakpoints_s[k] + u * np.diff(timed_start.breakpoints_s)[k])
    on_path = d.path.q(d.path.breakpoints_s[k] + u * np.diff(d.path.breakpoints_s)[k])
    assert np.abs(on_timed - on_path).max() > 1e3 * PATH_TOL
    with pytest.raises(ValueError, match="not breakpoints"):
        path_states(knots, d.path, timed, times + 1e-6, grid)


def test_position_rows_keep_the_band_but_where_the_start_is_in_it_within_the_limits(robot, searched):
    """The joint position rows keep the margin band, except at a sample where the start lies inside the band and
    within the limits (there the row reaches the start's own position); at a sample where the start is past a limit
    the row keeps the band (it used to reach the limit itself)."""
    res, knots, d = searched
    prog = KnotStateProgramme(robot, knots, ConstraintSet.TORQUE, torque_margin=0.005, free_directions=True,
                              accelerations=True, code="vm")
    start = states_on(knots, res.trajectory, knot_times_s(knots, res.trajectory))
    lo, hi = prog.position_row_bounds(start)
    assert lo.shape == hi.shape == (len(prog.sample_tr), robot.nq)
    assert np.all(lo == prog.q_lo) and np.all(hi == prog.q_hi)  # the thesis task's start keeps out of the band
    # the same knots' states with the accelerations 30 times larger: the quintics swing into the band and past it
    swing = KnotStates(start.v, 30.0 * start.a, start.T, start.q)
    pos = prog.sample_states(swing)[0]
    past_hi, past_lo = pos > prog.q_max, pos < prog.q_min
    in_hi, in_lo = (pos > prog.q_hi) & ~past_hi, (pos < prog.q_lo) & ~past_lo
    assert past_hi.any() and past_lo.any() and (in_hi | in_lo).any()
    lo, hi = prog.position_row_bounds(swing)
    np.testing.assert_array_equal(hi[in_hi], pos[in_hi])
    np.testing.assert_array_equal(lo[in_lo], pos[in_lo])
    assert np.all(hi[~in_hi] == np.broadcast_to(prog.q_hi, hi.shape)[~in_hi])
    assert np.all(lo[~in_lo] == np.broadcast_to(prog.q_lo, lo.shape)[~in_lo])
