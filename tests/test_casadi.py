import numpy as np
import pinocchio as pin
import pytest

from baselines.casadi_optimal import (
    LOCAL_ACCEPT_RATIO,
    MAX_LOCAL_MARGIN_ROUNDS,
    RETIME_N_GRID,
    TimeOptimalProblem,
    interval_peak_ratios,
    plan_casadi,
)
from baselines.topp import retime_trajectory
from trajopt.core.errors import ConvergenceError, InfeasibleError, InvalidInputError, SolverError
from trajopt.core.robots import irb6
from trajopt.core.robots.symbolic import SymbolicRobot, rnea_tree_expr
from trajopt.core.tasks import thesis_task
from trajopt.core.validation import Tolerances, segment_deviation_m, validate

RNEA_TOLERANCE_NM = 1e-9  # [N m] symbolic vs Pinocchio motor torques
FK_TOLERANCE_M = 1e-12  # [m] symbolic vs Pinocchio hand position
DENSE_TORQUE_RATIO = 1.01  # peak |tau| / tau_max allowed on 1 ms sampling (torque imposed at check points)
DEVIATION_SLACK_CM = 0.05  # [cm] hand deviation allowed above delta between check points
SAME_OPTIMUM_S = 1e-5  # [s] two solves of one NLP from different guesses
N_TEST = 10  # nodes per phase in the tests (the tables use more; see benchmarks/bench_casadi.py)
ROUND_OFF = 1e-12  # [rad, rad/s] q and q_dot of consecutive Hermite pieces at a node
KNOT_JUMP_RAD = 1e-7  # gap of (q, q_dot, q_ddot) between consecutive cubic pieces (IPOPT constraint tolerance)
RETIMED_PEAK_RATIO = 1.0002  # peak |tau| / tau_max and |q_dot| / q_dot_max of a re-timed T* at 0.2 ms (measured
# 1.0000041 and 1.00012 on the thesis task at N = 10: the exact timing holds its rows at the grid's ends and midpoints)
ROW_ROUND_OFF = 1e-12  # a torque row of the NLP against Pinocchio's torque / limit at the same state


@pytest.fixture(scope="module")
def robot():
    return irb6()


@pytest.fixture(scope="module")
def points(robot):
    return thesis_task().joint_points(robot)


@pytest.fixture(scope="module")
def free_speed(robot, points):
    return plan_casadi(robot, points, constraint_set="torque+speed", n_nodes_per_phase=N_TEST)


def test_symbolic_rnea_matches_pinocchio(robot):
    sym = SymbolicRobot(robot)
    rng = np.random.default_rng(6)
    lim = robot.limits
    for _ in range(20):
        q = rng.uniform(lim.q_lower_rad, lim.q_upper_rad)
        v, a = rng.uniform(-5, 5, 6), rng.uniform(-50, 50, 6)
        tau = np.array(sym.inverse_dynamics(q, v, a)).ravel()
        np.testing.assert_allclose(tau, robot.inverse_dynamics(q, v, a), rtol=0, atol=RNEA_TOLERANCE_NM)
        pos = np.array(sym.hand_position(q)).ravel()
        np.testing.assert_allclose(pos, robot.forward_kinematics(q)[:3, 3], rtol=0, atol=FK_TOLERANCE_M)


