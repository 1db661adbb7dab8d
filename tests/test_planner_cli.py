"""``trajopt plan TASK.toml --method ap --variant listing|text --out DIR``."""

import json

import pytest

from trajopt.cli import main
from trajopt.cli.plan import VALIDATOR_FAILED
from trajopt.core.trajectory import read_csv

TASK = """robot = "irb6"
[[points]]
position_m = [0.715, 0.0, 0.85]
rpy_deg = [0.0, 135.0, 0.0]
command = "MOVEA"
[[points]]
position_m = [0.80, 0.0, 1.74]
rpy_deg = [0.0, 79.5, 0.0]
command = "MOVEA"
[[points]]
position_m = [1.02, 0.0, 1.22]
rpy_deg = [0.0, 135.0, 0.0]
command = "MOVEA"
[[points]]
position_m = [0.0, 1.02, 1.22]
rpy_deg = [0.0, 135.0, 90.0]
command = "MOVEA"
"""


@pytest.mark.parametrize("variant,expect_s", [("listing", 1.7285), ("text", 1.5730)])
def test_plan_command_writes_csv_and_summary(tmp_path, variant, expect_s):
    task = tmp_path / "task.toml"
    task.write_text(TASK)
    out = tmp_path / "out"
    # listing: motor 3 at 1.032 x its limit; text: joint 3 past its position limit: the validator fails both (exit 3)
    assert main(["plan", str(task), "--method", "ap", "--variant", variant, "--out", str(out)]) == VALIDATOR_FAILED
    s = json.loads((out / "summary.json").read_text())
    assert not s["validation"]["passed"]
    expect = "motor 3 torque" if variant == "listing" else "joint 3 leaves"
    assert any(expect in f for f in s["validation"]["failures"])
    for key in ("duration_s", "via_times_s", "peak_torque_ratio", "peak_speed_ratio"):
        assert key in s
    assert s["method"] == "ap" and s["options"]["variant"] == variant
    assert s["diagnostics"]["limiting_joints"] == ([3, 3, 1] if variant == "listing" else [3, 2, 1])
    assert s["duration_s"] == pytest.approx(expect_s, rel=1e-3)
    assert len(s["peak_torque_ratio_per_motor"]) == 6 and len(s["via_times_s"]) == 4
    assert s["peak_torque_ratio"] == max(s["peak_torque_ratio_per_motor"])
    t, q, v, a = read_csv(out / "trajectory.csv")
    assert t[-1] == pytest.approx(s["duration_s"], abs=1e-9) and q.shape[1] == 6


def test_plan_command_bad_method(tmp_path, capsys):
    task = tmp_path / "task.toml"
    task.write_text(TASK)
    assert main(["plan", str(task), "--method", "nope", "--out", str(tmp_path / "o")]) == 2
    assert "unknown method" in capsys.readouterr().err


# ap_plus, thesis task case B, 3 cm bound (the table's row ap_plus_b_3cm; 1.331 s before the rectification points
# left the orientation free, 1.3222 s before step 6's knot-state programme, 1.2291 s before its moving stage).
# Step 6's moving stage ends in a local optimum that follows the round-off of the linear algebra: with one
# OpenMP / BLAS thread (as tests/conftest.py and the package's workers run) 1.13394 s from this file, 1.1325 s
# with OpenBLAS on two threads (2026-12-24, twenty-fourth session); 1.13245 s on one thread since the programme's
# Hessian is assembled through the samples' states (the same matrix to round-off; twenty-fifth session).
AP_PLUS_B_3CM_S = 1.1325


def test_plan_ap_plus_with_a_deviation_bound(tmp_path):
    task = tmp_path / "task.toml"
    task.write_text(TASK.replace('"MOVEA"', '"MOVEL"'))
    out = tmp_path / "out"
    assert main(["plan", str(task), "--method", "ap_plus", "--max-deviation-cm", "3", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["options"]["max_deviation_m"] == pytest.approx(0.03, abs=1e-15)
    assert s["validation"]["passed"] and s["max_deviation_cm"] <= 3.0
    assert s["duration_s"] == pytest.approx(AP_PLUS_B_3CM_S, rel=1e-3)


@pytest.mark.parametrize("method,value,expect", [("ap_plus", "-1", "must be a distance in (0, 10000] cm, got -1"),
                                                 ("ap_plus", "nan", "must be a distance in (0, 10000] cm, got nan"),
                                                 ("ila", "3", "--max-deviation-cm is an option of ap_plus, casadi; "
                                                                     "method 'ila' has none")])
def test_plan_max_deviation_flag_refuses_bad_values(tmp_path, capsys, method, value, expect):
    task = tmp_path / "task.toml"
    task.write_text(TASK)
    assert main(["plan", str(task), "--method", method, "--max-deviation-cm", value, "--out",
                 str(tmp_path / "o")]) == 2
    assert expect in capsys.readouterr().err
