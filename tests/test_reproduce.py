"""The main job on the quick configuration: every row's verdict, the table's columns, and its numbers."""

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from trajopt.bench import reproduce
from trajopt.bench.reproduce import COLUMNS, mismatches, run_reproduce
from trajopt.bench.rows import ROWS
from trajopt.cli import main
from trajopt.core.errors import InvalidInputError, TrajoptError
from trajopt.core.trajectory import read_csv

REQUIRED_COLUMNS = ["row", "method", "constraint_set", "expected_verdict", "verdict", "duration_s",
                    "duration_feasible_s", "ratio_to_optimum", "t_star_s", "t_star_2n_s", "peak_torque_ratio",
                    "peak_speed_ratio", "visits_points", "stops_at_points", "max_deviation_cm", "compute_time_s"]
ORACLE_REL = 1e-4  # the oracle prints 4 digits (tests/test_planner_oracle.py compares to them too)
ANALYTIC_S = 1e-9  # [s] ILA's times are sums of closed-form segment times
TOPP_PIN_REL = 2e-4  # TOPP durations pinned to this run's values (grid of 400; two solvers agree to 4e-5)


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    df = run_reproduce(out, quick=True, progress=lambda *a, **k: None)
    return out, df.set_index("row", drop=False)


def test_every_row_has_its_expected_verdict(table):
    _, df = table
    assert list(df["row"]) == list(ROWS)
    assert mismatches(df) == []
    assert set(df[df.expected_verdict == "fail"]["row"]) == {"ap_a", "ap_b", "ap_text_a", "ap_text_b"}
    # eq. 3.13's case A takes joint 3 past its position limit, which no time scaling mends: the method boundary
    # says validation_failed (trajectory kept, verdict fail); AP's torque excesses are the table's to scale: ok
    assert df.loc["ap_text_a", "status"] == "validation_failed"
    assert (df.drop(index="ap_text_a")["status"] == "ok").all()


def test_columns_and_files(table):
    out, df = table
    assert set(REQUIRED_COLUMNS) <= set(COLUMNS) and list(df.columns) == COLUMNS
    on_disk = pd.read_csv(out / "table.csv")
    assert list(on_disk["row"]) == list(df["row"])
    for row in df["row"]:
        t, q, _, _ = read_csv(out / "trajectories" / f"{row}.csv")
        np.testing.assert_allclose(t[-1], df.loc[row, "duration_s"], atol=1e-9)
        assert (out / "figures" / f"path_{row}.png").stat().st_size > 0
    md = (out / "table.md").read_text()
    assert "thesis_time_s" in md and md.count("\n| ") == len(df) + 1
    assert not (out / "table.partial.csv").exists()


def test_thesis_planner_rows_are_the_oracles(table):
    _, df = table
    for row, t in {"ap_a": 1.7285, "ap_b": 1.5898, "ap_text_a": 1.5730, "ap_text_b": 1.4925}.items():
        assert df.loc[row, "duration_s"] == pytest.approx(t, rel=ORACLE_REL)


def test_ila_rows(table):
    _, df = table
    for row, t in {"ila_a": 2.251594, "ila_b": 3.051594, "ila_c": 3.451594}.items():
        assert df.loc[row, "duration_s"] == pytest.approx(t, abs=1e-6)
    assert (df.loc[["ila_a", "ila_b", "ila_c"], "constraint_set"] == "speed+acceleration").all()
    assert (df.loc[["ila_a", "ila_b", "ila_c"], "compared_in"] == "torque+speed").all()
    assert not df.loc["ila_a", "visits_points"] and df.loc["ila_b", "stops_at_points"]


def test_topp_rows_pinned(table):
    _, df = table
    for row, t in {"toppra_ap_a": 1.423817, "toppra_ap_b": 1.355472, "toppra_spline": 1.294522}.items():
        assert df.loc[row, "duration_s"] == pytest.approx(t, rel=TOPP_PIN_REL)
    assert df.loc["convex_ap_b", "duration_s"] == pytest.approx(df.loc["toppra_ap_b", "duration_s"], rel=TOPP_PIN_REL)


def test_feasible_duration_and_ratios(table):
    _, df = table
    passing = df[df.verdict == "pass"]
    np.testing.assert_array_equal(passing["duration_feasible_s"], passing["duration_s"])
    over = df.loc[["ap_a", "ap_b", "ap_text_b"]]
    # slowing by k divides the dynamic part of the torque by k^2: a 3.2 % peak needs less than 1.6 % more time
    assert (over["duration_feasible_s"] > over["duration_s"]).all()
    assert (over["duration_feasible_s"] < over["duration_s"] * over["peak_torque_ratio"] ** 0.5).all()
    assert np.isnan(df.loc["ap_text_a", "duration_feasible_s"])  # a position limit: no time scaling helps
    own = {"torque": df.loc["casadi_free", "duration_feasible_s"],
           "torque+speed": df.loc["casadi_free_speed", "duration_feasible_s"]}
    for r in df.itertuples():
        if np.isfinite(r.duration_feasible_s):
            # the shortest of T* at N, at 2N and the T* row's own motion (its 2N solution's path re-timed)
            best = min(r.t_star_s, r.t_star_2n_s, own[r.compared_in])
            assert r.ratio_to_optimum == pytest.approx(r.duration_feasible_s / best, rel=1e-12)
            assert r.ratio_to_optimum >= 1.0 - abs(r.t_star_s - r.t_star_2n_s) / best, r.row
    for key in ("casadi_free", "casadi_free_speed"):
        t_star = df.loc[key]
        # the N solution is the coarser refinement step; the row reports its finest (2N) solution re-timed along its
        # path, which removes the transcription's uniform margin: shorter
        assert t_star.t_star_s > t_star.t_star_2n_s > t_star.duration_s, key
        assert t_star.ratio_to_optimum == 1.0, key
    assert df[df.compared_in == "torque"]["t_star_s"].nunique() == 1


