"""The main job: every method on a task (by default the IRB-6 thesis task), Table 4.2 regenerated and extended.

``run_reproduce(out_dir)`` runs the rows of :data:`trajopt.bench.rows.ROWS` through the method registry and
writes ``table.csv``, ``table.md``, ``run.json``, ``trajectories/<row>.csv`` and ``figures/``. Every row is
validated by the one validator in the set it is compared in, with the one tolerance; its ``duration_feasible_s``
is its duration after the smallest uniform time scaling that brings every limit of that set within tolerance,
and ``ratio_to_optimum`` is that over T*, the free-path CasADi optimum of the same set solved at N and 2N nodes
per phase (both are in the table), or the T* row's own motion, its path re-timed, when shorter: the ratios divide
by the shortest of the three. A row whose verdict differs from its expectation is
named in ``mismatches`` and makes ``trajopt reproduce`` exit non-zero.
"""

from __future__ import annotations

import json
import math
import platform
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import InvalidInputError, TrajoptError
from ..core.files import atomic_write_text, claim_out_dir
from ..core.processes import available_cores
from ..core.result import ConstraintSet, Result
from ..core.tasks import Command, Task, thesis_task
from ..core.validation import feasible_duration_s, validate
from .figures import FigureJob, draw_all
from .registry import get_method
from .row_workers import run_rows
from .rows import (
    QUICK_CASADI_MAX_NODES,
    QUICK_CASADI_NODES,
    ROWS,
    TABLE_CASADI_MAX_NODES,
    TABLE_CASADI_NODES,
    Row,
)
from .sources import derived_options
from .thesis_reference import THESIS_TABLE_4_2

COLUMNS = ["row", "method", "case", "constraint_set", "compared_in", "expected_verdict", "verdict", "duration_s",
           "duration_feasible_s", "ratio_to_optimum", "t_star_s", "t_star_2n_s", "t_star_gap", "peak_torque_ratio",
           "peak_speed_ratio", "peak_acceleration_ratio", "visits_points", "stops_at_points", "max_deviation_cm",
           "compute_time_s", "status", "source_row", "failures", "expected_reason", "thesis_compute_s",
           "thesis_deviation_cm", "thesis_time_s"]
MAX_WORKERS = 64  # row worker processes (each imports the package and holds its own robot and results)
OWNED_OUTPUTS = ("table.csv", "table.md", "table.partial.csv", "table.partial.md", "run.json", "errors")


def owned_outputs(row_keys: Iterable[str]) -> tuple[str, ...]:
    """What a run writes into its folder, and a new run there replaces: the tables, each row's trajectory and figures.

    Every row's, so that a run of some rows leaves none of an earlier run's other rows; a file of the user's in
    ``trajectories/`` or ``figures/`` is kept.
    """
    per_row = [f"{folder}/{prefix}{key}{suffix}" for key in row_keys
               for folder, prefix, suffix in (("trajectories", "", ".csv"), ("figures", "path_", ".png"),
                                              ("figures", "torques_", ".png"))]
    return OWNED_OUTPUTS + tuple(per_row)


def is_thesis_task(robot, task: Task) -> bool:
    """True for the thesis task (its via points, any commands) on the IRB-6: the rows the thesis's numbers describe."""
    reference = thesis_task()
    return (getattr(robot, "name", None) == "irb6" and isinstance(task, Task)
            and len(task.points) == len(reference.points)
            and all(p.position_m == r.position_m and p.rpy_deg == r.rpy_deg and p.q_rad == r.q_rad
                    for p, r in zip(task.points, reference.points, strict=True)))


