"""``trajopt suite-report DIR``: per robot and method, success, T/T*, deviation, peak ratios, compute time.

Every number is computed from the store (:func:`~.store.load_jobs`). T/T* is ``ratio_to_optimum`` on
``duration_feasible_s`` (the duration after the smallest uniform time scaling keeping every limit of the
comparison set), over T* of the same task and set (the shortest of its CasADi motions, free-path or bounded:
:func:`~.store.with_ratios`); a method's refusals (any status but ``ok``) are counted per
status and leave no ratio. Writes ``DIR/report.md`` and ``DIR/figures/*.png``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ...core.files import atomic_write_text, path_exists
from .store import STORE_NAME, load_jobs, reading, runs_of_report


def _q(x, p: float) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.percentile(x, p)) if x.size else math.nan


SUMMARY_COLUMNS = ("robot", "compared_in", "method", "jobs", "ok", "success_rate", "refusals", "validator_pass_rate",
                   "ok_failing_contract", "n_ratio", "ratio_median", "ratio_p90", "ratio_max", "deviation_median_cm",
                   "peak_torque_ratio_median", "peak_torque_ratio_max", "peak_speed_ratio_median",
                   "peak_speed_ratio_max", "compute_median_s", "compute_p90_s")
# the columns of load_jobs' frame the tables and plots read
JOB_COLUMNS = ("robot", "compared_in", "method", "status", "verdict", "duration_feasible_s", "ratio_to_optimum",
               "max_deviation_cm", "peak_torque_ratio", "peak_speed_ratio", "compute_time_s")


def summary_table(df):
    """One row per robot, comparison set and method: counts, success rate, T/T*, deviation, peaks, compute time."""
    import pandas as pd

    from ..metrics import require_columns
    from ..registry import METHODS

    require_columns(df, JOB_COLUMNS, "summary_table")
    rows = []
    for (robot, cs, method), g in df.groupby(["robot", "compared_in", "method"], sort=True):
        ok = g[g["status"] == "ok"]
        names = set(g["method_name"].dropna()) if "method_name" in g else set()
        exact = bool(names) and all(METHODS[n].holds_limits for n in names if n in METHODS)
        # the statuses-agree-with-the-validator contract: an ok row of a method that holds its limits must pass as
        # it is; one of a method compared after the uniform scaling (AP, ILA) must have a feasible scaling
        breaches = int((ok["verdict"] != "pass").sum()) if exact else \
            int((~np.isfinite(ok["duration_feasible_s"].astype(float))).sum())
        refused = g[g["status"] != "ok"]["status"].value_counts()
        ratio = ok["ratio_to_optimum"]
        rows.append({
            "robot": robot, "compared_in": cs, "method": method, "jobs": len(g), "ok": len(ok),
            "success_rate": len(ok) / len(g) if len(g) else math.nan,
            "refusals": ", ".join(f"{k} {v}" for k, v in refused.items()) or "-",
            "validator_pass_rate": float((ok["verdict"] == "pass").mean()) if len(ok) else math.nan,
            "ok_failing_contract": breaches,
            "n_ratio": int(np.isfinite(ratio.astype(float)).sum()),
            "ratio_median": _q(ratio, 50), "ratio_p90": _q(ratio, 90), "ratio_max": _q(ratio, 100),
            "deviation_median_cm": _q(ok["max_deviation_cm"], 50),
            "peak_torque_ratio_median": _q(ok["peak_torque_ratio"], 50),
            "peak_torque_ratio_max": _q(ok["peak_torque_ratio"], 100),
            "peak_speed_ratio_median": _q(ok["peak_speed_ratio"], 50),
            "peak_speed_ratio_max": _q(ok["peak_speed_ratio"], 100),
            "compute_median_s": _q(g["compute_time_s"], 50), "compute_p90_s": _q(g["compute_time_s"], 90)})
    return pd.DataFrame(rows) if rows else pd.DataFrame(columns=list(SUMMARY_COLUMNS))


def headline_table(df):
    """Per robot and method: median and p90 of T/T* (the README's table)."""
    s = summary_table(df)
    return s[["robot", "compared_in", "method", "n_ratio", "ratio_median", "ratio_p90", "success_rate"]]


def same_deviation_table(df):
    """Per robot and ``deviation_bound`` entry: the source's feasible duration over the optimum within its deviation.

    Each job of an entry whose source use is ``deviation_bound`` (CasADi with the hand kept within the source's
    measured deviation) is paired with its own source job (``source_key``); a pair counts when both are ok with a
    feasible duration. ``ratio`` = T_source / T_bounded-optimum on the feasible durations, per task. Where a source
    job has several such entries (two local solves of the same bounded problem), a further row ``best of ...``
    divides by the shortest of them on each task (any one ok counts), as T* is the shortest of its candidates.
    """
    import pandas as pd

    from ..metrics import require_columns

    require_columns(df, ("robot", "method", "status", "duration_feasible_s", "max_deviation_cm", "job_key"),
                    "same_deviation_table")
    cols = ["robot", "source", "bounded_optimum", "pairs", "ratio_median", "ratio_p90", "ratio_max",
            "deviation_median_cm"]
    if "source_use" not in df or not (df["source_use"] == "deviation_bound").any():
        return pd.DataFrame(columns=cols)
    by_key = df.set_index("job_key")
    rows = []
    bounded = df[df["source_use"] == "deviation_bound"]

    def row(robot, entry, g):
        src = by_key.reindex(g["source_key"])
        ok = (g["status"].to_numpy() == "ok") & (src["status"].to_numpy() == "ok")
        t_src = src["duration_feasible_s"].to_numpy(dtype=float)
        t_opt = g["duration_feasible_s"].to_numpy(dtype=float)
        ok &= np.isfinite(t_src) & np.isfinite(t_opt)
        ratio = t_src[ok] / t_opt[ok]
        names = src["method"].dropna().unique()
        return {"robot": robot, "source": ", ".join(sorted(names)) or "-", "bounded_optimum": entry,
                "pairs": int(ok.sum()), "ratio_median": _q(ratio, 50), "ratio_p90": _q(ratio, 90),
                "ratio_max": _q(ratio, 100),
                "deviation_median_cm": _q(src["max_deviation_cm"].to_numpy(dtype=float)[ok], 50)}

    for (robot, entry), g in bounded.groupby(["robot", "method"], sort=True):
        rows.append(row(robot, entry, g))
    for robot, g in bounded.groupby("robot", sort=True):
        src_method = by_key.reindex(g["source_key"])["method"].to_numpy()
        for source in sorted({m for m in src_method if isinstance(m, str)}):
            mine = g[src_method == source]
            entries = sorted(mine["method"].unique())
            if len(entries) < 2:
                continue
            t = pd.to_numeric(mine["duration_feasible_s"], errors="coerce").where(mine["status"] == "ok")
            best = mine.assign(duration_feasible_s=t).dropna(subset=["duration_feasible_s"])
            best = best.loc[best.groupby("source_key")["duration_feasible_s"].idxmin()]
            rows.append(row(robot, "best of " + ", ".join(entries), best))
    return pd.DataFrame(rows, columns=cols)


def t_star_table(df):
    """Per robot and comparison set: the tasks with a T*, and the entries holding it (``t_star_method``), counted.

    ``bounded`` counts the tasks whose T* is held by an entry that is not an optimum one (a CasADi optimum bounded at
    a source's deviation, shorter than every free-path solve of the task).
    """
    import pandas as pd

    cols = ["robot", "compared_in", "tasks", "bounded", "held_by"]
    if "t_star_method" not in df:
        return pd.DataFrame(columns=cols)
    has = df[np.isfinite(pd.to_numeric(df["t_star_s"], errors="coerce"))]
    rows = []
    for (robot, cs), g in has.groupby(["robot", "compared_in"], sort=True):
        per_task = g.drop_duplicates("task")
        optimum = set(g.loc[g["optimum"] == 1, "method"]) if "optimum" in g else set()
        held = per_task["t_star_method"].value_counts()
        rows.append({"robot": robot, "compared_in": cs, "tasks": len(per_task),
                     "bounded": int((~per_task["t_star_method"].isin(optimum)).sum()),
                     "held_by": ", ".join(f"{k} {v}" for k, v in sorted(held.items()))})
    return pd.DataFrame(rows, columns=cols)


# methods whose ok rows that pass the validator as they are are motions through every via point within the set's
# limits: all but ILA, which passes near its intermediate points (AP and TOPP-RA rows had been left out, and on a UR5
# task under torque+speed an AP row 3.0 % below T* went unreported)
BEST_KNOWN_METHODS = ("casadi", "ap_plus", "ap", "toppra", "convex_topp")
BEST_KNOWN_REL_TOL = 1e-9  # relative margin below T* that counts as a shorter motion (not T*'s own row again)


def best_known_table(df):
    """Per robot and comparison set: T* against the best known motion of the same task and set.

    The best known motion is the shortest feasible duration among the ok rows of :data:`BEST_KNOWN_METHODS` (any
    entry: a bounded optimum, one warm-started from another method, ``ap_plus`` itself) that pass the validator as
    they are. Each is a motion through the task's via points within the set's limits, so it bounds the true optimum
    from above as T* does; where it is shorter, T* is a local optimum and T/T* understates the gap (T* counts every
    CasADi motion, so a shorter one is another method's row since 2026-12-24). Columns: the
    tasks with a T*, those where a row is shorter than T* by more than :data:`BEST_KNOWN_REL_TOL` (and the
    entries holding those best motions), and T* over the best known motion (median, p90, max) over the tasks.
    """
    import pandas as pd

    cols = ["robot", "compared_in", "tasks", "t_star_above_best", "t_star_over_best_median",
            "t_star_over_best_p90", "t_star_over_best_max", "best_held_by"]
    if "method_name" not in df or "t_star_s" not in df:
        return pd.DataFrame(columns=cols)
    finite = [np.isfinite(pd.to_numeric(df[c], errors="coerce")) for c in ("duration_feasible_s", "t_star_s")]
    known = df[(df["status"] == "ok") & (df["verdict"] == "pass") & df["method_name"].isin(BEST_KNOWN_METHODS)
               & finite[0] & finite[1]]
    rows = []
    for (robot, cs), g in known.groupby(["robot", "compared_in"], sort=True):
        best = g.loc[g.groupby("task")["duration_feasible_s"].idxmin()]
        over = best["t_star_s"].to_numpy(dtype=float) / best["duration_feasible_s"].to_numpy(dtype=float)
        below = best[over > 1.0 + BEST_KNOWN_REL_TOL]
        held = below["method"].value_counts()
        rows.append({"robot": robot, "compared_in": cs, "tasks": len(best), "t_star_above_best": len(below),
                     "t_star_over_best_median": _q(over, 50), "t_star_over_best_p90": _q(over, 90),
                     "t_star_over_best_max": _q(over, 100),
                     "best_held_by": ", ".join(f"{k} {v}" for k, v in sorted(held.items())) or "-"})
    return pd.DataFrame(rows, columns=cols)


def resolution_table(df):
    """Per robot and CasADi entry: the nodes per phase of the reported solves and their relative N-to-2N gaps.

    From the ``nodes_per_phase`` and ``resolution_gap`` columns of the ok rows. Stores and exports made before
    2026-12-22 have neither: such CasADi rows (``method_name`` casadi) are counted in ``unrecorded``, so a folder
    resumed from an old export lists every CasADi entry, not only those run since (it had listed only those).
    ``gap_median`` / ``gap_max`` are over the refined solves; ``single_solves`` counts the rows solved once (no gap
    measured).
    """
    import pandas as pd

    cols = ["robot", "method", "ok", "nodes_per_phase", "single_solves", "refined", "unrecorded", "gap_median",
            "gap_max"]
    column = {c: df[c] if c in df else np.nan for c in ("nodes_per_phase", "resolution_gap", "method_name")}
    df = df.assign(_nodes=pd.to_numeric(column["nodes_per_phase"], errors="coerce"),
                   _gap=pd.to_numeric(column["resolution_gap"], errors="coerce"), _name=column["method_name"])
    recorded = np.isfinite(df["_nodes"].to_numpy(dtype=float))
    keep = (df["status"] == "ok").to_numpy() & (recorded | (df["_name"] == "casadi").to_numpy())
    rows = []
    for (robot, method), g in df[keep].groupby(["robot", "method"], sort=True):
        nodes = g["_nodes"].to_numpy(dtype=float)
        has = np.isfinite(nodes)
        gap = g["_gap"].to_numpy(dtype=float)[has]
        rows.append({"robot": robot, "method": method, "ok": len(g),
                     "nodes_per_phase": ", ".join(str(v) for v in sorted(set(nodes[has].astype(int).tolist()))) or "-",
                     "single_solves": int((~np.isfinite(gap)).sum()), "refined": int(np.isfinite(gap).sum()),
                     "unrecorded": int((~has).sum()), "gap_median": _q(gap, 50), "gap_max": _q(gap, 100)})
    return pd.DataFrame(rows, columns=cols)


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def markdown_table(df) -> str:
    """A DataFrame as a Markdown table (numbers to 3 significant digits)."""
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(_fmt(r[c]) for c in cols) + " |")
    return "\n".join(lines)


