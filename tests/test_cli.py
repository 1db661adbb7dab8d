"""The command line and the README's set-up commands."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_info_prints_model_and_thesis_ik():
    out = subprocess.run([sys.executable, "-m", "trajopt.cli", "info"], capture_output=True, text=True, check=True)
    assert "gravity 9.80621" in out.stdout
    assert re.search(r"P1: .* 0\.000,\s+97\.501,\s+234\.749,\s+72\.750", out.stdout)


def test_readme_commands_and_ci_agree():
    readme = (ROOT / "README.md").read_text()
    commands = [line.strip() for line in readme.splitlines() if line.startswith("    python3 -m venv")]
    assert len(commands) == 2, commands
    main_job, tests = commands
    assert "trajopt reproduce --out" in main_job
    assert "pytest" in tests and "ruff check" in tests
    ci = (ROOT / ".ci" / "run").read_text()
    assert tests in ci


def test_plan_with_another_method_and_unknown_method(tmp_path):
    task = tmp_path / "task.toml"
    task.write_text('robot = "irb6"\n[[points]]\nq_deg = [0.0, 97.5, 234.7, 72.75, -90.0, 90.0]\n'
                    '[[points]]\nq_deg = [20.0, 90.0, 260.0, 60.0, -90.0, 90.0]\ncommand = "MOVEA"\n')
    out = subprocess.run([sys.executable, "-m", "trajopt.cli", "plan", str(task), "--method", "ila", "--out",
                          str(tmp_path / "o")], capture_output=True, text=True, check=True)
    assert "validator: pass" in out.stdout
    import json

    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    # ILA rest to rest: T_1 = max(25.3 deg / 1.75 rad/s = 0.252 s, 2 T_acc = 0.4 s), plus T_acc at each end
    assert abs(s["duration_s"] - (max(np.radians(25.3) / 1.75, 0.4) + 0.4)) < 1e-9
    bad = subprocess.run([sys.executable, "-m", "trajopt.cli", "plan", str(task), "--method", "nope", "--out",
                          str(tmp_path / "o2")], capture_output=True, text=True)
    assert bad.returncode == 2 and "valid methods: ap, ap_plus, ila, toppra, convex_topp, casadi" in bad.stderr


def test_readme_python_example_runs():
    readme = (ROOT / "README.md").read_text()
    code = readme.split("```python\n", 1)[1].split("```", 1)[0]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    duration, passed, peak, feasible = out.stdout.split()
    assert abs(float(duration) - 1.7285) < 1e-4  # oracle, case A (listing)
    # motor 3 reaches 1.032 x its limit: outside the 1 % tolerance; 1.3 % slower keeps every limit
    assert passed == "False" and peak == "1.032" and abs(float(feasible) - 1.7503) < 1e-4


def test_an_interrupt_is_one_line_on_stderr_and_ends_the_open_progress_line_on_stdout(capsys, monkeypatch):
    """The interrupt line began with a newline on stderr (two lines) to end a progress line that stdout holds."""
    from trajopt.cli import main
    from trajopt.cli import plan as cli_plan
    from trajopt.core import interrupts

    def interrupted(args):
        print("[ 3/34] ap_plus_b ...", end="")
        interrupts.keep("kept 2 of 34 rows in out/table.partial.csv")
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_plan, "_cmd_plan", interrupted)
    assert main(["plan", "task.toml", "--out", "o"]) == 130
    out, err = capsys.readouterr()
    assert out == "[ 3/34] ap_plus_b ...\n"
    assert err == "trajopt: interrupted (SIGINT); kept 2 of 34 rows in out/table.partial.csv\n"


def test_the_research_scripts_argument_types_refuse_what_would_fail_later(tmp_path):
    """``--repeat 0`` ended a benchmark in a StatisticsError after its first part, ``--out DIR`` after the whole run,
    ``--timeout 0`` made every oracle run a loop; the scripts' types refuse these while parsing."""
    import argparse

    from trajopt.cli.arguments import existing_folder, int_in, number_in, output_file, output_folder

    assert int_in(1)("3") == 3 and int_in(1, 64)("64") == 64 and number_in(0.0, 1.0)("0.5") == 0.5
    assert number_in(0.0, low_open=True)("1e-3") == 1e-3
    (tmp_path / "f").write_text("")
    for parse, text, needle in ((int_in(1), "0", "must be an integer >= 1, got 0"),
                                (int_in(1, 64), "65", "must be an integer in [1, 64], got 65"),
                                (int_in(0), "1.5", "must be an integer >= 0, got '1.5'"),
                                (number_in(0.0, 1.0), "nan", "must be a number in [0, 1], got nan"),
                                (number_in(0.0, low_open=True), "0", "must be a number > 0, got 0"),
                                (number_in(0.0, low_open=True), "inf", "must be a number > 0, got inf"),
                                (output_file, str(tmp_path), "is a folder; give a file name"),
                                (output_file, str(tmp_path / "no" / "x.md"), "is not a folder; make it first"),
                                (output_folder, str(tmp_path / "f"), "is a file; give a folder"),
                                (existing_folder, str(tmp_path / "none"), "is not a folder")):
        with pytest.raises(argparse.ArgumentTypeError, match=re.escape(needle)):
            parse(text)
    assert output_file(str(tmp_path / "x.md")) == tmp_path / "x.md"
    assert output_folder(str(tmp_path / "new")) == tmp_path / "new"


def test_a_second_signal_right_after_the_first_is_the_same_request(monkeypatch):
    """A double Ctrl-C 5-30 ms apart: the second KeyboardInterrupt landed in the clean-up after the one-line message
    (restoring the handlers) and ended in a traceback, the process killed by SIGINT (campaign 5)."""
    import os
    import signal

    from trajopt.core import interrupts

    # a state of this test's own: the signal it records must not outlive it (requested() would then stop the next
    # test's solves and figure workers in this process)
    monkeypatch.setattr(interrupts, "STATE", interrupts._State())
    previous = interrupts.install()
    try:
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # the handler runs between bytecodes, soon after the signal
                pass
        try:  # within REPEAT_WINDOW_S: the same request, not raised (a KeyboardInterrupt here would end the session)
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):
                pass
        except KeyboardInterrupt:
            pytest.fail("the second signal raised KeyboardInterrupt again")
        assert interrupts.exit_code() == 130  # the first signal's
        interrupts.STATE.first_at_s -= interrupts.REPEAT_WINDOW_S  # later: a stop the first did not reach
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):
                pass
        assert interrupts.exit_code() == 143
    finally:
        interrupts.restore(previous)
