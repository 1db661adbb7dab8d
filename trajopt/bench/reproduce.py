"""The main job: every method on the built-in IRB-6 task, Table 4.2 regenerated and extended.

``run_reproduce(out_dir)`` writes ``table.csv``, ``table.md``, ``trajectories/<row>.csv`` and ``figures/``.
Each row is a :class:`RowSpec` in :data:`ROWS` (see :mod:`trajopt.bench.rows`); every number in the table comes
from running it; the thesis's numbers appear only in their own ``thesis_*`` columns.
"""

from __future__ import annotations

import importlib
import json
import platform
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from ..core.result import ConstraintSet, Result
from ..core.validation import Tolerances, validate
from .thesis_reference import THESIS_TABLE_4_2

# Methods whose limits hold exactly by construction are checked at 1 % (issues 5 and 6); the thesis planner at
# its own convergence tolerance, 5 % (section 4.2.2: "inferieure a 5%"; the oracle's peaks are 1.00-1.03).
STRICT_TOLERANCES = Tolerances(torque_ratio=1.01, speed_ratio=1.01)
STRICT_METHODS = ("toppra", "convex_topp", "casadi")
# The optimum each constraint set's ratios are taken against.
OPTIMUM_ROW = {ConstraintSet.TORQUE.value: "casadi_free", ConstraintSet.TORQUE_SPEED.value: "casadi_free_speed"}

COLUMNS = ["row", "method", "case", "constraint_set", "compute_time_s", "visits_points", "stops_at_points",
           "max_deviation_cm", "duration_s", "ratio_to_optimum", "optimum_row", "peak_torque_ratio",
           "peak_speed_ratio", "verdict", "status", "thesis_compute_s", "thesis_deviation_cm", "thesis_time_s"]


@dataclass
class Context:
    """What rows share: the robot, the task, a cache of results other rows build on, and the run's settings.

    Attributes:
        quick: a short configuration (coarser grids) for tests and notebooks.
    """

    robot: object
    quick: bool = False
    results: dict[str, Result] = field(default_factory=dict)

    def task(self, command: str = "MOVEL"):
        """The thesis task with one command for every segment."""
        from ..core.tasks import thesis_task

        return thesis_task(command)

    @cached_property
    def joint_points(self) -> np.ndarray:
        """Via points of the thesis task [rad], (4, 6) (IK once per run)."""
        return self.task().joint_points(self.robot)

    def get(self, row: str) -> Result:
        """The result of another row (computed on demand, then cached)."""
        if row not in self.results:
            self.results[row] = ROWS[row].run(self)
        return self.results[row]


@dataclass(frozen=True)
class RowSpec:
    """A table row: a method, a case, and how to run it."""

    key: str
    method: str
    case: str
    run: Callable[[Context], Result]
    description: str = ""


ROWS: dict[str, RowSpec] = {}


def register(key: str, method: str, case: str, description: str = ""):
    """Decorator adding a row to :data:`ROWS`."""

    def deco(fn):
        ROWS[key] = RowSpec(key, method, case, fn, description)
        return fn

    return deco


def _via_points_q(res, ctx: Context):
    """The via points a row's trajectory refers to: from dict diagnostics (ILA, AP) or the task's."""
    d = res.diagnostics
    return d.get("via_points_q", ctx.joint_points) if isinstance(d, dict) else ctx.joint_points


def evaluate_row(ctx: Context, spec: RowSpec) -> dict:
    """Run (or fetch) a row, validate it densely, return its table entry."""
    res = ctx.get(spec.key)
    via_q = _via_points_q(res, ctx)
    tol = STRICT_TOLERANCES if res.method in STRICT_METHODS else Tolerances()
    rep = validate(res.trajectory, ctx.robot, np.asarray(via_q), constraint_set=res.constraint_set,
                   require_via=res.visits_via_points, tolerances=tol)
    return {"row": spec.key, "method": spec.method, "case": spec.case, "constraint_set": res.constraint_set.value,
            "compute_time_s": res.compute_time_s, "visits_points": rep.visits_via_points,
            "stops_at_points": rep.stops_at_via_points, "max_deviation_cm": rep.max_deviation_cm,
            "duration_s": res.duration_s, "peak_torque_ratio": float(np.max(rep.peak_torque_ratio)),
            "peak_speed_ratio": float(np.max(rep.peak_speed_ratio)), "verdict": rep.verdict, "status": res.status,
            **_thesis_columns(spec.key), "_report": rep, "_result": res}


