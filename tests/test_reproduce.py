"""The main job on the quick configuration: the table's shape and its invariants."""

import numpy as np
import pandas as pd
import pytest

from trajopt.bench.reproduce import COLUMNS, ROWS, run_reproduce
from trajopt.core.trajectory import read_csv

# How much a method may seem faster than the CasADi optimum under the same constraint set: the optimum's own
# discretisation error at the quick configuration's nodes per phase (benchmarks/bench_casadi.py measures N vs 2N).
OPTIMUM_DISCRETISATION_REL = 0.02
TOPP_GRID_REL = 0.005  # TOPP on a path vs the method's own timing of that path (grid error, quick grid)
REQUIRED_ROWS = ["ila_a", "ila_b", "ila_c", "ap_a", "ap_b", "ap_text_a", "ap_text_b", "toppra_ap_a", "toppra_ap_b",
                 "toppra_spline", "convex_ap_b", "casadi_free", "casadi_free_speed", "casadi_dev3cm", "casadi_stop"]


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    df = run_reproduce(out, quick=True, progress=lambda *a, **k: None)
    return out, df


def test_every_required_row_ran(table):
    out, df = table
    assert set(REQUIRED_ROWS) <= set(ROWS) and set(REQUIRED_ROWS) <= set(df["row"])
    assert list(df.columns) == COLUMNS
    errors = df[df["verdict"].str.startswith("ERROR")]
    assert errors.empty, errors[["row", "verdict"]].to_string()
    on_disk = pd.read_csv(out / "table.csv")
    assert list(on_disk["row"]) == list(df["row"])
    for row in df["row"]:
        t, q, _, _ = read_csv(out / "trajectories" / f"{row}.csv")
        np.testing.assert_allclose(t[-1], df.set_index("row").loc[row, "duration_s"], atol=1e-9)
        assert (out / "figures" / f"path_{row}.png").stat().st_size > 0
        assert (out / "figures" / f"torques_{row}.png").stat().st_size > 0
    md = (out / "table.md").read_text()
    assert "thesis_time_s" in md and md.count("\n| ") == len(df) + 1


def test_ratios_to_the_optimum_within_the_same_constraint_set(table):
    _, df = table
    for r in df.itertuples():
        if r.optimum_row is None or (isinstance(r.optimum_row, float) and np.isnan(r.optimum_row)):
            continue
        opt = df.set_index("row").loc[r.optimum_row]
        assert opt["constraint_set"] == r.constraint_set
        assert r.ratio_to_optimum >= 1.0 - OPTIMUM_DISCRETISATION_REL, (r.row, r.ratio_to_optimum)
    assert set(df[df.constraint_set == "torque"]["optimum_row"]) == {"casadi_free"}


def test_time_optimal_parameterisation_is_never_slower_on_its_path(table):
    _, df = table
    d = df.set_index("row")["duration_s"]
    assert d["toppra_ap_a"] <= d["ap_a"] * (1 + TOPP_GRID_REL)
    assert d["toppra_ap_b"] <= d["ap_b"] * (1 + TOPP_GRID_REL)
    assert abs(d["convex_ap_b"] - d["toppra_ap_b"]) <= 0.01 * d["toppra_ap_b"]


def test_thesis_numbers_only_in_their_columns(table):
    _, df = table
    thesis_rows = set(df[df["thesis_time_s"].notna()]["row"])
    assert thesis_rows == {"ila_a", "ila_b", "ila_c", "ap_a", "ap_b"}


def test_validator_verdicts(table):
    _, df = table
    v = df.set_index("row")["verdict"]
    for row in ["ap_a", "ap_b", "toppra_ap_a", "toppra_ap_b", "convex_ap_b", "toppra_spline", "casadi_free",
                "casadi_free_speed", "casadi_dev3cm", "casadi_stop", "ila_b", "ila_c"]:
        assert v[row] == "pass", (row, v[row])
    dev = df.set_index("row")["max_deviation_cm"]
    assert dev["casadi_dev3cm"] <= 3.0 + 0.05  # the bound, checked on dense sampling (0.5 mm slack)
