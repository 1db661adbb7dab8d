"""Where the thesis planner loses time: a decomposition of T_AP / T* from the benchmark table.

For a case (A: no rectification, B: rectified), with all times under the constraint set ``torque`` (the one the
thesis planner keeps):

- time-scaling loss: T_AP - T_TOPP(AP path), what the time-optimal parameterisation of AP's *own* path saves;
- path loss: T_TOPP(AP path) - T_casadi(AP's via speeds), what a free path between the via points saves when
  the joint speeds at the via points are AP's (CasADi with those speeds imposed);
- via-speed loss: T_casadi(AP's via speeds) - T_casadi_free, what free via-point speeds save on top;
- for reference, the cost of stopping at the via points: T_casadi_stop - T_casadi_free.

Each time is the row's feasible duration (``duration_feasible_s``: AP's plan slowed until it keeps the limits, as the
table divides it) and T* the table's (the divisor of its ratios), so T_AP / T* here is the table's ratio; with the
raw durations a quick table's AP case A (motor 3 at 1.032 x its limit) gave 1.766 against its 1.788. A table without
those columns (an older one) falls back on ``duration_s``. The three losses add up to T_AP - T*. The path term
compares a TOPP timing of AP's path (whose via speeds are TOPP's, not AP's) with the optimum at AP's via speeds, so
it can in principle be negative; it is reported as is.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import InvalidInputError

BREAKDOWN_ROWS = {"A": ("ap_a", "toppra_ap_a", "casadi_ap_a_via"), "B": ("ap_b", "toppra_ap_b", "casadi_ap_b_via")}


def require_columns(table, columns, who: str):
    """``table`` if it is a DataFrame holding ``columns``; else InvalidInputError naming ``who`` and what is missing."""
    have = getattr(table, "columns", None)
    if have is None or not hasattr(table, "itertuples"):
        raise InvalidInputError(f"{who}: expected a pandas DataFrame (trajopt.bench.suite.store.load_jobs, or the "
                                f"table a run writes), got {type(table).__name__}")
    missing = [c for c in columns if c not in set(have)]
    if missing:
        raise InvalidInputError(f"{who}: the table has no column {', '.join(missing[:4])}"
                                + (f" (and {len(missing) - 4} more)" if len(missing) > 4 else ""))
    return table


def suboptimality_breakdown(table) -> list[dict]:
    """Rows of the decomposition from a benchmark table (a DataFrame as written by ``trajopt reproduce``).

    Raises:
        InvalidInputError: not a table with ``row`` and ``duration_s`` columns, a row given twice, or a duration
            that is not > 0.
    """
    require_columns(table, ("row", "duration_s"), "suboptimality_breakdown (the table trajopt reproduce writes)")
    repeated = table["row"][table["row"].duplicated()].tolist()
    if repeated:
        raise InvalidInputError(f"suboptimality_breakdown: row {repeated[0]!r} appears twice; give one table")
    feasible = "duration_feasible_s" in table.columns
    t = {}
    for r in table.itertuples():
        value = r.duration_feasible_s if feasible else r.duration_s
        if value is not None and np.isfinite(float(value)):
            t[r.row] = float(value)
    if feasible and "ratio_to_optimum" in table.columns and "casadi_free" in t:  # the table's T*, its ratios' divisor
        ratio = float(table.set_index("row").loc["casadi_free", "ratio_to_optimum"])
        if np.isfinite(ratio) and ratio > 0:
            t["casadi_free"] = t["casadi_free"] / ratio
    bad = [k for k, v in t.items() if v <= 0.0]
    if bad:
        raise InvalidInputError(f"suboptimality_breakdown: row {bad[0]!r} has duration {t[bad[0]]:g} s; a motion "
                                "time is > 0")
    out = []
    free = t.get("casadi_free")
    for case, (ap, topp, via) in BREAKDOWN_ROWS.items():
        if any(r not in t for r in (ap, topp, via)) or free is None:
            continue
        total = t[ap] - free
        out.append({"case": case, "T_ap_s": t[ap], "T_toppra_ap_path_s": t[topp], "T_casadi_ap_via_speeds_s": t[via],
                    "T_casadi_free_s": free, "time_scaling_loss_s": t[ap] - t[topp],
                    "path_loss_s": t[topp] - t[via], "via_speed_loss_s": t[via] - free,
                    "ratio_ap_to_optimum": t[ap] / free,
                    "share_time_scaling": (t[ap] - t[topp]) / total if total > 0 else np.nan})
    if "casadi_stop" in t and free is not None:
        out.append({"case": "stop", "T_casadi_stop_s": t["casadi_stop"], "T_casadi_free_s": free,
                    "stop_cost_s": t["casadi_stop"] - free})
    return out
