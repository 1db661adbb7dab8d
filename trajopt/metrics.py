"""Where the thesis planner loses time: a decomposition of T_AP / T* from the benchmark table.

For a case (A: no rectification, B: rectified), with all times under the constraint set ``torque`` (the one the
thesis planner keeps):

- time-scaling loss: T_AP - T_TOPP(AP path), what the time-optimal parameterisation of AP's *own* path saves;
- path and via-speed loss: T_TOPP(AP path) - T_casadi_free, what a free path through the same via points saves
  on top (AP's path geometry and its heuristic via-point speeds together);
- for reference, the cost of stopping at the via points: T_casadi_stop - T_casadi_free.
"""

from __future__ import annotations

import numpy as np

BREAKDOWN_ROWS = {"A": ("ap_a", "toppra_ap_a"), "B": ("ap_b", "toppra_ap_b")}


def suboptimality_breakdown(table) -> list[dict]:
    """Rows of the decomposition from a benchmark table (a DataFrame as written by ``trajopt reproduce``)."""
    t = {r.row: float(r.duration_s) for r in table.itertuples() if r.duration_s is not None
         and np.isfinite(float(r.duration_s))}
    out = []
    free = t.get("casadi_free")
    for case, (ap, topp) in BREAKDOWN_ROWS.items():
        if ap not in t or topp not in t or free is None:
            continue
        out.append({"case": case, "T_ap_s": t[ap], "T_toppra_ap_path_s": t[topp], "T_casadi_free_s": free,
                    "time_scaling_loss_s": t[ap] - t[topp], "path_and_via_speed_loss_s": t[topp] - free,
                    "ratio_ap_to_optimum": t[ap] / free,
                    "share_time_scaling": (t[ap] - t[topp]) / (t[ap] - free) if t[ap] > free else np.nan})
    if "casadi_stop" in t and free is not None:
        out.append({"case": "stop", "T_casadi_stop_s": t["casadi_stop"], "T_casadi_free_s": free,
                    "stop_cost_s": t["casadi_stop"] - free})
    return out
