"""TOPP-RA and convex time-optimal path parameterisation on the shared model (issue 5)."""

import numpy as np
import pytest
import toppra.algorithm
from toppra.constraint import DiscretizationType, JointTorqueConstraint, LinearConstraint
from toppra.interpolator import AbstractGeometricPath

from baselines.convex_topp import solve_convex_topp
from baselines.path import JointPath
from baselines.reachability import (
    capped_max_velocity_curve,
    max_velocity_curve,
    stage_lines,
    stopping_bound,
    toppra_profile,
)
from baselines.topp import retime_path, retime_trajectory, spline_toppra
from baselines.topp_common import PathDynamics, path_dynamics, reconstruct, speed_bounds
from baselines.toppra_baseline import SampledJointTorqueConstraint, ToppraPath, solve_toppra, solve_toppra_library
from trajopt.core.errors import InfeasibleError, InvalidInputError, JointLimitError
from trajopt.core.result import ConstraintSet
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task
from trajopt.core.trajectory import Trajectory, quintic_hermite_piece
from trajopt.core.validation import Tolerances, validate

SOLVER_AGREEMENT_REL = 1e-6  # closed-form TOPP-RA vs the convex optimum of the same rows (measured ~2e-9)
RETIMING_AGREEMENT_REL = 5e-5  # same on stop-and-go paths, graded grids near the stops (measured 8e-6)
TOPPRA_AGREEMENT = 1e-6  # relative: toppra's seidel solver against the closed form on the same rows
ROW_FEASIBILITY_NM = 1e-9  # [N m] closed-form TOPP-RA profile against its own torque rows
LIBRARY_AGREEMENT_REL = 1e-4  # toppra (rest bound 1e-9, greedy on coupled rows) vs the convex optimum (~4e-5)
DENSE_TOLERANCES = Tolerances(torque_ratio=1.01)  # issue 5: torque ratio at most 1.01 on 1 ms sampling
FEASIBLE_TIMING = Tolerances(torque_ratio=1.0, speed_ratio=1.0)  # a reference timing must respect the limits
CHAIN_RULE_TOL = 1e-9  # q, q_dot, q_ddot of the reconstruction vs the chain rule on the path (round-off)
ON_PATH_TOL_RAD = 1e-12  # retimed trajectory at its grid times vs the source trajectory's path
LINEARITY_TOL_NM = 1e-9  # tau = m s_ddot + c s_dot^2 + g vs the inverse dynamics
FD_STEP = 1e-6  # finite-difference step in s
FD_TOL = 1e-6  # path derivative vs central difference
CONSTRAINT_SETS = (ConstraintSet.TORQUE, ConstraintSet.TORQUE_SPEED)


@pytest.fixture(scope="module")
def points(robot):
    return thesis_task().joint_points(robot)


@pytest.fixture(scope="module")
def spline(points):
    return JointPath.cubic_spline(points)


def scaled_until_feasible(robot, points, build, constraint_set):
    """Smallest duration scale (steps of 5 %) at which ``build(scale)`` respects the limits on dense sampling."""
    scale = 1.0
    for _ in range(200):
        traj = build(scale)
        if validate(traj, robot, points, constraint_set=constraint_set, tolerances=FEASIBLE_TIMING).passed:
            return traj
        scale *= 1.05
    raise AssertionError("no feasible timing found")


def stop_and_go_quintic(robot, points, scale):
    """Rest-to-rest quintic per segment (stops at every via point), segment time from the speed limits."""
    dq = np.diff(points, axis=0)
    durations = scale * 1.875 * np.max(np.abs(dq) / robot.limits.qd_max_rad_s, axis=1)
    coeffs = np.array([quintic_hermite_piece(p0, 0 * p0, 0 * p0, p1, 0 * p1, 0 * p1, h)
                       for p0, p1, h in zip(points[:-1], points[1:], durations, strict=True)])
    return Trajectory.from_pieces(durations, coeffs, np.concatenate([[0.0], np.cumsum(durations)]))


