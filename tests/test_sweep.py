"""The epsilon sweep on the suite engine: tidy rows, reruns skip what is stored, failures are rows."""

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from trajopt.bench.sweep import SWEEP_COLUMNS, SweepConfig, run_epsilon_sweep

ROOT = Path(__file__).resolve().parents[1]
THESIS_AP_B_S = 1.5898  # AP case B at epsilon 0.1 (the oracle's figure)
# CasADi bounds the deviation at its nodes; between them, at 8 nodes per phase, the validator's 1 ms sampling
# measures the hand 1.9 % past the bound on the thesis task (epsilon 0.1)
DEVIATION_BETWEEN_NODES_REL = 0.05


def test_config_file_sweeps_epsilon_from_0_to_1():
    cfg = SweepConfig.from_toml(ROOT / "experiments" / "epsilon_sweep" / "config.toml")
    assert len(cfg.epsilons) >= 21 and cfg.epsilons[0] == 0.0 and cfg.epsilons[-1] == 1.0
    assert cfg.suite is None
    suite_cfg = SweepConfig.from_toml(ROOT / "experiments" / "epsilon_sweep" / "smoke_suite.toml")
    assert Path(suite_cfg.suite).name == "smoke.toml" and Path(suite_cfg.suite).exists()
    # one AP job per epsilon and one frontier job per AP job, on every task of the suite
    from trajopt.bench.suite import expand_jobs

    jobs = expand_jobs(suite_cfg.suite_config(), check_options=False)
    n_tasks = len({j.task_id for j in jobs})
    assert n_tasks == 3 and len(jobs) == 2 * n_tasks * len(suite_cfg.epsilons)
    frontier = [j for j in jobs if j.entry == "casadi_frontier"]
    assert all(j.source.entry == "ap_eps" and j.use == "deviation_bound" for j in frontier)


def test_sweep_rows_rerun_and_failures(tmp_path):
    out = tmp_path / "sweep.csv"
    log = []
    # at epsilon 1 the listing's rectification point of segment 2 is infeasible: a row with its error
    cfg = SweepConfig(epsilons=(0.1, 1.0), frontier=False, workers=1)
    df = run_epsilon_sweep(cfg, out, progress=log.append)
    assert list(df.columns) == SWEEP_COLUMNS and len(df) == 2 and df.attrs["n_run"] == 2
    ok = df[df.epsilon == 0.1].iloc[0]
    # AP case B at the thesis's epsilon; motor 3 at 1.017 x its limit fails the 1 % tolerance
    assert ok.status == "ok" and ok.verdict == "fail" and ok.task == "thesis"
    np.testing.assert_allclose(ok.duration_s, THESIS_AP_B_S, rtol=1e-4)
    np.testing.assert_allclose(ok.peak_torque_ratio, 1.0166, rtol=1e-3)
    assert ok.duration_s < ok.duration_feasible_s < ok.duration_s * ok.peak_torque_ratio ** 0.5
    bad = df[df.epsilon == 1.0].iloc[0]
    assert bad.status == "error" and bad.error.startswith("infeasible: rectification point of segment 2")
    again = run_epsilon_sweep(cfg, out, progress=log.append)
    assert again.attrs["n_run"] == 0  # nothing recomputed
    pd.testing.assert_frame_equal(again, df, check_dtype=False)
    assert len(pd.read_csv(out)) == 2


def test_frontier_is_the_optimum_at_ap_deviation(tmp_path):
    cfg = SweepConfig(epsilons=(0.1,), frontier=True, casadi_nodes_per_phase=8, workers=1)
    df = run_epsilon_sweep(cfg, tmp_path / "sweep.csv", progress=lambda *a, **k: None)
    ap = df[df.kind == "ap"].iloc[0]
    fr = df[df.kind == "casadi_frontier"].iloc[0]
    assert fr.status == "ok", fr.error
    assert fr.bound_cm == ap.max_deviation_cm and fr.epsilon == 0.1
    assert fr.max_deviation_cm <= ap.max_deviation_cm * (1 + DEVIATION_BETWEEN_NODES_REL)
    assert fr.duration_feasible_s < ap.duration_feasible_s


def test_sweep_of_a_task_file_on_a_urdf_arm(tmp_path):
    """``--task`` / ``--robot``: the UR5 task file swept over epsilon; each row is the planner's own plan of it."""
    from trajopt.bench.registry import solve
    from trajopt.core.tasks import load_task

    task_file = ROOT / "experiments" / "tasks" / "ur5_four_points.toml"
    cfg = SweepConfig(epsilons=(0.0, 0.3, 1.0), frontier=False, workers=1, task=str(task_file), robot="ur5",
                      initial_acceleration_rad_s2=5.0)
    df = run_epsilon_sweep(cfg, tmp_path / "sweep.csv", progress=lambda *a, **k: None)
    assert len(df) == 3 and set(df.task) == {"ur5_four_points"}
    task = load_task(task_file)
    robot = task.build_robot()
    for eps in (0.0, 0.3):
        row = df[df.epsilon == eps].iloc[0]
        direct = solve("ap", robot, task, {"epsilon": eps, "initial_acceleration_rad_s2": 5.0})
        assert row.status == "ok" and direct.ok, row.error
        np.testing.assert_allclose(row.duration_s, direct.duration_s, rtol=1e-12)
    far = df[df.epsilon == 1.0].iloc[0]  # the rectification point of segment 1 leaves the UR5's reach
    assert far.status == "error" and "rectification point of segment 1" in far.error


def test_sweep_refuses_a_robot_without_a_task():
    import pytest

    from trajopt.core.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="--robot needs --task"):
        SweepConfig(epsilons=(0.1,), robot="ur5")


