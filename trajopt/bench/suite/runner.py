"""Running a suite on Dask: a LocalCluster (one single-threaded worker process per core) or a given scheduler.

``run_suite(config, out_dir)`` expands the suite into jobs, skips those the store already holds (resume is the
default when the folder exists; ``force`` starts over), submits the rest to Dask, stores each row as it
arrives (one SQLite transaction per job), and ends by exporting ``jobs.csv`` and ``jobs.parquet``. Each job
runs in the worker's guarded executor (:mod:`.executor`): a timeout or a crash is a row with its status.

SIGINT, SIGTERM and SIGHUP stop a run: pending jobs are cancelled, the cluster is closed, the store keeps every job
finished so far (and ``jobs.partial.csv`` is exported); :attr:`SuiteRun.exit_code` is then 130, 143 or 129.
Worker processes of a LocalCluster ignore SIGINT and SIGHUP (a terminal's Ctrl-C, or its closing, reaches the whole
process group; the coordinating process alone decides).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shlex
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...core import interrupts
from ...core.errors import InvalidInputError
from ...core.files import atomic_write_text
from .config import SuiteConfig
from .jobs import Job, expand_jobs, generated_tasks
from .store import JOB_KEYS_META, STORE_NAME, Store, export, import_rows, read_csv_rows, runs_of_report

OWNED = (STORE_NAME, STORE_NAME + "-wal", STORE_NAME + "-shm", "jobs.csv", "jobs.parquet", "jobs.partial.csv",
         "jobs.partial.parquet", "tasks.json", "suite.json", "report.md", "figures")
# local worker processes per core at most: each job is single-threaded, so more only share the cores; --workers 100000
# spawned processes for minutes (and a SIGTERM waited for the cluster's start)
MAX_WORKERS_PER_CORE = 4


@dataclass
class SuiteRun:
    """What a run did.

    Attributes:
        out_dir: the suite folder.
        n_jobs: jobs of the suite.
        n_skipped: jobs already in the store (resume).
        n_run: jobs run and stored by this run.
        n_failed: of those, rows whose status is not ok.
        wall_time_s: wall time of the run [s].
        interrupted_by: the signal's name when a signal stopped the run, else empty.
        csv_path: the exported CSV (``jobs.csv``, or ``jobs.partial.csv`` after an interrupt).
    """

    out_dir: Path
    n_jobs: int
    n_skipped: int
    n_run: int
    n_failed: int
    wall_time_s: float
    interrupted_by: str = ""
    csv_path: Path | None = None

    @property
    def exit_code(self) -> int:
        """0, or 130 (SIGINT) / 143 (SIGTERM) after an interrupt."""
        if not self.interrupted_by:
            return 0
        return interrupts.EXIT_CODES[signal.Signals[self.interrupted_by]]

    @property
    def n_stored(self) -> int:
        """Jobs of the suite in the store after the run."""
        return self.n_skipped + self.n_run


def prepare_out_dir(out: Path, force: bool) -> bool:
    """Check the suite folder ``out``; with ``force`` remove what a suite run owns there. Returns whether it resumes.

    The run holds the folder (:func:`~trajopt.core.files.locked_out_dir`) before this. A folder with a store is
    resumed from it; one with an exported ``jobs.csv`` and no store (a clone's) is resumed from the CSV
    (:func:`~.store.import_csv`).
    """
    from ...core.files import remove_owned

    has_store = (out / STORE_NAME).exists()
    has_export = (out / "jobs.csv").exists()
    if not has_store and not has_export and not force and any(out.iterdir()):
        raise InvalidInputError(f"--out {out}: the folder exists and holds no suite store; choose an empty or new "
                                "folder, or give --force to use it anyway")
    if force:
        remove_owned(out, OWNED)
        has_store = False
    return has_store or (has_export and not force)


class _Stop:
    """Signal flag: the first SIGINT / SIGTERM / SIGHUP asks the run to stop."""

    def __init__(self):
        self.signal: signal.Signals | None = None

    def __call__(self, signum, frame) -> None:
        if self.signal is None:
            self.signal = signal.Signals(signum)


@contextlib.contextmanager
def _signals(stop: _Stop):
    if not _main_thread():
        yield
        return
    old = {s: signal.signal(s, stop) for s in interrupts.STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def _children_ignore_sigint():
    """While the local cluster starts, its worker processes start with SIGINT ignored, from their exec on.

    A terminal's Ctrl-C reaches the whole process group and is the coordinating process's to handle (it stops the run
    and keeps the store); a worker killed by it would leave its job stored as crashed. multiprocessing starts each
    worker through a two-line shell wrapper around the interpreter (``trap '' INT; exec python ...``): an ignored
    signal stays ignored across exec, and Python then installs no KeyboardInterrupt handler. The coordinator keeps
    its own handler meanwhile. Before, SIGINT was set to SIG_IGN in the coordinator while the cluster started, for
    the workers to inherit: a Ctrl-C of those seconds (2.5 s into `trajopt suite`) was lost and the suite ran to
    its end, exit 0; with a handler there and nothing in the workers, a worker interrupted while it imported numpy
    printed a KeyboardInterrupt traceback.
    """
    if os.name != "posix":  # pragma: no cover - no /bin/sh
        with _sigint_ignored_here():
            yield
        return
    import multiprocessing
    import multiprocessing.spawn
    import tempfile

    real = os.fsdecode(multiprocessing.spawn.get_executable())  # bytes in Python 3.11
    with tempfile.TemporaryDirectory(prefix="trajopt-workers-") as tmp:
        wrapper = Path(tmp) / "python"
        wrapper.write_text(f"#!/bin/sh\ntrap '' INT HUP\nexec {shlex.quote(real)} \"$@\"\n")
        wrapper.chmod(0o755)
        if not os.access(wrapper, os.X_OK):  # a temporary folder mounted noexec
            with _sigint_ignored_here():
                yield
            return
        multiprocessing.set_executable(str(wrapper))
        try:
            yield
        finally:
            multiprocessing.set_executable(real)


@contextlib.contextmanager
def _main_module_not_imported_by_workers():
    """While the local cluster starts, its worker processes do not import the calling script (``__main__``).

    multiprocessing's spawn runs the main module again in every child it starts (as ``__mp_main__``, from its file,
    or by name after ``python -m``), for the child to find functions defined there. A plain script that calls
    :func:`run_suite` or the sweep without an ``if __name__ == "__main__":`` guard then ran again in each worker:
    each started its own sweep and cluster while it bootstrapped, and the caller got Dask's ``RuntimeError: Nanny
    failed to start`` (2026-12-22). The workers run only this package's functions (the guarded executor), so
    nothing of the caller's is needed there: its file and spec are hidden from multiprocessing for the few seconds
    of the start, and put back. Notebooks and the REPL have neither, and nothing changes for them.
    """
    main = sys.modules.get("__main__")
    saved = {name: getattr(main, name) for name in ("__file__", "__spec__") if getattr(main, name, None) is not None}
    for name in saved:
        if name == "__spec__":
            main.__spec__ = None
        else:
            del main.__file__
    try:
        yield
    finally:
        for name, value in saved.items():
            setattr(main, name, value)


@contextlib.contextmanager
def _sigint_ignored_here():
    """SIGINT ignored here while the cluster starts, so that the workers inherit it.

    The fallback of :func:`_children_ignore_sigint`: a Ctrl-C of those seconds is then lost (the run goes on; a
    second one stops it).
    """
    old = {s: signal.signal(s, signal.SIG_IGN) for s in interrupts.CHILD_IGNORED} if _main_thread() else {}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


SCHEDULER_TIMEOUT_S = 5.0  # [s] to connect to a given scheduler
SCHEDULER_ANSWER_S = 15.0  # [s] for it to answer the Client's handshake


def check_scheduler_address(scheduler: str) -> None:
    """Refuse a scheduler address that is not ``tcp://host:port`` (or ``tls://``), before any connection."""
    import re

    if not isinstance(scheduler, str) or not re.fullmatch(r"(tcp|tls)://[^\s/:]+(:\d{1,5})", scheduler.strip()):
        raise InvalidInputError(f"--scheduler must be a Dask scheduler address tcp://HOST:PORT (e.g. "
                                f"tcp://127.0.0.1:8786), got {scheduler!r:.60}")


