"""The rows of the main job's table (see :mod:`trajopt.bench.reproduce`): one registered function per row.

Row keys follow issue 7: ILA cases (``ila_*``), the thesis planner (``ap_*``: variant listing; ``ap_text_*``:
eq. 3.13), TOPP-RA / convex re-timing of AP's own paths and of a spline, and the CasADi optima. Each row names
its constraint set through its result; ratios to the optimum are taken within a set only.
"""

from __future__ import annotations

from ..core.result import ConstraintSet
from .reproduce import Context, register

TORQUE, TORQUE_SPEED = ConstraintSet.TORQUE, ConstraintSet.TORQUE_SPEED
QUICK_CASADI_NODES = 20  # nodes per phase in the quick configuration (tests, notebooks)
# Nodes per phase in the full table: N = 40 -> 80 changes T* by 1.2 % under torque, 0.14 % under torque+speed.
TABLE_CASADI_NODES = 40
TOPP_GRID = 400  # TOPP grid intervals (150 lets ILA B's re-timed speeds exceed their limits by 3 % between nodes)


def _ila(ctx: Context, case: str):
    from baselines.ila import ila_thesis_cases

    if "_ila" not in ctx.results:
        ctx.results["_ila"] = ila_thesis_cases(ctx.robot, ctx.task("MOVEL"))
    return ctx.results["_ila"][case]


def _ap(ctx: Context, command: str, variant: str, **options):
    from ..planner import PlannerOptions, plan_ap

    return plan_ap(ctx.robot, ctx.task(command), PlannerOptions(variant=variant, **options))


def _retime(ctx: Context, row: str, constraint_set, solver: str = "toppra"):
    from baselines.topp import retime_trajectory

    src = ctx.get(row)
    return retime_trajectory(ctx.robot, src.trajectory, constraint_set=constraint_set, solver=solver,
                             n_grid=TOPP_GRID,
                             visits_via_points=src.visits_via_points)


def _spline(ctx: Context, constraint_set):
    from baselines.topp import spline_toppra

    return spline_toppra(ctx.robot, ctx.joint_points, constraint_set=constraint_set,
                         n_grid=TOPP_GRID)


def _casadi(ctx: Context, constraint_set, warm_row: str, **kwargs):
    from baselines.casadi_optimal import plan_casadi

    return plan_casadi(ctx.robot, ctx.joint_points, constraint_set=constraint_set,
                       n_nodes_per_phase=QUICK_CASADI_NODES if ctx.quick else TABLE_CASADI_NODES,
                       warm_start=ctx.get(warm_row).trajectory, **kwargs)


def _casadi_with_via_speeds(ctx: Context, row: str):
    """The free-path optimum with the via-point joint speeds of another row's trajectory imposed."""
    traj = ctx.get(row).trajectory
    v = traj.qd(traj.via_times_s)
    v[[0, -1]] = 0.0  # rest (the source is at rest to round-off)
    return _casadi(ctx, TORQUE, row, via_velocities_rad_s=v)


# (key, method, case, description, how to run it)
ROW_TABLE = [
    ("ila_a", "ila", "A", "ILA, no stop",
     lambda ctx: _ila(ctx, "A")),
    ("ila_b", "ila", "B", "ILA, stops + added point",
     lambda ctx: _ila(ctx, "B")),
    ("ila_c", "ila", "C", "ILA, stops, also at added point",
     lambda ctx: _ila(ctx, "C")),
    ("ap_a", "ap", "A", "thesis planner, listing, MOVEA",
     lambda ctx: _ap(ctx, "MOVEA", "listing")),
    ("ap_b", "ap", "B", "thesis planner, listing, MOVEL",
     lambda ctx: _ap(ctx, "MOVEL", "listing")),
    ("ap_text_a", "ap_text", "A", "thesis planner, eq. 3.13, MOVEA",
     lambda ctx: _ap(ctx, "MOVEA", "text")),
    ("ap_text_b", "ap_text", "B", "thesis planner, eq. 3.13, MOVEL",
     lambda ctx: _ap(ctx, "MOVEL", "text")),
    ("ap_a_speed", "ap", "A", "thesis planner, listing, speed limits kept",
     lambda ctx: _ap(ctx, "MOVEA", "listing", constraint_set="torque+speed")),
    ("toppra_ap_a", "toppra", "AP A path", "TOPP-RA on AP case A's path",
     lambda ctx: _retime(ctx, "ap_a", TORQUE)),
    ("toppra_ap_b", "toppra", "AP B path", "TOPP-RA on AP case B's path",
     lambda ctx: _retime(ctx, "ap_b", TORQUE)),
    ("convex_ap_b", "convex_topp", "AP B path", "convex TOPP on AP case B's path",
     lambda ctx: _retime(ctx, "ap_b", TORQUE, solver="convex")),
    ("toppra_ila_b", "toppra", "ILA B path", "TOPP-RA on ILA case B's path (speed kept)",
     lambda ctx: _retime(ctx, "ila_b", TORQUE_SPEED)),
    ("toppra_spline", "toppra", "spline", "cubic spline + TOPP-RA",
     lambda ctx: _spline(ctx, TORQUE)),
    ("toppra_spline_speed", "toppra", "spline", "cubic spline + TOPP-RA, speed limits",
     lambda ctx: _spline(ctx, TORQUE_SPEED)),
    ("casadi_free", "casadi", "free path", "CasADi optimum, free path",
     lambda ctx: _casadi(ctx, TORQUE, "ap_a")),
    ("casadi_free_speed", "casadi", "free path", "CasADi optimum, free path, speed limits",
     lambda ctx: _casadi(ctx, TORQUE_SPEED, "ap_a")),
    ("casadi_dev3cm", "casadi", "deviation <= 3 cm", "CasADi optimum, hand within 3 cm of the lines",
     lambda ctx: _casadi(ctx, TORQUE, "ap_b", max_deviation_m=0.03)),
    ("casadi_stop", "casadi", "stop at via points", "CasADi optimum, stopping at every via point",
     lambda ctx: _casadi(ctx, TORQUE, "ila_b", stop_at_via=True)),
    ("casadi_ap_a_via", "casadi", "AP A via speeds", "CasADi optimum with AP case A's via-point speeds",
     lambda ctx: _casadi_with_via_speeds(ctx, "ap_a")),
    ("casadi_ap_b_via", "casadi", "AP B via speeds", "CasADi optimum with AP case B's via-point speeds",
     lambda ctx: _casadi_with_via_speeds(ctx, "ap_b")),
]

for _key, _method, _case, _description, _run in ROW_TABLE:
    register(_key, _method, _case, _description)(_run)
