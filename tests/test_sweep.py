"""The epsilon sweep: tidy rows, reruns skip what exists, failures are rows."""

from pathlib import Path

import numpy as np
import pandas as pd

from trajopt.bench.sweep import SWEEP_COLUMNS, SweepConfig, run_epsilon_sweep

ROOT = Path(__file__).resolve().parents[1]


def test_config_file_has_at_least_21_values_from_0_to_half():
    cfg = SweepConfig.from_toml(ROOT / "experiments" / "epsilon_sweep" / "config.toml")
    assert len(cfg.epsilons) >= 21 and cfg.epsilons[0] == 0.0 and cfg.epsilons[-1] == 0.5


def test_sweep_rows_rerun_and_failures(tmp_path):
    out = tmp_path / "sweep.csv"
    log = []
    cfg = SweepConfig(epsilons=(0.1, 1.5), frontier=False)  # 1.5 is outside [0, 1]: a row with its error
    df = run_epsilon_sweep(cfg, out, progress=log.append)
    assert list(df.columns) == SWEEP_COLUMNS and len(df) == 2
    ok = df[df.epsilon == 0.1].iloc[0]
    # AP case B at the thesis's epsilon (oracle: 1.5898 s); motor 3 at 1.017 x its limit fails the 1 % tolerance
    assert ok.status == "ok" and ok.verdict == "fail"
    np.testing.assert_allclose(ok.duration_s, 1.5898, rtol=1e-4)
    np.testing.assert_allclose(ok.peak_torque_ratio, 1.0166, rtol=1e-3)
    assert ok.duration_s < ok.duration_feasible_s < ok.duration_s * ok.peak_torque_ratio ** 0.5
    bad = df[df.epsilon == 1.5].iloc[0]
    assert bad.status == "error" and "epsilon" in bad.error and "[0, 1]" in bad.error
    n_log = len(log)
    again = run_epsilon_sweep(cfg, out, progress=log.append)
    assert len(again) == 2 and len(log) == n_log  # nothing recomputed
    assert len(pd.read_csv(out)) == 2
