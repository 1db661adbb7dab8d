"""Full time-optimal trajectory through the via points: multi-phase free-time direct transcription (CasADi/IPOPT).

One phase per segment, each with its own duration T_p and N intervals of length h_p = T_p / N. States are q and
q_dot at the nodes, controls are piecewise-constant accelerations q_ddot on each interval. The double integrator
is integrated exactly (q_{k+1} = q_k + h v_k + h^2 a_k / 2, v_{k+1} = v_k + h a_k), so the reconstructed
trajectory (quadratic pieces, C1) *is* the transcribed one, with nothing left to interpolate. Piecewise-constant
acceleration fits a time-optimal problem, whose torques are bang-bang or on singular arcs; the price is that
q_ddot jumps at the nodes (continuity_order = 1).

Limits: via points and rest (and optionally stops) are bounds on the boundary nodes; joint speeds are linear on
an interval, so bounds at the nodes are exact; joint positions are quadratic on an interval, and bounding the
nodes and the middle Bernstein coefficient q_k + h v_k / 2 keeps them inside the limits everywhere. Motor
torques (through the closed chain, with the symbolic RNEA of :mod:`baselines.casadi_rnea`) are imposed at
``checks_per_interval`` equally spaced points of every interval including both ends, so the two torques at a
node (with the acceleration before and after it) are both limited; between check points the dense validator
measures them, and ``torque_margin`` can tighten the limit. The hand's deviation from the straight segment
between the via points (variant b) is imposed at the same check points.

Objective: the sum of the phase durations plus ``regularization / K * sum |a_{k+1} - a_k|^2`` (K intervals):
without it, the light wrist joints (free directions of the problem) chatter and exploit the gaps between
check points (joint 5 at 140 rad/s at N = 20, torque 1.15 x the limit between checks). Its weight per
acceleration jump falls as 1/K, so it vanishes as N grows; the diagnostics report both terms.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from trajopt.core.errors import InvalidInputError, SolverError
from trajopt.core.result import ConstraintSet, Result, Status
from trajopt.core.trajectory import Trajectory

from .casadi_rnea import SymbolicRobot

DEFAULT_NODES_PER_PHASE = 40
DEFAULT_CHECKS_PER_INTERVAL = 3  # torque/position/deviation check points per interval, both ends included
GUESS_SPEED_FACTOR = 1.875  # peak / mean speed of a quintic rest-to-rest profile: guess T = factor |dq| / qd_max
MIN_PHASE_S, MAX_PHASE_S = 1e-3, 60.0  # [s] bounds of every phase duration
TORQUE_ONLY_SPEED_CAP_FACTOR = np.inf  # optional cap = factor x qd_max under ``torque`` (none by default)
DEFAULT_REGULARIZATION = 1e-6  # [s / (rad/s^2)^2] weight of sum |a_{k+1} - a_k|^2 / K (vanishes as N grows)
VIA_REPAIR_TOLERANCE = 1e-6  # [rad] largest acceptable correction of the solver's node states by the exact rollout
# IPOPT's "acceptable" exit (15 iterations in a row at these tolerances) is taken as success, with its status in
# Result.status: L-BFGS stalls short of tol = 1e-8 on some instances; 1e-6 on the KKT error of an objective
# of ~1 s is far below the discretisation error, and the constraint tolerance stays tight.
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
DEFAULT_IPOPT = {"hessian_approximation": "limited-memory", "tol": 1e-8, "constr_viol_tol": 1e-9,
                 "acceptable_tol": 1e-6, "acceptable_constr_viol_tol": 1e-8, "acceptable_dual_inf_tol": 1e-4,
                 "acceptable_compl_inf_tol": 1e-6, "max_iter": 3000, "print_level": 0, "sb": "yes",
                 "linear_solver": "mumps"}


class TimeOptimalProblem:
    """The transcribed NLP for one robot, via-point list and option set; build once, solve many times."""

    def __init__(self, robot, joint_points, *, constraint_set: ConstraintSet | str = ConstraintSet.TORQUE,
                 n_nodes_per_phase: int = DEFAULT_NODES_PER_PHASE, max_deviation_m: float | None = None,
                 stop_at_via: bool = False, checks_per_interval: int = DEFAULT_CHECKS_PER_INTERVAL,
                 torque_margin: float = 0.0, speed_cap_factor: float = TORQUE_ONLY_SPEED_CAP_FACTOR,
                 regularization: float = DEFAULT_REGULARIZATION, ipopt_options: dict | None = None,
                 via_velocities_rad_s=None):
        t0 = time.perf_counter()
        self.robot = robot
        self.points = _check_points(robot, joint_points)
        self.via_velocities = _check_via_velocities(via_velocities_rad_s, self.points, stop_at_via)
        try:
            self.constraint_set = ConstraintSet(constraint_set)
        except ValueError:
            raise InvalidInputError(f"constraint_set must be one of {[c.value for c in ConstraintSet]}, got "
                                    f"{constraint_set!r}") from None
        if int(n_nodes_per_phase) != n_nodes_per_phase or n_nodes_per_phase < 2:
            raise InvalidInputError(f"n_nodes_per_phase must be an integer >= 2, got {n_nodes_per_phase!r}")
        if int(checks_per_interval) != checks_per_interval or checks_per_interval < 2:
            raise InvalidInputError(f"checks_per_interval must be an integer >= 2 (both ends), got "
                                    f"{checks_per_interval!r}")
        if max_deviation_m is not None and not (np.isfinite(max_deviation_m) and max_deviation_m > 0):
            raise InvalidInputError(f"max_deviation_m must be > 0 m or None, got {max_deviation_m!r}")
        if not (0.0 <= torque_margin < 1.0):
            raise InvalidInputError(f"torque_margin must be in [0, 1), got {torque_margin!r}")
        if not speed_cap_factor >= 1.0:
            raise InvalidInputError(f"speed_cap_factor must be >= 1 (or inf), got {speed_cap_factor!r}")
        self.speed_cap_factor = float(speed_cap_factor)
        if not (np.isfinite(regularization) and regularization >= 0):
            raise InvalidInputError(f"regularization must be >= 0, got {regularization!r}")
        self.regularization = float(regularization)
        self.N, self.P, self.n = int(n_nodes_per_phase), len(self.points) - 1, robot.nq
        self.n_checks = int(checks_per_interval)
        self.max_deviation_m, self.stop_at_via, self.torque_margin = max_deviation_m, bool(stop_at_via), torque_margin
        self.ipopt_options = {**DEFAULT_IPOPT, **(ipopt_options or {})}
        self._sym = SymbolicRobot(robot)
        if max_deviation_m is not None and self._sym.hand_position is None:
            raise InvalidInputError(f"{robot.name}: max_deviation_m needs a hand frame (hand_frame_id)")
        self._build()
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ layout
    def _split(self, x):
        P, N, n = self.P, self.N, self.n
        K = P * N
        T = x[:P]
        Q = ca.reshape(x[P:P + (K + 1) * n], n, K + 1)
        V = ca.reshape(x[P + (K + 1) * n:P + 2 * (K + 1) * n], n, K + 1)
        A = ca.reshape(x[P + 2 * (K + 1) * n:], n, K)
        return T, Q, V, A

    def _interval_function(self) -> ca.Function:
        """SX function of one interval: (h, q_k, v_k, a_k, q_k+1, v_k+1, segment ends) -> constraint column."""
        n = self.n
        h = ca.SX.sym("h")
        qk, vk, ak, q1, v1 = (ca.SX.sym(name, n) for name in ("q_k", "v_k", "a_k", "q_k1", "v_k1"))
        e0, e1 = ca.SX.sym("e0", 3), ca.SX.sym("e1", 3)
        # exact double integrator; middle Bernstein coefficient of the quadratic q(s) (with the node bounds, q
        # stays in its limits); torques (and the hand's squared distance from the segment) at the check points
        g = [q1 - qk - h * vk - 0.5 * h * h * ak, v1 - vk - h * ak, qk + 0.5 * h * vk]
        for f in np.linspace(0.0, 1.0, self.n_checks):
            s = f * h
            qs, vs = qk + s * vk + 0.5 * s * s * ak, vk + s * ak
            g.append(self._sym.inverse_dynamics(qs, vs, ak))
            if self.max_deviation_m is not None:
                g.append(_segment_distance_sq(self._sym.hand_position(qs), e0, e1))
        return ca.Function("interval", [h, qk, vk, ak, q1, v1, e0, e1], [ca.vertcat(*g)])

    @property
    def _v_slice(self) -> slice:
        """Position of the node speeds V in the decision vector."""
        K1 = self.P * self.N + 1
        return slice(self.P + K1 * self.n, self.P + 2 * K1 * self.n)

    def _build(self):
        """One interval function mapped over all K intervals (no Python loop over nodes in the NLP graph)."""
        P, N, n = self.P, self.N, self.n
        K = P * N
        lim = self.robot.limits
        x = ca.MX.sym("x", P + (2 * (K + 1) + K) * n)
        T, Q, V, A = self._split(x)
        H = ca.mtimes(T.T, ca.DM(np.kron(np.eye(P), np.ones((1, N))) / N))  # (1, K) interval lengths [s]
        ends = self.robot.hand_positions(self.points).T if self.max_deviation_m is not None else np.zeros((3, P + 1))
        E0, E1 = np.repeat(ends[:, :-1], N, axis=1), np.repeat(ends[:, 1:], N, axis=1)
        G = self._interval_function().map(K)(H, Q[:, :-1], V[:, :-1], A, Q[:, 1:], V[:, 1:], E0, E1)
        tau_max = np.asarray(lim.tau_max_nm) * (1.0 - self.torque_margin)
        lo = [np.zeros(2 * n), lim.q_lower_rad]
        hi = [np.zeros(2 * n), lim.q_upper_rad]
        for _ in range(self.n_checks):
            lo.append(-tau_max)
            hi.append(tau_max)
            if self.max_deviation_m is not None:
                lo.append([-np.inf])
                hi.append([self.max_deviation_m ** 2])
        self._nlp_g_bounds = tuple(np.tile(np.concatenate(b), K).astype(float) for b in (lo, hi))
        f = ca.sum1(T)
        if self.regularization > 0:
            f = f + self.regularization / K * ca.sumsqr(A[:, 1:] - A[:, :-1])
        opts = {"ipopt": self.ipopt_options, "print_time": False}
        self._solver = ca.nlpsol("time_optimal", "ipopt", {"x": x, "f": f, "g": ca.vec(G)}, opts)
        self._lbx, self._ubx = self._variable_bounds()

    def _variable_bounds(self):
        P, N, n = self.P, self.N, self.n
        K = P * N
        lim = self.robot.limits
        inf = np.inf
        vmax = np.asarray(lim.qd_max_rad_s) * (1.0 if self.constraint_set is ConstraintSet.TORQUE_SPEED
                                               else self.speed_cap_factor)
        Ql, Qu = np.tile(lim.q_lower_rad[:, None], K + 1), np.tile(lim.q_upper_rad[:, None], K + 1)
        Vl, Vu = np.tile(-np.asarray(vmax)[:, None], K + 1), np.tile(np.asarray(vmax)[:, None], K + 1)
        for p in range(P + 1):
            Ql[:, p * N] = Qu[:, p * N] = self.points[p]
        rest = [0, K] if not self.stop_at_via else [p * N for p in range(P + 1)]
        for k in rest:
            Vl[:, k] = Vu[:, k] = 0.0
        if self.via_velocities is not None:
            for p in range(1, P):
                Vl[:, p * N] = Vu[:, p * N] = self.via_velocities[p]
        Al, Au = np.full((n, K), -inf), np.full((n, K), inf)
        lb = np.concatenate([np.full(P, MIN_PHASE_S), Ql.ravel("F"), Vl.ravel("F"), Al.ravel("F")])
        ub = np.concatenate([np.full(P, MAX_PHASE_S), Qu.ravel("F"), Vu.ravel("F"), Au.ravel("F")])
        return lb, ub

    # ------------------------------------------------------------------ initial guesses
    def default_guess(self) -> np.ndarray:
        """Quintic rest-to-rest joint interpolation, durations from the speed limits (GUESS_SPEED_FACTOR)."""
        lim = self.robot.limits
        dq = np.abs(np.diff(self.points, axis=0))
        T = np.maximum(GUESS_SPEED_FACTOR * np.max(dq / lim.qd_max_rad_s, axis=1), 0.1)
        s = np.linspace(0.0, 1.0, self.N + 1)
        blend, dblend = 10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4)
        Q, V = [self.points[0][:, None]], [np.zeros((self.n, 1))]
        for p in range(self.P):
            d = (self.points[p + 1] - self.points[p])[:, None]
            Q.append(self.points[p][:, None] + d * blend[None, 1:])
            V.append(d * dblend[None, 1:] / T[p])
        return self._pack(T, np.hstack(Q), np.hstack(V))

    def guess_from(self, trajectory: Trajectory) -> np.ndarray:
        """Sample any trajectory through the same via points at the nodes (phase durations from its via times).

        Under ``torque+speed`` a guess faster than the speed limits (the thesis planner reaches 4.2 rad/s) is
        slowed down uniformly until its node speeds respect them: slowing a motion scales its velocity torques by
        1/c^2 and keeps the gravity torques, so the guess stays inside the torque limits, where clipping the
        speeds alone would leave a guess that violates its own integrator constraints.
        """
        vt = np.asarray(trajectory.via_times_s, dtype=float)
        if len(vt) != self.P + 1 or np.any(np.diff(vt) <= 0) or trajectory.n_joints != self.n:
            raise InvalidInputError(f"warm start: need {self.P + 1} increasing via times and {self.n} joints, got "
                                    f"via times {vt.tolist()} and {trajectory.n_joints} joints")
        T = np.diff(vt)
        t = np.concatenate([[vt[0]]] + [vt[p] + T[p] * np.arange(1, self.N + 1) / self.N for p in range(self.P)])
        Q, V = trajectory.q(t).T, trajectory.qd(t).T
        vmax = -self._lbx[self._v_slice].reshape(self.n, -1, order="F")
        c = max(1.0, float(np.max(np.abs(V) / np.where(vmax > 0, vmax, np.inf))))
        return self._pack(c * T, Q, V / c)

    def _pack(self, T, Q, V) -> np.ndarray:
        h = np.repeat(T / self.N, self.N)
        A = np.diff(V, axis=1) / h[None, :]
        x = np.concatenate([T, Q.ravel("F"), V.ravel("F"), A.ravel("F")])
        return np.clip(x, self._lbx, self._ubx)

    # ------------------------------------------------------------------ solve
    def solve(self, warm_start: Trajectory | np.ndarray | None = None) -> Result:
        """Solve from the default guess, a Trajectory, or a decision vector; raise SolverError on failure."""
        if warm_start is None:
            x0, source = self.default_guess(), "quintic guess"
        elif isinstance(warm_start, Trajectory):
            x0, source = self.guess_from(warm_start), "trajectory"
        else:
            x0, source = np.asarray(warm_start, dtype=float), "vector"
            if x0.shape != self._lbx.shape:
                raise InvalidInputError(f"warm start vector must have shape {self._lbx.shape}, got {x0.shape}")
        lbg, ubg = self._nlp_g_bounds
        t0 = time.perf_counter()
        sol = self._solver(x0=x0, lbx=self._lbx, ubx=self._ubx, lbg=lbg, ubg=ubg)
        solve_time = time.perf_counter() - t0
        stats = self._solver.stats()
        status = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", -1))
        what = (f"casadi time-optimal ({self.constraint_set.value}, N = {self.N}, stop_at_via = {self.stop_at_via}, "
                f"max_deviation_m = {self.max_deviation_m})")
        if status not in SUCCESS_STATUSES:
            raise SolverError(f"{what}: IPOPT failed after {iters} iterations from the {source}; check that the "
                              "limits admit a motion through the via points (e.g. torque limits above gravity)",
                              status)
        x = np.array(sol["x"]).ravel()
        T, Q, V, A = (np.array(ca.DM(y)) for y in self._split(ca.DM(x)))
        traj, repair = self._rollout(T.ravel(), A)
        node_err = float(np.max(np.abs(traj.q(traj.breakpoints_s).T - Q)))
        if node_err > VIA_REPAIR_TOLERANCE:
            raise SolverError(f"{what}: the exact rollout leaves the solver's nodes by {node_err:.3g} rad "
                              f"(> {VIA_REPAIR_TOLERANCE:g}); the solution is not consistent", status)
        diag = {"solver_status": status, "iterations": iters, "n_nodes_per_phase": self.N,
                "checks_per_interval": self.n_checks, "torque_margin": self.torque_margin,
                "regularization": self.regularization,
                "phase_durations_s": T.ravel().tolist(), "objective": float(sol["f"]),
                "regularization_term": float(sol["f"]) - float(np.sum(T)),
                "max_deviation_m": self.max_deviation_m, "warm_start": source, "rollout_repair_rad_s2": repair,
                "rollout_node_error_rad": node_err, "decision_vector": x}
        if self.constraint_set is ConstraintSet.TORQUE:
            peak = float(np.max(np.abs(V) / np.asarray(self.robot.limits.qd_max_rad_s)[:, None]))
            diag["peak_speed_over_qd_max"] = peak
            diag["speed_cap_active"] = bool(peak > self.speed_cap_factor * (1.0 - 1e-6))
        return Result("casadi", traj, self.constraint_set, Status.OK, self.build_time_s, solve_time,
                          visits_via_points=True, diagnostics=diag)

    def _fixed_end_velocity(self, p: int) -> np.ndarray | None:
        """The joint speed [rad/s] imposed at the end of phase p (rest, a stop, a given via speed), or None."""
        if self.stop_at_via or p == self.P - 1:
            return np.zeros(self.n)
        return None if self.via_velocities is None else self.via_velocities[p + 1].copy()

    def _rollout(self, T: np.ndarray, A: np.ndarray) -> tuple[Trajectory, float]:
        """Exact double-integrator pieces; per phase, A gets the least-norm correction that lands on the via point.

        Returns the trajectory and the largest correction [rad/s^2] (solver round-off, ~1e-9 or less).
        """
        N, n = self.N, self.n
        coeffs, durations, repair = [], [], 0.0
        v0 = np.zeros(n)
        for p in range(self.P):
            h = T[p] / N
            a = A[:, p * N:(p + 1) * N].copy()
            v_end = self._fixed_end_velocity(p)
            # q_N = q_0 + N h v_0 + h^2 sum_k (N - k - 1/2) a_k ;  v_N = v_0 + h sum_k a_k
            w_q = h * h * (N - np.arange(N) - 0.5)
            w_v = np.full(N, h)
            rows = [w_q] if v_end is None else [w_q, w_v]
            M = np.array(rows)
            target_q = self.points[p + 1] - self.points[p] - N * h * v0
            for i in range(n):
                r = [target_q[i] - w_q @ a[i]] + ([] if v_end is None else [v_end[i] - v0[i] - w_v @ a[i]])
                da = M.T @ np.linalg.solve(M @ M.T, np.array(r))
                a[i] += da
                repair = max(repair, float(np.max(np.abs(da))))
            q = self.points[p].copy()
            for k in range(N):
                coeffs.append(np.stack([q, v0, 0.5 * a[:, k]], axis=-1))
                durations.append(h)
                q, v0 = q + h * v0 + 0.5 * h * h * a[:, k], v0 + h * a[:, k]
            if v_end is not None:
                v0 = v_end
            # the next phase starts exactly on its via point (the rolled-out end equals it to round-off)
        breakpoints = np.concatenate([[0.0], np.cumsum(durations)])
        traj = Trajectory(breakpoints, np.array(coeffs), breakpoints[::N].copy(), continuity_order=1)
        return traj, repair


def _check_via_velocities(via_velocities_rad_s, points: np.ndarray, stop_at_via: bool) -> np.ndarray | None:
    """Validate imposed via-point joint speeds [rad/s], shape (n_points, nq), zero at both ends."""
    if via_velocities_rad_s is None:
        return None
    v = np.asarray(via_velocities_rad_s, dtype=float)
    if v.shape != points.shape or not np.all(np.isfinite(v)):
        raise InvalidInputError(f"via_velocities_rad_s must be a finite array of shape {points.shape} (one joint "
                                f"speed vector per via point), got shape {v.shape}")
    if np.any(v[[0, -1]] != 0.0):
        raise InvalidInputError("via_velocities_rad_s: the motion starts and ends at rest; the first and last rows "
                                f"must be zero, got {v[0].tolist()} and {v[-1].tolist()}")
    if stop_at_via:
        raise InvalidInputError("give either stop_at_via or via_velocities_rad_s, not both")
    return v


def _segment_distance_sq(p, a, b):
    """Squared distance [m^2] of a CasADi point from the segment a -> b (C1: clipped projection; a != b)."""
    d = b - a
    L = ca.norm_2(d)
    u = d / L
    r = p - a
    s = ca.dot(r, u)
    perp = r - s * u
    return ca.dot(perp, perp) + ca.fmax(-s, 0) ** 2 + ca.fmax(s - L, 0) ** 2


def _check_points(robot, joint_points) -> np.ndarray:
    pts = np.asarray(joint_points, dtype=float)
    if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] != robot.nq:
        raise InvalidInputError(f"joint_points must have shape (n_points >= 2, {robot.nq}), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InvalidInputError("joint_points must be finite")
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    bad = np.argwhere((pts < lo) | (pts > hi))
    if bad.size:
        k, i = bad[0]
        raise InvalidInputError(f"via point {k + 1}: joint {i + 1} = {pts[k, i]:.4f} rad is outside "
                                f"[{lo[i]:.4f}, {hi[i]:.4f}] rad")
    if np.any(np.all(np.abs(np.diff(pts, axis=0)) < 1e-9, axis=1)):
        raise InvalidInputError("two consecutive via points are identical (a zero-length segment)")
    return pts


def plan_casadi(robot, joint_points, *, constraint_set: ConstraintSet | str = ConstraintSet.TORQUE,
                n_nodes_per_phase: int = DEFAULT_NODES_PER_PHASE, max_deviation_m: float | None = None,
                stop_at_via: bool = False, warm_start: Trajectory | None = None,
                ipopt_options: dict | None = None, **options) -> Result:
    """Fastest trajectory through ``joint_points`` [rad] under the limits (see module docstring).

    Args:
        robot: robot with a ``pin.Model`` (``model``) and optional closed-chain coupling maps.
        joint_points: via points (n_points, nq) [rad]; rest at the first and the last.
        constraint_set: ``torque`` (motor torques and joint positions) or ``torque+speed``.
        n_nodes_per_phase: intervals per segment.
        max_deviation_m: bound on the hand's distance from each straight segment [m] (None: free path).
        stop_at_via: zero joint speed at every via point.
        warm_start: any Trajectory through the same via points (sampled at the nodes).
        ipopt_options: IPOPT options overriding DEFAULT_IPOPT.
        **options: ``checks_per_interval``, ``torque_margin``, ``regularization``, ``speed_cap_factor``,
            ``via_velocities_rad_s`` (joint speeds imposed at the via points, (n_points, nq) [rad/s], zero at
            both ends: the free path with another method's via-point speeds) (see :class:`TimeOptimalProblem`).

    Raises:
        InvalidInputError: bad arguments. SolverError: IPOPT did not succeed (its status is attached).
    """
    problem = TimeOptimalProblem(robot, joint_points, constraint_set=constraint_set,
                                 n_nodes_per_phase=n_nodes_per_phase, max_deviation_m=max_deviation_m,
                                 stop_at_via=stop_at_via, ipopt_options=ipopt_options, **options)
    return problem.solve(warm_start)


def discretisation_study(robot, joint_points, *, n_nodes_per_phase: int = DEFAULT_NODES_PER_PHASE,
                         **kwargs) -> dict:
    """Optima for N and 2N nodes per phase (the 2N problem warm-started from the N solution)."""
    coarse = plan_casadi(robot, joint_points, n_nodes_per_phase=n_nodes_per_phase, **kwargs)
    kwargs = {k: v for k, v in kwargs.items() if k != "warm_start"}
    fine = plan_casadi(robot, joint_points, n_nodes_per_phase=2 * n_nodes_per_phase,
                       warm_start=coarse.trajectory, **kwargs)
    t_n, t_2n = coarse.duration_s, fine.duration_s
    return {"N": n_nodes_per_phase, "T_N_s": t_n, "T_2N_s": t_2n, "difference_s": t_n - t_2n,
            "relative_difference": (t_n - t_2n) / t_2n, "result_N": coarse, "result_2N": fine}