def test_symbolic_rnea_generic_axes_and_unsupported_joint():
    # a small tree with RX, RY, RZ joints and off-axis inertias, against pin.rnea
    model = pin.Model()
    rng = np.random.default_rng(1)
    parent = 0
    for k, joint in enumerate((pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ())):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        parent = model.addJoint(parent, joint, placement, f"j{k}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    data = model.createData()
    import casadi as ca

    q, v, a = ca.SX.sym("q", 3), ca.SX.sym("v", 3), ca.SX.sym("a", 3)
    f = ca.Function("f", [q, v, a], [rnea_tree_expr(model, q, v, a)])
    for _ in range(5):
        x = [rng.normal(size=3) for _ in range(3)]
        np.testing.assert_allclose(np.array(f(*x)).ravel(), pin.rnea(model, data, *x), atol=RNEA_TOLERANCE_NM)
    model.addJoint(parent, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")  # prismatic is supported now
    with pytest.raises(InvalidInputError, match="JointModelSpherical"):
        rnea_tree_expr(model, ca.SX.sym("q", 6), ca.SX.sym("v", 6), ca.SX.sym("a", 6))


def test_free_path_passes_dense_validation(robot, points, free_speed):
    rep = validate(free_speed.trajectory, robot, points, constraint_set="torque+speed")
    assert rep.passed, rep.failures
    assert np.max(rep.peak_torque_ratio) <= DENSE_TORQUE_RATIO
    assert free_speed.method == "casadi" and free_speed.status == "ok"
    d = free_speed.diagnostics
    assert d.solver_status == "Solve_Succeeded" and d.iterations > 0 and d.n_nodes_per_phase == N_TEST
    np.testing.assert_allclose(np.sum(d.phase_durations_s), free_speed.duration_s, rtol=1e-12)
    np.testing.assert_allclose(free_speed.trajectory.via_times_s, np.concatenate(
        [[0.0], np.cumsum(d.phase_durations_s)]), atol=1e-12)
    # the reported cubic is what was constrained: pieces meet to the solver's tolerance; q and q_dot exactly (the
    # Hermite cubics of the node states), so the trajectory claims C1 and its acceleration jumps are that tolerance
    assert d.knot_jump < KNOT_JUMP_RAD
    jumps = free_speed.trajectory.knot_jumps()
    assert np.max(jumps) < KNOT_JUMP_RAD and np.max(jumps[:, :2]) < ROUND_OFF
    assert free_speed.trajectory.continuity_order == 1


def test_restrictions_never_beat_the_free_path(robot, points, free_speed):
    # torque-only relaxes torque+speed; stopping and bounded deviation restrict it
    relaxed = plan_casadi(robot, points, constraint_set="torque", n_nodes_per_phase=N_TEST,
                          warm_start=free_speed.trajectory)
    stop = plan_casadi(robot, points, constraint_set="torque+speed", n_nodes_per_phase=N_TEST, stop_at_via=True)
    delta_m = 0.03
    line = plan_casadi(robot, points, constraint_set="torque+speed", n_nodes_per_phase=N_TEST,
                       max_deviation_m=delta_m, warm_start=stop.trajectory)
    assert relaxed.duration_s <= free_speed.duration_s + SAME_OPTIMUM_S
    assert stop.duration_s >= free_speed.duration_s - SAME_OPTIMUM_S
    assert line.duration_s >= free_speed.duration_s - SAME_OPTIMUM_S
    for res, cs in ((relaxed, "torque"), (stop, "torque+speed"), (line, "torque+speed")):
        rep = validate(res.trajectory, robot, points, constraint_set=cs)
        assert rep.passed, rep.failures
        assert np.max(rep.peak_torque_ratio) <= DENSE_TORQUE_RATIO
    v_via = stop.trajectory.qd(stop.trajectory.via_times_s)
    assert np.max(np.abs(v_via)) < 1e-9
    assert validate(stop.trajectory, robot, points, constraint_set="torque+speed").stops_at_via_points
    # the hand bulges between check points by 1.3 mm at N = 10 (measured): the bound is checked at 2 N_TEST
    fine = plan_casadi(robot, points, constraint_set="torque+speed", n_nodes_per_phase=2 * N_TEST,
                       max_deviation_m=delta_m, warm_start=line.trajectory)
    rep = validate(fine.trajectory, robot, points, constraint_set="torque+speed")
    assert rep.passed, rep.failures
    assert rep.max_deviation_cm <= 100 * delta_m + DEVIATION_SLACK_CM


def test_warm_start_reaches_the_same_optimum(robot, points, free_speed):
    problem = TimeOptimalProblem(robot, points, constraint_set="torque+speed", n_nodes_per_phase=N_TEST)
    warm = problem.solve(free_speed.trajectory)
    assert warm.diagnostics.warm_start == "trajectory"
    # a local method: restarted from its own solution it may move to a better local optimum, never a worse one
    assert warm.duration_s <= free_speed.duration_s + SAME_OPTIMUM_S
    again = problem.solve(warm.diagnostics.node_states)
    assert again.diagnostics.warm_start == "states" and again.duration_s <= warm.duration_s + SAME_OPTIMUM_S
    with pytest.raises(InvalidInputError, match="via times"):
        problem.guess_from(type(free_speed.trajectory)(np.array([0.0, 1.0]), np.zeros((1, 6, 1)),
                                                      np.array([0.0, 1.0])))


def test_warm_first_solve_stays_at_its_start(robot, points, free_speed):
    """Started at an optimum of the same transcription, the first solve with IPOPT's warm-start settings ends
    there (never worse) and passes the validator; without a start the option changes nothing."""
    common = dict(constraint_set="torque+speed", n_nodes_per_phase=N_TEST, warm_start=free_speed.trajectory)
    plain = plan_casadi(robot, points, **common)
    near = plan_casadi(robot, points, warm_first_solve=True, **common)
    assert near.diagnostics.warm_first_solve and not plain.diagnostics.warm_first_solve
    assert near.duration_s <= free_speed.duration_s + SAME_OPTIMUM_S
    assert validate(near.trajectory, robot, points, constraint_set="torque+speed").passed
    cold = plan_casadi(robot, points, constraint_set="torque+speed", n_nodes_per_phase=N_TEST, warm_first_solve=True)
    assert not cold.diagnostics.warm_first_solve  # nothing to stay near: IPOPT's defaults


def test_retime_keeps_the_solution_path_and_times_it_exactly(robot, points, free_speed):
    """``retime``: the reported trajectory is TOPP-RA's re-timing of the solution's own path, shorter, through the
    same configurations (at the grid's parameters s = t / T), within the torque and speed limits at 0.2 ms."""
    res = plan_casadi(robot, points, constraint_set="torque+speed", n_nodes_per_phase=N_TEST, retime=True)
    d = res.diagnostics
    assert d.retime == "kept" and d.transcription_duration_s == free_speed.duration_s  # the same solve, then the timing
    assert res.duration_s < free_speed.duration_s and d.retime_time_s > 0.0
    direct = retime_trajectory(robot, free_speed.trajectory, constraint_set="torque+speed", n_grid=RETIME_N_GRID)
    t, s = res.trajectory.breakpoints_s, direct.diagnostics.grid
    assert direct.duration_s == res.duration_s and len(t) == len(s)
    np.testing.assert_allclose(res.trajectory.q(t), free_speed.trajectory.q(s * free_speed.duration_s), rtol=0,
                               atol=ROUND_OFF)
    np.testing.assert_allclose(np.diff(res.trajectory.via_times_s), d.phase_durations_s, rtol=0, atol=ROUND_OFF)
    rep = validate(res.trajectory, robot, points, constraint_set="torque+speed", step_s=2e-4)
    assert rep.passed, rep.failures
    assert np.max(rep.peak_torque_ratio) <= RETIMED_PEAK_RATIO and np.max(rep.peak_speed_ratio) <= RETIMED_PEAK_RATIO
    assert not free_speed.diagnostics.retime and np.isnan(free_speed.diagnostics.transcription_duration_s)
    with pytest.raises(InvalidInputError, match="retime must be true or false, got 'yes'"):
        plan_casadi(robot, points, retime="yes")
    with pytest.raises(InvalidInputError, match="would change the speeds imposed at the via points"):
        plan_casadi(robot, points, retime=True, via_velocities_rad_s=np.zeros_like(points))


def test_bad_input_raises(robot, points):
    with pytest.raises(InvalidInputError, match="shape"):
        plan_casadi(robot, points[:, :5])
    with pytest.raises(InvalidInputError, match="constraint_set"):
        plan_casadi(robot, points, constraint_set="speed")
    with pytest.raises(InvalidInputError, match="n_nodes_per_phase"):
        plan_casadi(robot, points, n_nodes_per_phase=1)
    with pytest.raises(InvalidInputError, match="max_deviation_m"):
        plan_casadi(robot, points, max_deviation_m=-0.01)
    with pytest.raises(InvalidInputError, match="identical"):
        plan_casadi(robot, np.vstack([points[:2], points[1:2]]))
    outside = points.copy()
    outside[1, 2] = robot.limits.q_upper_rad[2] + 0.1
    with pytest.raises(InvalidInputError, match="via point 2: joint 3"):
        plan_casadi(robot, outside)


def test_gravity_above_a_limit_at_a_rest_point_is_infeasible_before_ipopt(points):
    weak = irb6()
    weak.limits = weak.limits.with_torque(5.0)  # below the gravity torque of motors 2 and 3 at every point
    with pytest.raises(InfeasibleError, match=r"casadi: via point 1 \(at rest\): motor 2 gravity torque -26.\d\d N m "
                                              r"exceeds its limit 5 N m"):
        plan_casadi(weak, points[:2], n_nodes_per_phase=3)
    # the method's own margin can do the same: it is named
    with pytest.raises(InfeasibleError, match=r"limit 300 N m tightened by torque_margin 0.99 to 3.00 N m; lower"):
        plan_casadi(irb6(), points[:2], n_nodes_per_phase=3, torque_margin=0.99)
    # at the method boundary: a status, not an exception
    from trajopt.bench.registry import get_method
    method = get_method("casadi")
    res = method.run(weak, thesis_task(), method.make_options({"n_nodes_per_phase": 3, "refine": False}))
    assert res.status == "infeasible" and "motor 2 gravity torque" in res.message


def test_solver_failure_raises_with_status(robot, points):
    # per-solve margins (NLP parameters, not checked at the build) leaving every motor 0.1 % of its limit: no motion
    # joins the two points. Motor 2 alone at 5 % is not enough: the transcription lets the arm start by falling (an
    # acceleration at t = 0 that meets gravity), which the build's rest check refuses for a robot held there before
    problem = TimeOptimalProblem(robot, points[:2], n_nodes_per_phase=3)
    with pytest.raises(SolverError) as err:
        problem.solve(torque_margins=[0.999] * 6)
    assert err.value.status == "Infeasible_Problem_Detected"
    # an iteration cap is a non-convergence (status not_converged), with the cap and what to do
    with pytest.raises(ConvergenceError, match=r"IPOPT stopped at its iteration cap of 3 from the quintic guess "
                                               r"\[solver status: Maximum_Iterations_Exceeded\]; raise max_iter"):
        plan_casadi(irb6(), points, n_nodes_per_phase=4, ipopt_options={"max_iter": 3})


def test_a_spent_wall_time_budget_stops_ipopt_with_its_own_status(robot, points):
    # a suite job's budget (trajopt.core.budget) becomes IPOPT's max_wall_time: the solve ends as a status
    from trajopt.bench.registry import get_method
    from trajopt.core.budget import MIN_SOLVER_TIME_S, wall_time_budget

    with wall_time_budget(1e-6), pytest.raises(ConvergenceError, match="wall-time limit of 1 s"):
        plan_casadi(robot, points, n_nodes_per_phase=40)  # needs far more than MIN_SOLVER_TIME_S = 1 s
    assert MIN_SOLVER_TIME_S == 1.0
    method = get_method("casadi")
    with wall_time_budget(1e-6):
        res = method.run(robot, thesis_task(), method.make_options({"n_nodes_per_phase": 40}))
    assert res.status == "not_converged" and "budget" in res.message and res.trajectory is None
    assert TimeOptimalProblem(robot, points[:2], n_nodes_per_phase=2).wall_time_budget_s is None  # no budget


def test_a_budget_spent_at_a_finer_level_keeps_the_coarser_solution(robot, points, monkeypatch):
    """A refined solve whose budget runs out at N = 2 N_TEST returns the N_TEST solution, unconverged and saying why
    (before, the job lost the solution it had: three Panda suite rows were not_converged so)."""
    from trajopt.core import budget
    from trajopt.core.budget import MIN_SOLVER_TIME_S

    alone = plan_casadi(robot, points, n_nodes_per_phase=2 * N_TEST)
    builds: list[float | None] = []

    def remaining_s() -> float | None:
        """No budget when the first level is built, the least one (MIN_SOLVER_TIME_S) at the next: its
        N = 4 N_TEST solve from the split takes several times that (66 iterations, 3.8 s, benchmarks/README.md)."""
        builds.append(None if not builds else MIN_SOLVER_TIME_S)
        return builds[-1]

    monkeypatch.setattr(budget, "remaining_s", remaining_s)
    res = plan_casadi(robot, points, n_nodes_per_phase=2 * N_TEST, refine=True, max_nodes_per_phase=4 * N_TEST)
    d = res.diagnostics
    assert res.ok and d.n_nodes_per_phase == 2 * N_TEST and not d.converged
    assert res.duration_s == pytest.approx(alone.duration_s, rel=1e-12)  # the same first solve, checked the same way
    assert d.refinement_stopped == res.message and res.message.startswith(f"refinement stopped at N = {2 * N_TEST}: ")
    assert "wall-time limit of 1 s" in res.message
    assert [n for n, *_ in d.refinement] == [2 * N_TEST] and builds == [None, MIN_SOLVER_TIME_S]
    assert validate(res.trajectory, robot, points, constraint_set="torque").passed


STOP_AFTER_FLAG_S = 2.0  # [s] from the recorded signal to the end of the solve: one IPOPT iteration here (< 0.3 s)


def test_a_recorded_signal_stops_ipopt_at_its_next_iteration(robot, points):
    """CasADi's own Ctrl-C check can land in a line-search evaluation, which IPOPT takes for an evaluation error:
    the signal was consumed and the solve and its refinement ran on (20 s and more, in CI). Here the flag is set
    from another thread, with no exception anywhere, as after such a consumed signal: the iteration callback
    (trajopt.core.solver_stop) must stop IPOPT, and the solve raise KeyboardInterrupt."""
    import signal
    import threading
    import time

    from trajopt.core import interrupts

    problem = TimeOptimalProblem(robot, points, n_nodes_per_phase=40)
    timer = threading.Timer(0.3, lambda: setattr(interrupts.STATE, "signal_number", signal.SIGINT))
    try:
        timer.start()
        t0 = time.perf_counter()
        with pytest.raises(KeyboardInterrupt, match="interrupted"):
            problem.solve()  # about 3-7 s uninterrupted (N = 40, quintic guess)
        elapsed = time.perf_counter() - t0
    finally:
        timer.cancel()
        interrupts.STATE.signal_number = None
    assert problem._solver.stats()["return_status"] == "User_Requested_Stop"
    assert elapsed < 0.3 + STOP_AFTER_FLAG_S, elapsed
    assert problem.solve().ok  # the flag cleared, the same problem solves


COMPILED_SAME_T_REL = 1e-12  # compiled and virtual-machine stage functions: one NLP, the same iterates


def test_compiled_stage_is_the_same_nlp_and_is_cached(robot, points, tmp_path, monkeypatch):
    # the stage function and its derivatives as C (trajopt.core.codegen): the same optimum and iterations as
    # CasADi's virtual machine; compiled once, then taken from the cache (the key: what the function computes)
    from trajopt.core import codegen as casadi_codegen

    if casadi_codegen.c_compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("TRAJOPT_CACHE_DIR", str(tmp_path))
    # MUMPS's automatic ordering (7): identical iterates from identical function values. Under the default QAMD
    # ordering (6) the last-bit differences of compiled against interpreted arithmetic change the iteration count
    # by one (27 / 26 at N = 10, T* 3e-9 apart, inside IPOPT's tolerance), which would hide what is tested here.
    # One torque check per interval: a stage a quarter the size of the default's, which compiles in a fraction of its
    # 10 s at -O0; what is tested does not depend on the check count.
    same = {"solver_options": {"mumps_pivot_order": 7}, "checks_per_interval": 1}
    vm = TimeOptimalProblem(robot, points, n_nodes_per_phase=N_TEST, stage_code="vm", **same)
    first = TimeOptimalProblem(robot, points, n_nodes_per_phase=N_TEST, stage_code="compiled", **same)
    assert vm.stage_code == "vm" and first.stage_code == "compiled" and first.stage_compiled_now
    assert first.stage_library is not None and first.stage_library.parent == tmp_path / "casadi"
    a, b = vm.solve(), first.solve()
    assert b.diagnostics.stage_code == "compiled"
    assert b.diagnostics.iterations == a.diagnostics.iterations
    assert b.duration_s == pytest.approx(a.duration_s, rel=COMPILED_SAME_T_REL)
    # another N and other torque limits: the same stage function, so the same library, not compiled again
    weak = irb6()
    weak.limits = weak.limits.with_torque(0.9 * np.asarray(robot.limits.tau_max_nm))
    again = TimeOptimalProblem(weak, points, n_nodes_per_phase=N_TEST + 2, stage_code="compiled", checks_per_interval=1)
    assert not again.stage_compiled_now and again.stage_library == first.stage_library
    assert again.solve().duration_s > b.duration_s  # lower limits, slower: the limits are the NLP's, not baked in
    monkeypatch.setenv("TRAJOPT_CASADI_STAGE_CODE", "compiled")  # what "auto" means comes from the environment
    assert TimeOptimalProblem(robot, points[:2], n_nodes_per_phase=2, checks_per_interval=1).stage_code == "compiled"
    monkeypatch.setenv("TRAJOPT_CASADI_STAGE_CODE", "fast")
    with pytest.raises(InvalidInputError, match="TRAJOPT_CASADI_STAGE_CODE must be 'compiled' or 'vm'"):
        TimeOptimalProblem(robot, points[:2], n_nodes_per_phase=2)
    with pytest.raises(InvalidInputError, match="stage_code must be one of"):
        TimeOptimalProblem(robot, points[:2], n_nodes_per_phase=2, stage_code="jit")
    # the optimisation level is part of the key: a library compiled at -O0 is never taken for an -O1 one
    keys = {}
    for level in ("0", "1"):
        monkeypatch.setenv("TRAJOPT_CASADI_OPT_LEVEL", level)
        keys[level] = casadi_codegen.library_key(first._stage_function())
    assert keys["0"] != keys["1"]
    monkeypatch.setenv("TRAJOPT_CASADI_OPT_LEVEL", "fast")
    with pytest.raises(InvalidInputError, match="TRAJOPT_CASADI_OPT_LEVEL must be one of"):
        casadi_codegen.compiler_flags()
    monkeypatch.delenv("TRAJOPT_CASADI_OPT_LEVEL")
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setenv("PATH", str(tmp_path))  # no compiler anywhere: a clear error, not a crash
    monkeypatch.setenv("TRAJOPT_CACHE_DIR", str(tmp_path / "empty"))
    with pytest.raises(SolverError, match="no C compiler found"):
        TimeOptimalProblem(robot, points[:2], n_nodes_per_phase=2, stage_code="compiled")


def test_fast_warm_start_is_slowed_to_the_speed_limits(robot, points):
    fast = plan_casadi(robot, points, constraint_set="torque", n_nodes_per_phase=4)
    vmax = robot.limits.qd_max_rad_s
    peak = np.max(np.abs(fast.trajectory.qd(fast.trajectory.sample(1e-3)[0])) / vmax)
    assert peak > 1.5  # the torque-only optimum is faster than the speed limits
    problem = TimeOptimalProblem(robot, points, constraint_set="torque+speed", n_nodes_per_phase=N_TEST)
    X, _ = problem.guess_from(fast.trajectory)
    V = X[6:12]
    T = X[18, :-1].reshape(problem.P, problem.N).sum(axis=1)
    c = T / np.diff(fast.trajectory.via_times_s)
    np.testing.assert_allclose(c, c[0], rtol=1e-12)  # one uniform time scale
    assert c[0] > 1.0 and np.max(np.abs(V) / vmax[:, None]) <= 1.0 + 1e-12


def test_imposed_via_speeds_are_met_and_never_faster_than_free(robot):
    from trajopt.planner import plan_ap

    pts = thesis_task().joint_points(robot)
    ap = plan_ap(robot, thesis_task("MOVEA")).trajectory
    v_via = ap.qd(ap.via_times_s)
    v_via[[0, -1]] = 0.0
    free = plan_casadi(robot, pts, n_nodes_per_phase=10, warm_start=ap)
    fixed = plan_casadi(robot, pts, n_nodes_per_phase=10, warm_start=ap, via_velocities_rad_s=v_via)
    traj = fixed.trajectory
    np.testing.assert_allclose(traj.qd(traj.via_times_s[1:-1] - 1e-12), v_via[1:-1], atol=1e-6)
    assert fixed.duration_s >= free.duration_s * (1 - 1e-6)  # a constrained optimum is never faster
    assert validate(traj, robot, pts, tolerances=Tolerances(torque_ratio=1.01)).passed
    with pytest.raises(InvalidInputError, match="shape"):
        plan_casadi(robot, pts, via_velocities_rad_s=np.zeros((3, 6)))


def test_coarse_solution_is_verified_by_the_shared_validator(robot, points):
    """At 6 nodes per phase and 2 check points per interval the torques bulge past the limits between the
    checks; the method's dense check slows the solution uniformly (k^2 identity: only what the validator needs)
    or re-solves with the offending motors' limits tightened; either way the returned trajectory passes."""
    coarse = dict(constraint_set="torque", n_nodes_per_phase=6, checks_per_interval=2)
    with pytest.raises(InvalidInputError, match="verify_rounds"):
        plan_casadi(robot, points, verify_rounds=-1, **coarse)
    problem = TimeOptimalProblem(robot, points, **coarse)
    unchecked = problem.solve()
    rep = validate(unchecked.trajectory, robot, points, constraint_set="torque")
    assert not rep.passed and rep.limits_failed  # the transcription alone fails at 1 ms sampling
    scaled = plan_casadi(robot, points, **coarse)  # default: no re-solve, the uniform scaling
    d = scaled.diagnostics
    assert d.verify_rounds == 0 and d.time_scale > 1.0
    np.testing.assert_allclose(scaled.duration_s, unchecked.duration_s * d.time_scale, rtol=1e-12)
    assert validate(scaled.trajectory, robot, points, constraint_set="torque").passed
    # the scaling is the smallest that passes: 1e-4 less and a motor is past its 1 % again
    faster = unchecked.trajectory.time_scaled(d.time_scale * (1 - 1e-4))
    assert not validate(faster, robot, points, constraint_set="torque").passed
    resolved = plan_casadi(robot, points, verify_rounds=2, **coarse)
    assert resolved.diagnostics.verify_rounds >= 1 and max(resolved.diagnostics.torque_margins) > 0.005
    assert validate(resolved.trajectory, robot, points, constraint_set="torque").passed


@pytest.mark.parametrize("constraint_set, max_deviation_m",
                         [("torque", None), ("torque+speed", None), ("torque", 0.05)])
def test_torque_rows_are_the_motor_torques_at_the_check_points(robot, points, constraint_set, max_deviation_m):
    """The rows the local margins tighten (``torque_rows``) are, in the NLP's constraint vector, motor i's torque
    over its limit at check point c of interval k of the jerk cubic (and at the final node), to round-off."""
    p = TimeOptimalProblem(robot, points, n_nodes_per_phase=4, constraint_set=constraint_set,
                           max_deviation_m=max_deviation_m)
    X, U = p.default_guess()
    S = p.scale_of(X, U)
    tau_inv = 1.0 / np.asarray(robot.limits.tau_max_nm)
    g = np.asarray(p._solver.get_function("nlp_g")(p.pack(X, U, S), np.concatenate([S, tau_inv]))).ravel()
    n = p.n
    q, v, a, h, j = X[:n, :-1], X[n:2 * n, :-1], X[2 * n:3 * n, :-1], X[3 * n, :-1], U[:n]
    expected = np.empty(p.torque_rows().shape)
    for c in range(p.n_checks):
        s = c / p.n_checks * h
        qs, vs, acc = q + s * v + s * s / 2 * a + s ** 3 / 6 * j, v + s * a + s * s / 2 * j, a + s * j
        expected[:-1, c] = robot.inverse_dynamics_batch(qs.T, vs.T, acc.T) * tau_inv
    expected[-1, :] = robot.inverse_dynamics_batch(X[:n, -1:].T, X[n:2 * n, -1:].T, X[2 * n:3 * n, -1:].T) * tau_inv
    assert np.max(np.abs(expected)) > 0.1  # the guess moves: the rows are not all zero
    np.testing.assert_allclose(g[p.torque_rows()], expected, rtol=0, atol=ROW_ROUND_OFF)
    if max_deviation_m is None:
        with pytest.raises(InvalidInputError, match="max_deviation_m"):
            p.deviation_rows()
        return
    # the deviation rows: the hand's squared distance from its segment over the bound's square, at the same checks
    ends = robot.hand_positions(points)
    dist = np.empty(p.deviation_rows().shape)
    for c in range(p.n_checks):
        s = c / p.n_checks * h
        qs = q + s * v + s * s / 2 * a + s ** 3 / 6 * j
        xyz = robot.hand_positions(qs.T)
        for k in range(p.K):
            dist[k, c] = segment_deviation_m(xyz[k:k + 1], ends[k // p.N], ends[k // p.N + 1])[0]
    assert np.max(dist) > 0.1 * max_deviation_m
    np.testing.assert_allclose(g[p.deviation_rows()], (dist / max_deviation_m) ** 2, rtol=0, atol=ROW_ROUND_OFF)


def test_local_margins_keep_the_torque_within_its_limit_between_the_checks(robot, points):
    """With no uniform margin the cubic's torque bulges past its limit between the check points; the local rounds
    tighten the offending intervals only, until no interval's peak (0.2 ms sampling) exceeds the limit."""
    common = dict(constraint_set="torque", n_nodes_per_phase=N_TEST, torque_margin=0.0)
    plain = plan_casadi(robot, points, **common)
    assert float(np.max(interval_peak_ratios(plain.trajectory, robot))) > LOCAL_ACCEPT_RATIO  # the check can fail
    assert np.isnan(plain.diagnostics.local_peak_torque_ratio).all() and plain.diagnostics.local_margin_rounds == 0
    local = plan_casadi(robot, points, local_margin_rounds=MAX_LOCAL_MARGIN_ROUNDS, **common)
    d = local.diagnostics
    peak = interval_peak_ratios(local.trajectory, robot)
    assert 1 <= d.local_margin_rounds <= MAX_LOCAL_MARGIN_ROUNDS
    assert float(np.max(peak)) <= LOCAL_ACCEPT_RATIO
    assert d.local_peak_torque_ratio[1] == pytest.approx(float(np.max(peak)), rel=1e-12)
    assert 0 < d.local_margin_pairs < peak.size  # local: not every interval and motor
    assert d.time_scale == 1.0 and d.t_star_2n_s == local.duration_s
    rep = validate(local.trajectory, robot, points, constraint_set="torque", step_s=2e-4)
    assert rep.passed and float(np.max(rep.peak_torque_ratio)) <= LOCAL_ACCEPT_RATIO
    with pytest.raises(InvalidInputError, match="local_margin_rounds"):
        plan_casadi(robot, points, local_margin_rounds=MAX_LOCAL_MARGIN_ROUNDS + 1, **common)
    problem = TimeOptimalProblem(robot, points, n_nodes_per_phase=4)
    with pytest.raises(InvalidInputError, match="interval margins"):
        problem.solve(interval_margins=np.zeros((problem.K, problem.n)))


def test_local_deviation_margins_keep_the_hand_within_its_bound_between_the_checks(robot, points):
    """With a 3 cm bound the hand's distance from its segment bulges past it between the check points (near an
    interval's end node); with ``local_deviation_margins`` the local rounds tighten the offending intervals' deviation
    rows (and their end nodes') until no interval's peak, sampled every 0.2 ms, exceeds the bound."""
    bound = 0.03
    common = dict(constraint_set="torque", n_nodes_per_phase=N_TEST, torque_margin=0.0, max_deviation_m=bound,
                  local_margin_rounds=MAX_LOCAL_MARGIN_ROUNDS)
    plain = plan_casadi(robot, points, **common)
    problem = TimeOptimalProblem(robot, points, n_nodes_per_phase=N_TEST, max_deviation_m=bound)
    assert float(np.max(problem.interval_deviation_ratios(plain.trajectory))) > LOCAL_ACCEPT_RATIO  # it can fail
    assert np.isnan(plain.diagnostics.local_peak_deviation_ratio).all()
    local = plan_casadi(robot, points, local_deviation_margins=True, **common)
    d = local.diagnostics
    ratio = problem.interval_deviation_ratios(local.trajectory)
    assert float(np.max(ratio)) <= LOCAL_ACCEPT_RATIO
    assert d.local_peak_deviation_ratio[1] == pytest.approx(float(np.max(ratio)), rel=1e-12)
    assert 0 < d.local_deviation_intervals < problem.K  # local: not every interval
    assert float(np.max(interval_peak_ratios(local.trajectory, robot))) <= LOCAL_ACCEPT_RATIO
    rep = validate(local.trajectory, robot, points, constraint_set="torque", step_s=2e-4)
    assert rep.passed and rep.max_deviation_cm <= 100 * bound
    assert d.time_scale == 1.0
    # the bound costs time: never faster than the solve that let the hand bulge past it
    assert local.duration_s >= plain.duration_s * (1.0 - 1e-9)
    for bad in (dict(local_deviation_margins=True, max_deviation_m=None),
                dict(local_deviation_margins=True, local_margin_rounds=0),
                dict(local_deviation_margins="yes")):
        with pytest.raises(InvalidInputError, match="local_deviation_margins"):
            plan_casadi(robot, points, **(common | bad))
    with pytest.raises(InvalidInputError, match="deviation margins"):
        problem.solve(deviation_margins=np.zeros(problem.K + 1))
    with pytest.raises(InvalidInputError, match="deviation margins need"):
        TimeOptimalProblem(robot, points, n_nodes_per_phase=4).solve(deviation_margins=np.zeros(12))
