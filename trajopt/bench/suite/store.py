"""The crash-safe result store: SQLite in WAL mode, one row per finished job, each written in a transaction.

A run killed at any point (SIGKILL included) leaves the store as of its last committed job: SQLite rolls an
unfinished transaction back on the next open. The primary key is the job key, so a job is stored at most
once; ``--resume`` runs only the jobs of the suite that the store does not hold.

:func:`export` writes ``jobs.csv`` and ``jobs.parquet`` (atomically, through
:func:`trajopt.core.files.atomic_path`) with :data:`CSV_COLUMNS` first; T* and ``ratio_to_optimum`` are joined
there: T* of a job is the smallest ``duration_feasible_s`` of the ok T* candidates of the same task in the same
comparison set, ``t_star_method`` the entry that holds it, and ``ratio_to_optimum = duration_feasible_s / T*``. The
candidates are the optimum jobs (entries with ``optimum = true``: the free-path CasADi solves, from different starts)
and every other ok job of :data:`T_STAR_METHODS` (the CasADi optima bounded at a source's deviation): each of those is
a motion through the task's via points within the set's limits, so a motion of the free-path problem too, and
where one is shorter than every free-path solve, those stopped in poorer local optima.
"""

from __future__ import annotations

import io
import json
import math
import re
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ...core.files import atomic_path, path_exists, writable_folder
from .jobs import Job

STORE_NAME = "store.sqlite"
JOB_KEYS_META = "job_keys"  # meta entry: the JSON list of the suite's job keys at its last run (what is reported)
CSV_COLUMNS = ["job_key", "robot", "task", "method", "constraint_set", "status", "duration_s", "duration_feasible_s",
               "t_star_s", "ratio_to_optimum", "max_deviation_cm", "compute_time_s", "message"]
# a transcription's resolution (CasADi): the nodes per phase of the reported solve, and the relative N-to-2N gap of
# its refinement (empty for a single solve); added on 2026-12-22, so older stores and exports have no such columns
RESOLUTION_COLUMNS = ["nodes_per_phase", "resolution_gap"]
EXTRA_COLUMNS = ["method_name", "variant", "compared_in", "verdict", "peak_torque_ratio", "peak_speed_ratio",
                 "epsilon", "n_points", "optimum", "source_key", "source_use", "wall_time_s", "failures", "options",
                 *RESOLUTION_COLUMNS]
_FIELDS = ["job_key", "robot", "task", "method", "method_name", "variant", "constraint_set", "compared_in", "status",
           "verdict", "duration_s", "duration_feasible_s", "max_deviation_cm", "peak_torque_ratio", "peak_speed_ratio",
           "epsilon", "compute_time_s", "wall_time_s", "n_points", "optimum", "source_key", "source_use", "message",
           "failures", "options", "finished_at", *RESOLUTION_COLUMNS]
_REAL = {"duration_s", "duration_feasible_s", "max_deviation_cm", "peak_torque_ratio", "peak_speed_ratio", "epsilon",
         "compute_time_s", "wall_time_s", "finished_at", "resolution_gap"}
_INT = {"n_points", "optimum", "nodes_per_phase"}
JOINED_COLUMNS = ["t_star_s", "ratio_to_optimum", "t_star_method"]  # computed at export (with_ratios), never stored
# methods whose every ok job is a T* candidate (see the module docstring); an entry of another method is one only
# with ``optimum = true``
T_STAR_METHODS = ("casadi",)


def _sql_type(field: str) -> str:
    return "TEXT PRIMARY KEY" if field == "job_key" else "REAL" if field in _REAL else \
        "INTEGER" if field in _INT else "TEXT"


SCHEMA = ("CREATE TABLE IF NOT EXISTS jobs (" + ", ".join(f"{f} {_sql_type(f)}" for f in _FIELDS)
          + ", trajectory BLOB)")


def _options_text(options: dict[str, Any]) -> str:
    return json.dumps(options, sort_keys=True, default=str)


