"""The command line and the README's set-up commands."""

import re
import subprocess
import sys
from pathlib import Path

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
