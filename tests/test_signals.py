"""Interrupts: SIGINT / SIGTERM / SIGHUP stop plan and reproduce within seconds; SIGKILL leaves no complete-looking
table."""

import os
import signal
import subprocess
import sys
import time

import pytest

STOP_WITHIN_S = 5.0  # [s] from the signal to the process's exit
START_TIMEOUT_S = 120.0  # [s] to reach the row being interrupted (the machine may be loaded)


def _start(args, tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # -X faulthandler: a process that overruns STOP_WITHIN_S is sent SIGABRT and prints where each thread was
    return subprocess.Popen([sys.executable, "-X", "faulthandler", "-m", "trajopt.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)


def _wait_for(proc, marker: str) -> str:
    seen = ""
    t0 = time.monotonic()
    while marker not in seen:
        ch = proc.stdout.read(1)
        if not ch:
            raise AssertionError(f"process ended before {marker!r}: {seen} {proc.stderr.read()}")
        seen += ch
        if time.monotonic() - t0 > START_TIMEOUT_S:
            proc.kill()
            raise AssertionError(f"{marker!r} not reached in {START_TIMEOUT_S} s")
    return seen


def _stop(proc, sig) -> tuple[int, float, str]:
    time.sleep(0.5)  # inside the solver
    t0 = time.monotonic()
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=STOP_WITHIN_S)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)  # faulthandler: the Python stacks of the process that did not stop
        try:
            _, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        name = signal.Signals(sig).name
        raise AssertionError(f"no exit {STOP_WITHIN_S} s after {name}; where it was:\n{err}") from None
    return proc.returncode, time.monotonic() - t0, err


@pytest.mark.parametrize("sig,code,workers,marker", [
    (signal.SIGINT, 130, "1", "casadi_free"),  # in this process: IPOPT's callback sees the signal
    (signal.SIGTERM, 143, "1", "casadi_free"),
    (signal.SIGHUP, 129, "1", "casadi_free"),  # the terminal closed (campaign 5: killed silently, nothing kept)
    (signal.SIGINT, 130, "2", "[ 1/2] ila_a"),  # in a row worker (trajopt.bench.row_workers), which is killed
    (signal.SIGTERM, 143, "2", "[ 1/2] ila_a"),
])
def test_reproduce_stops_during_a_casadi_row(tmp_path, sig, code, workers, marker):
    out = tmp_path / "out"
    proc = _start(["reproduce", "--out", str(out), "--rows", "ila_a,casadi_free", "--workers", workers], tmp_path)
    _wait_for(proc, marker)
    rc, elapsed, err = _stop(proc, sig)
    assert rc == code and elapsed < STOP_WITHIN_S, (rc, elapsed, err)
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("trajopt: interrupted")
    assert "kept 1 of 2 rows" in err
    assert not (out / "table.csv").exists() and (out / "table.partial.csv").exists()
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp") or ".tmp." in p.name]


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_reproduce_stops_while_drawing_its_figures(tmp_path, sig, code):
    # the figures are drawn after the rows, in spawned worker processes that ignore SIGINT (trajopt.bench.figures)
    out = tmp_path / "out"
    proc = _start(["reproduce", "--out", str(out), "--rows", "ila_a,ila_b,ila_c,ap_a,ap_b,ap_text_a,ap_text_b"],
                  tmp_path)
    _wait_for(proc, "drawing 14 figures")
    rc, elapsed, err = _stop(proc, sig)
    assert rc == code and elapsed < STOP_WITHIN_S, (rc, elapsed, err)
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("trajopt: interrupted")
    assert "kept 7 of 7 rows" in err
    assert not (out / "table.csv").exists() and (out / "table.partial.csv").exists()
    assert "Not every figure was drawn" in (out / "table.partial.md").read_text()
    assert len(list((out / "figures").glob("*.png"))) < 14
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp") or ".tmp." in p.name]


def test_plan_stops_during_casadi(tmp_path):
    task = tmp_path / "task.toml"
    task.write_text('robot = "irb6"\n[[points]]\nq_deg = [0.0, 97.5, 234.7, 72.75, -90.0, 90.0]\n'
                    '[[points]]\nq_deg = [20.0, 90.0, 260.0, 60.0, -90.0, 90.0]\n'
                    '[[points]]\nq_deg = [60.0, 80.0, 280.0, 40.0, -60.0, 100.0]\n')
    proc = _start(["plan", str(task), "--method", "casadi", "--out", str(tmp_path / "o")], tmp_path)
    _wait_for(proc, "planning with casadi")
    rc, elapsed, err = _stop(proc, signal.SIGINT)
    assert rc == 130 and elapsed < STOP_WITHIN_S, (rc, elapsed, err)
    assert "Traceback" not in err and "nothing was written" in err
    assert not (tmp_path / "o" / "trajectory.csv").exists()


def test_sigkill_leaves_no_table_and_a_rerun_completes(tmp_path):
    out = tmp_path / "out"
    proc = _start(["reproduce", "--out", str(out), "--rows", "ila_a,casadi_free", "--no-figures", "--workers", "2"],
                  tmp_path)
    _wait_for(proc, "[ 1/2] ila_a")  # casadi_free is being computed in a row worker, which dies with its parent
    proc.kill()
    proc.wait(timeout=30)
    assert not (out / "table.csv").exists()
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp") or ".tmp." in p.name]
    done = subprocess.run([sys.executable, "-m", "trajopt.cli", "reproduce", "--out", str(out), "--rows", "ila_a",
                           "--no-figures"], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (out / "table.csv").exists() and sorted(p.name for p in (out / "trajectories").iterdir()) == ["ila_a.csv"]