def stop_and_go_trapezoid(robot, points, scale):
    """Straight joint lines with trapezoidal speed (acceleration a quarter of the time): q_ddot jumps at knots."""
    durations, coeffs, vias = [], [], [0.0]
    for p0, p1 in zip(points[:-1], points[1:], strict=True):
        d = p1 - p0
        D = scale * (4.0 / 3.0) * np.max(np.abs(d) / robot.limits.qd_max_rad_s)
        ta = D / 4.0
        A = 1.0 / (ta * (D - ta))
        V = A * ta
        la, lb = 0.5 * A * ta ** 2, 0.5 * A * ta ** 2 + V * (D - 2 * ta)
        coeffs += [np.stack([p0, 0 * d, 0.5 * A * d], -1), np.stack([p0 + la * d, V * d, 0 * d], -1),
                   np.stack([p0 + lb * d, V * d, -0.5 * A * d], -1)]
        durations += [ta, D - 2 * ta, ta]
        vias.append(vias[-1] + D)
    return Trajectory.from_pieces(durations, np.array(coeffs), vias, continuity_order=1)


# ----------------------------------------------------------------------------- path
def test_spline_path_visits_via_points_and_derivatives_match_fd(spline, points, rng):
    assert np.max(np.abs(spline.via_points() - points)) < 1e-12
    s = rng.uniform(0.01, 0.99, 20)
    for d in (1, 2):
        fd = (spline.evaluate(s + FD_STEP, d - 1) - spline.evaluate(s - FD_STEP, d - 1)) / (2 * FD_STEP)
        assert np.max(np.abs(spline.evaluate(s, d) - fd)) < FD_TOL * (1 + np.max(np.abs(fd)))


def test_trajectory_path_is_the_trajectory_rescaled(robot, points, rng):
    traj = stop_and_go_trapezoid(robot, points, 1.0)
    path = JointPath.from_trajectory(traj)
    T = traj.duration_s
    s = rng.uniform(0, 1, 50)
    assert np.allclose(path.evaluate(s), traj.q(s * T), atol=1e-12)
    assert np.allclose(path.evaluate(s, 1), T * traj.qd(s * T), atol=1e-10)
    assert np.allclose(path.evaluate(s, 2), T ** 2 * traj.qdd(s * T), atol=1e-8)
    assert np.allclose(path.via_parameters * T, traj.via_times_s, atol=1e-12)


def test_torque_is_linear_in_path_acceleration_and_squared_speed(robot, spline, rng):
    grid = spline.grid(40)
    dyn = path_dynamics(robot, spline, grid, 2)
    s_mid = 0.5 * (grid[:-1] + grid[1:])
    q, dq, ddq = spline.evaluate(s_mid), spline.evaluate(s_mid, 1), spline.evaluate(s_mid, 2)
    for _ in range(5):
        sd, sdd = rng.uniform(0.1, 2.0), rng.uniform(-3.0, 3.0)
        x_mid = sd ** 2 + np.diff(grid) * sdd  # x = s_dot^2 at the midpoint when s_dot = sd at s_i
        tau = robot.inverse_dynamics_batch(q, dq * np.sqrt(x_mid)[:, None], ddq * x_mid[:, None] + dq * sdd)
        rows = dyn.A[:, 1] * sdd + dyn.B[:, 1] * sd ** 2 + dyn.C[:, 1]
        assert np.max(np.abs(rows - tau)) < LINEARITY_TOL_NM


def test_sampled_constraint_with_one_sub_interval_equals_stock_interpolation(robot, spline):
    grid = spline.grid(30)
    tau_lim = np.column_stack([-robot.limits.tau_max_nm, robot.limits.tau_max_nm])
    stock = JointTorqueConstraint(robot.inverse_dynamics, tau_lim, np.zeros(6), DiscretizationType.Interpolation)
    ours = SampledJointTorqueConstraint(robot, tau_lim, np.zeros(6), n_sub=1)
    a0, b0, c0, F0, g0, _, _ = stock.compute_constraint_params(ToppraPath(spline), grid)
    a1, b1, c1, F1, g1, _, _ = ours.compute_constraint_params(ToppraPath(spline), grid)
    for x, y in ((a0, a1), (b0, b1), (c0, c1)):  # stage N has no interval: toppra never uses its row
        assert np.allclose(x[:-1], y[:-1], rtol=1e-12, atol=1e-9)
    assert np.array_equal(F0, F1) and np.allclose(g0, g1)


