"""The smoke suite end to end, as subprocesses: a real scheduler and worker, SIGKILL then resume, SIGINT, report.

The local run (module fixture) is the reference: a run through ``--scheduler`` and a killed-then-resumed run
must hold the same job keys with the same results.
"""

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from trajopt.bench.suite import CSV_COLUMNS, SuiteConfig, expand_jobs, load_jobs

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "experiments" / "suites" / "smoke.toml"
CLI = [sys.executable, "-m", "trajopt.cli"]
RUN_TIMEOUT_S = 600  # one smoke run on a loaded 2-core machine (about 30 s unloaded)
STOP_WITHIN_S = 10.0  # a signal stops a run within a few seconds
SAME_RESULT_RTOL = 1e-9  # the same job on another worker process: the same floating-point operations
RESULT_COLUMNS = ["status", "duration_s", "duration_feasible_s", "max_deviation_cm", "peak_torque_ratio"]


def _suite(args, **kw):
    return subprocess.run([*CLI, "suite", str(SMOKE), *args], capture_output=True, text=True,
                          timeout=RUN_TIMEOUT_S, **kw)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stored(out: Path) -> int:
    db = out / "store.sqlite"
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(db, timeout=5) as c:
            return int(c.execute("SELECT COUNT(*) FROM jobs").fetchone()[0])
    except sqlite3.OperationalError:  # the table is not created yet
        return 0


def _results(out: Path) -> pd.DataFrame:
    return load_jobs(out).set_index("job_key").sort_index()


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    assert list(a.index) == list(b.index)
    assert (a["status"] == b["status"]).all()
    for c in RESULT_COLUMNS[1:]:
        np.testing.assert_allclose(a[c].to_numpy(float), b[c].to_numpy(float), rtol=SAME_RESULT_RTOL)


@pytest.fixture(scope="module")
def keys():
    return sorted(j.key for j in expand_jobs(SuiteConfig.from_toml(SMOKE)))


@pytest.fixture(scope="module")
def reference(tmp_path_factory, keys):
    out = tmp_path_factory.mktemp("suite") / "local"
    p = _suite(["--out", str(out), "--workers", "2"])
    assert p.returncode == 0, p.stderr[-2000:]
    assert "dashboard: http://" in p.stdout
    return out


def test_local_run_exports_every_job(reference, keys):
    df = pd.read_csv(reference / "jobs.csv")
    assert list(df.columns[:len(CSV_COLUMNS)]) == CSV_COLUMNS
    assert sorted(df["job_key"]) == keys and df["job_key"].is_unique
    parquet = pd.read_parquet(reference / "jobs.parquet").replace({"": np.nan})  # the CSV reads "" as NaN
    pd.testing.assert_frame_equal(parquet, df, check_dtype=False)
    ok = df[df["status"] == "ok"]
    assert len(ok) >= len(df) - 2  # the smoke tasks are feasible for every method (ratio check below)
    torque = ok[ok["compared_in"] == "torque"]
    assert torque["t_star_s"].notna().all()
    np.testing.assert_allclose(torque["ratio_to_optimum"], torque["duration_feasible_s"] / torque["t_star_s"])
    # a second run of the same command resumes: nothing to run
    p = _suite(["--out", str(reference), "--workers", "1"])
    assert p.returncode == 0 and f"{len(keys)} already in the store" in p.stdout
    assert "dask:" not in p.stdout  # no cluster started when nothing is pending


def test_scheduler_and_worker_subprocesses_give_the_same_store(reference, tmp_path, keys):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = Path(sys.executable).parent / "dask"
    sched = subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--dashboard-address", f"127.0.0.1:{_free_port()}"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        worker = subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--nworkers", "1",
                                   "--host", "127.0.0.1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        from distributed import Client

        with Client(address, timeout="60s") as c:
            c.wait_for_workers(1, timeout=120)
        out = tmp_path / "remote"
        p = _suite(["--out", str(out), "--scheduler", address])
        assert p.returncode == 0, p.stderr[-2000:]
        assert f"dask: {address}, 1 worker(s)" in p.stdout
        _same(_results(out), _results(reference))
        assert sorted(_results(out).index) == keys
        # a second run on the same worker: registering the teardown plugin again tore the first instance down, which
        # killed the executor child the run's first job then ran in (a `crashed` row; campaign 5)
        again = tmp_path / "remote_again"
        p = _suite(["--out", str(again), "--scheduler", address])
        assert p.returncode == 0, p.stderr[-2000:]
        _same(_results(again), _results(reference))
    finally:
        for proc in (worker, sched):
            if proc is not None:
                proc.terminate()
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()