def test_reproduce_exits_non_zero_on_an_unexpected_verdict(tmp_path, monkeypatch, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "ok"), "--rows", "ila_a", "--no-figures"]) == 0
    monkeypatch.setitem(reproduce.ROWS, "ila_a", replace(ROWS["ila_a"], expected_verdict="fail"))
    assert main(["reproduce", "--out", str(tmp_path / "bad"), "--rows", "ila_a", "--no-figures"]) == 1
    err = capsys.readouterr().err
    assert "ila_a: verdict pass, expected fail" in err


def test_rerun_replaces_what_it_owns(tmp_path):
    out = tmp_path / "out"
    run_reproduce(out, rows=["ila_a", "ila_b"], figures=False, progress=lambda *a, **k: None)
    (out / "notes.txt").write_text("mine")
    (out / "trajectories" / "mine.csv").write_text("mine")  # the user's files beside the rows' (removed before)
    (out / "figures").mkdir()
    (out / "figures" / "my.png").write_text("mine")
    (out / "figures" / "path_ila_b.png").write_text("an earlier run's figure")
    run_reproduce(out, rows=["ila_a"], figures=False, progress=lambda *a, **k: None)
    assert sorted(p.name for p in (out / "trajectories").iterdir()) == ["ila_a.csv", "mine.csv"]
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["my.png"]
    assert (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("workers", [0, True, 2.0, "2"])
def test_run_reproduce_refuses_a_bad_number_of_workers(tmp_path, workers):
    with pytest.raises(InvalidInputError, match=r"workers must be an integer in \[1, 64\]"):
        run_reproduce(tmp_path / "o", rows=["ila_a"], workers=workers, progress=lambda *a, **k: None)
    assert not (tmp_path / "o").exists()


def test_run_reproduce_refuses_a_row_named_twice(tmp_path):
    with pytest.raises(InvalidInputError, match="rows named twice: ila_a; name each row once"):
        run_reproduce(tmp_path / "o", rows=["ila_a", "ap_a", "ila_a"], progress=lambda *a, **k: None)
    assert not (tmp_path / "o").exists()


def test_a_task_out_of_the_robots_reach_is_one_error_before_any_row(tmp_path):
    """The thesis task's poses on the UR5 (no IK solution): before, each of the 34 rows failed with the same error
    and a table of error rows was written."""
    from trajopt.core.errors import UnreachablePoseError
    from trajopt.core.robots import make_robot
    from trajopt.core.tasks import thesis_task

    rows: list[str] = []
    with pytest.raises(UnreachablePoseError, match=r"P1: no inverse-kinematics solution .* out of reach of ur5"):
        run_reproduce(tmp_path / "o", robot=make_robot("ur5"), task=thesis_task(), workers=1,
                      progress=lambda *a, **k: rows.append(str(a)))
    assert not (tmp_path / "o").exists() and rows == []


def test_a_row_worker_that_dies_is_named_with_its_error():
    from trajopt.bench.row_workers import run_rows

    seen = []
    with pytest.raises(TrajoptError, match=r"row ila_[ab]: its worker process died \(exit code 1: TypeError: .*bogus"):
        run_rows({"bogus": 1}, ["ila_a", "ila_b"], 2, lambda key, entry: seen.append(key))
    assert seen == []


def test_a_t_star_row_that_fails_the_validator_supplies_no_ratio():
    """A casadi_free through an obstacle of the task (validation_failed) gave every ratio of its set before."""
    from trajopt.bench.reproduce import Context, _add_ratios
    from trajopt.core.robots import irb6
    from trajopt.core.tasks import thesis_task

    ctx = Context(irb6(), thesis_task(), quick=True)
    entries = [{"row": "casadi_free", "verdict": "fail", "status": "validation_failed", "compared_in": "torque",
                "duration_s": 0.98, "duration_feasible_s": float("nan"), "compute_time_s": 1.0},
               {"row": "ap_b", "verdict": "fail", "status": "ok", "compared_in": "torque", "duration_s": 1.59,
                "duration_feasible_s": 1.62, "compute_time_s": 0.1}]
    said: list[str] = []
    _add_ratios(ctx, entries, said.append)
    assert "ratio_to_optimum" not in entries[1] and "t_star_s" not in entries[1]
    assert said == ["T* (torque): the row casadi_free is validation_failed with verdict fail: no ratio in this set"]