@dataclass
class Context:
    """What rows share: the robot, the task, the results other rows build on, and the run's settings.

    Attributes:
        robot: the robot.
        base_task: the task; case A gives every segment MOVEA, case B MOVEL.
        quick: a short configuration (coarser CasADi nodes) for tests and notebooks.
        thesis: True on the thesis task (the thesis's columns are filled in); None (default): True when the task's
            via points are the thesis's and the robot is the IRB-6 (a UR5 context got Table 4.2's numbers before).
    """

    robot: Any
    base_task: Task
    quick: bool = False
    thesis: bool | None = None
    results: dict[str, Result] = field(default_factory=dict)
    rows: dict[str, Row] = field(default_factory=lambda: dict(ROWS))
    planner_acceleration_rad_s2: float | None = None

    def __post_init__(self):
        if self.thesis is None:
            self.thesis = is_thesis_task(self.robot, self.base_task)
        elif self.thesis and not is_thesis_task(self.robot, self.base_task):
            robot = getattr(self.robot, "name", self.robot)
            raise InvalidInputError(f"thesis = True fills in the thesis's numbers (Table 4.2), but the task "
                                    f"{self.base_task.name!r} on {robot!r} is not the thesis task on the IRB-6; leave "
                                    "thesis out")

    def task(self, case: str) -> Task:
        """The task of a case: A every segment MOVEA, B every segment MOVEL."""
        if case not in ("A", "B"):
            raise InvalidInputError(f"case must be 'A' (every segment MOVEA) or 'B' (every segment MOVEL), got "
                                    f"{case!r}")
        return self.base_task.with_commands(Command.MOVEA if case == "A" else Command.MOVEL)

    @cached_property
    def joint_points(self) -> np.ndarray:
        """Via points of the task [rad], (n_points, nq) (IK once per run)."""
        return self.base_task.joint_points(self.robot)

    @property
    def casadi_nodes(self) -> int:
        """Nodes per phase of the CasADi rows (the first solve of the T* rows)."""
        return QUICK_CASADI_NODES if self.quick else TABLE_CASADI_NODES

    @property
    def casadi_max_nodes(self) -> int:
        """The refinement cap of the T* rows."""
        return QUICK_CASADI_MAX_NODES if self.quick else TABLE_CASADI_MAX_NODES

    def options_of(self, row: Row) -> dict[str, Any]:
        """The option values a row runs with: its own, the run's settings, and what its source provides."""
        values = dict(row.options)
        if row.method == "ap" and self.planner_acceleration_rad_s2 is not None:
            values.setdefault("initial_acceleration_rad_s2", self.planner_acceleration_rad_s2)
        if row.method == "casadi":
            values.setdefault("n_nodes_per_phase", self.casadi_nodes)
            # T* rows refine N -> 2N until the gap is below 0.2 % (capped); the restricted optima solve once
            values.setdefault("refine", row.optimum)
            if row.optimum:
                values.setdefault("max_nodes_per_phase", self.casadi_max_nodes)
        if row.source_use == "rectification_point":
            values["added_point_q_rad"] = self.rectification_point()
        elif row.source_row is not None:
            src = self.get(row.source_row)
            if not src.ok or src.trajectory is None:
                raise InvalidInputError(f"row {row.key}: its source row {row.source_row} has no trajectory "
                                        f"({src.status.value}: {src.message})")
            values = derived_options(values, str(row.source_use), src)
        return values

    def rectification_point(self) -> np.ndarray:
        """The planner's eq. 3.17 rectification point of the last segment (step 1, variant text, epsilon 0.10).

        ILA's added point in the thesis's cases B and C (section 4.2.1; see :mod:`baselines.ila`).
        """
        from ..planner.shape import step1_shape_constraints

        task = self.task("B")
        shape = step1_shape_constraints(self.robot, task, self.joint_points, epsilon=0.10, variant="text")
        return np.asarray(shape.rectification_q_of(len(self.joint_points) - 2), dtype=float)

    def get(self, key: str) -> Result:
        """The result of a row (computed on demand, then cached)."""
        if key not in self.results:
            row = self.rows[key]
            spec = get_method(row.method)
            options = spec.make_options(self.options_of(row))
            self.results[key] = spec.run(self.robot, self.task(row.case), options)
        return self.results[key]


def _thesis_columns(key: str, thesis: bool) -> dict:
    """The thesis's Table 4.2 entries of a row (None where the thesis has no such row)."""
    entry = THESIS_TABLE_4_2.get(key, {}) if thesis else {}
    return {f"thesis_{name}": entry.get(name) for name in ("compute_s", "deviation_cm", "time_s")}