def _thesis_columns(key: str) -> dict:
    """The thesis's Table 4.2 entries of a row (None where the thesis has no such row)."""
    thesis = THESIS_TABLE_4_2.get(key, {})
    return {f"thesis_{name}": thesis.get(name) for name in ("compute_s", "deviation_cm", "time_s")}


def _failed_row(spec: RowSpec, exc: BaseException) -> dict:
    return {"row": spec.key, "method": spec.method, "case": spec.case, "constraint_set": "",
            "verdict": f"ERROR: {type(exc).__name__}: {exc}", "status": "error", **_thesis_columns(spec.key)}


def run_reproduce(out_dir: str | Path, *, rows: list[str] | None = None, quick: bool = False,
                  figures: bool = True, progress=print):
    """Run the rows, write the table, trajectories and figures into out_dir; return the pandas DataFrame."""
    import pandas as pd

    importlib.import_module(".rows", __package__)  # registers the rows
    from ..core.robots import irb6

    out = Path(out_dir)
    (out / "trajectories").mkdir(parents=True, exist_ok=True)
    ctx = Context(irb6(), quick=quick)
    keys = rows or list(ROWS)
    unknown = [k for k in keys if k not in ROWS]
    if unknown:
        from ..core.errors import InvalidInputError

        raise InvalidInputError(f"unknown rows {unknown}; valid rows: {list(ROWS)}")
    entries = []
    t_start = time.perf_counter()
    for n, key in enumerate(keys, 1):
        spec = ROWS[key]
        t0 = time.perf_counter()
        progress(f"[{n:2d}/{len(keys)}] {key:18s} {spec.description} ...", end="", flush=True)
        try:
            entry = evaluate_row(ctx, spec)
            entry["_result"].trajectory.to_csv(out / "trajectories" / f"{key}.csv")
            progress(f" {entry['duration_s']:.4f} s, {entry['verdict'][:60]} ({time.perf_counter() - t0:.1f} s)")
        except Exception as exc:  # a failing row is a row with its error, not a crash
            entry = _failed_row(spec, exc)
            (out / "errors").mkdir(exist_ok=True)
            (out / "errors" / f"{key}.txt").write_text(traceback.format_exc())
            progress(f" ERROR {type(exc).__name__}: {exc}")
        entries.append(entry)
    by_key = {e["row"]: e for e in entries}
    for e in entries:
        opt = OPTIMUM_ROW.get(e.get("constraint_set", ""))
        if opt in by_key and "duration_s" in by_key[opt] and "duration_s" in e:
            e["optimum_row"] = opt
            e["ratio_to_optimum"] = e["duration_s"] / by_key[opt]["duration_s"]
    df = pd.DataFrame([{c: e.get(c) for c in COLUMNS} for e in entries], columns=COLUMNS)
    df.to_csv(out / "table.csv", index=False)
    (out / "table.md").write_text(to_markdown(df))
    meta = {"python": sys.version.split()[0], "platform": platform.platform(), "cpu": platform.processor(),
            "quick": quick, "total_time_s": time.perf_counter() - t_start, "versions": _versions()}
    (out / "run.json").write_text(json.dumps(meta, indent=2))
    if figures:
        _figures(ctx, entries, out / "figures")
    progress(f"wrote {out / 'table.md'} ({len(df)} rows, {time.perf_counter() - t_start:.1f} s)")
    return df


def _versions() -> dict:
    import importlib.metadata as md

    out = {}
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


def to_markdown(df) -> str:
    """The table as Markdown, the thesis's Table 4.2 beside it in labelled columns."""
    cols = [c for c in COLUMNS if c not in ("status",)]
    lines = ["# Table 4.2, regenerated and extended (IRB-6, thesis task)", "",
             "Every number comes from this run, except the `thesis_*` columns (Table 4.2 of the thesis). "
             "Ratios are taken against the CasADi free-path optimum *under the same constraint set* "
             "(`optimum_row`).", "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(_fmt(r[c]) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def _figures(ctx: Context, entries: list[dict], fig_dir: Path) -> None:
    from .plotting import plot_hand_path, plot_motor_torques, save

    for e in entries:
        if "_result" not in e:
            continue
        res = e["_result"]
        via_q = _via_points_q(res, ctx)
        title = f"{e['row']}: {e['method']} case {e['case']} ({e['constraint_set']}), T = {e['duration_s']:.3f} s"
        save(plot_hand_path(ctx.robot, res.trajectory, via_q, title), fig_dir / f"path_{e['row']}.png")
        save(plot_motor_torques(ctx.robot, res.trajectory, title), fig_dir / f"torques_{e['row']}.png")
