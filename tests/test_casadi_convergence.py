"""Convergence control of the CasADi transcription: exact mesh refinement, the N-to-2N gap, the diagnostics."""

import numpy as np
import pytest

from baselines.casadi_optimal import CasadiDiagnostics, TimeOptimalProblem, plan_casadi
from baselines.methods import CasadiOptions
from trajopt.core.errors import InvalidInputError
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task

SPLIT_TOLERANCE = 1e-12  # [rad, rad/s, rad/s^2] a coarse cubic split in two vs the original (round-off)
N0 = 4  # first N in these tests (the benchmark starts at 10 and goes to 80)


@pytest.fixture(scope="module")
def robot():
    return irb6()


@pytest.fixture(scope="module")
def points(robot):
    return thesis_task().joint_points(robot)[:3]  # two segments keep the tests fast


@pytest.fixture(scope="module")
def refined(robot, points):
    return plan_casadi(robot, points, n_nodes_per_phase=N0, refine=True, gap_target=1e-9, max_nodes_per_phase=4 * N0)


def test_refinement_split_is_exact_and_feasible_for_the_fine_dynamics(robot, points):
    coarse = TimeOptimalProblem(robot, points, n_nodes_per_phase=N0)
    res = coarse.solve()
    fine = TimeOptimalProblem(robot, points, n_nodes_per_phase=2 * N0, symbolic=coarse._sym)
    X, U = fine.refine_from(coarse, *res.diagnostics.node_states)
    traj, jump = fine.trajectory_of(X, U)
    assert jump < SPLIT_TOLERANCE * 1e3  # the coarse solution's own gaps (IPOPT tolerance) carry over
    t = np.linspace(0.0, res.duration_s, 501)
    for d in range(3):
        np.testing.assert_allclose(traj.evaluate(t, d), res.trajectory.evaluate(t, d), rtol=0,
                                   atol=SPLIT_TOLERANCE * 10 ** (2 * d))
    np.testing.assert_allclose(traj.via_times_s, res.trajectory.via_times_s, rtol=0, atol=SPLIT_TOLERANCE)
    with pytest.raises(InvalidInputError, match="coarse problem"):
        coarse.refine_from(fine, X, U)


def test_refinement_reports_both_optima_and_their_gap(refined):
    d = refined.diagnostics
    assert isinstance(d, CasadiDiagnostics)
    assert [r[0] for r in d.refinement] == [N0, 2 * N0, 4 * N0]
    assert d.n_nodes_per_phase == 4 * N0
    assert d.t_star_n_s == d.refinement[-2][1] and d.t_star_2n_s == d.refinement[-1][1] == refined.duration_s
    assert d.gap == pytest.approx((d.t_star_n_s - d.t_star_2n_s) / d.t_star_2n_s, rel=1e-12)
    assert d.converged is False  # a gap target of 1e-9 is not met at 16 nodes per phase
    assert refined.solve_time_s == pytest.approx(sum(r[3] for r in d.refinement), rel=1e-9)


def test_refinement_stops_at_the_gap_target(robot, points, refined):
    first_gap = (refined.diagnostics.refinement[0][1] - refined.diagnostics.refinement[1][1]) \
        / refined.diagnostics.refinement[1][1]
    loose = plan_casadi(robot, points, n_nodes_per_phase=N0, refine=True, gap_target=abs(first_gap) * 1.01 + 1e-12,
                        max_nodes_per_phase=4 * N0)
    assert loose.diagnostics.converged and loose.diagnostics.n_nodes_per_phase == 2 * N0
    np.testing.assert_allclose(loose.diagnostics.gap, first_gap, rtol=1e-6)


def test_bad_convergence_options_raise(robot, points):
    with pytest.raises(InvalidInputError, match="gap_target"):
        plan_casadi(robot, points, refine=True, gap_target=0.0)
    with pytest.raises(InvalidInputError, match="max_nodes_per_phase"):
        plan_casadi(robot, points, n_nodes_per_phase=20, refine=True, max_nodes_per_phase=30)
    with pytest.raises(InvalidInputError, match="solver"):
        TimeOptimalProblem(robot, points, solver="snopt")
    with pytest.raises(InvalidInputError, match="hessian"):
        TimeOptimalProblem(robot, points, hessian="bfgs")
    with pytest.raises(InvalidInputError, match="initial_guess"):
        CasadiOptions(initial_guess="ap")


def test_the_consistency_check_measures_each_defect_on_its_state_scale(robot, points):
    """The dynamics' defect of a node is the jerk cubic's end minus the next node; a jerk changed by delta on
    interval k moves it by (h^3 / 6, h^2 / 2, h) delta in (q, q_dot, q_ddot) of that interval only, and the solve's
    consistency measure is the largest defect over its row's scale (at least 1)."""
    problem = TimeOptimalProblem(robot, points, n_nodes_per_phase=N0)
    res = problem.solve()
    X, U = res.diagnostics.node_states
    n, k, j, delta = problem.n, 3, 1, 0.5
    U2 = U.copy()
    U2[j, k] += delta
    D = problem._defects(X, U2) - problem._defects(X, U)
    h = X[3 * n, k]
    expected = np.zeros_like(D)
    expected[[j, n + j, 2 * n + j], k] = [h ** 3 / 6 * delta, h ** 2 / 2 * delta, h * delta]
    np.testing.assert_allclose(D, expected, rtol=0, atol=SPLIT_TOLERANCE)
    d = res.diagnostics
    assert 0.0 <= d.knot_jump_relative <= d.knot_jump  # scales of at least 1: never above the physical defect
    assert d.knot_jump_relative < 1e-9  # IPOPT's constr_viol_tol on the scaled rows