def _connect(scheduler: str):
    """A Client of the scheduler, or TimeoutError when it has not answered within ``SCHEDULER_ANSWER_S``.

    Client's own timeout bounds the TCP connection, not the handshake: a service that accepts the connection and
    never answers held it (and SIGTERM) until that service closed, 110 s later. The Client is made in a daemon thread
    that is left behind when it does not answer.
    """
    from distributed import Client

    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["client"] = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S:g}s")
        except BaseException as exc:  # handed to the caller
            box["error"] = exc

    thread = threading.Thread(target=connect, name="trajopt-scheduler-connect", daemon=True)
    thread.start()
    thread.join(SCHEDULER_ANSWER_S)
    if thread.is_alive():
        raise TimeoutError(f"no answer within {SCHEDULER_ANSWER_S:g} s: not a Dask scheduler?")
    if "error" in box:
        raise box["error"]
    return box["client"]


def _start_client(scheduler: str | None, workers: int, memory_limit_mb: int, say: Callable[..., Any]):
    from distributed import Client, LocalCluster

    if scheduler:
        check_scheduler_address(scheduler)
        try:
            client = _connect(scheduler)
        except (OSError, TimeoutError, ValueError, MemoryError, RuntimeError) as exc:
            # a service that is not a Dask scheduler answers with bytes that decode as a 3 EiB message
            reason = "not a Dask scheduler" if isinstance(exc, MemoryError) else f"{type(exc).__name__}: {exc}"[:120]
            raise InvalidInputError(f"--scheduler {scheduler}: cannot connect ({reason}); check the address and that "
                                    "`dask scheduler` runs there") from None
        return client, None
    # the workers' logs at CRITICAL only: a job's failure is its row (the guarded executor, KilledWorker), and at
    # ERROR a Ctrl-C while the cluster starts could print a worker's heartbeat traceback ("Failed to communicate
    # with scheduler during heartbeat", once in three full test runs, 2026-12-22) after the one-line exit
    with _children_ignore_sigint(), _main_module_not_imported_by_workers():
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               memory_limit=f"{memory_limit_mb + 1500}MiB", dashboard_address="127.0.0.1:0",
                               silence_logs=logging.CRITICAL, host="127.0.0.1")
    client = Client(cluster)
    return client, cluster