def test_toppra_rows_equal_convex_rows(robot, spline):
    grid = spline.grid(30)
    tau_lim = np.column_stack([-robot.limits.tau_max_nm, robot.limits.tau_max_nm])
    ours = SampledJointTorqueConstraint(robot, tau_lim, np.zeros(6), n_sub=3)
    a, b, c, *_ = ours.compute_constraint_params(ToppraPath(spline), grid)
    dyn = path_dynamics(robot, spline, grid, 3)
    N = len(grid) - 1
    for x, y in ((a, dyn.A), (b, dyn.B), (c, dyn.C)):
        assert np.allclose(x[:-1], y.reshape(N, -1), rtol=1e-12, atol=1e-9)


# ----------------------------------------------------------------------------- thesis spline
@pytest.mark.parametrize("constraint_set", CONSTRAINT_SETS)
def test_spline_toppra_and_convex_agree_and_validate(robot, points, constraint_set):
    results = [spline_toppra(robot, points, constraint_set=constraint_set, solver=s) for s in ("toppra", "convex")]
    T_ra, T_cvx = (r.duration_s for r in results)
    assert abs(T_ra - T_cvx) <= SOLVER_AGREEMENT_REL * T_cvx
    T_lib = spline_toppra(robot, points, constraint_set=constraint_set, solver="toppra_library").duration_s
    assert T_cvx <= T_lib <= T_cvx * (1 + LIBRARY_AGREEMENT_REL)
    for res, method in zip(results, ("toppra", "convex_topp"), strict=True):
        assert res.method == method and res.constraint_set is constraint_set
        report = validate(res.trajectory, robot, points, constraint_set=constraint_set, tolerances=DENSE_TOLERANCES)
        assert report.passed, report.verdict
    if constraint_set is ConstraintSet.TORQUE:  # the torque-only optimum exceeds the 1.75 rad/s the speed set keeps
        speed = validate(results[0].trajectory, robot, points).peak_speed_ratio
        assert np.max(speed) > 1.0


@pytest.mark.parametrize("constraint_set", CONSTRAINT_SETS)
def test_closed_form_profile_meets_its_rows_and_is_maximal(robot, spline, constraint_set):
    res = retime_path(robot, spline, constraint_set=constraint_set, n_grid=100)
    grid, x = res.diagnostics.grid, res.diagnostics.x
    dyn = path_dynamics(robot, spline, grid, 2)
    u = np.diff(x) / (2 * np.diff(grid))
    tau = dyn.A * u[:, None, None] + dyn.B * x[:-1, None, None] + dyn.C
    assert np.max(np.abs(tau) - robot.limits.tau_max_nm) <= ROW_FEASIBILITY_NM
    assert x[0] == 0.0 and x[-1] == 0.0 and np.all(x >= 0.0)
    # maximal (bang-bang): on most intervals a torque row or a speed bound is active
    active = np.max(np.abs(tau) / robot.limits.tau_max_nm, axis=(1, 2)) > 1 - 1e-9
    if constraint_set is ConstraintSet.TORQUE_SPEED:
        bound = speed_bounds(robot, dyn.dq, 0.0)
        active |= (x[:-1] >= bound[:-1] * (1 - 1e-9)) | (x[1:] >= bound[1:] * (1 - 1e-9))
    assert np.mean(active) > 0.9


def _stage_rows(K: np.ndarray, C: np.ndarray, h: float, x_max: np.ndarray):
    """Closed-form profile of one-joint rows u + K x + C within +-1 on a uniform grid, and the rows' values."""
    N = len(K)
    grid = np.arange(N + 1) * h
    A, B = np.ones((N, 1, 1)), K.reshape(N, 1, 1)
    x = toppra_profile(PathDynamics(grid, np.array([0.0]), A, B, C.reshape(N, 1, 1), np.ones((N + 1, 1))),
                       np.array([1.0]), x_max)
    return x, np.diff(x) / (2 * h) + K * x[:-1] + C