class Store:
    """The SQLite store of a suite folder.

    Args:
        path: the database file (``DIR/store.sqlite``).
        read_only: open an existing store for reading only, in a folder that cannot be written (a read-only
            checkout, a colleague's results): SQLite in WAL mode writes files beside its store even to read it, so
            the store is read as immutable (nothing else may be writing it). Default: read and write.
    """

    def __init__(self, path: str | Path, read_only: bool = False):
        from ...core.errors import InvalidInputError

        self.path = Path(path)
        if read_only:
            self.db = sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro&immutable=1", uri=True)
        else:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise InvalidInputError(f"--out {self.path.parent}: cannot create the folder "
                                        f"({exc.strerror})") from None
            if not writable_folder(self.path.parent):  # SQLite's "unable to open database file"
                raise InvalidInputError(f"{self.path.parent}: the suite folder is not writable (the store's journal "
                                        "is written beside it); make it writable, or copy the folder elsewhere")
            self.db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        try:
            if not read_only:
                self.db.execute("PRAGMA journal_mode=WAL")
                self.db.execute("PRAGMA synchronous=NORMAL")
                self.db.execute(SCHEMA)
            have = {r[1] for r in self.db.execute("PRAGMA table_info(jobs)")}
            if read_only and not have:
                raise sqlite3.DatabaseError("it has no jobs table")
            for column in RESOLUTION_COLUMNS:  # a store written before these columns: its rows have them empty
                if column not in have:
                    if read_only:
                        raise sqlite3.DatabaseError(f"its jobs table has no column {column} (a store written before "
                                                    "2026-12-18: open it once in a writable folder to add it)")
                    self.db.execute(f"ALTER TABLE jobs ADD COLUMN {column} {_sql_type(column)}")
            if not read_only:
                self.db.execute("CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT)")
            missing = [c for c in _FIELDS if c not in have and c not in RESOLUTION_COLUMNS]
            if missing:  # another program's SQLite file with a table of the same name
                raise sqlite3.DatabaseError(f"its jobs table has no column {', '.join(missing[:3])}")
            # every page once: a damaged data page (a disk or copy error) was a raw sqlite3.DatabaseError at the
            # first query that read it (campaign 5); about 10 ms per MB
            check = self.db.execute("PRAGMA quick_check").fetchone()[0]
            if check != "ok":
                self.db.close()
                raise InvalidInputError(f"{self.path} is damaged (SQLite: {str(check)[:120]}); restore it from a "
                                        "copy, or import the folder's last export: move the store away and run the "
                                        "suite again (it resumes from jobs.csv)")
        except sqlite3.DatabaseError as exc:  # not an SQLite file (or a damaged one, or another program's)
            self.db.close()
            raise InvalidInputError(f"{self.path} is not a suite store ({exc}); give the suite folder that "
                                    "`trajopt suite` wrote, or start over with --force") from None

    def close(self) -> None:
        """Close the database (the WAL is checkpointed into the file)."""
        self.db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def keys(self) -> set[str]:
        """Keys of the stored jobs."""
        return {r[0] for r in self.db.execute("SELECT job_key FROM jobs")}

    def count(self) -> int:
        """Number of stored jobs."""
        return int(self.db.execute("SELECT COUNT(*) FROM jobs").fetchone()[0])

    def set_meta(self, name: str, value: str) -> None:
        """Record a run property (suite name, config text, ...)."""
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (name, value))

    def meta(self) -> dict[str, str]:
        """Run properties."""
        return dict(self.db.execute("SELECT name, value FROM meta").fetchall())

    def add(self, job: Job, row: dict[str, Any]) -> bool:
        """Store a finished job's row in one transaction; False if the key was already stored."""
        values: dict[str, Any] = {
            "job_key": job.key, "robot": job.robot, "task": job.task_id, "method": job.entry,
            "method_name": job.method, "variant": job.variant, "constraint_set": job.constraint_set,
            "n_points": job.n_points, "optimum": int(job.optimum),
            "source_key": job.source.key if job.source is not None else None, "source_use": job.use,
            "options": _options_text(job.options), "finished_at": time.time()}
        for f in _FIELDS:
            if f not in values:
                v = row.get(f)
                if f in _REAL and v is not None:
                    v = float(v)
                values[f] = v
        values["compared_in"] = values["compared_in"] or job.compared_in
        cols = [*_FIELDS, "trajectory"]
        params = [values[f] for f in _FIELDS] + [row.get("trajectory")]
        self.db.execute("BEGIN IMMEDIATE")
        try:
            cur = self.db.execute(f"INSERT OR IGNORE INTO jobs ({', '.join(cols)}) VALUES "
                                  f"({', '.join('?' * len(cols))})", params)
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        return cur.rowcount == 1

    def forget(self, contains: str) -> int:
        """Remove the stored rows that are not ok and whose message contains ``contains``; return their number.

        A resume then runs those jobs again (after a fix of what refused them).
        """
        with self.db:
            cur = self.db.execute("DELETE FROM jobs WHERE status != 'ok' AND instr(message, ?) > 0", (contains,))
        return int(cur.rowcount)

    def trajectory(self, key: str):
        """The stored trajectory of a job (None if the run did not keep it)."""
        from .jobs import trajectory_from_bytes

        r = self.db.execute("SELECT trajectory FROM jobs WHERE job_key = ?", (key,)).fetchone()
        return None if r is None or r[0] is None else trajectory_from_bytes(r[0])

    def frame(self, keys: Iterable[str] | None = None):
        """The stored rows as a pandas DataFrame (without trajectories), T* and ratio joined (see the module)."""
        import pandas as pd

        df = pd.read_sql_query(f"SELECT {', '.join(_FIELDS)} FROM jobs ORDER BY task, method, variant, "
                               "constraint_set", self.db)
        if keys is not None:
            df = df[df["job_key"].isin(set(keys))]
        for column in RESOLUTION_COLUMNS:  # a column empty in every row reads as None objects, not as NaN
            df[column] = pd.to_numeric(df[column])
        return with_ratios(df)


