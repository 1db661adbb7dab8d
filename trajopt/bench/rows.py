"""The rows of the main job's table (see :mod:`trajopt.bench.reproduce`), as data.

A row is a method name (from the registry), its options, a case of the task (A: every segment MOVEA, B: every
segment MOVEL, as in the thesis's section 4.2), and the verdict the validator is expected to give it. A derived
row names its source explicitly: ``retime`` (TOPP re-timing the source row's path), ``via_speeds`` (CasADi with
the source row's via-point joint speeds imposed), ``warm_start`` (CasADi started from the source row), and
``rectification_point`` (ILA's added point is the planner's eq. 3.17 rectification point of the last segment).
The constraint set is the options' ``constraint_set`` (the method's default when not given).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..core.result import ConstraintSet

TORQUE, TORQUE_SPEED = ConstraintSet.TORQUE.value, ConstraintSet.TORQUE_SPEED.value
QUICK_CASADI_NODES = 10  # nodes per phase in the quick configuration (tests, notebooks)
QUICK_CASADI_MAX_NODES = 20  # the quick T* rows: N = 10 and 20
# The quick rows keep the method's 4 torque checks per interval: the re-timing and the local margin rounds below
# hold the torque between them at N = 10 as well (every quick CasADi row passes, at a peak torque of at most
# 1.00001 x its limit, 2026-12-25; 1.00054 with local rounds on every row), and the rows share their compiled
# stage with the other 4-check solves. Before the local rounds they ran 8 checks (at 4, AP B's via speeds left
# 1.023 x between), three more libraries to compile: the quick table took 43 s, 30 s at 4 (libraries cached, idle,
# 2026-12-24).
TABLE_CASADI_NODES = 20  # nodes per phase of the full table's CasADi rows (the T* rows' first solve)
TABLE_CASADI_MAX_NODES = 80  # the full table's T* rows refine 20 -> 40 -> 80 until the gap is below 0.2 %
# How the CasADi rows hold the torque limits between the transcription's check points, where its cubics bulge.
# A row re-times its solution's own path (``retime``: TOPP-RA in closed form on 1600 intervals, kept when shorter
# and valid), which removes the cost of the method's default uniform 0.5 % margin: measured in this table
# (2026-12-25, twenty-ninth session; benchmarks/README.md, "the table's CasADi rows re-timed"), T* (torque, refined
# 20 -> 80) 0.973888 s at a peak of 1.000065 x a limit at 1 ms in 18.5 s of compute, against 0.974881 s (0.99996)
# in 24.9 s with local margins and no re-timing; torque+speed 1.870241 s against 1.870252 s; stopping at the via
# points 1.152745 s against 1.154162 s. The method's defaults otherwise (its uniform margin, no local rounds).
TABLE_CASADI_RETIMED = {"retime": True}
# Local margins (no uniform one: the rows of the intervals whose torque bulges past a limit at 0.2 ms sampling are
# tightened and the problem solved again, ``local_margin_rounds``) where a re-timing cannot do the work: with a
# deviation bound (the rounds tighten its rows too; the row is then re-timed as well, 1.110612 s against
# 1.112515 s) and with imposed via-point speeds (a re-timing would change their magnitudes; refused).
TABLE_CASADI_LOCAL = {"torque_margin": 0.0, "local_margin_rounds": 4}
TOPP_GRID = 400  # TOPP grid intervals (150 lets ILA B's re-timed speeds exceed their limits by 3 % between nodes)
SOURCE_USES = ("retime", "via_speeds", "warm_start", "rectification_point")
VERDICTS = ("pass", "fail")
# The thesis planner converges when step 6 changes no bound by more than its 5 % tolerance (section 4.2.2);
# its peak torques land up to a few percent over the limits, which the common 1 % tolerance reports.
AP_OVER_LIMIT = "the thesis planner stops within its 5 % convergence tolerance: torques up to a few % over"


@dataclass(frozen=True)
class Row:
    """One row of the table.

    Attributes:
        key: the row's name (``ap_a``, ``casadi_free``, ...).
        method: registry name of the method.
        description: what the row is, in a few words.
        case: ``A`` (every segment MOVEA) or ``B`` (every segment MOVEL).
        options: option values of the method (names and values as ``trajopt methods`` lists them).
        expected_verdict: ``pass`` or ``fail``: what the validator is expected to say in the row's set.
        expected_reason: why a row is expected to fail (shown in the table).
        source_row: the row this one is derived from (None for a row of its own).
        source_use: how the source feeds this row (one of SOURCE_USES).
        optimum: True for the T* row of its constraint set (the free-path CasADi optimum).
    """

    key: str
    method: str
    description: str
    case: str = "B"
    options: Mapping[str, Any] = field(default_factory=dict)
    expected_verdict: str = "pass"
    expected_reason: str = ""
    source_row: str | None = None
    source_use: str | None = None
    optimum: bool = False

    def __post_init__(self):
        if self.case not in ("A", "B"):
            raise ValueError(f"row {self.key}: case must be 'A' or 'B', got {self.case!r}")
        if self.expected_verdict not in (*VERDICTS, ""):
            raise ValueError(f"row {self.key}: expected_verdict must be one of {VERDICTS}")
        if self.source_use is not None and self.source_use not in SOURCE_USES:
            raise ValueError(f"row {self.key}: source_use must be one of {SOURCE_USES}")
        if (self.source_row is None) != (self.source_use in (None, "rectification_point")):
            raise ValueError(f"row {self.key}: a source row needs a source use and conversely")


def _ila(key, description, **options) -> Row:
    added = options.get("added_point") == "given"
    return Row(key, "ila", description, options=options,
               source_use="rectification_point" if added else None)


def _ap(key, case, description, **options) -> Row:
    return Row(key, "ap", description, case=case, options=options)


def _ap_plus(key, description, **options) -> Row:
    return Row(key, "ap_plus", description, case="B", options=options)


AP_PLUS_DEVIATION_M = 0.03  # the bound of the ap_plus_b_3cm rows (the casadi_dev3cm optimum's)
# The ablation of ap_plus (case B): step 6's programme off, each improvement switched off in turn, and all of them
# (the exact timing alone).
AP_PLUS_ABLATION: tuple[Row, ...] = (
    _ap_plus("ap_plus_b_no_programme", "ap_plus without step 6 (the knot-state programme)", knot_programme=False),
    _ap_plus("ap_plus_b_3cm_no_programme", "ap_plus, 3 cm, without step 6 (the knot-state programme)",
             max_deviation_m=AP_PLUS_DEVIATION_M, knot_programme=False),
    _ap_plus("ap_plus_b_fixed_knots", "ap_plus, step 6's fixed stage alone (no knot moves)",
             free_rectification_points=False, free_midpoints=False),
    _ap_plus("ap_plus_b_3cm_fixed_knots", "ap_plus, 3 cm, step 6's fixed stage alone (no knot moves)",
             max_deviation_m=AP_PLUS_DEVIATION_M, free_rectification_points=False, free_midpoints=False),
    _ap_plus("ap_plus_b_exact", "ap_plus, no improvement: step-2 speeds, E = F = 0, step 5 (exact timing only)",
             dynamic_via_speeds=False, boundary_accelerations=False),
    _ap_plus("ap_plus_b_no_speeds", "ap_plus without improvement 1 (step-2 speeds)", dynamic_via_speeds=False),
    _ap_plus("ap_plus_b_no_ef", "ap_plus without improvement 2 (E = F = 0)", boundary_accelerations=False),
    _ap_plus("ap_plus_b_3cm_exact", "ap_plus, 3 cm, without improvements 1 and 2",
             max_deviation_m=AP_PLUS_DEVIATION_M, dynamic_via_speeds=False, boundary_accelerations=False),
    _ap_plus("ap_plus_b_3cm_no_speeds", "ap_plus, 3 cm, without improvement 1 (step-2 speeds)",
             max_deviation_m=AP_PLUS_DEVIATION_M, dynamic_via_speeds=False),
    _ap_plus("ap_plus_b_3cm_no_ef", "ap_plus, 3 cm, without improvement 2 (E = F = 0)",
             max_deviation_m=AP_PLUS_DEVIATION_M, boundary_accelerations=False),
)


def _topp(key, method, source, constraint_set, description) -> Row:
    return Row(key, method, description, options={"constraint_set": constraint_set, "n_grid": TOPP_GRID},
               source_row=source, source_use="retime")


def _casadi(key, description, constraint_set=TORQUE, source="ap_a", use="warm_start", optimum=False,
            limits: Mapping[str, Any] = TABLE_CASADI_RETIMED, **options) -> Row:
    return Row(key, "casadi", description, options={"constraint_set": constraint_set, **limits, **options},
               source_row=source, source_use=use, optimum=optimum)


ROWS_TABLE: tuple[Row, ...] = (
    _ila("ila_a", "ILA, no stop"),
    _ila("ila_b", "ILA, stops + added point", stop_at_points=True, added_point="given"),
    _ila("ila_c", "ILA, stops, also at the added point", stop_at_points=True, added_point="given",
         stop_at_added_point=True),
    _ap("ap_a", "A", "thesis planner, listing, MOVEA", variant="listing"),
    _ap("ap_b", "B", "thesis planner, listing, MOVEL", variant="listing"),
    _ap("ap_text_a", "A", "thesis planner, eq. 3.13, MOVEA", variant="text"),
    _ap("ap_text_b", "B", "thesis planner, eq. 3.13, MOVEL", variant="text"),
    _ap("ap_a_speed", "A", "thesis planner, listing, speed limits kept", variant="listing",
        constraint_set=TORQUE_SPEED),
    _ap_plus("ap_plus_b", "ap_plus: dynamic speeds, non-zero E/F, step 5, exact timing"),
    Row("ap_plus_a", "ap_plus", "ap_plus on case A (MOVEA: step 6 moves a knot inside each transition)", case="A"),
    _ap_plus("ap_plus_b_3cm", "ap_plus with the hand within 3 cm of the lines", max_deviation_m=AP_PLUS_DEVIATION_M),
    _ap_plus("ap_plus_b_speed", "ap_plus with the speed limits kept", constraint_set=TORQUE_SPEED),
    *AP_PLUS_ABLATION,
    _topp("toppra_ap_a", "toppra", "ap_a", TORQUE, "TOPP-RA on AP case A's path"),
    _topp("toppra_ap_b", "toppra", "ap_b", TORQUE, "TOPP-RA on AP case B's path"),
    _topp("convex_ap_b", "convex_topp", "ap_b", TORQUE, "convex TOPP on AP case B's path"),
    _topp("toppra_ila_b", "toppra", "ila_b", TORQUE_SPEED, "TOPP-RA on ILA case B's path"),
    Row("toppra_spline", "toppra", "cubic spline + TOPP-RA", options={"constraint_set": TORQUE, "n_grid": TOPP_GRID}),
    Row("toppra_spline_speed", "toppra", "cubic spline + TOPP-RA, speed limits",
        options={"constraint_set": TORQUE_SPEED, "n_grid": TOPP_GRID}),
    _casadi("casadi_free", "CasADi optimum, free path (T*)", optimum=True),
    _casadi("casadi_free_speed", "CasADi optimum, free path, speed limits (T*)", TORQUE_SPEED, optimum=True),
    _casadi("casadi_dev3cm", "CasADi optimum, hand within 3 cm of the lines", source="ap_b", max_deviation_m=0.03,
            limits=TABLE_CASADI_LOCAL, local_deviation_margins=True, retime=True),
    _casadi("casadi_stop", "CasADi optimum, stopping at every via point", source="ila_b", stop_at_via_points=True),
    _casadi("casadi_ap_a_via", "CasADi optimum with AP case A's via-point speeds", use="via_speeds",
            limits=TABLE_CASADI_LOCAL),
    _casadi("casadi_ap_b_via", "CasADi optimum with AP case B's via-point speeds", source="ap_b", use="via_speeds",
            limits=TABLE_CASADI_LOCAL),
)


def _expect(rows: tuple[Row, ...], failing: Mapping[str, str]) -> dict[str, Row]:
    """The rows by key, with the expected failures (key -> reason) applied."""
    from dataclasses import replace

    out = {r.key: r for r in rows}
    for key, reason in failing.items():
        out[key] = replace(out[key], expected_verdict="fail", expected_reason=reason)
    return out


# Measured on the thesis task (the oracle's figures: the same durations to 4 digits).
EXPECTED_FAILURES: dict[str, str] = {
    "ap_a": AP_OVER_LIMIT + " (motor 3: 1.032 x its limit)",
    "ap_b": AP_OVER_LIMIT + " (motor 3: 1.017 x)",
    "ap_text_a": "eq. 3.13's via-point speed takes joint 3 2.55 deg past its 295 deg limit (as the oracle's eqfix)",
    "ap_text_b": AP_OVER_LIMIT + " (motor 3: 1.041 x)",
}

ROWS: dict[str, Row] = _expect(ROWS_TABLE, EXPECTED_FAILURES)
