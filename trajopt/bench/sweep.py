"""The shape-factor sweep on the suite engine: AP over epsilon, the deviation-bounded optimum as the frontier.

The sweep is a suite (:mod:`trajopt.bench.suite`) with one method-option sweep: the entry ``ap_eps`` (the
thesis planner, one job per epsilon) and the derived entry ``casadi_frontier`` (CasADi with the hand's
deviation bounded by the deviation each AP job achieved, warm-started from it; constraint set ``torque``).
Its tasks are the thesis task (case B, MOVEL everywhere) by default, or every task of a suite file's
generators (``suite = "..."``). The jobs run on Dask into a store beside the CSV (``<stem>_store/``), so an
interrupted sweep loses nothing and a rerun skips what is stored; a failure is a row with its error. The tidy
CSV (one row per task, kind and epsilon) is written atomically at the end.
"""

from __future__ import annotations

import math
import signal
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import interrupts
from ..core.errors import InvalidInputError, fmt_number
from ..core.files import atomic_path, check_out_dir

SWEEP_COLUMNS = ["task", "kind", "variant", "epsilon", "bound_cm", "status", "error", "duration_s",
                 "duration_feasible_s", "max_deviation_cm", "peak_torque_ratio", "peak_speed_ratio", "verdict",
                 "compute_time_s", "job_key"]
AP_ENTRY, FRONTIER_ENTRY = "ap_eps", "casadi_frontier"
MAX_EPSILONS = 1000  # shape factors per sweep (the thesis task's default sweep has 21)
SWEEP_KEYS = {"epsilon_min", "epsilon_max", "n_epsilon", "epsilons", "variant", "frontier", "casadi_nodes_per_phase",
              "suite", "workers", "task", "robot", "initial_acceleration_rad_s2"}


