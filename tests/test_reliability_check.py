"""experiments/reliability/check.py: the status contract's counts on a stored campaign, and that each can fail."""

import contextlib
import importlib.util
import shutil
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = ROOT / "experiments" / "reliability" / "ur5_obstacles"


def _check_module():
    spec = importlib.util.spec_from_file_location("reliability_check",
                                                  ROOT / "experiments" / "reliability" / "check.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture()
def campaign(tmp_path):
    folder = tmp_path / "ur5_obstacles"
    folder.mkdir()
    for name in ("jobs.csv", "suite.json"):
        shutil.copy(CAMPAIGN / name, folder / name)
    return folder


def test_the_stored_obstacle_campaign_keeps_the_contract(campaign):
    ok, text = _check_module().check(campaign)
    assert ok and "blamed_input + ok_failing_contract = 0: the contract holds" in text


@pytest.mark.parametrize("status, column", [("invalid_input", "blamed_input"), ("crashed", "uncaught"),
                                            ("timeout", "timeout")])
def test_each_breach_is_counted(campaign, status, column):
    df = pd.read_csv(campaign / "jobs.csv")
    row = df.index[(df["method"] == "ap_plus") & (df["status"] == "not_converged")][0]
    df.loc[row, "status"] = status
    df.to_csv(campaign / "jobs.csv", index=False)
    ok, text = _check_module().check(campaign)
    assert not ok and "= 1: **the contract is broken**" in text
    assert df.loc[row, "task"] in text.split("## Crashed")[1]
    header = next(line for line in text.splitlines() if line.startswith("| robot |")).split(" | ")
    prefix = f"| ur5 | {df.loc[row, 'compared_in']} | ap_plus |"
    counted = [line.split(" | ") for line in text.splitlines() if line.startswith(prefix)]
    assert int(counted[0][header.index(column)]) == 1


def test_a_folder_it_cannot_check_is_one_line_and_exit_2(campaign, tmp_path, capsys):
    """A missing or corrupt suite.json, a header-only jobs.csv, a missing folder and a file were tracebacks."""
    check = _check_module()
    (campaign / "suite.json").write_text("{not json")
    header_only = tmp_path / "header_only"
    header_only.mkdir()
    (header_only / "jobs.csv").write_text((campaign / "jobs.csv").read_text().splitlines()[0] + "\n")
    (tmp_path / "afile").write_text("")
    for args, needle in (([str(campaign)], "suite.json: not the record `trajopt suite` writes (JSONDecodeError)"),
                         ([str(header_only)], "no job is stored yet"),
                         ([str(tmp_path / "none")], "is not a folder"),
                         ([str(tmp_path / "afile")], "is not a folder")):
        # argparse refuses a path that is not a folder (its usage line and the message, exit 2)
        with pytest.raises(SystemExit) if "folder" in needle else contextlib.nullcontext():
            assert check.main(args) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") <= 2 and "Traceback" not in err, err