def test_closed_form_stops_where_the_torque_grows_faster_with_speed_than_a_stop_relieves():
    # rows u + K x within +-1, h = 0.1: where K > 1 / 2h = 5, x_(i+1) = x + 2 h u >= 0 needs u + K x <= 1 at
    # u >= -x / 2h, so x <= 1 / (K - 5) = 0.2 at K = 10 (near a stationary point of a path, where m = M q' is small
    # and c is not). The backward pass used to ignore it: it returned x = 0.6 at the first K = 10 stage, then
    # clipped x_(i+1) at 0, the row there at 3 x its limit. By hand: accelerate (u = 1) to the largest x from which
    # stage 3 is entered at x <= 0.2, i.e. x_2 = 0.4 (u_2 = -1), then stop and start within the K = 10 stages.
    x_max = np.full(7, 50.0)
    x_max[[0, -1]] = 0.0
    x, rows = _stage_rows(np.array([0.0, 0.0, 0.0, 10.0, 10.0, 10.0]), np.zeros(6), 0.1, x_max)
    assert np.allclose(x, [0.0, 0.2, 0.4, 0.2, 0.0, 0.2, 0.0], rtol=0.0, atol=1e-12)
    assert np.max(np.abs(rows)) <= 1.0 + 1e-12


class _StageRows(LinearConstraint):
    """The one-joint rows u + K x + C within +-1 at each grid point, for the toppra library (collocation)."""

    def __init__(self, K: np.ndarray, C: np.ndarray, x_max: np.ndarray):
        super().__init__()
        self.K, self.C, self.x_max = K, C, x_max
        self.discretization_type = DiscretizationType.Collocation
        self.identical, self.dof = True, 1

    def compute_constraint_params(self, path, gridpoints):
        ones = np.ones((len(gridpoints), 1))
        K, C = np.append(self.K, 0.0)[:, None], np.append(self.C, 0.0)[:, None]  # the end point: no row
        xbound = np.column_stack([np.zeros(len(gridpoints)), self.x_max])
        return ones, K, C, np.array([[1.0], [-1.0]]), np.array([1.0, 1.0]), None, xbound


class _UnitPath(AbstractGeometricPath):
    """A one-joint path on [0, 1] (toppra asks for its interval; the rows above do not use it)."""

    def __call__(self, s, order: int = 0):
        return np.zeros((np.size(s), 1))

    @property
    def dof(self) -> int:
        return 1

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, 1.0])


@pytest.mark.parametrize("seed", range(8))
def test_closed_form_agrees_with_toppra_on_random_stage_rows(seed):
    # random one-joint rows with speed terms on both sides of 1 / 2h and offsets: the closed form holds every row
    # and gives toppra's profile (its LPs compute both ends of every controllable set)
    rng = np.random.default_rng(seed)
    N = 40
    h = 1.0 / N
    K = np.where(rng.random(N) < 0.5, rng.uniform(-5.0, 5.0, N), rng.uniform(25.0, 80.0, N))
    C = rng.uniform(-0.5, 0.5, N)
    x_max = rng.uniform(0.05, 0.5, N + 1)
    x_max[[0, -1]] = 0.0
    x, rows = _stage_rows(K, C, h, x_max)
    assert np.max(np.abs(rows)) <= 1.0 + 1e-12
    assert np.all(x >= 0.0) and np.all(x <= x_max)
    inst = toppra.algorithm.TOPPRA([_StageRows(K, C, x_max)], _UnitPath(), gridpoints=np.linspace(0.0, 1.0, N + 1),
                                   solver_wrapper="seidel")
    _, sd, _ = inst.compute_parameterization(0.0, 0.0)
    assert np.max(np.abs(x - sd ** 2)) <= TOPPRA_AGREEMENT * np.max(x)