def t_star_candidates(df):
    """The rows that are T* candidates (a boolean Series): ok, and an optimum entry's or of :data:`T_STAR_METHODS`."""
    ok = df["status"] == "ok"
    optimum = df["optimum"] == 1 if "optimum" in df else False
    of_method = df["method_name"].isin(T_STAR_METHODS) if "method_name" in df else False
    return ok & (optimum | of_method)


def with_ratios(df):
    """Add ``t_star_s``, ``t_star_method`` and ``ratio_to_optimum``.

    T* is the shortest T* candidate (:func:`t_star_candidates`) of the same task and comparison set; only ok rows get a
    ratio (a refusal's feasible duration, when it has one, is kept, not divided).
    """
    import pandas as pd

    df = df.drop(columns=JOINED_COLUMNS, errors="ignore")
    cand = df[t_star_candidates(df)].assign(
        _t=lambda d: pd.to_numeric(d["duration_feasible_s"], errors="coerce"),
        _other=lambda d: d["optimum"] != 1 if "optimum" in d else True).dropna(subset=["_t"])
    # the shortest per task and set; of equal ones, an optimum entry's (a free-path solve ending at its bounded start)
    best = cand.sort_values(["_t", "_other"], kind="stable").drop_duplicates(["task", "compared_in"])
    best = best[["task", "compared_in", "_t", "method"]].rename(columns={"_t": "t_star_s", "method": "t_star_method"})
    df = df.merge(best, on=["task", "compared_in"], how="left")
    # a refusal has no ratio (a validation_failed AP plan had 575.9, from a 159 x scaling of a refused trajectory)
    ratio = pd.to_numeric(df["duration_feasible_s"], errors="coerce") / df["t_star_s"]
    df["ratio_to_optimum"] = ratio.where(df["status"] == "ok")
    return df[CSV_COLUMNS + [c for c in EXTRA_COLUMNS if c in df.columns] + ["t_star_method"]]


