"""The notebooks run end to end (short configuration) and produce what they promise."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
NOTEBOOK_TIMEOUT_S = 600
EXPECTED_OUTPUT = {"01_chapter4": "results_chapter4/table.csv", "02_epsilon_sweep": "results_sweep/sweep.csv",
                   "03_suboptimality": "results_subopt/table.csv", "04_ap_plus": "results_ap_plus/table.csv",
                   "any_robot": "results_any_robot/durations.csv", "suite_analysis": "results_suite/jobs.csv"}


# any_robot solves one CasADi problem per transcription of the UR5: on CasADi's virtual machine (9.6 s for the notebook)
# rather than compiled at -O0 first (23 s); the others share the IRB-6 libraries of the other tests
VM_STAGE_NOTEBOOKS = ("any_robot",)


def test_the_notebooks_are_the_listed_ones():
    assert [p.stem for p in NOTEBOOKS] == sorted(EXPECTED_OUTPUT)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path, tmp_path, monkeypatch):
    monkeypatch.setenv("TRAJOPT_NOTEBOOK_QUICK", "1")
    if path.stem in VM_STAGE_NOTEBOOKS:  # the kernel inherits the environment
        monkeypatch.setenv("TRAJOPT_CASADI_STAGE_CODE", "vm")
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:  # notebooks import, call and plot: no algorithm defined in a cell
        if cell.cell_type == "code":
            assert "def " not in cell.source and "class " not in cell.source, cell.source
    NotebookClient(nb, timeout=NOTEBOOK_TIMEOUT_S, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    assert (tmp_path / EXPECTED_OUTPUT[path.stem]).stat().st_size > 0