def test_sigkill_then_resume_holds_every_job_once(reference, tmp_path, keys):
    out = tmp_path / "killed"
    proc = subprocess.Popen([*CLI, "suite", str(SMOKE), "--out", str(out), "--workers", "1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    t0 = time.monotonic()
    while _stored(out) < 3 and proc.poll() is None and time.monotonic() - t0 < RUN_TIMEOUT_S:
        time.sleep(0.2)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)  # the whole run: coordinator, cluster, workers, executors
    proc.wait(timeout=30)
    partway = _stored(out)
    assert 3 <= partway < len(keys)
    assert not (out / "jobs.csv").exists()
    p = _suite(["--out", str(out), "--workers", "2"])
    assert p.returncode == 0, p.stderr[-2000:]
    assert f"{partway} already in the store" in p.stdout
    with sqlite3.connect(out / "store.sqlite") as c:
        stored = [r[0] for r in c.execute("SELECT job_key FROM jobs")]
    assert sorted(stored) == keys  # every job exactly once
    _same(_results(out), _results(reference))


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_a_signal_stops_the_run_and_keeps_the_store(tmp_path, keys, sig, code):
    """SIGHUP (the terminal or ssh session closed) killed the run with no message and no partial export, and the
    workers with it (campaign 5); it now stops the run as SIGINT does."""
    out = tmp_path / sig.name
    proc = subprocess.Popen([*CLI, "suite", str(SMOKE), "--out", str(out), "--workers", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    t0 = time.monotonic()
    while _stored(out) < 1 and proc.poll() is None and time.monotonic() - t0 < RUN_TIMEOUT_S:
        time.sleep(0.2)
    assert proc.poll() is None
    t_sig = time.monotonic()
    if sig is not signal.SIGTERM:
        os.killpg(proc.pid, sig)  # a terminal's Ctrl-C, or its closing, reaches the whole process group
    else:
        proc.send_signal(sig)  # `kill PID`: the coordinator only
    stdout, stderr = proc.communicate(timeout=60)
    assert time.monotonic() - t_sig < STOP_WITHIN_S
    assert proc.returncode == code, stderr[-2000:]
    last = stdout.strip().splitlines()[-1]
    n = _stored(out)
    assert last.startswith(f"trajopt suite: interrupted by {sig.name}: kept {n} of {len(keys)} jobs")
    assert "Traceback" not in stderr
    partial = pd.read_csv(out / "jobs.partial.csv")
    assert len(partial) == n and not (out / "jobs.csv").exists()
    assert "crashed" not in set(partial["status"])  # the workers and their jobs' processes left the signal to it


def _spawned_children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` and that multiprocessing spawned (Linux /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == pid and b"spawn_main" in cmdline:
            found.append(int(stat.parent.name))
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the worker processes through /proc")
def test_a_ctrl_c_while_the_cluster_starts_stops_the_run(tmp_path):
    """Ctrl-C (SIGINT to the process group) while the local cluster starts: before, the coordinator ignored SIGINT
    for those seconds and the suite ran to its end (exit 0); the workers must not die of it either (a traceback,
    or a job stored as crashed)."""
    out = tmp_path / "starting"
    proc = subprocess.Popen([*CLI, "suite", str(SMOKE), "--out", str(out), "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    t0 = time.monotonic()  # the first worker process started: the cluster is starting, no worker is ready yet
    while not _spawned_children(proc.pid) and proc.poll() is None and time.monotonic() - t0 < RUN_TIMEOUT_S:
        time.sleep(0.02)
    assert proc.poll() is None
    t_sig = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert time.monotonic() - t_sig < STOP_WITHIN_S
    assert proc.returncode == 130, stderr[-2000:]
    assert stdout.strip().splitlines()[-1].startswith("trajopt suite: interrupted by SIGINT: kept ")
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr[-2000:]
    partial = pd.read_csv(out / "jobs.partial.csv")
    assert (partial["status"] != "crashed").all() and not (out / "jobs.csv").exists()


def test_report_from_the_store(reference):
    p = subprocess.run([*CLI, "suite-report", str(reference)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    text = (reference / "report.md").read_text()
    df = pd.read_csv(reference / "jobs.csv")
    assert "## Headline: T/T* per robot and method" in text
    for name in ("irb6_ratio_vs_deviation.png", "irb6_ratio_ecdf.png"):
        assert (reference / "figures" / name).stat().st_size > 10_000
    # the median T/T* of TOPP-RA on the spline, as the report prints it (3 significant digits)
    med = df[(df["method"] == "toppra_spline") & (df["status"] == "ok")]["ratio_to_optimum"].median()
    row = next(ln for ln in text.splitlines() if ln.startswith("| irb6 | torque | toppra_spline |"))
    assert f"| {med:.3g} |" in row


def test_cli_errors_are_one_line(tmp_path):
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    p = _suite(["--out", str(tmp_path / "other")])
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "--force" in p.stderr
    assert (tmp_path / "other" / "notes.txt").exists()
    p = subprocess.run([*CLI, "suite-report", str(tmp_path / "none")], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "no suite store" in p.stderr and p.stderr.count("\n") == 1
    p = _suite(["--out", str(tmp_path / "x"), "--scheduler", f"tcp://127.0.0.1:{_free_port()}"])
    assert p.returncode == 2 and "cannot connect" in p.stderr and p.stderr.count("\n") == 1
    assert not (tmp_path / "x").exists()  # the scheduler is reached before the folder is made


def test_ok_rows_of_exact_methods_pass_the_validator(reference):
    """The status contract on the smoke suite: an ok row of a method that holds its limits (TOPP-RA, CasADi,
    even at 6 nodes per phase) passes the shared validator as it is; the report counts the breaches (none)."""
    from trajopt.bench.registry import METHODS
    from trajopt.bench.suite.report import summary_table
    from trajopt.bench.suite.store import load_jobs

    df = load_jobs(reference)
    exact = df[df["method_name"].map(lambda n: METHODS[n].holds_limits) & (df["status"] == "ok")]
    assert {"casadi", "toppra"} <= set(exact["method_name"]) and len(exact) >= 12
    assert (exact["verdict"] == "pass").all(), exact[exact["verdict"] != "pass"][["method", "failures"]]
    summary = summary_table(df).set_index("method")
    for method in ("casadi_free", "casadi_dev_ap", "toppra_spline", "toppra_ap"):
        assert (summary.loc[[method], "ok_failing_contract"] == 0).all()


def test_a_clone_folder_resumes_from_its_csv_and_reruns_refused_jobs(reference, tmp_path, keys):
    """A clone's suite folder holds jobs.csv and report.md, no store: it reads as the store did, its report keeps
    the run lines, and a run resumes from the CSV; ``--rerun TEXT`` runs again the not-ok rows whose message
    holds TEXT, and the job comes back with the result it had."""
    import shutil

    clone = tmp_path / "clone"
    clone.mkdir()
    for name in ("jobs.csv", "report.md", "suite.json", "tasks.json"):
        shutil.copy(reference / name, clone / name)
    _same(_results(clone), _results(reference))
    df = pd.read_csv(clone / "jobs.csv", keep_default_na=False)
    i = int(df.index[df["method"] == "toppra_spline"][0])
    key = df.loc[i, "job_key"]
    df.loc[i, ["status", "message"]] = ["solver_failed", "refused by the old check"]
    df.to_csv(clone / "jobs.csv", index=False)
    p = subprocess.run([*CLI, "suite-report", str(clone), "--no-figures"], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    runs = [ln for ln in (reference / "report.md").read_text().splitlines() if ln.startswith("- run: ")]
    assert runs and [ln for ln in (clone / "report.md").read_text().splitlines() if ln.startswith("- run: ")] == runs
    p = _suite(["--out", str(clone), "--workers", "1", "--rerun", "by the old check"])
    assert p.returncode == 0, p.stderr[-2000:]
    assert f"no store in {clone}: {len(keys)} rows imported from jobs.csv" in p.stdout
    assert "1 stored jobs not ok with 'by the old check' in their message: run again" in p.stdout
    assert f"{len(keys) - 1} already in the store (resume)" in p.stdout and "(1 run, 0 not ok)" in p.stdout
    _same(_results(clone), _results(reference))
    assert _results(clone).loc[key, "status"] == "ok"
    p = subprocess.run([*CLI, "suite-report", str(clone), "--no-figures"], capture_output=True, text=True,
                       timeout=300)
    lines = [ln for ln in (clone / "report.md").read_text().splitlines() if ln.startswith("- run: ")]
    assert lines[:-1] == runs and "--rerun 'by the old check'`: 1 jobs in" in lines[-1]


def test_the_teardown_plugin_kills_the_executor_child_of_a_closing_worker_only(monkeypatch):
    """Dask tears a plugin down when a client registers one of the same name on a running worker: on an external
    worker (--scheduler) every suite run after the first killed the executor child of its first job, stored as
    `crashed` ("killed by SIGKILL (memory limit?)") in 3 runs of 3 (campaign 5)."""
    from types import SimpleNamespace

    from distributed.core import Status

    from trajopt.bench.suite import worker_plugin

    killed = []
    monkeypatch.setattr(worker_plugin, "kill_child", lambda: killed.append(True))
    plugin = worker_plugin.ExecutorTeardown()
    for status, kills in ((Status.running, False), (Status.paused, False), (Status.closing, True),
                          (Status.closing_gracefully, True), (Status.closed, True)):
        killed.clear()
        plugin.teardown(SimpleNamespace(status=status))
        assert bool(killed) == kills, status
