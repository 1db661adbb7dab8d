"""Full time-optimal trajectory through the via points: multi-phase free-time direct transcription (CasADi).

One phase per segment, each with N intervals of equal length h_p = T_p / N. The transcription is a *triple
integrator* (chosen by measurement, see ``benchmarks/README.md``): the states at the nodes are (q, q_dot,
q_ddot, h) and the control on an interval is a constant jerk j, so q is a piecewise cubic, C2, integrated
exactly (q_{k+1} = q + h v + h^2 a / 2 + h^3 j / 6, ...). The reconstructed trajectory is built from the
solver's own node states and jerks: it *is* the transcribed one, nothing is interpolated.

Stage form (what ``fatrop`` needs, and IPOPT does not mind): the decision vector is [x_0, u_0, x_1, ..., x_K]
with x = (q, v, a, h) and u = (j, dh); h_{k+1} = h_k + dh_k, dh fixed to 0 except on the last interval of a
phase, so each phase keeps one interval length. Variables are scaled (positions by 1 rad, speeds,
accelerations, jerks and interval lengths by the magnitudes of the initial guess, passed as NLP parameters);
constraints are scaled by their limits.

Limits, all imposed so that the reconstructed cubic meets them where they are imposed:

- via points, rest (q_dot = 0 at both ends), optional stops or imposed via speeds: bounds on boundary nodes;
- joint positions: the cubic on an interval lies in the convex hull of its Bernstein coefficients q_k,
  q_k + h v_k / 3, q_{k+1} - h v_{k+1} / 3, q_{k+1}; bounding all four keeps q in its limits everywhere;
- joint speeds (``torque+speed``): q_dot is quadratic; its Bernstein coefficients v_k, v_k + h a_k / 2, v_{k+1}
  are bounded, so the speed limit holds everywhere;
- motor torques (closed chain, symbolic RNEA of :mod:`trajopt.core.robots.symbolic`): at ``checks_per_interval`` equally
  spaced points of every interval (4 by default), its start included, and at the final node; q, q_dot, q_ddot are
  continuous, so the torque is too; between check points the torque bulges (up to 2.2 % with 3 checks, 0.9 % with
  4 at N = 20 under the 3 cm deviation bound), which ``torque_margin`` (0.5 % by default) absorbs;
- hand deviation from the straight segment between the via points: at the same check points.

Objective: sum of the phase durations plus ``regularization / K * sum |h_k j_k / a_scale|^2``, a vanishing
weight on the acceleration change per interval that keeps the light wrist from chattering.

Convergence control (:func:`plan_casadi`): the problem at N is solved, then at 2N warm-started from the N solution
(split exactly: every cubic halves into two cubics, so the guess satisfies the 2N dynamics), and so on until the
relative N-to-2N gap is below ``gap_target`` or 2N would exceed ``max_nodes_per_phase``. The result is the 2N
solution (the smaller T*) with both values in :class:`CasadiDiagnostics`.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from trajopt.core import budget, solver_stop
from trajopt.core import codegen as casadi_codegen
from trajopt.core.errors import (
    BudgetSpentError,
    ConvergenceError,
    InvalidInputError,
    SolverError,
    TrajoptError,
    fmt_number,
    fmt_values,
)
from trajopt.core.joint_points import check_joint_points, check_rest_gravity
from trajopt.core.option_types import describe_value
from trajopt.core.result import ConstraintSet, Result, Status
from trajopt.core.robots.symbolic import SymbolicRobot
from trajopt.core.trajectory import Trajectory
from trajopt.core.validation import MAX_DEVIATION_BOUND_M, segment_deviation_m, slowed_to_pass, validate

from .topp import retime_trajectory

DEFAULT_NODES_PER_PHASE = 10  # first N of the refinement (the 10 -> 20 gap is the first one measured)
DEFAULT_GAP_TARGET = 2e-3  # relative N-to-2N gap at which refinement stops
DEFAULT_MAX_NODES_PER_PHASE = 80  # refinement cap: the finest N solved
DEFAULT_TORQUE_MARGIN = 0.005  # limits tightened 0.5 %: the cubic bulges up to 1.4 % between check points
# re-solves with tightened torque limits when the dense check fails, before the uniform scaling; measured on 4 UR5
# suite tasks at N = 10: scaling alone 1.716 / 1.334 / 1.386 / 1.065 s, one re-solve then scaling 1.781 / 1.351 /
# (failed) / 1.108 s at 2-3x the time, so none by default
DEFAULT_VERIFY_ROUNDS = 0
VERIFY_TARGET_RATIO = 0.998  # a re-solve aims the dense peak torque / limit of each offending motor here
MAX_VERIFY_MARGIN = 0.5  # largest tightening of a torque limit by the verification
# Local margins (``local_margin_rounds``): the torque rows of an interval whose torque bulges past its limit between
# the check points are tightened, that interval and motor only, and the problem is solved again from its solution.
# Measured on the thesis task (torque set, refined to N = 80 from AP case A, margin 0): T* 0.97329 s with a peak of
# 1.0092 at 0.2 ms; one round aimed at 0.998 gave 0.97435 s at 0.9991 (1098 of 1446 interval-motor pairs
# tightened; aimed at 0.999, four rounds and 0.97387 s); the uniform 0.5 % margin gives 0.97577 s at 1.0031
# (benchmarks/README.md, "local torque margins").
# ``retime``: the reported solution's path re-timed time-optimally (TOPP-RA, closed form) on this many grid
# intervals. At N = 10 (the thesis task and 30 suite tasks) the TOPP-RA baseline's 400 left peaks of up to 1.0038 x
# a limit at 1 ms and durations 0.06-0.3 % longer; 1600 peaks of at most 1.0001, in 42-146 ms (benchmarks/README.md)
RETIME_N_GRID = 1600
LOCAL_MARGIN_STEP_S = 2e-4  # [s] sampling of the local check (issue 13's "feasible at 0.2 ms")
LOCAL_MARGIN_MIN_SAMPLES = 8  # at least this many sample steps per interval
# With ``local_deviation_margins`` the same rounds tighten the deviation rows of an interval whose hand distance from
# its segment, sampled as the torque, bulges past the bound between the check points (the distance aimed at
# LOCAL_TARGET_RATIO of the bound; the rows bound the squared distance, so their bound is (1 - margin)^2).
LOCAL_TARGET_RATIO = 0.998  # an offending interval's rows are tightened to aim its peak here
LOCAL_ACCEPT_RATIO = 1.0  # the rounds stop when every interval's peak |torque| / limit is at most this
MAX_LOCAL_MARGIN = 0.5  # largest local tightening of an interval's rows
MAX_LOCAL_MARGIN_ROUNDS = 10
DEFAULT_CHECKS_PER_INTERVAL = 4  # torque / deviation check points per interval (start included; 3 leaves 2.2 % bulges)
# largest transcription accepted: N = 160 took 163 s per solve on the thesis task (benchmarks/README.md), so 1000 is
# hours; more than 32 checks per interval make the stage function's code too large to compile in reasonable time
MAX_NODES_PER_PHASE, MAX_CHECKS_PER_INTERVAL = 1000, 32
GUESS_SPEED_FACTOR = 1.875  # peak / mean speed of a quintic rest-to-rest profile: guess T = factor |dq| / qd_max
MIN_PHASE_S, MAX_PHASE_S = 1e-3, 60.0  # [s] bounds of every phase duration
TORQUE_ONLY_SPEED_CAP_FACTOR = np.inf  # optional cap = factor x qd_max under ``torque`` (none by default)
DEFAULT_REGULARIZATION = 1e-6  # [s] weight of sum |h j / a_scale|^2 / K (vanishes as N grows)
# largest acceptable gap of the integrated jerks at a node (the dynamics' defect), relative to each state row's scale
# (the guess's magnitude, at least 1 rad, rad/s, rad/s^2): IPOPT's constr_viol_tol (1e-9) holds on the scaled gaps, so
# on a Panda's accelerations (scales ~1e3 rad/s^2) a converged solve has physical gaps of 1e-6 and more; an absolute
# 1e-6 refused 24 converged UR5 / Panda suite solves (Solve_Succeeded, gaps 1.1-2.3e-6 rad/s^2)
KNOT_JUMP_TOLERANCE = 1e-6
SCALE_FLOOR = 1e-3  # smallest variable scale, relative to the largest of its kind
SOLVERS = ("ipopt", "fatrop")
# the stage function and its derivatives as compiled C (casadi_codegen; about 8x faster solves, same iterates), when
# a C compiler is found; "vm": CasADi's virtual machine
DEFAULT_STAGE_CODE = "auto"
HESSIANS = ("exact", "limited-memory")
# IPOPT's "acceptable" exit is taken as success (its status is in the diagnostics); the constraint tolerance
# stays tight. mu_strategy adaptive and the variable scaling are what make the cubic transcription converge fast.
# mumps_pivot_order 6 (QAMD) instead of MUMPS's automatic choice: the same iterates, and the N = 80 thesis solve in
# 12.1 s instead of 16.5 s (98 iterations; AMD 12.1 s, PORD 14.5 s, AMF 16.8 s; benchmarks/README.md).
WALL_TIME_STATUS = "Maximum_WallTime_Exceeded"  # IPOPT's max_wall_time was reached (not_converged)
ITERATION_CAP_STATUS = "Maximum_Iterations_Exceeded"  # IPOPT's max_iter was reached (not_converged)
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Success")
DEFAULT_IPOPT = {"tol": 1e-8, "constr_viol_tol": 1e-9, "acceptable_tol": 1e-6, "acceptable_constr_viol_tol": 1e-8,
                 "acceptable_dual_inf_tol": 1e-4, "acceptable_compl_inf_tol": 1e-6, "max_iter": 3000,
                 "print_level": 0, "sb": "yes", "linear_solver": "mumps", "mu_strategy": "adaptive",
                 "mumps_pivot_order": 6}
# refined solves start from an exactly split, feasible solution: small bound pushes keep IPOPT near it (N = 80
# thesis solve: 98 iterations, 116 without these options; mu_init 1e-3 to 1e-6 gave the same 98 under adaptive mu)
WARM_IPOPT = {"mu_init": 1e-4, "warm_start_init_point": "yes", "warm_start_bound_push": 1e-6,
              "warm_start_slack_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6}
DEFAULT_FATROP = {"tol": 1e-8, "constr_viol_tol": 1e-9, "max_iter": 3000,
                  "print_level": 0}


@dataclass
class CasadiDiagnostics:
    """What a CasADi solve reports.

    Attributes:
        solver: ``ipopt`` or ``fatrop`` and the Hessian (``exact`` / ``limited-memory``).
        solver_status: the NLP solver's return status.
        iterations: NLP iterations of the reported (finest) solve.
        n_nodes_per_phase: N of the finest solve (the reported trajectory).
        t_star_n_s: T* at N / 2 nodes per phase [s] (NaN without refinement).
        t_star_2n_s: T* at N nodes per phase [s] (the reported duration).
        gap: (t_star_n_s - t_star_2n_s) / t_star_2n_s (NaN without refinement).
        converged: gap below the target (False when refinement stopped at the cap, by the budget, or is off).
        refinement_stopped: why the refinement stopped before its gap target and its cap (the wall-time budget of a
            suite job ran out at the finer level: the reported solve is the coarser one), else "".
        refinement: (N, T* [s], iterations, solve time [s]) of every solve in order.
        phase_durations_s: segment durations of the reported trajectory [s].
        objective: final objective (duration plus regularisation) [s].
        regularization_term: objective minus duration [s].
        warm_start: what the first solve started from.
        warm_first_solve: the first solve ran with IPOPT's warm-start settings (``WARM_IPOPT``).
        knot_jump: largest gap of (q, q_dot, q_ddot) between consecutive pieces (solver round-off).
        knot_jump_relative: the same gaps over each state row's scale (at least 1), the consistency check's
            measure (``KNOT_JUMP_TOLERANCE``).
        peak_speed_over_qd_max: peak node speed / qd_max (``torque`` set only; NaN otherwise).
        checks_per_interval, torque_margin, regularization, max_deviation_m: the transcription's settings
            (``torque_margin``: the largest of the per-motor margins of the reported solve).
        torque_margins: per-motor margins [fraction of the limit] of the reported solve.
        verify_rounds: re-solves with tightened margins after the dense check (0: the first solution passed).
        dense_peak_torque_ratio: peak |motor torque| / limit of the reported trajectory at the validator's
            sampling.
        time_scale: factor by which the solution was slowed uniformly to pass the validator after the re-solves
            (1: it passed as solved).
        local_margin_rounds: re-solves with local margins (``local_margin_rounds`` of :func:`plan_casadi`) done.
        local_peak_torque_ratio: peak |motor torque| / limit at ``LOCAL_MARGIN_STEP_S`` sampling of the solution
            before the local rounds, then after them (NaN, NaN without them).
        local_margin_pairs: (interval, motor) pairs whose torque rows the local rounds tightened.
        local_margin_max: the largest local tightening [fraction of the limit].
        local_margin_solve_s: compute time of the local rounds' re-solves [s] (in ``solve_time_s`` too).
        local_peak_deviation_ratio: with ``local_deviation_margins``, the peak hand distance from its segment / the
            bound at ``LOCAL_MARGIN_STEP_S`` sampling before the local rounds, then after them (NaN, NaN otherwise).
        local_deviation_intervals: intervals whose deviation rows the local rounds tightened.
        retime: with ``retime``, what the re-timing of the solution's path did: ``kept`` (the reported trajectory is
            the re-timed one) or ``not kept: <why>``; "" without it.
        transcription_duration_s: with ``retime``, the duration of the transcription's solution (after the
            validator's check and any uniform scaling) [s], which ``t_star_2n_s`` and ``gap`` still describe; NaN
            without it.
        retime_time_s: compute time of the re-timing and its check [s] (in ``solve_time_s`` too).
        decision_vector: the solver's final (scaled) decision vector.
        node_states: physical (X (nx, K + 1), U (nu, K)) of the solution, for refinement and warm starts.
        stage_code: how the stage function ran: ``compiled`` (:mod:`trajopt.core.codegen`) or ``vm``.
    """

    solver: str
    solver_status: str
    iterations: int
    n_nodes_per_phase: int
    t_star_n_s: float
    t_star_2n_s: float
    gap: float
    converged: bool
    refinement_stopped: str = ""
    refinement: list = field(default_factory=list)
    phase_durations_s: list = field(default_factory=list)
    objective: float = float("nan")
    regularization_term: float = float("nan")
    warm_start: str = ""
    warm_first_solve: bool = False
    knot_jump: float = 0.0
    knot_jump_relative: float = 0.0
    peak_speed_over_qd_max: float = float("nan")
    checks_per_interval: int = DEFAULT_CHECKS_PER_INTERVAL
    torque_margin: float = 0.0
    regularization: float = DEFAULT_REGULARIZATION
    max_deviation_m: float | None = None
    decision_vector: np.ndarray | None = None
    node_states: tuple | None = None
    torque_margins: list = field(default_factory=list)
    verify_rounds: int = 0
    dense_peak_torque_ratio: float = float("nan")
    time_scale: float = 1.0
    stage_code: str = "vm"
    local_margin_rounds: int = 0
    local_peak_torque_ratio: tuple = (float("nan"), float("nan"))
    local_margin_pairs: int = 0
    local_margin_max: float = 0.0
    local_margin_solve_s: float = 0.0
    local_peak_deviation_ratio: tuple = (float("nan"), float("nan"))
    local_deviation_intervals: int = 0
    retime: str = ""
    transcription_duration_s: float = float("nan")
    retime_time_s: float = 0.0
    _duals: tuple | None = None  # (variable scale, lam_x, lam_g) of the solve, for a warm re-solve
    _interval_margins: np.ndarray | None = None  # the local margins (K + 1, n) the solve ran with
    _deviation_margins: np.ndarray | None = None  # the local deviation margins (K,) the solve ran with


class TimeOptimalProblem:
    """The transcribed NLP for one robot, via-point list, N and option set; build once, solve many times."""

    def __init__(self, robot, joint_points, *, constraint_set: ConstraintSet | str = ConstraintSet.TORQUE,
                 n_nodes_per_phase: int = DEFAULT_NODES_PER_PHASE, max_deviation_m: float | None = None,
                 stop_at_via: bool = False, checks_per_interval: int = DEFAULT_CHECKS_PER_INTERVAL,
                 torque_margin: float = DEFAULT_TORQUE_MARGIN, speed_cap_factor: float = TORQUE_ONLY_SPEED_CAP_FACTOR,
                 regularization: float = DEFAULT_REGULARIZATION, solver: str = "ipopt", hessian: str = "exact",
                 solver_options: dict | None = None, ipopt_options: dict | None = None,
                 via_velocities_rad_s=None, symbolic: SymbolicRobot | None = None, expand: bool = False,
                 stage_code: str = DEFAULT_STAGE_CODE):
        t0 = time.perf_counter()
        self.robot = robot
        self.points = _check_points(robot, joint_points)
        self.via_velocities = _check_via_velocities(via_velocities_rad_s, self.points, stop_at_via)
        try:
            self.constraint_set = ConstraintSet(constraint_set)
        except ValueError:
            raise InvalidInputError(f"constraint_set must be one of {[c.value for c in ConstraintSet]}, got "
                                    f"{constraint_set!r}") from None
        check_transcription(n_nodes_per_phase, checks_per_interval, max_deviation_m, torque_margin, solver, hessian)
        # at rest at the ends (and at every via point with stop_at_via): IPOPT would end Infeasible_Problem_Detected
        check_rest_gravity(robot, self.points, who="casadi", torque_margin=torque_margin,
                           rest_points=range(len(self.points)) if stop_at_via else None)
        if not speed_cap_factor >= 1.0:
            raise InvalidInputError(f"speed_cap_factor must be >= 1 (or inf), got {fmt_number(speed_cap_factor)}")
        if not (np.isfinite(regularization) and regularization >= 0):
            raise InvalidInputError(f"regularization must be >= 0, got {fmt_number(regularization)}")
        self.speed_cap_factor, self.regularization = float(speed_cap_factor), float(regularization)
        self.N, self.P, self.n = int(n_nodes_per_phase), len(self.points) - 1, robot.nq
        self.K = self.P * self.N
        self.n_checks = int(checks_per_interval)
        self.max_deviation_m, self.stop_at_via, self.torque_margin = max_deviation_m, bool(stop_at_via), torque_margin
        self.solver_name, self.hessian = solver, hessian
        casadi_codegen.resolve_stage_code(stage_code)  # checks the option
        self.expand, self.stage_code_option = bool(expand), stage_code
        base = DEFAULT_IPOPT if solver == "ipopt" else DEFAULT_FATROP
        self.solver_options = {**base, **(ipopt_options or {}), **(solver_options or {})}
        if hessian == "limited-memory":
            self.solver_options["hessian_approximation"] = "limited-memory"
        self._sym = symbolic if symbolic is not None else SymbolicRobot(robot)
        if max_deviation_m is not None and self._sym.hand_position is None:
            raise InvalidInputError(f"{robot.name}: max_deviation_m needs a hand frame (hand_frame_id)")
        self.nx, self.nu = 3 * self.n + 1, self.n + 1
        self._build()
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ layout
    def split(self, w: np.ndarray, scale: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(X (nx, K + 1), U (nu, K)) in physical units from a decision vector (scaled by ``scale``)."""
        nx, nu, K = self.nx, self.nu, self.K
        w = np.asarray(w, dtype=float).ravel()
        S = np.ones(nx + nu) if scale is None else scale
        body = w[:K * (nx + nu)].reshape(K, nx + nu).T * S[:, None]
        X = np.hstack([body[:nx], (w[K * (nx + nu):] * S[:nx])[:, None]])
        return X, body[nx:]

    def pack(self, X: np.ndarray, U: np.ndarray, scale: np.ndarray) -> np.ndarray:
        """Decision vector (scaled) from physical X (nx, K + 1) and U (nu, K)."""
        body = np.vstack([X[:, :-1], U]) / scale[:, None]
        return np.concatenate([body.T.ravel(), X[:, -1] / scale[:self.nx]])

    def _stage_function(self) -> ca.Function:
        """SX function of one interval in physical units: (x, u, segment ends e0, e1) -> [x_next; path values].

        x_next is the exact integration of the cubic; the path values are, in the order of the bounds, the two
        inner Bernstein coefficients of q [rad], under ``torque+speed`` the inner one of q_dot [rad/s], then per
        check point the motor torques [N m] and, with a deviation bound, the squared hand distance from the
        segment [m^2]. The variable scaling and every limit are applied outside (:meth:`_stage_row_scale`), so
        the function depends only on the robot's dynamics and the transcription's structure: one compiled
        library (:mod:`trajopt.core.codegen`) serves every task, limit and bound.
        """
        n = self.n
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu)
        e0, e1 = ca.SX.sym("e0", 3), ca.SX.sym("e1", 3)
        q, v, a, h = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n]
        j, dh = u[:n], u[n]
        nxt = ca.vertcat(q + h * v + h ** 2 / 2 * a + h ** 3 / 6 * j, v + h * a + h ** 2 / 2 * j, a + h * j, h + dh)
        path = [q + h * v / 3, q + 2 * h * v / 3 + h ** 2 * a / 6]
        if self.constraint_set is ConstraintSet.TORQUE_SPEED:
            path.append(v + h * a / 2)
        for f in np.arange(self.n_checks) / self.n_checks:
            s = f * h
            qs, vs, as_ = q + s * v + s * s / 2 * a + s ** 3 / 6 * j, v + s * a + s * s / 2 * j, a + s * j
            path.append(self._sym.inverse_dynamics(qs, vs, as_))
            if self.max_deviation_m is not None:
                path.append(_segment_distance_sq(self._sym.hand_position(qs), e0, e1))
        name = f"stage_{_safe_name(self.robot.name)}_{self.n_checks}"
        return ca.Function(name, [x, u, e0, e1], [ca.vertcat(nxt, *path)])

    def _stage_row_scale(self, tau_inv: ca.MX) -> ca.MX:
        """Per path row of the stage function, the factor that scales it to its bound of ``_stage_bounds``."""
        rows = [ca.MX.ones(2 * self.n)]
        if self.constraint_set is ConstraintSet.TORQUE_SPEED:
            rows.append(ca.MX(ca.DM(1.0 / np.asarray(self.robot.limits.qd_max_rad_s, dtype=float))))
        for _ in range(self.n_checks):
            rows.append(tau_inv)
            if self.max_deviation_m is not None:
                rows.append(ca.MX(1.0 / self.max_deviation_m ** 2))
        return ca.vertcat(*rows)

    def _stage_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lim = self.robot.limits
        lo = [np.zeros(self.nx), lim.q_lower_rad, lim.q_lower_rad]
        hi = [np.zeros(self.nx), lim.q_upper_rad, lim.q_upper_rad]
        if self.constraint_set is ConstraintSet.TORQUE_SPEED:
            lo.append(-np.ones(self.n))
            hi.append(np.ones(self.n))
        for _ in range(self.n_checks):
            lo.append(-np.ones(self.n))
            hi.append(np.ones(self.n))
            if self.max_deviation_m is not None:
                lo.append([-np.inf])
                hi.append([1.0])
        return np.concatenate(lo).astype(float), np.concatenate(hi).astype(float)

    def _build(self):
        """One stage function mapped over the K intervals, the final node's torque, and the solver."""
        n, K, nx, nu = self.n, self.K, self.nx, self.nu
        w = ca.MX.sym("w", K * (nx + nu) + nx)
        S = ca.MX.sym("scale", nx + nu)
        TI = ca.MX.sym("tau_inv", n)
        body = ca.reshape(w[:K * (nx + nu)], nx + nu, K)
        Xs = ca.horzcat(body[:nx, :], w[K * (nx + nu):])  # scaled states (the decision variables)
        X = Xs * ca.repmat(S[:nx], 1, K + 1)
        U = body[nx:, :] * ca.repmat(S[nx:], 1, K)
        ends = (self.robot.hand_positions(self.points).T if self.max_deviation_m is not None
                else np.zeros((3, self.P + 1)))
        E0, E1 = np.repeat(ends[:, :-1], self.N, axis=1), np.repeat(ends[:, 1:], self.N, axis=1)
        stage = self._stage_function()
        self.stage_code = self._resolved_stage_code()
        self.stage_library: Path | None = None
        self.stage_compiled_now = False  # True when this build compiled the library (not taken from the cache)
        if self.stage_code == "compiled":
            stage, self.stage_library, self.stage_compiled_now = casadi_codegen.compiled(stage)
        G = stage.map(K)(X[:, :-1], U, E0, E1)
        gap = Xs[:, 1:] - G[:nx, :] / ca.repmat(S[:nx], 1, K)
        path = G[nx:, :] * ca.repmat(self._stage_row_scale(TI), 1, K)
        xK = X[:, -1]
        tau_K = self._sym.inverse_dynamics(xK[:n], xK[n:2 * n], xK[2 * n:3 * n])
        g = ca.vertcat(ca.vec(ca.vertcat(gap, path)), tau_K * TI)
        lo, hi = self._stage_bounds()
        self._lbg = np.concatenate([np.tile(lo, K), -np.ones(n)])
        self._ubg = np.concatenate([np.tile(hi, K), np.ones(n)])
        Xh = X[:, :-1]
        f = ca.sum2(Xh[3 * n, :])
        if self.regularization > 0:
            jerk_step = ca.repmat(Xh[3 * n, :], n, 1) * U[:n, :] / ca.repmat(S[2 * n:3 * n], 1, K)
            f = f + self.regularization / K * ca.sumsqr(jerk_step)
        nlp = {"x": w, "p": ca.vertcat(S, TI), "f": f, "g": g}
        expand = self.expand and self.stage_code == "vm"
        # a suite job's budget (core.budget), read after the stage's compilation: IPOPT stops at what is left
        self.wall_time_budget_s = budget.remaining_s() if self.solver_name == "ipopt" else None
        if self.wall_time_budget_s is not None and "max_wall_time" not in self.solver_options:
            self.solver_options["max_wall_time"] = self.wall_time_budget_s
        if self.solver_name == "ipopt":
            opts = {"ipopt": self.solver_options, "print_time": False, "expand": expand}
            # SIGINT / SIGTERM stop IPOPT at its next iteration (trajopt.core.solver_stop)
            # (held by the problem: CasADi keeps no reference to the Python callback object)
            self._stop_options = solver_stop.stop_options("time_optimal", w.numel(), g.numel(),
                                                          S.numel() + TI.numel())
            opts |= self._stop_options
        else:
            opts = {"fatrop": self.solver_options, "print_time": False, "expand": expand,
                    "structure_detection": "auto", "equality": list(self._lbg == self._ubg)}
        self._solver = ca.nlpsol("time_optimal", self.solver_name, nlp, opts)
        self._x_bounds, self._u_bounds = self._variable_bounds()

    def _resolved_stage_code(self) -> str:
        """``compiled`` or ``vm`` from the ``stage_code`` option (:func:`trajopt.core.codegen.resolve_stage_code`)."""
        if self.expand:  # expansion to SX needs the stage as SX
            if self.stage_code_option == "compiled":
                raise InvalidInputError("expand = True needs stage_code = 'vm' (a compiled stage is not SX)")
            return "vm"
        return casadi_codegen.resolve_stage_code(self.stage_code_option)

    def _variable_bounds(self) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """Physical bounds ((X_lo, X_hi), (U_lo, U_hi))."""
        P, N, n, K = self.P, self.N, self.n, self.K
        lim = self.robot.limits
        vmax = np.asarray(lim.qd_max_rad_s) * (1.0 if self.constraint_set is ConstraintSet.TORQUE_SPEED
                                               else self.speed_cap_factor)
        Xl = np.vstack([np.tile(lim.q_lower_rad[:, None], K + 1), np.tile(-vmax[:, None], K + 1),
                        np.full((n, K + 1), -np.inf), np.full((1, K + 1), MIN_PHASE_S / N)])
        Xu = np.vstack([np.tile(lim.q_upper_rad[:, None], K + 1), np.tile(vmax[:, None], K + 1),
                        np.full((n, K + 1), np.inf), np.full((1, K + 1), MAX_PHASE_S / N)])
        for p in range(P + 1):
            Xl[:n, p * N] = Xu[:n, p * N] = self.points[p]
        for k in ([0, K] if not self.stop_at_via else [p * N for p in range(P + 1)]):
            Xl[n:2 * n, k] = Xu[n:2 * n, k] = 0.0
        if self.via_velocities is not None:
            for p in range(1, P):
                Xl[n:2 * n, p * N] = Xu[n:2 * n, p * N] = self.via_velocities[p]
        Ul = np.vstack([np.full((n, K), -np.inf), np.zeros((1, K))])
        Uu = np.vstack([np.full((n, K), np.inf), np.zeros((1, K))])
        for p in range(1, P):
            Ul[n, p * N - 1], Uu[n, p * N - 1] = -np.inf, np.inf  # the interval length changes between phases
        return (Xl, Xu), (Ul, Uu)

    # ------------------------------------------------------------------ initial guesses
    def _states_at(self, T: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """X, U from phase durations and node samples (q, v, a of shape (n, K + 1)); jerk by differences."""
        h = np.repeat(T / self.N, self.N)
        hK = np.append(h, h[-1])
        X = np.vstack([q, v, a, hK[None, :]])
        U = np.vstack([np.diff(a, axis=1) / h[None, :], np.diff(hK)[None, :]])
        return X, U

    def default_guess(self) -> tuple[np.ndarray, np.ndarray]:
        """Quintic rest-to-rest joint interpolation per phase, durations from the speed limits."""
        lim = self.robot.limits
        dq = np.abs(np.diff(self.points, axis=0))
        T = np.maximum(GUESS_SPEED_FACTOR * np.max(dq / lim.qd_max_rad_s, axis=1), 0.1)
        s = np.linspace(0.0, 1.0, self.N + 1)
        b0, b1 = 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4
        b2 = 60 * s - 180 * s**2 + 120 * s**3
        q, v, a = [self.points[0][:, None]], [np.zeros((self.n, 1))], [np.zeros((self.n, 1))]
        for p in range(self.P):
            d = (self.points[p + 1] - self.points[p])[:, None]
            q.append(self.points[p][:, None] + d * b0[None, 1:])
            v.append(d * b1[None, 1:] / T[p])
            a.append(d * b2[None, 1:] / T[p] ** 2)
        return self._states_at(T, np.hstack(q), np.hstack(v), np.hstack(a))

    def guess_from(self, trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
        """Sample any trajectory through the same via points at the nodes (phase durations from its via times).

        Under ``torque+speed`` a guess faster than the speed limits is slowed down uniformly until its node
        speeds respect them (slowing keeps gravity torques and divides velocity torques by c^2).
        """
        vt = np.asarray(trajectory.via_times_s, dtype=float)
        if len(vt) != self.P + 1 or np.any(np.diff(vt) <= 0) or trajectory.n_joints != self.n:
            raise InvalidInputError(f"warm start: need {self.P + 1} increasing via times and {self.n} joints, got "
                                    f"via times {vt.tolist()} and {trajectory.n_joints} joints")
        T = np.diff(vt)
        # node times just inside each phase (left side at a via point) so one-sided derivatives stay in the phase
        t = np.concatenate([[vt[0]]] + [vt[p] + T[p] * np.arange(1, self.N + 1) / self.N for p in range(self.P)])
        q, v, a = trajectory.q(t).T, trajectory.qd(t).T, trajectory.qdd(t).T
        vmax = self._x_bounds[1][self.n:2 * self.n]
        c = max(1.0, float(np.max(np.abs(v) / np.where(vmax > 0, vmax, np.inf))))
        return self._states_at(c * T, q, v / c, a / c ** 2)

    def refine_from(self, coarse: TimeOptimalProblem, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact split of a coarse solution (N / 2 nodes per phase) into this problem's 2x finer nodes."""
        if coarse.N * 2 != self.N or coarse.P != self.P:
            raise InvalidInputError(f"refine_from: need a coarse problem with N = {self.N // 2}, got N = {coarse.N}")
        n, K = self.n, self.K
        Xf = np.empty((self.nx, K + 1))
        Xf[:, ::2] = X
        q, v, a, h = X[:n, :-1], X[n:2 * n, :-1], X[2 * n:3 * n, :-1], X[3 * n, :-1] / 2
        j = U[:n]
        Xf[:n, 1::2] = q + h * v + h ** 2 / 2 * a + h ** 3 / 6 * j
        Xf[n:2 * n, 1::2] = v + h * a + h ** 2 / 2 * j
        Xf[2 * n:3 * n, 1::2] = a + h * j
        Xf[3 * n, :] = np.append(np.repeat(h, 2), h[-1])
        Uf = np.vstack([np.repeat(j, 2, axis=1), np.diff(Xf[3 * n])[None, :]])
        return Xf, Uf

    def scale_of(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Variable scales (nx + nu,): 1 rad for q, the guess's largest magnitude per row for the others."""
        n = self.n
        mag = np.concatenate([np.max(np.abs(X), axis=1), np.max(np.abs(U), axis=1)])
        S = np.ones(self.nx + self.nu)
        for rows in (slice(n, 2 * n), slice(2 * n, 3 * n), slice(3 * n + 1, 4 * n + 1)):
            m = mag[rows]
            S[rows] = np.maximum(m, SCALE_FLOOR * max(float(np.max(m)), 1e-12))
        S[3 * n] = S[4 * n + 1] = max(mag[3 * n], 1e-6)
        return S

    # ------------------------------------------------------------------ solve
    def torque_rows(self) -> np.ndarray:
        """Indices (K + 1, checks, n) of the motor torque rows in the constraint vector.

        ``[k, c, i]`` is motor i at check point c of interval k; k = K is the final node (its one row repeated over c).
        """
        n, K = self.n, self.K
        block = len(self._stage_bounds()[0])  # rows per interval: the gaps, then the path rows
        first = self.nx + 2 * n + (n if self.constraint_set is ConstraintSet.TORQUE_SPEED else 0)
        per_check = n + (1 if self.max_deviation_m is not None else 0)
        rows = np.empty((K + 1, self.n_checks, n), dtype=int)
        c = np.arange(self.n_checks)[:, None] * per_check + np.arange(n)[None, :]
        rows[:K] = np.arange(K)[:, None, None] * block + first + c[None]
        rows[K] = K * block + np.arange(n)[None, :]
        return rows

    def deviation_rows(self) -> np.ndarray:
        """Indices (K, checks) of the deviation rows (squared hand distance / bound^2) in the constraint vector.

        ``[k, c]`` is check point c of interval k. Raises InvalidInputError without a deviation bound.
        """
        if self.max_deviation_m is None:
            raise InvalidInputError("deviation rows need max_deviation_m")
        return self.torque_rows()[:self.K, :, 0] + self.n

    def interval_deviation_ratios(self, trajectory: Trajectory, step_s: float = LOCAL_MARGIN_STEP_S) -> np.ndarray:
        """Peak hand distance from its segment / ``max_deviation_m``, (K,), of each piece of ``trajectory``.

        Sampled as :func:`interval_peak_ratios`; piece k belongs to segment k // N (the transcription's phases).
        """
        if self.max_deviation_m is None:
            raise InvalidInputError("deviation ratios need max_deviation_m")
        t, m = _piece_samples(trajectory, step_s)
        xyz = self.robot.hand_positions(trajectory.q(t)).reshape(self.K, m + 1, 3)
        ends = self.robot.hand_positions(self.points)
        out = np.empty(self.K)
        for p in range(self.P):
            pieces = xyz[p * self.N:(p + 1) * self.N].reshape(-1, 3)
            dist = segment_deviation_m(pieces, ends[p], ends[p + 1]).reshape(self.N, m + 1)
            out[p * self.N:(p + 1) * self.N] = dist.max(axis=1) / self.max_deviation_m
        return out

    def solve(self, warm_start: Trajectory | tuple | None = None, torque_margins=None, *,
              interval_margins: np.ndarray | None = None, duals: tuple | None = None,
              deviation_margins: np.ndarray | None = None) -> Result:
        """Solve from the default guess, a Trajectory, or physical (X, U); raise SolverError on failure.

        ``torque_margins``: per-motor fractions (n,) by which the torque limits are tightened in this solve
        (default: ``torque_margin`` for every motor); a parameter of the NLP, so no rebuild.
        ``interval_margins``: fractions (K + 1, n) by which the torque rows of each interval (all its check points;
        the last row is the final node) are tightened further, motor by motor (the local margins).
        ``deviation_margins``: fractions (K,) of the deviation bound by which the hand distance of each interval's
        check points and of its end node (the next interval's first check point) is kept further inside it (the
        rows, the squared distance over the bound's square, then have the bound (1 - margin)^2; a node shared by
        two intervals takes the larger margin). The hand's distance bulges most between an interval's last check
        point and its end node (at 0.89-0.91 of the interval on the thesis task at N = 10, 3 cm), where the
        interval's own check points hold it poorly: tightened alone, the peak fell by 0.2-0.5 of the margin added.
        ``duals``: the ``_duals`` of a previous solve's diagnostics (its variable scale and multipliers), reused as
        IPOPT's warm start; used with IPOPT's ``warm_start_init_point`` (``WARM_IPOPT``).
        """
        margins = np.broadcast_to(np.asarray(self.torque_margin if torque_margins is None else torque_margins,
                                             dtype=float), (self.n,)).copy()
        if not np.all((margins >= 0.0) & (margins < 1.0)):
            raise InvalidInputError(f"torque margins must be in [0, 1), got {margins.tolist()}")
        tau_inv = 1.0 / (np.asarray(self.robot.limits.tau_max_nm, dtype=float) * (1.0 - margins))
        if warm_start is None:
            (X0, U0), source = self.default_guess(), "quintic guess"
        elif isinstance(warm_start, Trajectory):
            (X0, U0), source = self.guess_from(warm_start), "trajectory"
        else:
            X0, U0 = (np.asarray(y, dtype=float) for y in warm_start)
            source = "states"
            if X0.shape != (self.nx, self.K + 1) or U0.shape != (self.nu, self.K):
                raise InvalidInputError(f"warm start states must have shapes {(self.nx, self.K + 1)} and "
                                        f"{(self.nu, self.K)}, got {X0.shape} and {U0.shape}")
        (Xl, Xu), (Ul, Uu) = self._x_bounds, self._u_bounds
        X0, U0 = np.clip(X0, Xl, Xu), np.clip(U0, Ul, Uu)
        S = self.scale_of(X0, U0) if duals is None else np.asarray(duals[0], dtype=float)
        lbx, ubx, x0 = self.pack(Xl, Ul, S), self.pack(Xu, Uu, S), self.pack(X0, U0, S)
        lbg, ubg = self._lbg, self._ubg
        if interval_margins is not None:
            m = np.asarray(interval_margins, dtype=float)
            if m.shape != (self.K + 1, self.n) or not np.all((m >= 0.0) & (m < 1.0)):
                raise InvalidInputError(f"interval margins must have shape {(self.K + 1, self.n)} and lie in [0, 1)")
            rows = self.torque_rows()
            factor = np.broadcast_to((1.0 - m)[:, None, :], rows.shape)
            lbg, ubg = lbg.copy(), ubg.copy()
            lbg[rows], ubg[rows] = self._lbg[rows] * factor, self._ubg[rows] * factor
        if deviation_margins is not None:
            dm = np.asarray(deviation_margins, dtype=float)
            if self.max_deviation_m is None:
                raise InvalidInputError("deviation margins need max_deviation_m")
            if dm.shape != (self.K,) or not np.all((dm >= 0.0) & (dm < 1.0)):
                raise InvalidInputError(f"deviation margins must have shape {(self.K,)} and lie in [0, 1)")
            rows = self.deviation_rows()
            per_check = np.repeat(dm[:, None], self.n_checks, axis=1)
            per_check[1:, 0] = np.maximum(dm[1:], dm[:-1])  # the node that ends interval k - 1 and starts k
            ubg = ubg.copy()
            ubg[rows] = self._ubg[rows] * (1.0 - per_check) ** 2
        warm: dict = {} if duals is None else {"lam_x0": duals[1], "lam_g0": duals[2]}
        t0 = time.perf_counter()
        sol = self._solver(x0=x0, p=np.concatenate([S, tau_inv]), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **warm)
        solve_time = time.perf_counter() - t0
        stats = self._solver.stats()
        status = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", -1))
        what = (f"casadi time-optimal ({self.constraint_set.value}, N = {self.N}, stop_at_via = {self.stop_at_via}, "
                f"max_deviation_m = {self.max_deviation_m}, {self.solver_name})")
        solver_stop.raise_if_interrupted(what)
        if status == WALL_TIME_STATUS:
            raise BudgetSpentError(f"{what}: IPOPT stopped at its wall-time limit of "
                                   f"{fmt_number(self.solver_options.get('max_wall_time'))} s (the job's budget, "
                                   f"settings.timeout_s) after {iters} iterations; give the job more time or fewer "
                                   "nodes per phase")
        if status == ITERATION_CAP_STATUS:  # an iteration cap is a non-convergence, not a verdict on the limits
            raise ConvergenceError(f"{what}: IPOPT stopped at its iteration cap of "
                                   f"{fmt_number(self.solver_options.get('max_iter'))} from the {source} "
                                   f"[solver status: {status}]; raise max_iter (ipopt_options), use fewer nodes per "
                                   "phase, or start from another trajectory")
        if status not in SUCCESS_STATUSES and not stats.get("success", False):
            raise SolverError(f"{what}: the NLP solver failed after {iters} iterations from the {source}; check "
                              "that the limits admit a motion through the via points (e.g. torque limits above "
                              "gravity)", status)
        w = np.array(sol["x"]).ravel()
        X, U = self.split(w, S)
        defects = np.abs(self._defects(X, U))
        traj, jump = self._hermite_trajectory(X), float(np.max(defects))
        relative = float(np.max(defects / np.maximum(S[:3 * self.n], 1.0)[:, None]))
        if relative > KNOT_JUMP_TOLERANCE:
            raise SolverError(f"{what}: consecutive pieces differ by {jump:.3g} at a node ({relative:.3g} of the "
                              f"state's scale, > {KNOT_JUMP_TOLERANCE:g}); the solution is not consistent", status)
        T = X[3 * self.n, :-1].reshape(self.P, self.N).sum(axis=1)
        peak = float("nan")
        if self.constraint_set is ConstraintSet.TORQUE:
            peak = float(np.max(np.abs(X[self.n:2 * self.n]) / np.asarray(self.robot.limits.qd_max_rad_s)[:, None]))
        diag = CasadiDiagnostics(
            solver=f"{self.solver_name}/{self.hessian}", solver_status=status, iterations=iters,
            n_nodes_per_phase=self.N, t_star_n_s=float("nan"), t_star_2n_s=traj.duration_s, gap=float("nan"),
            converged=False, refinement=[(self.N, traj.duration_s, iters, solve_time)],
            phase_durations_s=T.tolist(), objective=float(sol["f"]),
            regularization_term=float(sol["f"]) - float(np.sum(T)), warm_start=source, knot_jump=jump,
            knot_jump_relative=relative,
            peak_speed_over_qd_max=peak, checks_per_interval=self.n_checks, torque_margin=float(np.max(margins)),
            regularization=self.regularization, max_deviation_m=self.max_deviation_m, decision_vector=w,
            torque_margins=margins.tolist(), stage_code=self.stage_code)
        diag.node_states = (X, U)
        diag._duals = (S, np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        return Result("casadi", traj, self.constraint_set, Status.OK, self.build_time_s, solve_time,
                      visits_via_points=True, diagnostics=diag)

    def _defects(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """(q, q_dot, q_ddot) integrated over each interval with its jerk, minus the next node's (3 n, K)."""
        n = self.n
        q, v, a, h, j = X[:n, :-1], X[n:2 * n, :-1], X[2 * n:3 * n, :-1], X[3 * n, :-1], U[:n]
        ends = np.vstack([q + h * v + h ** 2 / 2 * a + h ** 3 / 6 * j, v + h * a + h ** 2 / 2 * j, a + h * j])
        return ends - X[:3 * n, 1:]

    def trajectory_of(self, X: np.ndarray, U: np.ndarray) -> tuple[Trajectory, float]:
        """The piecewise cubic of the node states, and the largest gap of the integrated jerks at a node.

        Each interval's cubic is the Hermite cubic of its end nodes' (q, q_dot): positions and speeds are then
        exact at every node (via points, rest, C1 continuity to round-off), and it differs from the cubic of
        the node's own jerk by the solver's constraint violation (the returned gap, checked against
        ``KNOT_JUMP_TOLERANCE``), which shows up only as acceleration jumps at the nodes. The trajectory therefore
        claims C1 (``continuity_order = 1``): claimed C2, the validator's 1e-5 rad/s^2 check of the acceleration
        jumps refused a converged T* (thesis task, N = 80: a jump of 1.15e-5 rad/s^2; ``bench_ap_plus.py``,
        2026-12-18).
        """
        return self._hermite_trajectory(X), float(np.max(np.abs(self._defects(X, U))))

    def _hermite_trajectory(self, X: np.ndarray) -> Trajectory:
        """The C1 piecewise cubic through the node states' (q, q_dot) (see :meth:`trajectory_of`)."""
        n = self.n
        q, v, h = X[:n, :-1], X[n:2 * n, :-1], X[3 * n, :-1]
        q1, v1 = X[:n, 1:], X[n:2 * n, 1:]
        c2 = (3.0 * (q1 - q) - h * (2.0 * v + v1)) / h ** 2
        c3 = (2.0 * (q - q1) + h * (v + v1)) / h ** 3
        coeffs = np.stack([q, v, c2, c3], axis=-1).transpose(1, 0, 2)  # (K, n, 4)
        breakpoints = np.concatenate([[0.0], np.cumsum(h)])
        return Trajectory(breakpoints, coeffs, breakpoints[::self.N].copy(), continuity_order=1)


def _check_nodes(n_nodes_per_phase) -> None:
    if int(n_nodes_per_phase) != n_nodes_per_phase or not 2 <= n_nodes_per_phase <= MAX_NODES_PER_PHASE:
        raise InvalidInputError(f"n_nodes_per_phase must be an integer in [2, {MAX_NODES_PER_PHASE}], got "
                                f"{fmt_number(n_nodes_per_phase)}")


def check_transcription(n_nodes_per_phase, checks_per_interval, max_deviation_m, torque_margin, solver,
                        hessian) -> None:
    """The transcription's settings (:class:`TimeOptimalProblem`; the registry checks them before a plan starts)."""
    _check_nodes(n_nodes_per_phase)
    if int(checks_per_interval) != checks_per_interval or not 1 <= checks_per_interval <= MAX_CHECKS_PER_INTERVAL:
        raise InvalidInputError(f"checks_per_interval must be an integer in [1, {MAX_CHECKS_PER_INTERVAL}], got "
                                f"{fmt_number(checks_per_interval)}")
    if max_deviation_m is not None and not (np.isfinite(max_deviation_m)
                                            and 0 < max_deviation_m <= MAX_DEVIATION_BOUND_M):
        raise InvalidInputError(f"max_deviation_m must be in (0, {MAX_DEVIATION_BOUND_M:g}] m or None, got "
                                f"{fmt_number(max_deviation_m)}")
    if not (0.0 <= torque_margin < 1.0):
        raise InvalidInputError(f"torque_margin must be in [0, 1), got {fmt_number(torque_margin)}")
    if solver not in SOLVERS:
        raise InvalidInputError(f"solver must be one of {list(SOLVERS)}, got {solver!r}")
    if hessian not in HESSIANS:
        raise InvalidInputError(f"hessian must be one of {list(HESSIANS)}, got {hessian!r}")
    if solver == "fatrop" and hessian != "exact":  # CasADi 3.8's FatropInterface::init fails an assertion with it
        raise InvalidInputError(f"solver 'fatrop' takes hessian = 'exact' only, got {hessian!r}; use solver = 'ipopt' "
                                "for a limited-memory Hessian")


def check_refinement(n_nodes_per_phase, refine: bool, gap_target, max_nodes_per_phase, verify_rounds,
                     local_margin_rounds: int = 0) -> None:
    """The refinement's settings (:func:`plan_casadi`; the registry checks them before a plan starts)."""
    _check_nodes(n_nodes_per_phase)
    if not (np.isfinite(gap_target) and gap_target > 0):
        raise InvalidInputError(f"gap_target must be > 0, got {fmt_number(gap_target)}")
    if refine and not int(max_nodes_per_phase) <= MAX_NODES_PER_PHASE:
        raise InvalidInputError(f"max_nodes_per_phase must be at most {MAX_NODES_PER_PHASE}, got "
                                f"{fmt_number(max_nodes_per_phase)}")
    if refine and int(max_nodes_per_phase) < 2 * n_nodes_per_phase:
        raise InvalidInputError(f"max_nodes_per_phase = {max_nodes_per_phase} leaves no refinement of "
                                f"N = {n_nodes_per_phase}; give at least {2 * n_nodes_per_phase} or refine=False")
    if verify_rounds < 0:
        raise InvalidInputError(f"verify_rounds must be >= 0, got {fmt_number(verify_rounds)}")
    if not 0 <= local_margin_rounds <= MAX_LOCAL_MARGIN_ROUNDS:
        raise InvalidInputError(f"local_margin_rounds must be in [0, {MAX_LOCAL_MARGIN_ROUNDS}], got "
                                f"{fmt_number(local_margin_rounds)}")


def check_local_deviation(local_deviation_margins, max_deviation_m, local_margin_rounds) -> None:
    """``local_deviation_margins`` is a bool, and True only with a deviation bound and local rounds."""
    if not isinstance(local_deviation_margins, (bool, np.bool_)):
        raise InvalidInputError(f"local_deviation_margins must be true or false, got {local_deviation_margins!r}")
    if local_deviation_margins and (max_deviation_m is None or not local_margin_rounds):
        raise InvalidInputError("local_deviation_margins needs a deviation bound (max_deviation_m) and "
                                "local_margin_rounds > 0")


def _check_via_velocities(via_velocities_rad_s, points: np.ndarray, stop_at_via: bool) -> np.ndarray | None:
    """Validate imposed via-point joint speeds [rad/s], shape (n_points, nq), zero at both ends."""
    if via_velocities_rad_s is None:
        return None
    try:
        v = np.asarray(via_velocities_rad_s, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"via_velocities_rad_s must be an array of shape {points.shape} [rad/s] (one joint "
                                f"speed vector per via point), got {describe_value(via_velocities_rad_s)}") from None
    if v.shape != points.shape:
        raise InvalidInputError(f"via_velocities_rad_s must be an array of shape {points.shape} [rad/s] (one joint "
                                f"speed vector per via point), got shape {v.shape}")
    bad = np.argwhere(~np.isfinite(v))
    if bad.size:
        k, i = bad[0]
        raise InvalidInputError(f"via_velocities_rad_s: via point {k + 1}, joint {i + 1} is not finite "
                                f"({fmt_number(v[k, i])})")
    if np.any(v[[0, -1]] != 0.0):
        raise InvalidInputError("via_velocities_rad_s: the motion starts and ends at rest; the first and last rows "
                                f"must be zero, got {fmt_values(v[0])} and {fmt_values(v[-1])}")
    if stop_at_via:
        raise InvalidInputError("give either stop_at_via or via_velocities_rad_s, not both")
    return v


def _safe_name(name: str) -> str:
    """A C identifier fragment from a robot name."""
    return re.sub(r"[^A-Za-z0-9_]", "_", name) or "robot"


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
    """The via points [rad]: the shared check (shape, finite, no repeated point), then the position limits."""
    pts = check_joint_points(robot, joint_points, who="casadi", check_limits=False)
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    bad = np.argwhere((pts < lo) | (pts > hi))
    if bad.size:
        k, i = bad[0]
        raise InvalidInputError(f"via point {k + 1}: joint {i + 1} = {pts[k, i]:.4f} rad is outside "
                                f"[{lo[i]:.4f}, {hi[i]:.4f}] rad")
    return pts


def plan_casadi(robot, joint_points, *, constraint_set: ConstraintSet | str = ConstraintSet.TORQUE,
                n_nodes_per_phase: int = DEFAULT_NODES_PER_PHASE, max_deviation_m: float | None = None,
                stop_at_via: bool = False, warm_start: Trajectory | None = None, refine: bool = False,
                gap_target: float = DEFAULT_GAP_TARGET, max_nodes_per_phase: int = DEFAULT_MAX_NODES_PER_PHASE,
                warm_refinement: bool = True, warm_first_solve: bool = False,
                verify_rounds: int = DEFAULT_VERIFY_ROUNDS, local_margin_rounds: int = 0,
                local_deviation_margins: bool = False, retime: bool = False, **options) -> Result:
    """Fastest trajectory through ``joint_points`` [rad] under the limits, refined to a converged N.

    Args:
        robot: robot with a ``pin.Model`` (``model``) and optional closed-chain coupling maps.
        joint_points: via points (n_points, nq) [rad]; rest at the first and the last.
        constraint_set: ``torque`` (motor torques and joint positions) or ``torque+speed``.
        n_nodes_per_phase: intervals per segment of the first solve.
        max_deviation_m: bound on the hand's distance from each straight segment [m] (None: free path).
        stop_at_via: zero joint speed at every via point.
        warm_start: any Trajectory through the same via points (sampled at the nodes) for the first solve.
        refine: double N (warm-started from the previous solution) until the relative N-to-2N gap is below
            ``gap_target`` or 2N exceeds ``max_nodes_per_phase``; False (default here; the registered method
            ``casadi`` refines): one solve at ``n_nodes_per_phase``.
        gap_target: relative gap (T_N - T_2N) / T_2N at which refinement stops.
        max_nodes_per_phase: largest N solved.
        warm_refinement: start the refined IPOPT solves with a small barrier parameter (``WARM_IPOPT``).
        warm_first_solve: start the first IPOPT solve from ``warm_start`` with the same settings, so that it
            stays near the start. A trajectory sampled at the nodes is not one of the transcription's (a jerky
            ``ap_plus`` path on ``ur5-cart-0040``: node gaps of 0.30 rad and 17 rad/s), and IPOPT's default
            barrier then carried the solve far from it: 1.2713 s from ``ap_plus``'s 0.6791 s, against 0.6127 s
            with this (see ``benchmarks/README.md``). Ignored without ``warm_start`` or with ``fatrop``.
        verify_rounds: the reported trajectory is checked by the shared validator (dense sampling, the common
            1 % tolerance) in its constraint set; where a motor's torque bulges past its limit between the check
            points, that motor's limit is tightened in the transcription by the excess (aiming the dense peak at
            ``VERIFY_TARGET_RATIO``) and the problem is solved again from the solution, up to this many times;
            if it still fails, it is slowed uniformly until it passes (``time_scale`` in the diagnostics). The
            result always passes the validator.
        local_margin_rounds: before that check, up to this many re-solves of the finest N with local margins: the
            torque rows of each (interval, motor) whose torque, sampled every ``LOCAL_MARGIN_STEP_S``, bulges past
            its limit between the check points are tightened by the excess (aimed at ``LOCAL_TARGET_RATIO``), the
            others left as they are, and the problem is solved again from the solution and its multipliers, until
            every peak is within ``LOCAL_ACCEPT_RATIO`` (the diagnostics' ``local_*`` fields). With
            ``torque_margin = 0`` this replaces the uniform margin by one only where the cubic bulges. The reported
            N-to-2N gap is the refinement's, before these rounds.
        local_deviation_margins: with ``max_deviation_m`` and ``local_margin_rounds``, the rounds also tighten the
            deviation rows of each interval whose hand distance from its segment, sampled as the torque, bulges past
            the bound between the check points, until none does (``local_peak_deviation_ratio`` in the
            diagnostics); False: the bound holds at the check points only.
        retime: last, re-time the solution's path time-optimally (:func:`_retimed`: TOPP-RA in closed form on
            ``RETIME_N_GRID`` intervals, torque rows at both ends and the midpoint of each) and report that
            trajectory when it is shorter and passes the shared validator. The path, the via points and the
            deviation stay; the timing is exact along the path, where the transcription's cubics meet the torque
            limits at their check points only (at N = 10, 0.3-10 % shorter on 30 suite tasks; benchmarks/README.md).
            Not with ``via_velocities_rad_s``, whose magnitudes a re-timing would change.
        **options: ``checks_per_interval``, ``torque_margin``, ``regularization``, ``speed_cap_factor``,
            ``solver`` (``ipopt`` / ``fatrop``), ``hessian`` (``exact`` / ``limited-memory``),
            ``solver_options`` / ``ipopt_options`` (override the defaults), ``via_velocities_rad_s`` (joint
            speeds imposed at the via points, (n_points, nq) [rad/s], zero at both ends), ``stage_code``
            (``auto`` / ``compiled`` / ``vm``: the stage function and its derivatives as compiled C, cached, or
            on CasADi's virtual machine; same iterates, :mod:`trajopt.core.codegen`).

    Raises:
        InvalidInputError: bad arguments. SolverError: the NLP solver did not succeed (its status is attached).
        BudgetSpentError (a ConvergenceError): IPOPT reached the wall-time budget of a suite job
            (:mod:`trajopt.core.budget`) in the first solve. At a finer level the coarser solution is returned
            instead, unconverged, with the reason in ``diagnostics.refinement_stopped`` and ``message``.
    """
    check_refinement(n_nodes_per_phase, refine, gap_target, max_nodes_per_phase, verify_rounds, local_margin_rounds)
    check_local_deviation(local_deviation_margins, max_deviation_m, local_margin_rounds)
    check_retime(retime, options.get("via_velocities_rad_s"))
    kw = dict(constraint_set=constraint_set, max_deviation_m=max_deviation_m, stop_at_via=stop_at_via, **options)
    warm_kw = dict(kw)
    if options.get("solver", "ipopt") == "ipopt":
        warm_kw["solver_options"] = {**WARM_IPOPT, **(kw.get("solver_options") or {})}
    first_kw = warm_kw if warm_first_solve and warm_start is not None else kw
    problem = TimeOptimalProblem(robot, joint_points, n_nodes_per_phase=n_nodes_per_phase, **first_kw)
    kw["symbolic"] = warm_kw["symbolic"] = problem._sym
    res = problem.solve(warm_start)
    build, solve, history = problem.build_time_s, res.solve_time_s, list(res.diagnostics.refinement)
    warm = res.diagnostics.warm_start
    previous = res
    refine_kw = warm_kw if warm_refinement else kw
    stopped = ""
    while refine and 2 * problem.N <= max_nodes_per_phase:
        fine = TimeOptimalProblem(robot, joint_points, n_nodes_per_phase=2 * problem.N, **refine_kw)
        try:
            res = fine.solve(fine.refine_from(problem, *previous.diagnostics.node_states))
        except BudgetSpentError as exc:
            # a suite job's budget ran out at the finer level: the coarser solution stands (checked below as any
            # solve is), reported unconverged with the reason, rather than no result at all
            build, stopped = build + fine.build_time_s, f"refinement stopped at N = {problem.N}: {exc}"
            res = previous
            break
        build, solve = build + fine.build_time_s, solve + res.solve_time_s
        history += res.diagnostics.refinement
        t_n, t_2n = previous.duration_s, res.duration_s
        gap = (t_n - t_2n) / t_2n
        d = res.diagnostics
        d.t_star_n_s, d.t_star_2n_s, d.gap, d.converged = t_n, t_2n, gap, bool(abs(gap) < gap_target)
        problem, previous = fine, res
        if d.converged:
            break
    if local_margin_rounds and not stopped:  # no budget is left for their re-solves
        if problem.solver_name == "ipopt" and problem.solver_options.get("warm_start_init_point") != "yes":
            # the re-solves start at the solution with its multipliers: IPOPT's warm-start settings keep them there
            problem = TimeOptimalProblem(robot, joint_points, n_nodes_per_phase=problem.N, **warm_kw)
            build += problem.build_time_s
        res, local_s, history = _locally_tightened(problem, res, int(local_margin_rounds), history,
                                                   deviation=bool(local_deviation_margins))
        solve += local_s
    res, solve, history = _verified(problem, res, 0 if stopped else int(verify_rounds), solve, history)
    if retime:
        res = _retimed(problem, res)
        solve += res.diagnostics.retime_time_s
    res.diagnostics.refinement, res.diagnostics.warm_start = history, warm
    res.diagnostics.refinement_stopped, res.message = stopped, stopped
    res.diagnostics.warm_first_solve = first_kw is warm_kw and problem.solver_name == "ipopt"
    res.build_time_s, res.solve_time_s = build, solve
    return res


def check_retime(retime, via_velocities_rad_s) -> None:
    """Refuse a ``retime`` that is not a bool, or one with imposed via speeds (a re-timing changes their magnitudes)."""
    if not isinstance(retime, bool | np.bool_):
        raise InvalidInputError(f"retime must be true or false, got {retime!r:.40}")
    if retime and via_velocities_rad_s is not None:
        raise InvalidInputError("retime re-times the path and would change the speeds imposed at the via points "
                                "(via_velocities_rad_s); give one of them")


def _retimed(problem: TimeOptimalProblem, res: Result) -> Result:
    """``res`` with its path re-timed time-optimally, when that is shorter and passes the shared validator.

    The path is the solution's trajectory in s = t / T (:func:`~baselines.topp.retime_trajectory`): the same
    configurations in the same order, the via points at grid points, so the re-timed trajectory passes them, keeps
    the position limits and the deviation of the solution, and stops where it stops. Its timing meets the torque
    (and, under ``torque+speed``, the speed) limits on a fine grid, without the transcription's margin; the
    transcription's own trajectory meets them at its check points and bulges between them. Otherwise ``res`` is
    returned with the reason in ``diagnostics.retime``.
    """
    t0 = time.perf_counter()
    assert res.trajectory is not None  # a solve that returns has a trajectory
    d = res.diagnostics
    d.transcription_duration_s = res.trajectory.duration_s
    try:
        timed = retime_trajectory(problem.robot, res.trajectory, constraint_set=problem.constraint_set,
                                  n_grid=RETIME_N_GRID).trajectory
    except TrajoptError as exc:
        d.retime = f"not kept: {type(exc).__name__}: {exc}"[:300]
    else:
        assert timed is not None
        rep = validate(timed, problem.robot, problem.points, constraint_set=problem.constraint_set)
        if not rep.passed:
            d.retime = f"not kept: it fails the validator ({'; '.join(rep.failures)})"[:300]
        elif not timed.duration_s < res.trajectory.duration_s:
            d.retime = f"not kept: not shorter ({timed.duration_s:.6g} s)"
        else:
            d.retime, res.trajectory, res.validation = "kept", timed, rep
            d.dense_peak_torque_ratio = float(np.max(rep.peak_torque_ratio))
            d.phase_durations_s = np.diff(timed.via_times_s).tolist()
    d.retime_time_s = time.perf_counter() - t0
    return res


def _tightened(margins: np.ndarray, peak: np.ndarray, target: float, cap: float) -> np.ndarray:
    """Margins [fraction of the limit] tightened where the peak |torque| / limit exceeds ``target``.

    There the same torque would reach ``target`` of the tightened limit (the margin at most ``cap``); the other
    margins stay as they are.
    """
    return np.minimum(np.where(peak > target, 1.0 - (1.0 - margins) * target / peak, margins), cap)


def _piece_samples(trajectory: Trajectory, step_s: float) -> tuple[np.ndarray, int]:
    """Times (pieces * (m + 1),) sampling every piece, its ends included, at most ``step_s`` apart, and m."""
    b = trajectory.breakpoints_s
    h = np.diff(b)
    m = max(LOCAL_MARGIN_MIN_SAMPLES, int(np.ceil(float(np.max(h)) / step_s)))
    t = (b[:-1, None] + (np.arange(m + 1) / m)[None, :] * h[:, None]).ravel()
    return np.minimum(t, b[-1]), m


def interval_peak_ratios(trajectory: Trajectory, robot, step_s: float = LOCAL_MARGIN_STEP_S) -> np.ndarray:
    """Peak |motor torque| / limit (K + 1, n) of each piece of ``trajectory``, its ends included.

    Each piece is sampled at most ``step_s`` apart (at least ``LOCAL_MARGIN_MIN_SAMPLES`` steps); the last row is the
    final instant.
    """
    t, m = _piece_samples(trajectory, step_s)
    h = np.diff(trajectory.breakpoints_s)
    tau = np.abs(robot.inverse_dynamics_batch(trajectory.q(t), trajectory.qd(t), trajectory.evaluate(t, 2)))
    ratio = (tau / np.asarray(robot.limits.tau_max_nm, dtype=float)).reshape(len(h), m + 1, -1)
    return np.vstack([ratio.max(axis=1), ratio[-1, -1][None, :]])


def _locally_tightened(problem: TimeOptimalProblem, res: Result, rounds: int,
                       history: list, *, deviation: bool = False) -> tuple[Result, float, list]:
    """Local margins: up to ``rounds`` re-solves of the torque rows tightened where the cubic bulges.

    Each round tightens the rows of every (interval, motor) whose peak between the check points
    (:func:`interval_peak_ratios`) exceeds ``LOCAL_TARGET_RATIO`` to aim it there, and solves again warm from the
    previous solution and its multipliers. With ``deviation``, the deviation rows of every interval whose peak hand
    distance over the bound (:meth:`TimeOptimalProblem.interval_deviation_ratios`) exceeds it are tightened too.

    The rounds stop when every peak is within ``LOCAL_ACCEPT_RATIO``. A re-solve that fails (an IPOPT status, not
    an input error) ends them and leaves the last solution, which the shared validator then checks
    (:func:`_verified`). Returns (result, the re-solves' compute time [s], refinement history).
    """
    assert res.trajectory is not None
    margins = np.zeros((problem.K + 1, problem.n))  # those of the solve ``res`` holds
    dev_margins = np.zeros(problem.K) if deviation else None
    peak = interval_peak_ratios(res.trajectory, problem.robot)
    dev = problem.interval_deviation_ratios(res.trajectory) if deviation else np.zeros(1)
    first_peak, first_dev, spent, done = float(np.max(peak)), float(np.max(dev)), 0.0, 0
    for _ in range(rounds):
        if float(np.max(peak)) <= LOCAL_ACCEPT_RATIO and float(np.max(dev)) <= LOCAL_ACCEPT_RATIO:
            break
        # the pairs near the limit too (above the target, not only above 1): tightened alone, the others bulged next
        tighter = _tightened(margins, peak, LOCAL_TARGET_RATIO, MAX_LOCAL_MARGIN)
        dev_tighter = None if dev_margins is None else _tightened(dev_margins, dev, LOCAL_TARGET_RATIO,
                                                                  MAX_LOCAL_MARGIN)
        d = res.diagnostics
        try:
            new = problem.solve(d.node_states, interval_margins=tighter, duals=d._duals,
                                deviation_margins=dev_tighter)
        except (SolverError, ConvergenceError):
            break
        spent += new.solve_time_s
        history = history + new.diagnostics.refinement
        done += 1
        for name in ("t_star_n_s", "gap", "converged"):
            setattr(new.diagnostics, name, getattr(d, name))
        res, margins, dev_margins = new, tighter, dev_tighter
        assert res.trajectory is not None
        peak = interval_peak_ratios(res.trajectory, problem.robot)
        if deviation:
            dev = problem.interval_deviation_ratios(res.trajectory)
    d = res.diagnostics
    d.local_margin_rounds, d.local_peak_torque_ratio = done, (first_peak, float(np.max(peak)))
    d.local_margin_pairs, d.local_margin_max = int(np.count_nonzero(margins)), float(np.max(margins))
    d.local_margin_solve_s, d._interval_margins = spent, (margins if done else None)
    if deviation:
        assert dev_margins is not None
        d.local_peak_deviation_ratio = (first_dev, float(np.max(dev)))
        d.local_deviation_intervals = int(np.count_nonzero(dev_margins))
        d._deviation_margins = dev_margins if done else None
    if done:
        d.t_star_2n_s = res.duration_s
    return res, spent, history


def _verified(problem: TimeOptimalProblem, res: Result, rounds: int, solve_s: float,
              history: list) -> tuple[Result, float, list]:
    """The shared validator's check of ``res``: re-solves with tightened torque limits, then a uniform time scaling.

    Up to ``rounds`` re-solves, each tightening the limit of every motor whose dense peak exceeds
    ``VERIFY_TARGET_RATIO`` by that excess; if the trajectory still fails its torque or speed checks, it is slowed
    uniformly by the smallest factor that makes it pass (Hollerbach's scaling, the feasible duration of
    :func:`~trajopt.core.validation.feasible_duration_s`), recorded as ``time_scale`` in the diagnostics.
    Returns (result, accumulated solve time [s], refinement history); raises SolverError for a failure that no
    scaling mends (a via point, a position limit, gravity above a limit).
    """
    margins = np.full(problem.n, float(problem.torque_margin))
    first = res.diagnostics
    for r in range(rounds + 1):
        assert res.trajectory is not None  # a solve that returns has a trajectory
        rep = validate(res.trajectory, problem.robot, problem.points, constraint_set=problem.constraint_set)
        d = res.diagnostics
        d.verify_rounds, d.dense_peak_torque_ratio = r, float(np.max(rep.peak_torque_ratio))
        d.t_star_n_s, d.gap, d.converged = first.t_star_n_s, first.gap, first.converged
        if rep.passed or not rep.limits_failed or r == rounds:
            break
        peak = rep.peak_torque_ratio
        margins = _tightened(margins, peak, VERIFY_TARGET_RATIO, MAX_VERIFY_MARGIN)
        res = problem.solve(d.node_states, torque_margins=margins, interval_margins=d._interval_margins,
                            deviation_margins=d._deviation_margins)
        res.diagnostics._interval_margins = d._interval_margins
        res.diagnostics._deviation_margins = d._deviation_margins
        solve_s += res.solve_time_s
        history = history + res.diagnostics.refinement
    what = f"casadi time-optimal ({problem.constraint_set.value}, N = {problem.N})"
    if rep.passed:
        res.validation = rep  # the method boundary reuses it
        return res, solve_s, history
    assert res.trajectory is not None
    scaled, factor, rep = slowed_to_pass(res.trajectory, problem.robot, problem.points,
                                         constraint_set=problem.constraint_set)
    if not rep.passed:
        raise SolverError(f"{what}: the trajectory fails the validator ({'; '.join(rep.failures)}) and no uniform "
                          "time scaling mends it; raise checks_per_interval or n_nodes_per_phase",
                          res.diagnostics.solver_status)
    d = res.diagnostics
    d.time_scale, res.trajectory, res.validation = factor, scaled, rep
    d.dense_peak_torque_ratio = float(np.max(rep.peak_torque_ratio))
    d.t_star_2n_s = res.trajectory.duration_s
    d.phase_durations_s = [x * d.time_scale for x in d.phase_durations_s]
    return res, solve_s, history
