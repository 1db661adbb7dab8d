"""Convex time-optimal path parameterisation (Verscheure, Demeulenaere, Swevers, De Schutter, Diehl, 2009).

With b = s_dot^2 at the grid points and a = s_ddot constant on each interval, the motor torque is linear in
(a, b) (``tau = m(s) a + c(s) b + g(s)``, :mod:`baselines.topp_common`) and the motion time

    T = sum_k 2 h_k / (sqrt(b_k) + sqrt(b_{k+1})),   h_k = s_{k+1} - s_k,

is convex in b. Its second-order-cone form (Verscheure et al., eq. 17): with c_k <= sqrt(b_k) and
d_k >= 1 / (c_k + c_{k+1}),

    minimise   sum_k 2 h_k d_k
    subject to b_{k+1} - b_k = 2 h_k a_k,   b_k = 0 at rest points (ends, q' = 0),
               || (2 c_k, b_k - 1) || <= b_k + 1               (c_k^2 <= b_k),
               || (2, c_k + c_{k+1} - d_k) || <= c_k + c_{k+1} + d_k   (d_k (c_k + c_{k+1}) >= 1),
               -tau_max <= tau at both ends of every interval <= tau_max   (same rows as TOPP-RA's interpolation),
               b_k q'_j(s_k)^2 <= qd_max_j^2   (torque+speed only),

solved with cvxpy and the bundled Clarabel interior-point solver. Torque rows are scaled by 1 / tau_max.
"""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np
from scipy import sparse

from trajopt.core.errors import InfeasibleError, SolverError
from trajopt.core.result import ConstraintSet, Result, Status

from .path import JointPath
from .topp_common import (
    DEFAULT_N_SUB,
    MAX_SQUARED_PATH_SPEED,
    ToppDiagnostics,
    path_dynamics,
    profile_duration_s,
    reconstruct,
    rest_mask,
    speed_bounds,
    torque_limits,
    uses_speed,
)

CONIC_SOLVER = "CLARABEL"
# Clarabel's duality-gap tolerances (its defaults are 1e-8): at 1e-8 it could not close the gap on AP case B's path
# of the thesis task and stopped at its reduced tolerances (5e-5, "optimal_inaccurate", 62 iterations, 1.3554189 s);
# at 1e-7 it solves to "optimal" (54 iterations, 1.3554198 s). On the 8 thesis paths (spline and AP, cases A and B,
# both sets) every solve is optimal at 1e-7, in as many or fewer iterations (AP paths 58 / 41 / 54 / 39 against
# 64 / 50 / 62 / 46), the durations within 9e-7 s of those at 1e-8: 20x below the grid's own error (convex TOPP
# against TOPP-RA on the same grid, 1.5e-5 relative). Measured 2026-12-18, cvxpy 1.9.4, Clarabel 0.11.1.
CONIC_SOLVER_OPTIONS: dict = {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7}
# optimal_inaccurate is accepted too (the solver's reduced tolerances): the trajectory is checked by the shared
# validator at the method boundary (MethodSpec.holds_limits), so an inaccurate answer that breaks a limit is
# reported, not used
ACCEPTED_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