def _full_scan_profile(dyn, tau_lim, x_max):
    """The closed form as first written (every line scanned at every step, the pairwise maximum velocity curve)."""
    h = np.diff(dyn.grid)
    p_up, q_up, p_lo, q_lo, cap = stage_lines(dyn, tau_lim)
    N = len(h)
    mvc = np.minimum(np.minimum(max_velocity_curve(p_up, q_up, p_lo, q_lo), cap), x_max[:-1])
    mvc = np.minimum(mvc, stopping_bound(p_up, q_up, h))
    inv2h = 1.0 / (2.0 * h)
    s_lo = p_lo + inv2h[:, None]
    beta = np.empty(N + 1)
    beta[N] = b = float(x_max[N])
    for i in range(N - 1, -1, -1):
        c = b * float(inv2h[i])
        best = float(mvc[i])
        for s, q in zip(s_lo[i].tolist(), q_lo[i].tolist(), strict=True):
            if s > 0.0 and (c - q) / s < best:
                best = (c - q) / s
        if best < -1e-12:
            raise InfeasibleError("not controllable")
        beta[i] = b = max(best, 0.0)
    x = np.zeros(N + 1)
    xi = 0.0
    for i in range(N):
        u = min([p * xi + q for p, q in zip(p_up[i].tolist(), q_up[i].tolist(), strict=True)])
        xi = max(min(float(beta[i + 1]), xi + 2.0 * float(h[i]) * u), 0.0)
        x[i + 1] = xi
    return x


def _random_rows(rng, N, R, n, zero_fraction):
    """Random statically feasible stage rows (torque limits 1), some coefficients exactly zero, on a random grid."""
    grid = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.0, N))])
    grid /= grid[-1]
    A, B = rng.normal(size=(N, R, n)), rng.normal(size=(N, R, n)) * rng.uniform(0.1, 30.0)
    A[rng.random(A.shape) < zero_fraction] = 0.0
    C = rng.uniform(-0.9, 0.9, (N, R, n))
    return PathDynamics(grid, np.linspace(0.0, 1.0, R), A, B, C, np.ones((N + 1, n)))


@pytest.mark.parametrize("seed", range(6))
def test_certified_passes_give_the_full_scan_profile_bit_for_bit(robot, spline, seed):
    # the passes evaluate one certified line where they can and scan every line elsewhere; the maximum velocity
    # curve comes from Newton's method: the same numbers as scanning every line and every pair of rows
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(10):
        N = int(rng.integers(5, 120))
        dyn = _random_rows(rng, N, int(rng.integers(1, 4)), int(rng.integers(1, 7)), rng.choice([0.0, 0.3]))
        x_max = rng.uniform(0.05, 50.0, N + 1) if rng.random() < 0.5 else np.full(N + 1, 1e8)
        x_max[[0, -1]] = 0.0
        cases.append((dyn, np.ones(dyn.A.shape[2]), x_max))
    grid = spline.grid(60 + 40 * seed)
    dyn = path_dynamics(robot, spline, grid, 2)
    for cs in CONSTRAINT_SETS:
        x_max = speed_bounds(robot, dyn.dq, 0.0) if cs is ConstraintSet.TORQUE_SPEED else np.full(len(grid), 1e8)
        x_max[[0, -1]] = 0.0
        cases.append((dyn, robot.limits.tau_max_nm * (1.0 - 0.1 * seed), x_max))
    for dyn, tau_lim, x_max in cases:
        try:
            expected = _full_scan_profile(dyn, tau_lim, x_max)
        except InfeasibleError:
            with pytest.raises(InfeasibleError):
                toppra_profile(dyn, tau_lim, x_max)
            continue
        assert np.array_equal(toppra_profile(dyn, tau_lim, x_max), expected)


@pytest.mark.parametrize("seed", range(4))
def test_newton_velocity_curve_is_the_pairwise_minimum_bit_for_bit(seed):
    # ceilings finite, infinite and negative; stages with and without gravity within the limits at rest
    rng = np.random.default_rng(100 + seed)
    for _ in range(20):
        N = int(rng.integers(1, 200))
        dyn = _random_rows(rng, N, int(rng.integers(1, 4)), int(rng.integers(1, 7)), rng.choice([0.0, 0.5]))
        if rng.random() < 0.3:
            dyn.C[rng.random(N) < 0.2] *= 3.0  # some stages statically infeasible: g(0) < 0 there
        p_up, q_up, p_lo, q_lo, cap = stage_lines(dyn, np.ones(dyn.A.shape[2]))
        ceiling = np.minimum(cap, rng.choice([np.inf, 1e8, 1.0], size=N))
        ceiling[rng.random(N) < 0.05] = -1.0
        expected = np.minimum(max_velocity_curve(p_up, q_up, p_lo, q_lo), ceiling)
        assert np.array_equal(capped_max_velocity_curve(p_up, q_up, p_lo, q_lo, ceiling), expected)