def evaluate_row(ctx: Context, row: Row) -> dict:
    """Run (or fetch) a row, validate it densely in its comparison set, return its table entry.

    A row that cannot run on this robot or task (its input is refused, e.g. a rectification point without an
    inverse kinematics solution) is an entry with verdict ``error`` and the message.
    """
    try:
        res = ctx.get(row.key)
    except TrajoptError as exc:
        return {"row": row.key, "method": row.method, "case": row.case, "expected_verdict": row.expected_verdict,
                "expected_reason": row.expected_reason, "status": "invalid_input", "source_row": row.source_row,
                "verdict": "error", "failures": f"{type(exc).__name__}: {exc}",
                **_thesis_columns(row.key, bool(ctx.thesis)), "_result": None}
    compared = res.constraint_set.comparison_set
    entry: dict[str, Any] = {"row": row.key, "method": row.method, "case": row.case,
                             "constraint_set": res.constraint_set.value, "compared_in": compared.value,
                             "expected_verdict": row.expected_verdict, "expected_reason": row.expected_reason,
                             "status": res.status.value, "source_row": row.source_row,
                             "compute_time_s": res.compute_time_s, **_thesis_columns(row.key, bool(ctx.thesis)),
                             "_result": res}
    if not res.planned or res.trajectory is None:  # validation_failed keeps its trajectory: the validator's verdict
        return entry | {"verdict": "error", "failures": f"{res.status.value}: {res.message}"}
    via_q = res.via_points_q if res.via_points_q is not None else ctx.joint_points
    rep = validate(res.trajectory, ctx.robot, via_q, constraint_set=compared, require_via=res.visits_via_points,
                   obstacles=res.obstacles)
    feasible = feasible_duration_s(res.trajectory, ctx.robot, constraint_set=compared, report=rep)
    return entry | {
        "verdict": "pass" if rep.passed else "fail", "failures": "; ".join(rep.failures),
        "duration_s": res.duration_s, "duration_feasible_s": feasible,
        "peak_torque_ratio": float(np.max(rep.peak_torque_ratio)),
        "peak_speed_ratio": float(np.max(rep.peak_speed_ratio)),
        "peak_acceleration_ratio": (float(np.max(rep.peak_acceleration_ratio))
                                    if rep.peak_acceleration_ratio is not None else None),
        "visits_points": rep.visits_via_points, "stops_at_points": rep.stops_at_via_points,
        "max_deviation_cm": rep.max_deviation_cm, "_report": rep}


def t_star_refined(ctx: Context, key: str) -> tuple[float, float, float]:
    """T* of an optimum row at N and 2N nodes per phase [s], and the compute time of the 2N solve [s].

    Taken from the result's diagnostics when the method reports both (``t_star_n_s``, ``t_star_2n_s``);
    otherwise the row is solved again at 2N nodes per phase, warm-started from its N solution.
    """
    res = ctx.get(key)
    diag = res.diagnostics
    if math.isfinite(getattr(diag, "t_star_n_s", math.nan)) and math.isfinite(getattr(diag, "t_star_2n_s", math.nan)):
        return float(diag.t_star_n_s), float(diag.t_star_2n_s), 0.0
    row = ctx.rows[key]
    values = ctx.options_of(row)
    values["n_nodes_per_phase"] = 2 * int(values["n_nodes_per_phase"])
    values["warm_start"] = res.trajectory
    spec = get_method(row.method)
    fine = spec.run(ctx.robot, ctx.task(row.case), spec.make_options(values))
    return res.duration_s, (fine.duration_s if fine.ok else math.nan), fine.compute_time_s


def _add_ratios(ctx: Context, entries: list[dict], progress: Callable[..., Any]) -> None:
    """Fill t_star_s, t_star_2n_s, t_star_gap and ratio_to_optimum of every entry from its set's T* row.

    The ratios divide by the shortest of the transcription's T* at N and 2N and the T* row's own feasible duration
    (its path re-timed, when the row re-times it, is a valid motion shorter than the transcription's 2N solution).
    A T* row supplies T* only when it is ok and passes the validator, as in the suites: a ``validation_failed`` T*
    (its hand through an obstacle of the task) gave every ratio before; then its set has no ratio, and says so.
    """
    optimum: dict[str, tuple[float, float, float]] = {}
    for e in entries:
        row = ctx.rows[e["row"]]
        if row.optimum and e.get("verdict") != "pass":
            progress(f"T* ({e.get('compared_in', '?')}): the row {row.key} is {e.get('status')} with verdict "
                     f"{e.get('verdict')}: no ratio in this set")
        if row.optimum and e.get("verdict") == "pass" and e.get("status") == "ok":
            t_n, t_2n, extra_s = t_star_refined(ctx, row.key)
            e["compute_time_s"] += extra_s
            own = e.get("duration_feasible_s")
            optimum[e["compared_in"]] = (t_n, t_2n, own if own is not None and math.isfinite(own) else math.inf)
            progress(f"T* ({e['compared_in']}): {t_n:.4f} s at N, {t_2n:.4f} s at 2N "
                     f"(gap {100 * (t_n - t_2n) / t_2n:.2f} %), the row {e['duration_s']:.4f} s")
    for e in entries:
        if e.get("compared_in") in optimum:
            t_n, t_2n, own = optimum[e["compared_in"]]
            e["t_star_s"], e["t_star_2n_s"] = t_n, t_2n
            e["t_star_gap"] = (t_n - t_2n) / t_2n if math.isfinite(t_2n) else math.nan
            best = min(t_n, t_2n, own) if math.isfinite(t_2n) else min(t_n, own)
            if e.get("duration_feasible_s") is not None:
                e["ratio_to_optimum"] = e["duration_feasible_s"] / best