@dataclass(frozen=True)
class SweepConfig:
    """Sweep settings.

    Attributes:
        epsilons: shape factors to plan with (dimensionless, in [0, 1]).
        variant: step-1 variant of the planner (``listing`` or ``text``).
        frontier: also solve the CasADi optimum with the deviation bound each AP row achieved.
        casadi_nodes_per_phase: transcription nodes per segment for the frontier.
        suite: a suite file whose generators give the tasks (None: the thesis task, case B).
        workers: local Dask worker processes (None: one per core).
        task: a task file (TOML) to sweep instead of the thesis task, with its own commands (epsilon shapes its
            MOVEL segments); None: the thesis task.
        robot: robot name (``irb6``, ``ur5``, ``panda``) replacing the task file's; None: the task's own.
        initial_acceleration_rad_s2: the planner's initial acceleration bounds [rad/s^2] (required for a robot
            without acceleration limits, such as the URDF arms); None: the robot's limits.
    """

    epsilons: tuple[float, ...]
    variant: str = "listing"
    frontier: bool = True
    casadi_nodes_per_phase: int = 20
    suite: str | None = None
    workers: int | None = None
    task: str | None = None
    robot: str | None = None
    initial_acceleration_rad_s2: float | None = None

    def __post_init__(self):
        if isinstance(self.epsilons, str) or not isinstance(self.epsilons, tuple | list | np.ndarray):
            raise InvalidInputError(f"sweep: epsilons must be a sequence of shape factors in [0, 1], got "
                                    f"{type(self.epsilons).__name__} {self.epsilons!r:.40}")
        if not 1 <= len(self.epsilons) <= MAX_EPSILONS:
            raise InvalidInputError(f"sweep: give 1 to {MAX_EPSILONS} shape factors, got {len(self.epsilons)}")
        # the methods' own checks, before any job runs (the sweep's suite runs with check_options=False, so a bad
        # value would otherwise be one failed row per job, and the run would exit 0)
        from .registry import make_options

        for e in self.epsilons:
            make_options("ap", {"variant": self.variant, "epsilon": e})
        if not isinstance(self.frontier, bool):
            raise InvalidInputError(f"sweep: frontier must be true or false, got {self.frontier!r}")
        for name in ("casadi_nodes_per_phase", "workers"):
            value = getattr(self, name)
            if value is None and name == "workers":
                continue
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise InvalidInputError(f"sweep: {name} must be an integer, got {value!r:.40}")
        if self.workers is not None and self.workers < 1:
            raise InvalidInputError(f"sweep: workers must be at least 1 (local Dask worker processes), got "
                                    f"{self.workers}")
        if self.frontier:
            make_options("casadi", {"n_nodes_per_phase": self.casadi_nodes_per_phase, "refine": False})
        if self.task is not None and self.suite is not None:
            raise InvalidInputError("sweep: give a task file or a suite, not both")
        if self.robot is not None and self.task is None and self.suite is None:
            raise InvalidInputError("sweep: --robot needs --task (the thesis task is the IRB-6's)")
        a = self.initial_acceleration_rad_s2
        if a is not None and not (math.isfinite(a) and a > 0):
            raise InvalidInputError(f"sweep: initial_acceleration_rad_s2 must be a finite value > 0, got "
                                    f"{fmt_number(a)}")

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepConfig:
        """Read ``epsilon_min``, ``epsilon_max``, ``n_epsilon`` (or ``epsilons``), ``variant``, ``frontier``...

        A relative ``suite`` path is read from the sweep file's folder.
        """
        path = Path(path)
        try:
            d = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise InvalidInputError(f"cannot read sweep config {path}: {exc}") from None
        unknown = sorted(set(d) - SWEEP_KEYS)
        if unknown:
            raise InvalidInputError(f"{path}: unknown key {unknown[0]}; valid: {', '.join(sorted(SWEEP_KEYS))}")
        from .suite.config import _bool, _num

        where = str(path)
        if "epsilons" in d:
            both = sorted({"epsilon_min", "epsilon_max", "n_epsilon"} & set(d))
            if both:  # one of the two would silently win
                raise InvalidInputError(f"{where}: give epsilons or {', '.join(both)}, not both")
            values = d["epsilons"]
            if not isinstance(values, list):
                raise InvalidInputError(f"{where}: epsilons must be a list of numbers, got {values!r}")
            eps = tuple(_num(where, f"epsilons[{k}]", x) for k, x in enumerate(values))
        else:
            lo = _num(where, "epsilon_min", d.get("epsilon_min", 0.0))
            hi = _num(where, "epsilon_max", d.get("epsilon_max", 1.0), lo=lo)
            n = int(_num(where, "n_epsilon", d.get("n_epsilon", 21), integer=True, lo=1))
            if n > MAX_EPSILONS:
                raise InvalidInputError(f"{where}: n_epsilon must be at most {MAX_EPSILONS}, got {n}")
            eps = tuple(np.round(np.linspace(lo, hi, n), 6).tolist())
        suite, task = d.get("suite"), d.get("task")
        for name in ("suite", "task", "robot", "variant"):
            if d.get(name) is not None and not (isinstance(d[name], str) and d[name].strip()):
                raise InvalidInputError(f"{where}: {name} must be a non-empty string (a file name, or a name), got "
                                        f"{d[name]!r:.40}")
        if suite is not None:
            suite = str((path.parent / suite).resolve())
        if task is not None:
            task = str((path.parent / task).resolve())
        accel = d.get("initial_acceleration_rad_s2")
        nodes = int(_num(where, "casadi_nodes_per_phase", d.get("casadi_nodes_per_phase", 20), integer=True))
        workers = d.get("workers")
        return cls(eps, str(d.get("variant", "listing")), _bool(where, "frontier", d.get("frontier", True)), nodes,
                   suite, None if workers is None else int(_num(where, "workers", workers, integer=True, lo=1)),
                   task, d.get("robot"), None if accel is None else _num(where, "initial_acceleration_rad_s2", accel))

    def suite_config(self):
        """The sweep as a suite (see the module docstring)."""
        from ..core.tasks import thesis_task
        from .suite.config import MethodEntry, SuiteConfig

        eps = tuple(round(float(e), 6) for e in self.epsilons)
        ap_options: dict = {"variant": self.variant}
        if self.initial_acceleration_rad_s2 is not None:
            ap_options["initial_acceleration_rad_s2"] = self.initial_acceleration_rad_s2
        methods = [MethodEntry(AP_ENTRY, "ap", ap_options, ("torque",), {"epsilon": eps})]
        if self.frontier:
            methods.append(MethodEntry(FRONTIER_ENTRY, "casadi", {"n_nodes_per_phase": self.casadi_nodes_per_phase,
                                                                  "refine": False},
                                       ("torque",), source=AP_ENTRY, use="deviation_bound"))
        if self.suite is not None:
            base = SuiteConfig.from_toml(self.suite)
            return SuiteConfig(f"epsilon-sweep-{base.name}", base.generators, tuple(methods), ("torque",),
                               base.settings)
        from ..core.tasks import Task, load_task

        if self.task is not None:
            task = load_task(self.task)
            if task.urdf is not None:
                raise InvalidInputError(f"sweep: {self.task} names a URDF file; the sweep runs the named robots "
                                        "(irb6, ur5, panda): give --robot")
            robot = self.robot or task.robot
            task = Task(task.points, name=Path(self.task).stem, robot=robot)
            task.joint_points(task.build_robot())  # every point reachable and within the limits, before the run
            return SuiteConfig(f"epsilon-sweep-{task.name}", (), tuple(methods), ("torque",), tasks=(task,))
        task = thesis_task("MOVEL")
        task = Task(task.points, name="thesis", robot=task.robot)
        return SuiteConfig("epsilon-sweep-thesis", (), tuple(methods), ("torque",), tasks=(task,))


