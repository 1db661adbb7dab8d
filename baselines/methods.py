"""The baselines as registered methods: ``ila``, ``toppra``, ``convex_topp``, ``casadi``.

Each has an options dataclass (defaults and units documented) and a ``solve(robot, task, options)`` that
returns the shared :class:`~trajopt.core.result.Result`. Options holding Python objects (a reference
trajectory, an added point, imposed via speeds) are set by derived table rows, not on the command line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from trajopt.core.codegen import STAGE_CODES
from trajopt.core.errors import InvalidInputError, check_vector
from trajopt.core.methods import MethodSpec
from trajopt.core.option_types import Inactive, check_field_types, check_no_inactive
from trajopt.core.result import ConstraintSet, Result
from trajopt.core.trajectory import Trajectory
from trajopt.core.validation import slowed_to_pass

from .casadi_optimal import (
    DEFAULT_CHECKS_PER_INTERVAL,
    DEFAULT_GAP_TARGET,
    DEFAULT_MAX_NODES_PER_PHASE,
    DEFAULT_NODES_PER_PHASE,
    DEFAULT_TORQUE_MARGIN,
    DEFAULT_VERIFY_ROUNDS,
    check_local_deviation,
    check_refinement,
    check_retime,
    check_transcription,
    plan_casadi,
)
from .ila import THESIS_T_ACC_S, midpoint_q, plan_ila
from .topp import DEFAULT_INTERPOLANT, DEFAULT_N_GRID, check_margins, retime_trajectory, spline_toppra
from .topp_common import DEFAULT_N_SUB

TORQUE, TORQUE_SPEED = ConstraintSet.TORQUE, ConstraintSet.TORQUE_SPEED


# ----------------------------------------------------------------------------------------------------- ILA
@dataclass(frozen=True)
class IlaOptions:
    """Options of Paul's linear joint interpolation (annex E).

    Attributes:
        t_acc_s: half the blend duration T_acc [s] (Table A.5: 0.2 s).
        qd_max_rad_s: joint speed limit [rad/s] for every joint; None (default): the robot's speed limits.
        stop_at_points: stop at every intermediate via point (thesis case B).
        added_point: a point added in the last segment: ``none`` (default), ``midpoint`` (IK of the Cartesian
            midpoint), or ``given`` (``added_point_q_rad``, e.g. the planner's rectification point).
        added_point_q_rad: the added point [rad] when ``added_point = "given"``.
        stop_at_added_point: also stop at the added point (thesis case C).
        constraint_set: what ILA enforces: joint speeds (and its accelerations through T_acc), no torque.
    """

    t_acc_s: float = THESIS_T_ACC_S
    qd_max_rad_s: float | None = None
    stop_at_points: bool = False
    added_point: str = "none"
    added_point_q_rad: Any = None
    stop_at_added_point: bool = False
    constraint_set: ConstraintSet = ConstraintSet.SPEED_ACCELERATION

    def __post_init__(self):
        check_field_types(self)
        if self.added_point not in ("none", "midpoint", "given"):
            raise InvalidInputError(f"ILA: added_point must be 'none', 'midpoint' or 'given', got {self.added_point!r}")
        if (self.added_point == "given") != (self.added_point_q_rad is not None):
            raise InvalidInputError("ILA: give added_point_q_rad exactly when added_point = 'given'")
        if self.stop_at_added_point and self.added_point == "none":
            raise InvalidInputError("ILA: stop_at_added_point needs an added point")
        if ConstraintSet(self.constraint_set) is not ConstraintSet.SPEED_ACCELERATION:
            raise InvalidInputError("ILA enforces joint speeds only: constraint_set must be 'speed+acceleration'")


def solve_ila(robot, task, options: IlaOptions) -> Result:
    """Plan a task with ILA (see :func:`baselines.ila.plan_ila`)."""
    q = task.joint_points(robot)
    interior = list(range(1, len(q) - 1)) if options.stop_at_points else []
    if options.added_point == "none":
        res = plan_ila(robot, q, t_acc_s=options.t_acc_s, qd_max_rad_s=options.qd_max_rad_s, stop_at=interior)
    else:
        last = len(q) - 2
        q_add = (midpoint_q(robot, q, last) if options.added_point == "midpoint"
                 else check_vector("ILA: added_point_q_rad [rad]", options.added_point_q_rad, robot.nq))
        q_b = np.vstack([q[:-1], q_add, q[-1:]])
        k_add = len(q) - 1
        stops = interior + ([k_add] if options.stop_at_added_point else [])
        res = plan_ila(robot, q_b, t_acc_s=options.t_acc_s, qd_max_rad_s=options.qd_max_rad_s, stop_at=stops,
                       added_points_at=[k_add])
    res.via_points_q, res.options = q, options
    return res


ILA = MethodSpec("ila", "Paul's linear joint interpolation with quartic blends (annex E); no torque limits",
                 IlaOptions, (ConstraintSet.SPEED_ACCELERATION,), solve_ila, holds_limits=False)


# ----------------------------------------------------------------------------------------------------- TOPP
# options that act only in some configurations: the speed margin on the speed limits, the spline's settings when
# the path is a spline through the via points
TOPP_INACTIVE: tuple[Inactive, ...] = (
    Inactive(("speed_margin",), lambda o: o.constraint_set != ConstraintSet.TORQUE,
             "constraint_set = 'torque+speed' (the torque set has no speed limits)"),
    Inactive(("bc_type", "interpolant"), lambda o: o.reference_trajectory is None,
             "the path is the spline through the via points (no reference_trajectory)"),
    Inactive(("bc_type",), lambda o: o.interpolant != "pchip", "interpolant is 'limit_aware' or 'cubic' (a PCHIP "
             "has no end condition)"),
)


@dataclass(frozen=True)
class ToppOptions:
    """Options of the time-optimal path parameterisations (TOPP-RA, convex TOPP).

    Attributes:
        constraint_set: ``torque`` (default) or ``torque+speed``.
        n_grid: about this many grid intervals along the path.
        n_sub: torque check sub-intervals per grid interval.
        bc_type: end condition of the cubic spline through the via points (``natural`` or ``clamped``).
        interpolant: the path through the via points: ``limit_aware`` (default: the cubic spline, PCHIP on the
            joints it would take outside their position limits), ``cubic`` or ``pchip``.
        torque_margin: fraction by which the torque limits are tightened during the solve.
        speed_margin: fraction by which the speed limits are tightened during the solve.
        reference_trajectory: re-time the path this trajectory traces instead of a spline (derived rows).
        reference_visits_via_points: whether the reference trajectory passes through its via points.
    """

    constraint_set: ConstraintSet = ConstraintSet.TORQUE
    n_grid: int = DEFAULT_N_GRID
    n_sub: int = DEFAULT_N_SUB
    bc_type: str = "natural"
    interpolant: str = DEFAULT_INTERPOLANT
    torque_margin: float = 0.0
    speed_margin: float = 0.0
    reference_trajectory: Trajectory | None = None
    reference_visits_via_points: bool = True
    INACTIVE_RULES: ClassVar[tuple[Inactive, ...]] = TOPP_INACTIVE

    def __post_init__(self):
        check_field_types(self)
        if not self.reference_visits_via_points and self.reference_trajectory is None:  # it was silently ignored
            raise InvalidInputError("TOPP: reference_visits_via_points = false describes a reference_trajectory; "
                                    "give one, or leave the option out (a spline visits its via points)")
        check_margins(self.torque_margin, self.speed_margin)
        check_no_inactive(self, TOPP_INACTIVE)



def _topp(solver: str):
    def solve(robot, task, options: ToppOptions) -> Result:
        q = task.joint_points(robot)
        common: dict[str, Any] = {"constraint_set": options.constraint_set, "solver": solver, "n_grid": options.n_grid,
                                  "n_sub": options.n_sub, "torque_margin": options.torque_margin,
                                  "speed_margin": options.speed_margin}
        ref = options.reference_trajectory
        if ref is not None and ref.n_joints != robot.nq:
            raise InvalidInputError(f"{solver} TOPP: reference_trajectory has {ref.n_joints} joints, the robot "
                                    f"{robot.name} has {robot.nq}")
        if options.reference_trajectory is None:
            res = spline_toppra(robot, q, bc_type=options.bc_type, interpolant=options.interpolant, **common)
        else:
            res = retime_trajectory(robot, options.reference_trajectory,
                                    visits_via_points=options.reference_visits_via_points, **common)
        res.via_points_q, res.options = q, options
        if res.ok and res.trajectory is not None:
            # the limits hold at the grid's check points; between them the torque can bulge (measured on the
            # IRB-6 suite, AP's paths at 400 points: up to 1.025 x a limit): slowed just enough to pass
            res.trajectory, factor, res.validation = slowed_to_pass(
                res.trajectory, robot, q, constraint_set=res.constraint_set, require_via=res.visits_via_points)
            if math.isfinite(factor):
                res.diagnostics.time_scale = factor
        return res

    return solve


TOPPRA = MethodSpec("toppra", "TOPP-RA (toppra) time-optimal parameterisation of a cubic spline or a given path",
                    ToppOptions, (TORQUE, TORQUE_SPEED), _topp("toppra"))
CONVEX_TOPP = MethodSpec("convex_topp", "convex time-optimal path parameterisation (Verscheure; cvxpy/Clarabel)",
                         ToppOptions, (TORQUE, TORQUE_SPEED), _topp("convex"))


# --------------------------------------------------------------------------------------------------- CasADi
# the refinement's settings act only when it runs (warm_first_solve and initial_guess depend on a warm start that a
# suite entry's ``use = "warm_start"`` supplies at run time, after its options are checked: not listed)
CASADI_INACTIVE: tuple[Inactive, ...] = (
    Inactive(("gap_target", "max_nodes_per_phase"), lambda o: o.refine, "refine = true (the mesh refinement)"),
)


@dataclass(frozen=True)
class CasadiOptions:
    """Options of the full time-optimal trajectory through the via points (CasADi).

    Attributes:
        constraint_set: ``torque`` (default) or ``torque+speed``.
        n_nodes_per_phase: transcription intervals per segment of the first solve.
        refine: double N, warm-started from the previous solution, until the relative N-to-2N gap of T* is
            below ``gap_target`` or 2N would exceed ``max_nodes_per_phase`` (the diagnostics say which N and gap).
        gap_target: relative N-to-2N gap at which refinement stops (0.2 %).
        max_nodes_per_phase: refinement cap (largest N solved).
        solver: ``ipopt`` (default) or ``fatrop``.
        hessian: ``exact`` (default) or ``limited-memory`` (L-BFGS).
        checks_per_interval: torque / deviation check points per interval.
        torque_margin: fraction by which the torque limits are tightened in the transcription.
        verify_rounds: the result is checked by the shared validator (1 ms sampling, 1 % tolerance); a motor whose
            torque bulges past its limit between the check points has its limit tightened by the excess and the
            problem is solved again from the solution, up to this many times; if it still fails, the solution is
            slowed uniformly until it passes (the factor is ``time_scale`` in the diagnostics). An ``ok`` result
            always passes the validator (0: no re-solve, only the scaling).
        local_margin_rounds: before that check, up to this many re-solves of the finest N with the torque rows
            tightened only in the (interval, motor) pairs whose torque bulges past the limit between the check
            points (sampled every 0.2 ms), until none does (0: off; see ``baselines.casadi_optimal.plan_casadi``).
        local_deviation_margins: with ``max_deviation_m`` and ``local_margin_rounds``, the same rounds keep the hand
            within the bound between the check points too: the deviation rows of each interval whose distance from
            its segment bulges past the bound (sampled every 0.2 ms) are tightened, until none does.
        retime: last, re-time the solution's path time-optimally (TOPP-RA, closed form, 1600 grid intervals) and
            report that trajectory when it is shorter and passes the validator: the same path, an exact timing
            along it (``diagnostics.retime`` says whether it was kept). Not with ``via_velocities_rad_s``.
        max_deviation_m: bound on the hand's distance from the straight lines between via points [m]; None: free.
        stop_at_via_points: zero joint speed at every via point.
        via_velocities_rad_s: joint speeds imposed at the via points, (n_points, nq) [rad/s], zero at both ends.
        warm_start: a trajectory through the same via points to start from; None: ``initial_guess``.
        warm_first_solve: start IPOPT's first solve from ``warm_start`` with a small barrier parameter and bound
            pushes (``baselines.casadi_optimal.WARM_IPOPT``, as the refined solves), so that it stays near the
            start; False: IPOPT's defaults, which can carry it far from a start that is not one of the
            transcription's trajectories.
        initial_guess: without ``warm_start``: ``quintic`` (default: rest-to-rest quintics per segment) or
            ``toppra`` (the TOPP-RA re-timing of the limit-aware spline, feasible by construction; measured on the
            thesis task at N = 10: same T*, 107 IPOPT iterations against 24, see benchmarks/README.md).
        stage_code: ``auto`` (compiled C when a C compiler is found), ``compiled`` or ``vm`` (CasADi's virtual
            machine); the same NLP and iterates, about 8x faster solves compiled (``trajopt/core/codegen.py``).
    """

    constraint_set: ConstraintSet = ConstraintSet.TORQUE
    n_nodes_per_phase: int = DEFAULT_NODES_PER_PHASE
    refine: bool = True
    gap_target: float = DEFAULT_GAP_TARGET
    max_nodes_per_phase: int = DEFAULT_MAX_NODES_PER_PHASE
    solver: str = "ipopt"
    hessian: str = "exact"
    checks_per_interval: int = DEFAULT_CHECKS_PER_INTERVAL
    torque_margin: float = DEFAULT_TORQUE_MARGIN
    verify_rounds: int = DEFAULT_VERIFY_ROUNDS
    local_margin_rounds: int = 0
    local_deviation_margins: bool = False
    retime: bool = False
    max_deviation_m: float | None = None
    stop_at_via_points: bool = False
    via_velocities_rad_s: Any = None
    warm_start: Trajectory | None = None
    warm_first_solve: bool = False
    initial_guess: str = "quintic"
    stage_code: str = "auto"
    INACTIVE_RULES: ClassVar[tuple[Inactive, ...]] = CASADI_INACTIVE

    def __post_init__(self):
        check_field_types(self)
        if self.initial_guess not in ("toppra", "quintic"):
            raise InvalidInputError(f"casadi: initial_guess must be 'toppra' or 'quintic', got {self.initial_guess!r}")
        if self.stage_code not in STAGE_CODES:
            raise InvalidInputError(f"casadi: stage_code must be one of {', '.join(STAGE_CODES)}, got "
                                    f"{self.stage_code!r}")
        # the transcription's and the refinement's own checks, here so that a bad value is refused before a plan
        # starts (``trajopt plan`` printed its "planning with" line first)
        check_transcription(self.n_nodes_per_phase, self.checks_per_interval, self.max_deviation_m,
                            self.torque_margin, self.solver, self.hessian)
        check_refinement(self.n_nodes_per_phase, self.refine, self.gap_target, self.max_nodes_per_phase,
                         self.verify_rounds, self.local_margin_rounds)
        check_local_deviation(self.local_deviation_margins, self.max_deviation_m, self.local_margin_rounds)
        check_retime(self.retime, self.via_velocities_rad_s)
        check_no_inactive(self, CASADI_INACTIVE)



def solve_casadi(robot, task, options: CasadiOptions) -> Result:
    """Plan a task with the CasADi time-optimal transcription (see :func:`baselines.casadi_optimal.plan_casadi`)."""
    q = task.joint_points(robot)
    extra = {} if options.via_velocities_rad_s is None else {"via_velocities_rad_s": options.via_velocities_rad_s}
    warm = options.warm_start
    if warm is None and options.warm_first_solve:  # a suite entry's `use = "warm_start"` gives one at run time
        raise InvalidInputError("casadi: warm_first_solve = true needs a warm_start (a suite entry's use = "
                                "'warm_start', or CasadiOptions(warm_start=...)); drop the option")
    if warm is None and options.initial_guess == "toppra":
        warm = spline_toppra(robot, q, constraint_set=options.constraint_set).trajectory
    res = plan_casadi(robot, q, constraint_set=options.constraint_set, n_nodes_per_phase=options.n_nodes_per_phase,
                      refine=options.refine, gap_target=options.gap_target,
                      max_nodes_per_phase=options.max_nodes_per_phase, solver=options.solver,
                      hessian=options.hessian, checks_per_interval=options.checks_per_interval,
                      torque_margin=options.torque_margin, max_deviation_m=options.max_deviation_m,
                      stop_at_via=options.stop_at_via_points, warm_start=warm,
                      warm_first_solve=options.warm_first_solve, verify_rounds=options.verify_rounds,
                      local_margin_rounds=options.local_margin_rounds,
                      local_deviation_margins=options.local_deviation_margins, retime=options.retime,
                      stage_code=options.stage_code, **extra)
    res.via_points_q, res.options = q, options
    return res


CASADI = MethodSpec("casadi", "time-optimal trajectory through the via points, refined to an N-to-2N gap (CasADi)",
                    CasadiOptions, (TORQUE, TORQUE_SPEED), solve_casadi)

METHODS = (ILA, TOPPRA, CONVEX_TOPP, CASADI)
