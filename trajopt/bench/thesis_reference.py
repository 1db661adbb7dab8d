"""Numbers printed in the thesis and produced by its own program, for labelled comparison columns only.

Sources: Table 4.2 (seed lines 1130-1140) and section 4.2 for the thesis; the oracle (the thesis's Fortran,
repaired and run: ``shared/oracle/README.md``, ``thesis-task/{main,eqfix}/case{A,B}/summary.txt``) for the
program's figures. Nothing here is used to compute a result.
"""

from __future__ import annotations

# Table 4.2: compute time [s] on a 20 MHz 386, max deviation [cm], motion time [s].
THESIS_TABLE_4_2 = {
    "ila_a": {"compute_s": 7.0, "visits": False, "stops": False, "deviation_cm": 30.0, "time_s": 1.83},
    "ila_b": {"compute_s": 8.0, "visits": True, "stops": True, "deviation_cm": 10.0, "time_s": 3.05},
    "ila_c": {"compute_s": 8.0, "visits": True, "stops": True, "deviation_cm": 10.0, "time_s": 3.45},
    "ap_a": {"compute_s": 150.0, "visits": True, "stops": False, "deviation_cm": 30.0, "time_s": 1.71},
    "ap_b": {"compute_s": 474.0, "visits": True, "stops": False, "deviation_cm": 3.0, "time_s": 1.60},
}

# The oracle's figures (variant main = listing, eqfix = text).
ORACLE = {
    "ap_a": {"time_s": 1.7285, "via_times_s": (0.4502, 0.7565, 1.7285), "limiting_joints": (3, 3, 1),
             "iterations_phase1": 8, "deviation_cm": 31.7},
    "ap_b": {"time_s": 1.5898, "iterations_phase1": 8, "iterations_phase2": 30, "deviation_cm": 5.3},
    "ap_text_a": {"time_s": 1.5730, "via_times_s": (0.4347, 0.7466, 1.5730), "limiting_joints": (3, 2, 1),
                  "iterations_phase1": 8, "deviation_cm": 28.8},
    "ap_text_b": {"time_s": 1.4925, "iterations_phase1": 8, "iterations_phase2": 33, "deviation_cm": 11.3},
}