def _close(client, cluster) -> None:
    with contextlib.suppress(Exception):
        client.close(timeout=5)
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close(timeout=5)


def _write_inputs(out: Path, config: SuiteConfig, tasks, jobs: list[Job], config_text: str | None) -> None:
    meta = [{"task": t.task_id, "robot": t.robot, "generator": t.generator, "n_points": len(t.task.points),
             "movel_segments": sum(1 for c in t.task.commands if c.value == "MOVEL"),
             "movel_downgraded": t.movel_downgraded} for t in tasks]
    atomic_write_text(out / "tasks.json", json.dumps(meta, indent=1))
    atomic_write_text(out / "suite.json", json.dumps({"name": config.name, "description": config.description,
                                                      "n_jobs": len(jobs), "config": config_text}, indent=1))


def _row_of_error(exc: BaseException, job: Job) -> dict[str, Any]:
    name = type(exc).__name__
    what = "its worker died" if name == "KilledWorker" else f"{name}: {exc}"
    return {"status": "crashed", "message": f"the job could not run on Dask ({what})"[:1000],
            "compared_in": job.compared_in}


def run_suite(config: SuiteConfig, out_dir: str | Path, *, scheduler: str | None = None, workers: int | None = None,
              force: bool = False, config_text: str | None = None, check_options: bool = True,
              progress: Callable[..., Any] = print, progress_bar: bool | None = None,
              rerun: str | None = None) -> SuiteRun:
    """Run (or complete) a suite into ``out_dir`` (see the module docstring).

    Args:
        config: the suite.
        out_dir: the suite folder (store, exports, report).
        scheduler: address of an existing Dask scheduler (``tcp://host:8786``); None: a LocalCluster.
        workers: LocalCluster worker processes (default: the number of cores).
        force: start over: remove the store and the exports first.
        config_text: the suite file's text, recorded in ``suite.json``.
        check_options: check every entry's options before running (see :func:`~.jobs.expand_jobs`).
        progress: where progress lines go (``print``-like).
        progress_bar: draw a tqdm bar (default: when stderr is a terminal).
        rerun: run again the stored jobs that are not ok and whose message contains this text (after a fix of
            what refused them); their old rows are removed first.
    """
    t_start = time.perf_counter()
    cores = os.cpu_count() or 1
    if workers is not None and not 1 <= workers <= MAX_WORKERS_PER_CORE * cores:
        raise InvalidInputError(f"--workers must be in [1, {MAX_WORKERS_PER_CORE * cores}] (local processes, at most "
                                f"{MAX_WORKERS_PER_CORE} per core; this machine has {cores}), got {workers}; for more, "
                                "start a Dask cluster and pass --scheduler")
    if scheduler is not None:
        check_scheduler_address(scheduler)
    if rerun is not None and not rerun.strip():
        raise InvalidInputError("--rerun needs a piece of the messages to match, got an empty text")
    from ...core.files import check_out_dir, locked_out_dir

    check_out_dir(out_dir)
    # the tasks and the jobs before the folder is made: a refused suite (an unknown option, a duplicate entry, an
    # impossible generator) leaves no empty folder behind
    tasks = generated_tasks(config)
    jobs = expand_jobs(config, tasks, check_options=check_options)
    keys = [j.key for j in jobs]
    if len(set(keys)) != len(keys):
        raise InvalidInputError(f"suite {config.name!r}: two jobs have the same inputs (a method entry repeats "
                                "another); remove the duplicate")
    # an external scheduler is reached before the folder is made too: one that refuses leaves nothing behind
    remote = _start_client(scheduler, 1, config.settings.memory_limit_mb, progress) if scheduler is not None else None
    with contextlib.ExitStack() as cleanup:
        if remote is not None:  # closed by _run_pending when jobs ran; a second close is harmless
            cleanup.callback(_close, *remote)
        # held to the end of the run: a second run (or a --force) on the same store is refused while this one runs
        out = cleanup.enter_context(locked_out_dir(out_dir))
        resuming = prepare_out_dir(out, force)
        from_csv = resuming and not (out / STORE_NAME).exists()
        # a clone's export and report are read before a store exists: a refusal leaves the folder as it was, to be
        # imported by the next run
        clone_rows = read_csv_rows(out / "jobs.csv") if from_csv else None
        clone_runs = runs_of_report(out / "report.md") if from_csv else {}
        stop = _Stop()
        with Store(out / STORE_NAME) as store, _signals(stop):
            if from_csv:  # a clone's folder: its exported rows first (the report keeps its run lines)
                n_in, n_skip = import_rows(store, clone_rows, {j.key: j for j in jobs}, clone_runs)
                progress(f"suite {config.name}: no store in {out}: {n_in} rows imported from jobs.csv"
                         + (f" ({n_skip} rows of other jobs skipped)" if n_skip else ""))
            held = store.meta().get("suite")
            if held is not None and held != config.name:  # its rows would be reported beside this suite's (task names
                # such as irb6-0000 repeat from suite to suite, so their optima and ratios would mix)
                raise InvalidInputError(f"--out {out} holds the store of suite {held!r}, not {config.name!r}; give "
                                        "another folder, or --force to start it over")
            _write_inputs(out, config, tasks, jobs, config_text)
            store.set_meta("suite", config.name)
            # the jobs of the suite as it is now: the report reads these rows only. A store keeps the rows of an
            # earlier configuration under the same name (another seed, other entries), whose tasks may have the same
            # names as this one's (irb6-0000): their optima would be joined to this suite's rows
            store.set_meta(JOB_KEYS_META, json.dumps(sorted(keys)))
            if rerun is not None:
                n_forgot = store.forget(rerun)
                progress(f"suite {config.name}: {n_forgot} stored jobs not ok with {rerun!r} in their message: run "
                         "again")
            stored = store.keys()
            pending = [j for j in jobs if j.key not in stored]
            n_skipped = len(jobs) - len(pending)
            extra = len(stored - set(keys))
            progress(f"suite {config.name}: {len(tasks)} tasks, {len(jobs)} jobs"
                     + (f", {n_skipped} already in the store (resume)" if resuming else "")
                     + (f"; {extra} stored jobs belong to no job of this suite (kept, not exported)" if extra else ""))
            n_run = n_failed = 0
            if pending and stop.signal is None:
                n_run, n_failed = _run_pending(config, pending, store, stop, scheduler,
                                               workers or os.cpu_count() or 1, progress, progress_bar, remote)
            complete = store.keys() >= set(keys)
            csv = export(store, out, keys, partial=not complete)
            run = SuiteRun(out, len(jobs), n_skipped, n_run, n_failed, time.perf_counter() - t_start,
                           stop.signal.name if stop.signal is not None else "", csv)
            if n_run:
                store.set_meta(f"run {time.strftime('%Y-%m-%dT%H:%M:%S')}", json.dumps({
                    "command": shlex.join(["trajopt", *sys.argv[1:]]) if config_text is not None else "run_suite(...)",
                    "n_run": n_run, "n_failed": n_failed, "wall_time_s": run.wall_time_s,
                    "workers": scheduler or (workers or os.cpu_count()), "interrupted_by": run.interrupted_by}))
        if run.interrupted_by:
            progress(f"trajopt suite: interrupted by {run.interrupted_by}: kept {run.n_stored} of {run.n_jobs} jobs in "
                     f"{out / STORE_NAME} (exported {csv.name}); run the same command again to resume")
        else:
            progress(f"suite {config.name}: {run.n_stored}/{run.n_jobs} jobs stored ({n_run} run, {n_failed} not ok), "
                     f"{run.wall_time_s:.1f} s; wrote {csv}")
        return run