def test_speed_limits_never_shorten_the_motion(robot, points):
    T = {cs: spline_toppra(robot, points, constraint_set=cs).duration_s for cs in CONSTRAINT_SETS}
    assert T[ConstraintSet.TORQUE_SPEED] >= T[ConstraintSet.TORQUE]


def test_reconstruction_follows_the_chain_rule(robot, spline, rng):
    res = retime_path(robot, spline, constraint_set="torque", n_grid=60)
    grid, x = res.diagnostics.grid, res.diagnostics.x
    traj = res.trajectory
    t = rng.uniform(0, traj.duration_s, 200)
    k = np.clip(np.searchsorted(traj.breakpoints_s, t, side="right") - 1, 0, len(grid) - 2)
    tau = t - traj.breakpoints_s[k]
    sd0 = np.sqrt(x[k])
    u = (x[k + 1] - x[k]) / (2 * np.diff(grid)[k])
    s, sd = grid[k] + sd0 * tau + 0.5 * u * tau ** 2, sd0 + u * tau
    assert np.max(np.abs(traj.q(t) - spline.evaluate(s))) < CHAIN_RULE_TOL
    assert np.max(np.abs(traj.qd(t) - spline.evaluate(s, 1) * sd[:, None])) < CHAIN_RULE_TOL
    qdd = spline.evaluate(s, 2) * sd[:, None] ** 2 + spline.evaluate(s, 1) * u[:, None]
    assert np.max(np.abs(traj.qdd(t) - qdd)) < CHAIN_RULE_TOL * 1e3


# ----------------------------------------------------------------------------- never slower
@pytest.mark.parametrize("build", [stop_and_go_quintic, stop_and_go_trapezoid])
@pytest.mark.parametrize("constraint_set", CONSTRAINT_SETS)
def test_time_optimal_is_never_slower_than_a_feasible_timing(robot, points, build, constraint_set):
    source = scaled_until_feasible(robot, points, lambda sc: build(robot, points, sc), constraint_set)
    results = [retime_trajectory(robot, source, constraint_set=constraint_set, solver=s)
               for s in ("toppra", "convex")]
    for res in results:
        assert res.duration_s <= source.duration_s
        report = validate(res.trajectory, robot, points, constraint_set=constraint_set, tolerances=DENSE_TOLERANCES)
        assert report.passed, report.verdict
        grid = res.diagnostics.grid  # same geometric path: the grid points are reached in order
        assert np.max(np.abs(res.trajectory.q(res.trajectory.breakpoints_s) - source.q(grid * source.duration_s))) \
            < ON_PATH_TOL_RAD
    assert abs(results[0].duration_s - results[1].duration_s) <= RETIMING_AGREEMENT_REL * results[1].duration_s
    # the source path has corners at the via points: the re-timing stops there (measured)
    assert validate(results[0].trajectory, robot, points, constraint_set=constraint_set).stops_at_via_points
    if build is stop_and_go_trapezoid:
        lib = retime_trajectory(robot, source, constraint_set=constraint_set, solver="toppra_library")
        assert lib.diagnostics.one_sided_knots > 0


# ----------------------------------------------------------------------------- bad input
def test_non_finite_path_point_is_rejected(robot, points):
    bad = points.copy()
    bad[1, 2] = np.nan
    with pytest.raises(InvalidInputError, match="via point 2, joint 3"):
        spline_toppra(robot, bad, constraint_set="torque")


def test_zero_length_paths_are_rejected(robot, points):
    with pytest.raises(InvalidInputError, match="zero length"):
        spline_toppra(robot, np.repeat(points[:1], 3, axis=0), constraint_set="torque")
    still = Trajectory.from_pieces([1.0], np.repeat(points[0][None, :, None], 1, axis=0), [0.0, 1.0])
    with pytest.raises(InvalidInputError, match="zero length"):
        retime_trajectory(robot, still, constraint_set="torque")