def test_bad_sweep_settings_are_refused_before_any_job(tmp_path):
    """Values the methods would refuse, in a sweep file or in SweepConfig, are one-line errors before the run
    (the sweep's jobs run unchecked, so before, every job was a failed row and the run exited 0)."""
    import pytest

    from trajopt.core.errors import InvalidInputError

    for kwargs, needle in [({"epsilons": (0.1, 1.5)}, "epsilon must be in [0, 1]"),
                           ({"epsilons": (0.1,), "variant": "x"}, "unknown variant 'x'"),
                           ({"epsilons": (0.1,), "casadi_nodes_per_phase": 0}, "n_nodes_per_phase must be"),
                           ({"epsilons": ()}, "give 1 to 1000 shape factors"),
                           # from Python (a TypeError, or accepted and failing later, before)
                           ({"epsilons": None}, "epsilons must be a sequence of shape factors in [0, 1], got NoneType"),
                           ({"epsilons": 0.1}, "epsilons must be a sequence of shape factors"),
                           ({"epsilons": (0.1,), "workers": 0}, "workers must be at least 1"),
                           ({"epsilons": (0.1,), "workers": "2"}, "workers must be an integer, got '2'"),
                           ({"epsilons": (0.1,), "casadi_nodes_per_phase": "20"},
                            "casadi_nodes_per_phase must be an integer, got '20'")]:
        with pytest.raises(InvalidInputError, match=re.escape(needle)):
            SweepConfig(**kwargs)
    config = SweepConfig(epsilons=(0.1,), frontier=False)
    for out, needle in [(None, "give the output CSV's path, got None"), ("", "give the output CSV's path"),
                        (tmp_path, "is a folder; give the CSV file to write")]:  # the folder: after the whole sweep
        with pytest.raises(InvalidInputError, match=re.escape(needle)):
            run_epsilon_sweep(config, out)
    assert not any(tmp_path.iterdir())
    base = "frontier = false\n"
    for text, needle in [("n_epsilon = 100000000", "n_epsilon must be at most 1000"),
                         ("n_epsilon = 2.5", "n_epsilon must be a finite integer"),
                         ("epsilon_min = 0.8\nepsilon_max = 0.2", "epsilon_max must be >= 0.8"),
                         ('n_epsilon = 3\nfrontier = "no"', "frontier must be true or false"),
                         ('epsilons = [0.1, "a"]', "epsilons[1] must be a finite number"),
                         ("n_epsilon = 3\nworkers = 0", "workers must be >= 1"),
                         ("suite = 0", "suite must be a non-empty string"),  # before: TypeError (Path / int)
                         ('task = ["a.toml"]', "task must be a non-empty string"),
                         ("epsilon_min = 0.2\nepsilons = [0.5]", "give epsilons or epsilon_min, not both")]:
        p = tmp_path / "sweep.toml"
        p.write_text(text + "\n" + (base if "frontier" not in text else ""))
        with pytest.raises(InvalidInputError, match=re.escape(needle)):
            SweepConfig.from_toml(p)


def test_a_script_without_a_main_guard_runs_once(tmp_path):
    """multiprocessing's spawn re-ran an unguarded calling script in every Dask worker it started: each worker began
    its own sweep while it bootstrapped, and the caller got Dask's "RuntimeError: Nanny failed to start"."""
    import subprocess
    import sys

    script = tmp_path / "sweep_script.py"
    script.write_text("import sys\nfrom trajopt.bench.sweep import SweepConfig, run_epsilon_sweep\n"
                      "print('TOP LEVEL', flush=True)\n"
                      "df = run_epsilon_sweep(SweepConfig(epsilons=(0.1,), frontier=False, workers=1), sys.argv[1])\n"
                      "print('ROWS', len(df))\n")
    p = subprocess.run([sys.executable, str(script), str(tmp_path / "sweep.csv")], capture_output=True, text=True,
                       timeout=600, cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.count("TOP LEVEL") == 1 and "ROWS 1" in p.stdout, p.stdout


def test_an_interrupted_sweep_writes_its_rows_as_partial_and_no_complete_looking_csv(tmp_path, monkeypatch):
    """An interrupted sweep wrote sweep.csv under its final name (27 of 63 rows, nothing marking it partial) and the
    script exited 130 after SIGTERM. Its rows now go to sweep.partial.csv, an earlier sweep.csv is removed, and the
    signal is recorded for the exit code (143); the next complete run writes sweep.csv and removes the partial file."""
    import dataclasses

    from trajopt.bench.suite import runner
    from trajopt.core import interrupts

    out = tmp_path / "sweep.csv"
    cfg = SweepConfig(epsilons=(0.1,), frontier=False, workers=1)
    complete = run_epsilon_sweep(cfg, out, progress=lambda *a, **k: None)
    real = runner.run_suite

    def interrupted(*args, **kwargs):
        return dataclasses.replace(real(*args, **kwargs), interrupted_by="SIGTERM")

    monkeypatch.setattr(runner, "run_suite", interrupted)
    monkeypatch.setattr(interrupts.STATE, "signal_number", None)
    with pytest.raises(KeyboardInterrupt, match=r"sweep interrupted by SIGTERM; 1 of 1 jobs kept .* \(no sweep.csv\)"):
        run_epsilon_sweep(cfg, out, progress=lambda *a, **k: None)
    assert not out.exists() and interrupts.exit_code() == 143
    assert len(pd.read_csv(tmp_path / "sweep.partial.csv")) == len(complete)
    monkeypatch.setattr(runner, "run_suite", real)
    run_epsilon_sweep(cfg, out, progress=lambda *a, **k: None)
    assert out.exists() and not (tmp_path / "sweep.partial.csv").exists()