def _run_pending(config: SuiteConfig, pending: list[Job], store: Store, stop: _Stop, scheduler: str | None,
                 workers: int, progress: Callable[..., Any], progress_bar: bool | None,
                 remote=None) -> tuple[int, int]:
    from distributed import as_completed
    from tqdm import tqdm

    from .executor import run_guarded

    s = config.settings
    try:
        client, cluster = remote or _start_client(scheduler, workers, s.memory_limit_mb, progress)
    except Exception:
        if stop.signal is not None:  # a Ctrl-C to the process group reached a worker still starting: no job ran
            return 0, 0
        raise
    n_run = n_failed = 0
    bar = None
    try:
        if stop.signal is not None:  # the signal came while the cluster started: submit nothing
            return 0, 0
        from .worker_plugin import ExecutorTeardown

        try:  # a closing worker kills its job's process (a fast stop); a worker that cannot load it still runs jobs
            client.register_plugin(ExecutorTeardown(), name=ExecutorTeardown.name)
        except Exception as exc:  # noqa: BLE001 - a remote worker's own error, reported, not fatal
            progress(f"dask: the workers' teardown plugin was not registered ({type(exc).__name__}: "
                     f"{str(exc)[:80]}); an interrupt may take a few seconds longer")
        n_workers = len(client.scheduler_info().get("workers", {}))
        progress(f"dask: {client.scheduler.address}, {n_workers} worker(s); dashboard: "
                 f"{client.dashboard_link or 'unavailable'}")
        by_key = {f"suite-{j.key}": j for j in pending}
        futures = [client.submit(run_guarded, j.to_dict(), s.timeout_s, s.memory_limit_mb, s.store_trajectories,
                                 key=k, pure=False) for k, j in by_key.items()]
        ac = as_completed(futures)
        del futures
        show = sys.stderr.isatty() if progress_bar is None else progress_bar
        bar = tqdm(total=len(by_key), unit="job", disable=not show, dynamic_ncols=True, file=sys.stderr)
        t0 = last_line = time.perf_counter()
        while not ac.is_empty():
            if stop.signal is not None:
                break
            if not show and time.perf_counter() - last_line > 30.0:
                last_line = time.perf_counter()
                rate = n_run / max(last_line - t0, 1e-9)
                eta = f"{(len(by_key) - n_run) / rate:.0f} s" if rate > 0 else "unknown"
                progress(f"  {n_run}/{len(by_key)} done, {n_failed} failed, {len(by_key) - n_run} remaining, "
                         f"ETA {eta}")
            if not ac.has_ready():
                time.sleep(0.1)
                continue
            for f in ac.next_batch(block=False):
                job = by_key[f.key]
                if f.status == "finished":
                    row = f.result()
                elif f.status == "cancelled":
                    continue
                else:
                    row = _row_of_error(f.exception(), job)
                store.add(job, row)
                f.release()
                n_run += 1
                n_failed += row.get("status") != "ok"
                bar.update(1)
                bar.set_postfix(done=n_run, failed=n_failed, remaining=len(by_key) - n_run, refresh=False)
    finally:
        if bar is not None:
            bar.close()
        _close(client, cluster)
    return n_run, n_failed