def _suite_info(path: Path) -> dict:
    """The run's ``suite.json`` (name, description, number of jobs), empty without the file."""
    from ...core.errors import InvalidInputError

    if not path.exists():
        return {}
    hint = (f"run `trajopt suite CONFIG --out {path.parent}` again to rewrite it (the stored jobs are kept), or "
            "remove it")
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"{path} is not JSON ({exc}); {hint}") from None
    if not isinstance(info, dict):
        raise InvalidInputError(f"{path} is a JSON {type(info).__name__}, not an object; {hint}")
    return info


def write_report(suite_dir: str | Path, *, figures: bool = True) -> Path:
    """Write ``report.md`` (and figures) for a suite folder; return the report's path."""
    out = Path(suite_dir)
    if path_exists(out, "suite folder") and not out.is_dir():
        from ...core.errors import InvalidInputError

        raise InvalidInputError(f"{out} is a file; give the suite folder that `trajopt suite --out DIR` wrote")
    df = load_jobs(out)
    if df.empty:
        from ...core.errors import InvalidInputError

        raise InvalidInputError(f"{out}: no job is stored yet (an interrupted or refused run); run `trajopt suite "
                                f"CONFIG --out {out}` to complete it, then report")
    if (out / STORE_NAME).exists():
        with reading(out / STORE_NAME) as s:
            meta = s.meta()
    else:  # a clone's folder (jobs.csv, no store): the run lines of its report are kept
        meta = runs_of_report(out / "report.md")
    info = _suite_info(out / "suite.json")
    name = info.get("name", meta.get("suite", out.name))
    statuses = df["status"].value_counts()
    lines = [f"# Suite `{name}`", ""]
    if info.get("description"):
        lines += [info["description"], ""]
    lines += [f"- tasks: {df['task'].nunique()}, jobs stored: {len(df)}"
              + (f" of {info['n_jobs']}" if "n_jobs" in info else ""),
              "- statuses: " + ", ".join(f"{k} {v}" for k, v in statuses.items())]
    runs = sorted((k, json.loads(v)) for k, v in meta.items() if k.startswith("run "))
    for _, r in runs:
        lines.append(f"- run: `{r.get('command', '')}`: {r.get('n_run', 0)} jobs in {r.get('wall_time_s', 0):.0f} s "
                     f"on {r.get('workers', '?')} worker(s){' (interrupted)' if r.get('interrupted_by') else ''}")
    lines += ["", "T/T* is `ratio_to_optimum`: the feasible duration (after the smallest uniform time scaling that "
              "keeps every limit of the comparison set within the validator's 1 % tolerance) over T*, the "
              "shortest CasADi motion of the same task and set: the free-path solves from their several starts and "
              "the optima bounded at a source's deviation, each a motion through the via points within the set's "
              "limits, so a motion of the free-path problem too (their own feasible durations). A method's "
              "refusals (statuses other than ok) have no ratio and are listed per status: `validation_failed` is "
              "a trajectory the method boundary refused (for AP and ILA, one that leaves a joint position limit, "
              "which no time scaling mends); an ok trajectory without a feasible duration has no ratio either "
              "(`n_ratio` < `ok`). "
              "`validator_pass_rate` is the share of ok trajectories passing the validator as they are. "
              "`ok_failing_contract` counts the ok rows that break the status contract: for the methods that hold "
              "their limits (TOPP-RA, convex TOPP, CasADi, ap_plus), ok rows failing the validator as they are; for "
              "the methods compared after the uniform scaling (AP, ILA), ok rows that no scaling makes pass (a "
              "joint position limit left).", "",
              "## Headline: T/T* per robot and method", "", markdown_table(headline_table(df)), "",
              "## Where T* comes from", "",
              "The entries holding T*, counted over the tasks; `bounded`: the tasks where an optimum bounded at a "
              "source's deviation is shorter than every free-path solve (those stopped in poorer local optima).", "",
              markdown_table(t_star_table(df)), "",
              "## Per robot and method", "", markdown_table(summary_table(df)), ""]
    resolution = resolution_table(df)
    if len(resolution):
        lines += ["## The optima's resolution", "",
                  "The CasADi entries' transcriptions: the nodes per phase of each reported solve and, for a "
                  "refined solve, the relative gap (T_N - T_2N) / T_2N of its last two levels (a single solve has no "
                  "gap: its T* carries the discretisation error of its N). `unrecorded`: ok rows stored before the "
                  "resolution was recorded (2026-12-22; their suite file gives the nodes they were run at).", "",
                  markdown_table(resolution), ""]
    best = best_known_table(df)
    if len(best) and (best["t_star_above_best"] > 0).any():
        lines += ["## T* against the best known motion", "",
                  "T* is a local optimum. The best known motion of a task is the shortest feasible duration among "
                  "its ok rows of " + ", ".join(f"`{m}`" for m in BEST_KNOWN_METHODS) + " that pass the validator "
                  "as they are (T* counts every CasADi motion, so a shorter one is another method's row); each is a "
                  "motion through the via points within the set's limits. Where one is shorter than T*, T/T* "
                  "understates the gap by the factor T*/best.", "", markdown_table(best), ""]
    paired = same_deviation_table(df)
    if len(paired):
        lines += ["## Against the optimum at the same deviation", "",
                  "Each job of an entry bounded at its source's deviation (CasADi with the hand within the source's "
                  "measured deviation from the lines, warm-started from it) against that source job on the same "
                  "task: `ratio` = the source's feasible duration over the bounded optimum's, over the tasks where "
                  "both are ok.", "", markdown_table(paired), ""]
    if figures:
        from ..plotting import save
        from .plots import plot_ratio_ecdf, plot_ratio_vs_deviation

        lines += ["## Figures", ""]
        for robot, g in df.groupby("robot"):
            for stem, fn, what in (("ratio_vs_deviation", plot_ratio_vs_deviation, "T/T* against deviation"),
                                   ("ratio_ecdf", plot_ratio_ecdf, "empirical CDF of T/T*")):
                path = save(fn(g, f"{robot}: {what}"), out / "figures" / f"{robot}_{stem}.png")
                lines.append(f"![{robot}: {what}](figures/{path.name})")
        lines.append("")
    return atomic_write_text(out / "report.md", "\n".join(lines))