def mismatches(df) -> list[str]:
    """Rows whose verdict differs from their expected verdict, as ``row: got X, expected Y`` lines.

    Rows without an expectation (another task than the thesis's) are not judged.
    """
    judged = df[df["expected_verdict"].fillna("").astype(str) != ""]
    bad = judged[judged["verdict"] != judged["expected_verdict"]]
    return [f"{r.row}: verdict {r.verdict}, expected {r.expected_verdict}"
            + (f" ({r.failures})" if isinstance(r.failures, str) and r.failures else "") for r in bad.itertuples()]


def run_reproduce(out_dir: str | Path, *, rows: Iterable[str] | None = None, quick: bool = False,
                  figures: bool = True, robot=None, task: Task | None = None,
                  row_specs: dict[str, Row] | None = None, planner_acceleration_rad_s2: float | None = None,
                  workers: int | None = None, progress: Callable[..., Any] = print):
    """Run the rows, write the table, trajectories and figures into ``out_dir``; return the pandas DataFrame.

    Args:
        out_dir: output folder (what an earlier run wrote there is replaced).
        rows: row keys to run (default: all); rows they derive from are run too but not tabulated.
        quick: coarser CasADi nodes (tests, notebooks).
        figures: write the hand-path and motor-torque figures.
        robot: the robot (default: the IRB-6).
        task: the task (default: the thesis task of Table 4.1); cases A and B give it MOVEA / MOVEL throughout.
        row_specs: the row definitions (default: :data:`trajopt.bench.rows.ROWS`).
        planner_acceleration_rad_s2: the thesis planner rows' initial acceleration bounds [rad/s^2] (default: the
            robot's acceleration limits).
        workers: rows computed side by side in this many worker processes (default: one per core; 1: in this
            process, in table order; :mod:`trajopt.bench.row_workers`).
        progress: where progress lines go (``print``-like).

    Returns:
        The table as a DataFrame with :data:`COLUMNS`; ``mismatches(df)`` names the rows whose verdict differs
        from their expectation.
    """
    import pandas as pd

    from ..core.robots import irb6
    from ..core.tasks import thesis_task

    specs = dict(ROWS if row_specs is None else row_specs)
    keys = list(rows) if rows else list(specs)
    unknown = [k for k in keys if k not in specs]
    if unknown:
        raise InvalidInputError(f"unknown rows {unknown}; valid rows: {', '.join(specs)}")
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise InvalidInputError(f"rows named twice: {', '.join(twice)}; name each row once")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 1 <= workers <= MAX_WORKERS):
        raise InvalidInputError(f"workers must be an integer in [1, {MAX_WORKERS}] (processes computing rows side by "
                                f"side), got {workers!r}")
    if planner_acceleration_rad_s2 is not None:  # refused here, not as an error row of every thesis-planner row
        from ..planner import PlannerOptions

        try:
            PlannerOptions(initial_acceleration_rad_s2=planner_acceleration_rad_s2)
        except InvalidInputError as exc:
            raise InvalidInputError(f"--planner-acceleration (planner_acceleration_rad_s2): {exc}") from None
    thesis = task is None
    ctx = Context(robot if robot is not None else irb6(), task if task is not None else thesis_task(), quick,
                  thesis=thesis and robot is None, rows=specs, planner_acceleration_rad_s2=planner_acceleration_rad_s2)
    # the task's via points on this robot (IK, joint limits) before any row or output: an unreachable pose is one
    # error, not the same error in every row (34 of them with `--task T --robot ur5` on an IRB-6 task file)
    ctx.joint_points  # noqa: B018 - a cached property: computed (and checked) here, once
    needed, todo = set(), list(keys)
    while todo:  # the rows run: those asked for and those they derive from
        key = todo.pop()
        if key not in needed:
            needed.add(key)
            source = specs[key].source_row
            if source is not None and source in specs:
                todo.append(source)
    planner_rows = sorted(k for k in needed if specs[k].method == "ap")
    if planner_rows and ctx.robot.limits.qdd_max_rad_s2 is None and planner_acceleration_rad_s2 is None:
        raise InvalidInputError(f"robot {ctx.robot.name!r} has no joint acceleration limits: the thesis planner's rows "
                                f"({', '.join(planner_rows[:4])}{' ...' if len(planner_rows) > 4 else ''}) need "
                                "--planner-acceleration A [rad/s^2] (planner_acceleration_rad_s2)")
    with claim_out_dir(out_dir, owned_outputs(specs)) as out:  # held to the last write: a second run is refused
        if not ctx.thesis:  # the expected verdicts are the thesis task's; elsewhere the table reports, not judges
            specs = {k: replace(r, expected_verdict="", expected_reason="") for k, r in specs.items()}
            ctx.rows = specs
        entries: list[dict] = []
        t_start = time.perf_counter()
        figure_jobs: list = []
        figures_drawn = not figures
        n_workers = min(len(keys), available_cores() if workers is None else int(workers))

        def finished(key: str, entry: dict) -> None:  # a row's entry: kept, its trajectory and figures queued
            entries.append(entry)
            if entry["_result"] is not None:
                ctx.results[key] = entry["_result"]
            if entry["verdict"] == "error":
                return
            entry["_result"].trajectory.to_csv(out / "trajectories" / f"{key}.csv")
            if figures and entry["_result"].planned:
                figure_jobs.append(_figure_job(ctx, entry, out / "figures"))

        def outcome(entry: dict) -> str:
            if entry["verdict"] == "error":
                return f" {entry['failures'][:100]}"
            return f" {entry['duration_s']:.4f} s, {entry['verdict']} ({entry['compute_time_s']:.1f} s of compute)"

        try:
            if n_workers <= 1:
                for n, key in enumerate(keys, 1):
                    progress(f"[{n:2d}/{len(keys)}] {key:18s} {specs[key].description} ...", end="", flush=True)
                    finished(key, evaluate_row(ctx, specs[key]))
                    progress(outcome(entries[-1]))
            else:
                progress(f"{len(keys)} rows in {n_workers} worker processes, the longest first")

                def report(key: str, entry: dict) -> None:
                    finished(key, entry)
                    progress(f"[{len(entries):2d}/{len(keys)}] {key:18s} {specs[key].description}:{outcome(entry)}")

                settings = {"robot": ctx.robot, "base_task": ctx.base_task, "quick": quick, "thesis": ctx.thesis,
                            "rows": specs, "planner_acceleration_rad_s2": planner_acceleration_rad_s2}
                run_rows(settings, sorted(keys, key=lambda k: _cost_class(specs[k])), n_workers, report)
                entries.sort(key=lambda e: keys.index(e["row"]))  # table order
            _add_ratios(ctx, entries, progress)
            rows_time_s = time.perf_counter() - t_start
            if figure_jobs:  # after the rows, so that nothing runs beside a row's timed solve (trajopt.bench.figures)
                t0 = time.perf_counter()
                progress(f"drawing {2 * len(figure_jobs)} figures ...", end="", flush=True)
                draw_all(ctx.robot, figure_jobs)
                progress(f" in {out / 'figures'} ({time.perf_counter() - t0:.1f} s)")
            figures_drawn = True
        except KeyboardInterrupt:
            entries.sort(key=lambda e: keys.index(e["row"]))  # row workers finish in any order
            done = [e["row"] for e in entries]
            partial = pd.DataFrame([{c: e.get(c) for c in COLUMNS} for e in entries], columns=COLUMNS)
            from ..core.files import atomic_path

            with atomic_path(out / "table.partial.csv") as tmp:
                partial.to_csv(tmp, index=False)
            missing = [k for k in keys if k not in done]
            atomic_write_text(out / "table.partial.md", "# Partial table: the run was interrupted\n\nMissing rows: "
                              + (", ".join(missing) or "none") + "\n"
                              + ("" if figures_drawn else "\nNot every figure was drawn.\n"))
            from ..core import interrupts

            interrupts.keep(f"kept {len(done)} of {len(keys)} rows in {out / 'table.partial.csv'} (no table.csv)")
            raise
        df = pd.DataFrame([{c: e.get(c) for c in COLUMNS} for e in entries], columns=COLUMNS)
        meta = {"python": sys.version.split()[0], "platform": platform.platform(), "cpu": platform.processor(),
                "robot": ctx.robot.name, "task": ctx.base_task.name, "quick": quick,
                "casadi_nodes_per_phase": ctx.casadi_nodes, "rows_time_s": rows_time_s,
                "total_time_s": time.perf_counter() - t_start, "mismatches": mismatches(df), "versions": _versions()}
        atomic_write_text(out / "table.md", to_markdown(df, ctx))
        atomic_write_text(out / "run.json", json.dumps(meta, indent=2))
        from ..core.files import atomic_path

        with atomic_path(out / "table.csv") as tmp:  # last: a table.csv means a complete run
            df.to_csv(tmp, index=False)
        progress(f"wrote {out / 'table.csv'} ({len(df)} rows, {time.perf_counter() - t_start:.1f} s)")
        return df