def export(store: Store, out_dir: str | Path, keys: Iterable[str] | None = None, *, partial: bool = False) -> Path:
    """Write ``jobs.csv`` and ``jobs.parquet`` (or ``jobs.partial.*``) atomically; return the CSV path.

    A complete export removes an older partial one; a partial export removes the complete files, which no
    longer describe the store.
    """
    out = Path(out_dir)
    df = store.frame(keys)
    stem, stale = ("jobs.partial", "jobs") if partial else ("jobs", "jobs.partial")
    with atomic_path(out / f"{stem}.csv") as tmp:
        df.to_csv(tmp, index=False)
    with atomic_path(out / f"{stem}.parquet") as tmp:
        df.to_parquet(tmp, index=False)
    for suffix in (".csv", ".parquet"):
        (out / f"{stale}{suffix}").unlink(missing_ok=True)
    return out / f"{stem}.csv"


RUN_LINE = re.compile(r"^- run: `(?P<command>.*)`: (?P<n_run>\d+) jobs in (?P<wall_time_s>[0-9.]+) s on "
                      r"(?P<workers>\S+) worker\(s\)(?P<interrupted> \(interrupted\))?$")
IMPORTED_RUN_PREFIX = "run 0000-imported-"  # sorts before every dated run of the store


def read_csv_rows(csv_path: str | Path):
    """The rows of an exported ``jobs.csv`` as the store holds them (empty text as "", numbers as numbers)."""
    import pandas as pd

    from ...core.errors import InvalidInputError
    from ...core.result import Status
    from .jobs import RUNNER_STATUSES

    restore = "restore the file from the suite's export or start over with --force"
    try:
        raw = Path(csv_path).read_bytes()
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"{csv_path}: not a suite export ({type(exc).__name__}); {restore}") from None
    if not raw.strip():
        raise InvalidInputError(f"{csv_path}: the file is empty, not a suite export; {restore}")
    if not raw.endswith(b"\n"):  # pandas ends an export with a newline: a file cut inside a row is not complete
        raise InvalidInputError(f"{csv_path}: the file ends inside a row (truncated?); {restore}")
    try:
        df = pd.read_csv(io.StringIO(text), keep_default_na=False,  # the text read once above
                         na_values={c: [""] for c in _REAL | _INT | {"t_star_s", "ratio_to_optimum"}})
    except (ValueError, pd.errors.ParserError) as exc:  # EmptyDataError is a ValueError
        raise InvalidInputError(f"{csv_path}: not a suite export ({str(exc)[:80]}); {restore}") from None
    missing = [c for c in _FIELDS if c not in df.columns and c != "finished_at" and c not in RESOLUTION_COLUMNS]
    if missing:
        raise InvalidInputError(f"{csv_path}: not a suite export (missing columns {', '.join(missing)})")
    repeated = df["job_key"].duplicated(keep=False)
    if repeated.any():  # no export repeats a key (the store's primary key): an edited file, whose first copy won
        first, second = (int(i) + 2 for i in repeated.to_numpy().nonzero()[0][:2])
        raise InvalidInputError(f"{csv_path}: lines {first} and {second} hold the same job "
                                f"({str(df['job_key'].iloc[first - 2])[:40]}); {restore}")
    statuses = {x.value for x in Status} | set(RUNNER_STATUSES)
    bad_status = ~df["status"].astype(str).isin(statuses)
    if bad_status.any():
        i = int(bad_status.to_numpy().argmax())
        raise InvalidInputError(f"{csv_path}: line {i + 2}, column status: {str(df['status'].iloc[i])[:40]!r} is not a "
                                f"status ({', '.join(sorted(statuses))}); {restore}")
    for column in RESOLUTION_COLUMNS:  # an export made before these columns
        if column not in df.columns:
            df[column] = float("nan")
    for column in sorted((_REAL | _INT | {"t_star_s", "ratio_to_optimum"}) & set(df.columns)):
        values = pd.to_numeric(df[column], errors="coerce")
        bad = values.isna() & df[column].notna()  # a text where a number belongs (the CSV was edited or damaged)
        if bad.any():
            i = int(bad.to_numpy().argmax())
            raise InvalidInputError(f"{csv_path}: line {i + 2}, column {column}: {str(df[column].iloc[i])[:40]!r} "
                                    "is not a number; restore the file from the suite's export or start over "
                                    "with --force")
        df[column] = values
    return df