@pytest.mark.parametrize("solve", [solve_toppra, solve_toppra_library, solve_convex_topp])
def test_torque_limits_below_gravity_are_infeasible(points, solve):
    weak = irb6()
    weak.limits = weak.limits.with_torque(weak.limits.tau_max_nm * 0.05)  # motor 2 needs > 25 N m against gravity
    path = JointPath.cubic_spline(points)
    with pytest.raises(InfeasibleError, match="gravity"):
        spline_toppra(weak, points, constraint_set="torque")
    # called directly: the closed form checks the gravity rows of its own coefficients first; the others give the
    # solver's verdict
    verdict = "gravity torque of motor" if solve is solve_toppra else "FailUncontrollable|infeasible|not controllable"
    with pytest.raises(InfeasibleError, match=verdict):
        solve(weak, path, path.grid(50), constraint_set="torque")


def test_unknown_solver_and_path_outside_limits(robot, points):
    with pytest.raises(InvalidInputError, match="unknown TOPP solver"):
        spline_toppra(robot, points, constraint_set="torque", solver="bobrow")
    near = points.copy()
    near[1, 2] = robot.limits.q_upper_rad[2] - 1e-3  # the spline overshoots the point towards the limit
    with pytest.raises(JointLimitError, match="joint 3"):
        spline_toppra(robot, near, constraint_set="torque", interpolant="cubic")
    with pytest.raises(InvalidInputError, match="unknown interpolant"):
        spline_toppra(robot, near, constraint_set="torque", interpolant="akima")


def test_limit_aware_spline_is_the_spline_when_inside_and_stays_inside_otherwise(robot, points):
    cubic = JointPath.cubic_spline(points)
    same = JointPath.limit_aware_spline(points, robot.limits)
    np.testing.assert_array_equal(same.coefficients, cubic.coefficients)  # the thesis spline stays inside
    near = points.copy()
    near[1, 2] = robot.limits.q_upper_rad[2] - 1e-3  # the cubic spline overshoots this point beyond the limit
    path = JointPath.limit_aware_spline(near, robot.limits)
    assert "PCHIP on joints [3]" in path.name
    path.check_position_limits(robot)
    np.testing.assert_allclose(path.via_points(), near, rtol=0, atol=ON_PATH_TOL_RAD)
    knots = path.breakpoints[1:-1]
    for d in (0, 1):  # C1 at the knots
        jump = path.evaluate(knots, d, side="left") - path.evaluate(knots, d, side="right")
        assert np.max(np.abs(jump)) < CHAIN_RULE_TOL
    res = spline_toppra(robot, near, constraint_set="torque")
    assert validate(res.trajectory, robot, near, tolerances=DENSE_TOLERANCES).passed


def test_reconstruct_rejects_a_profile_that_never_moves(spline):
    grid = spline.grid(10)
    with pytest.raises(InfeasibleError, match="path speed is zero"):
        reconstruct(spline, grid, np.zeros_like(grid))


def test_retimed_path_is_slowed_just_enough_to_pass_between_grid_points():
    """TOPP-RA and convex TOPP on AP's path of an IRB-6 suite task: at 400 grid points motor 1 bulges to 1.02 x its
    limit between the check points; the method slows the result uniformly by the smallest factor that passes."""
    from pathlib import Path

    from trajopt.bench.registry import solve
    from trajopt.bench.sources import derived_options
    from trajopt.bench.suite.config import SuiteConfig
    from trajopt.bench.suite.jobs import generated_tasks
    from trajopt.core.robots import irb6
    from trajopt.core.validation import validate

    suite = SuiteConfig.from_toml(Path(__file__).resolve().parents[1] / "experiments" / "suites" / "irb6.toml")
    task = next(t.task for t in generated_tasks(suite) if t.task_id == "irb6-joint-0002")
    robot = irb6()
    ap = solve("ap", robot, task, {"variant": "listing"})
    assert ap.ok, ap.message
    for method in ("toppra", "convex_topp"):
        res = solve(method, robot, task, derived_options({"n_grid": 400}, "retime", ap))
        assert res.ok, res.message
        k = res.diagnostics.time_scale
        assert 1.0 < k < 1.03
        assert validate(res.trajectory, robot, task.joint_points(robot), constraint_set="torque").passed
        faster = res.trajectory.time_scaled(1.0 - 1e-4)  # a little faster than the returned one
        assert not validate(faster, robot, task.joint_points(robot), constraint_set="torque").passed