def _versions() -> dict:
    import importlib.metadata as md

    out: dict[str, str | None] = {}
    for name in ("tetreault-trajopt", "pin", "toppra", "casadi", "cvxpy", "clarabel", "numpy", "scipy"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = None
    return out


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "-"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 100 else f"{v:.0f}"
    return str(v)


MARKDOWN_COLUMNS = ["row", "method", "case", "compared_in", "expected_verdict", "verdict", "duration_s",
                    "duration_feasible_s", "ratio_to_optimum", "peak_torque_ratio", "peak_speed_ratio",
                    "visits_points", "stops_at_points", "max_deviation_cm", "compute_time_s", "thesis_time_s",
                    "thesis_deviation_cm"]


def to_markdown(df, ctx: Context | None = None) -> str:
    """The table as Markdown, the thesis's Table 4.2 beside it in labelled columns, and T* with its gap."""
    name = f"{ctx.robot.name}, task {ctx.base_task.name}" if ctx is not None else "IRB-6, thesis task"
    lines = [f"# Table 4.2, regenerated and extended ({name})", "",
             "Every number comes from this run, except the `thesis_*` columns (Table 4.2 of the thesis). Each row "
             "is validated in the constraint set it is compared in (`compared_in`), with one tolerance for all "
             "(1 % on every limit); `duration_feasible_s` is the duration after the smallest uniform time "
             "scaling that keeps every limit of that set; `ratio_to_optimum` is that over T*, the free-path "
             "CasADi optimum of the same set (the shortest of its N and 2N solutions and the T* row's own motion, "
             "its path re-timed).", ""]
    for cs in (ConstraintSet.TORQUE, ConstraintSet.TORQUE_SPEED):
        sel = df[(df["compared_in"] == cs.value) & df["t_star_s"].notna()]
        if not sel.empty:
            r = sel.iloc[0]
            line = (f"- T* ({cs.value}): {r.t_star_s:.4f} s at N, {r.t_star_2n_s:.4f} s at 2N "
                    f"(gap {100 * r.t_star_gap:.2f} %)")
            # what every ratio of the set divides by, from a row that has one (not a row past a position limit)
            rated = sel[sel["ratio_to_optimum"].notna()]
            if not rated.empty:
                divisor = rated.iloc[0].duration_feasible_s / rated.iloc[0].ratio_to_optimum
                line += f"; the ratios divide by {divisor:.4f} s"
            lines.append(line)
    reasons = df[df["expected_reason"].fillna("") != ""]
    for r in reasons.itertuples():
        lines.append(f"- `{r.row}` is expected to fail: {r.expected_reason}")
    lines += ["", "| " + " | ".join(MARKDOWN_COLUMNS) + " |", "|" + "---|" * len(MARKDOWN_COLUMNS)]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(_fmt(r[c]) for c in MARKDOWN_COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def _figure_job(ctx: Context, entry: dict, fig_dir: Path) -> FigureJob:
    """A planned row's figures (its via points resolved here: they may need the robot's inverse kinematics)."""
    res = entry["_result"]
    via_q = res.via_points_q if res.via_points_q is not None else ctx.joint_points
    title = (f"{entry['row']}: {entry['method']} case {entry['case']} ({entry['constraint_set']}), "
             f"T = {entry['duration_s']:.3f} s")
    return FigureJob(res.trajectory, np.asarray(via_q, dtype=float), title, fig_dir / f"path_{entry['row']}.png",
                     fig_dir / f"torques_{entry['row']}.png")


def _cost_class(row: Row) -> int:
    """Rows sent to the workers first (lower first): the CasADi optima, the other CasADi rows, ap_plus, the rest."""
    if row.method == "casadi":
        return 0 if row.optimum else 1
    return 2 if row.method == "ap_plus" else 3