def build_problem(robot, path: JointPath, grid: np.ndarray, *, constraint_set: ConstraintSet, n_sub: int,
                  torque_margin: float, speed_margin: float) -> tuple[cp.Problem, cp.Variable]:
    """The SOC program of the path on the grid; returns (problem, b as an expression over the grid)."""
    dyn = path_dynamics(robot, path, grid, n_sub)
    tau = torque_limits(robot, torque_margin)
    N = len(grid) - 1
    h = np.diff(grid)
    # b = 0 at the rest points (ends, stationary points) and there c = 0 too: constants, not variables (a cone
    # constraint pinned to its apex, c^2 <= b = 0, has no interior point and stalls the interior-point solver).
    free = np.flatnonzero(~rest_mask(path, grid))
    S = sparse.csr_matrix((np.ones(len(free)), (free, np.arange(len(free)))), shape=(N + 1, len(free)))
    a, b_free, c_free = cp.Variable(N, name="a"), cp.Variable(len(free), name="b"), cp.Variable(len(free), name="c")
    d = cp.Variable(N, name="d")
    b, c = S @ b_free, S @ c_free
    cons = [b[1:] - b[:-1] == 2.0 * cp.multiply(h, a), c_free >= 0.0,
            cp.SOC(b_free + 1.0, cp.vstack([2.0 * c_free, b_free - 1.0]), axis=0),
            cp.SOC(c[:-1] + c[1:] + d, cp.vstack([2.0 * np.ones(N), c[:-1] + c[1:] - d]), axis=0)]
    for r in range(len(dyn.theta)):
        for j in range(robot.nq):
            row = (cp.multiply(dyn.A[:, r, j] / tau[j], a) + cp.multiply(dyn.B[:, r, j] / tau[j], b[:-1])
                   + dyn.C[:, r, j] / tau[j])
            cons += [row <= 1.0, row >= -1.0]
    if uses_speed(constraint_set):
        bound = speed_bounds(robot, dyn.dq, speed_margin)
        finite = bound < MAX_SQUARED_PATH_SPEED
        if np.any(finite):
            cons.append(b[finite] <= bound[finite])
    return cp.Problem(cp.Minimize(2.0 * h @ d), cons), b


def solve_convex_topp(robot, path: JointPath, grid: np.ndarray, *, constraint_set: ConstraintSet | str,
                      n_sub: int = DEFAULT_N_SUB, torque_margin: float = 0.0,
                      speed_margin: float = 0.0) -> Result:
    """Time-optimal rest-to-rest parameterisation of ``path`` on ``grid`` by the convex (SOC) formulation.

    Same arguments as :func:`baselines.toppra_baseline.solve_toppra`.

    Raises:
        InfeasibleError: the limits admit no motion along the path (solver status infeasible).
        SolverError: the conic solver failed otherwise (its status in the message).
    """
    constraint_set = ConstraintSet(constraint_set)
    grid = np.asarray(grid, dtype=float)
    t0 = time.perf_counter()
    problem, b = build_problem(robot, path, grid, constraint_set=constraint_set, n_sub=n_sub,
                               torque_margin=torque_margin, speed_margin=speed_margin)
    t1 = time.perf_counter()
    try:
        problem.solve(solver=CONIC_SOLVER, **CONIC_SOLVER_OPTIONS)
    except cp.error.SolverError as exc:
        raise SolverError(f"{CONIC_SOLVER} failed on {path.name}: {exc}", "solver_error") from exc
    t2 = time.perf_counter()
    if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        raise InfeasibleError(f"convex TOPP: {path.name} admits no rest-to-rest motion under the "
                              f"{constraint_set.value} limits [{CONIC_SOLVER} status: {problem.status}]; raise the "
                              "limits or change the path")
    if problem.status not in ACCEPTED_STATUSES or b.value is None or not np.all(np.isfinite(b.value)):
        raise SolverError(f"{CONIC_SOLVER} could not parameterise {path.name}", str(problem.status))
    x = np.clip(np.asarray(b.value, dtype=float), 0.0, None)
    trajectory = reconstruct(path, grid, x)
    t3 = time.perf_counter()
    stats = problem.solver_stats
    return Result("convex_topp", trajectory, constraint_set, status=Status.OK, build_time_s=t1 - t0,
                  solve_time_s=t3 - t1, visits_via_points=True,
                  diagnostics=ToppDiagnostics(
                      solver=f"cvxpy {cp.__version__} / {CONIC_SOLVER}", status=str(problem.status), path=path.name,
                      n_intervals=len(grid) - 1, n_sub=n_sub, torque_margin=torque_margin, speed_margin=speed_margin,
                      profile_duration_s=profile_duration_s(grid, x), coefficients_time_s=t1 - t0,
                      parameterisation_time_s=t2 - t1, reconstruct_time_s=t3 - t2, grid=grid, x=x,
                      iterations=getattr(stats, "num_iters", None), objective_s=float(problem.value)))