def tidy(df):
    """Suite rows of a sweep as the sweep's tidy table (:data:`SWEEP_COLUMNS`)."""
    import pandas as pd

    ap = df[df["method"] == AP_ENTRY]
    by_key = ap.set_index("job_key")
    rows = []
    for r in df.itertuples():
        if r.method not in (AP_ENTRY, FRONTIER_ENTRY):
            continue
        row = {"task": r.task, "kind": "ap" if r.method == AP_ENTRY else FRONTIER_ENTRY, "job_key": r.job_key,
               "status": "ok" if r.status == "ok" else "error",
               "error": "" if r.status == "ok" else f"{r.status}: {r.message}",
               "duration_s": r.duration_s, "duration_feasible_s": r.duration_feasible_s,
               "max_deviation_cm": r.max_deviation_cm, "peak_torque_ratio": r.peak_torque_ratio,
               "peak_speed_ratio": r.peak_speed_ratio, "verdict": r.verdict, "compute_time_s": r.compute_time_s}
        import json

        opts = json.loads(r.options)
        if r.method == AP_ENTRY:
            row |= {"variant": opts.get("variant"), "epsilon": float(opts["epsilon"])}
        else:
            src = by_key.loc[r.source_key] if r.source_key in by_key.index else None
            if src is not None:
                src_opts = json.loads(src["options"])
                row |= {"variant": src_opts.get("variant"), "epsilon": float(src_opts["epsilon"]),
                        "bound_cm": src["max_deviation_cm"]}
        rows.append(row)
    out = pd.DataFrame(rows, columns=SWEEP_COLUMNS)
    return out.sort_values(["task", "kind", "epsilon"], kind="stable").reset_index(drop=True)


def run_epsilon_sweep(config: SweepConfig, out_csv: str | Path, *, progress=print, scheduler: str | None = None):
    """Run (or complete) the sweep; write the tidy CSV ``out_csv``; return it as a DataFrame.

    The DataFrame's ``attrs["n_run"]`` is the number of jobs this call ran (0 when everything was stored).
    """
    from .suite.runner import run_suite
    from .suite.store import STORE_NAME, Store

    if not isinstance(out_csv, str | Path) or not str(out_csv).strip():
        raise InvalidInputError(f"sweep: give the output CSV's path, got {out_csv!r:.40}")
    out_csv = Path(out_csv)
    if out_csv.is_dir():
        raise InvalidInputError(f"sweep: {out_csv} is a folder; give the CSV file to write (its store goes beside it, "
                                f"in {out_csv.stem or 'NAME'}_store/)")
    check_out_dir(out_csv.parent)
    store_dir = out_csv.parent / f"{out_csv.stem}_store"
    for e in config.epsilons:
        if not math.isfinite(float(e)):
            raise InvalidInputError(f"epsilon must be a finite number, got {fmt_number(e)}")
    suite = config.suite_config()
    run = run_suite(suite, store_dir, scheduler=scheduler, workers=config.workers, check_options=False,
                    progress=progress, progress_bar=False)
    from .suite.jobs import expand_jobs

    keys = {j.key for j in expand_jobs(suite, check_options=False)}
    with Store(store_dir / STORE_NAME) as s:
        df = tidy(s.frame(keys))
    partial = out_csv.with_name(f"{out_csv.stem}.partial{out_csv.suffix}")
    if run.interrupted_by:  # what was kept, under a name that says so; no complete-looking CSV is left
        with atomic_path(partial) as tmp:
            df.to_csv(tmp, index=False)
        out_csv.unlink(missing_ok=True)
        interrupts.note_signal(signal.Signals[run.interrupted_by])  # the command line exits 130 or 143
        raise KeyboardInterrupt(f"sweep interrupted by {run.interrupted_by}; {run.n_stored} of {run.n_jobs} jobs "
                                f"kept in {store_dir}, their rows in {partial} (no {out_csv.name})")
    with atomic_path(out_csv) as tmp:
        df.to_csv(tmp, index=False)
    partial.unlink(missing_ok=True)
    df.attrs["n_run"] = run.n_run
    df.attrs["interrupted_by"] = run.interrupted_by
    return df