def import_csv(store: Store, csv_path: str | Path, jobs: dict[str, Job], report_path: str | Path | None = None
               ) -> tuple[int, int]:
    """Fill an empty store from a folder's exported ``jobs.csv`` (a clone's suite folder holds no store).

    The rows keep their values but not their trajectories; a row whose key is no job of ``jobs`` (another package
    version, another suite file) is skipped. The run lines of ``report_path`` (``report.md``), when it exists,
    become the store's run records, so a report made after the resume still lists how the rows were made.
    Returns (rows imported, rows skipped).
    """
    return import_rows(store, read_csv_rows(csv_path), jobs,
                       runs_of_report(report_path) if report_path is not None else {})


def import_rows(store: Store, df, jobs: dict[str, Job], runs: dict[str, str]) -> tuple[int, int]:
    """:func:`import_csv` of rows already read (:func:`read_csv_rows`) and run records (:func:`runs_of_report`)."""
    n_in = n_skip = 0
    for rec in df.to_dict("records"):
        job = jobs.get(str(rec["job_key"]))
        if job is None:
            n_skip += 1
            continue
        row = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in rec.items()}
        n_in += store.add(job, row)
    for name, value in runs.items():
        store.set_meta(name, value)
    return n_in, n_skip


def runs_of_report(report_path: str | Path) -> dict[str, str]:
    """The run lines of a suite's ``report.md`` as store run records (name -> JSON); empty without the file."""
    path = Path(report_path)
    if not path.exists():
        return {}
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:  # a folder, an unreadable or a non-UTF-8 file where it belongs
        from ...core.errors import InvalidInputError

        what = "a folder" if path.is_dir() else f"unreadable ({exc})"
        raise InvalidInputError(f"{path} is {what}, not a suite report; move it away (a new report is written "
                                "there, and its run lines are read from the old one)") from None
    runs = [m for m in (RUN_LINE.match(ln) for ln in lines) if m]
    return {f"{IMPORTED_RUN_PREFIX}{i:03d}": json.dumps({
        "command": m["command"], "n_run": int(m["n_run"]), "wall_time_s": float(m["wall_time_s"]),
        "workers": m["workers"], "interrupted_by": "SIGINT" if m["interrupted"] else ""}) for i, m in enumerate(runs)}


def reading(db: Path) -> Store:
    """The store ``db`` opened to be read, as it is (``read_only``) in a folder that cannot be written.

    A read-only checkout or a colleague's results are read without the journal SQLite writes beside its store.
    """
    return Store(db, read_only=not writable_folder(db.parent))


def load_jobs(path: str | Path):
    """A suite folder's (or a store file's) rows as a DataFrame, T* and ratio joined.

    A folder without a store but with an exported ``jobs.csv`` (a clone's) is read from the CSV.
    """
    path = Path(path)
    db = path / STORE_NAME if path.is_dir() else path
    if not path_exists(db, "suite folder"):
        if path.is_dir() and (path / "jobs.csv").exists():
            return with_ratios(read_csv_rows(path / "jobs.csv"))
        from ...core.errors import InvalidInputError

        raise InvalidInputError(f"{path}: no suite store ({STORE_NAME}) and no jobs.csv; run "
                                f"`trajopt suite CONFIG --out {path}`")
    if db.is_file() and db.stat().st_size == 0:  # SQLite would make it a new, empty store (20 KB): read, not write
        from ...core.errors import InvalidInputError

        raise InvalidInputError(f"{db} is empty: not a suite store; give the suite folder that `trajopt suite` wrote")
    with reading(db) as s:
        keys = s.meta().get(JOB_KEYS_META)  # the suite's jobs at its last run (a store written before 2026-12-25
        return s.frame(json.loads(keys) if keys is not None else None)  # has none: all its rows)


def finite(x: Any) -> bool:
    """True for a finite number."""
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False
