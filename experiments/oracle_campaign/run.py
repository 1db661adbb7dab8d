"""Differential campaign: the project's thesis planner against the thesis's own program on random IRB-6 tasks.

    python experiments/oracle_campaign/run.py [--tasks 300] [--seed 11] [--jobs 2] [--out DIR]
        [--oracle /work/shared/oracle] [--timeout 3] [--fixtures tests/data/oracle_campaign --n-fixtures 60]

Needs the thesis's program, repaired (``oracle.py`` and ``tetreault_asea.F``, the folder given by ``--oracle`` or
``$TRAJOPT_ORACLE``) and gfortran; without them it says so and exits with status 0. The project never needs them:
what the campaign learns is committed as test data (``--fixtures``).

Tasks (seeded, ``numpy.random.Generator``): 3 to 8 via points, each a joint configuration drawn uniformly inside
the IRB-6's joint limits whose hand position is at least 0.2 m from the previous point's, given to both programs
as its Cartesian pose (position [m], roll-pitch-yaw [deg] of the forward kinematics); a random MOVEA or MOVEL per
segment. A configuration the thesis program's own inverse kinematics (INVKIN, one branch) does not give back for
its pose is drawn again: the program cannot reach it (the number of such draws is printed). Every task runs
through the project's planner (``trajopt.bench.registry.solve("ap", ...)``, variants ``listing`` and ``text``)
and through the program (``main`` and ``eqfix``). Command convention: the program's VAL entry J makes segment
J linear; in the project's task the point J + 1 carries that command.

Writes ``campaign.csv`` (one row per task and variant) and ``summary.md`` (agreement classes per variant) in
``--out`` (default: ``experiments/oracle_campaign/results``).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from trajopt.cli.arguments import existing_folder, int_in, number_in, output_folder

HERE = Path(__file__).resolve().parent
FALLBACK_ORACLE = "/work/shared/oracle"
DEFAULT_ORACLE = os.environ.get("TRAJOPT_ORACLE", "").strip() or FALLBACK_ORACLE  # an empty variable is unset
VARIANTS = (("listing", "main"), ("text", "eqfix"))  # project variant <-> the program's build
MIN_HAND_DISTANCE_M = 0.2  # [m] consecutive via points' hand positions at least this far apart
N_POINTS = (3, 8)  # via points per task, inclusive
SAME_CONFIG_RAD = 1e-6  # [rad] the listing's IK gives the drawn configuration back (modulo 2 pi)
TIME_REL_TARGET = 0.005  # the "within 0.5%"
TIME_REL_ALL = 0.01  # the "within 1% on all"
TORQUE_SAMPLE_S = 1e-3  # [s] sampling of the project's trajectory for its peak torque ratios

_robot = None
_oracle = None


def _init_worker(oracle_dir: str) -> None:
    global _robot, _oracle
    sys.path.insert(0, oracle_dir)
    import oracle  # noqa: PLC0415 (the thesis program's driver, outside the project)

    from trajopt.core.robots import irb6

    _oracle = oracle
    _robot = irb6()


def draw_task(rng: np.random.Generator, robot, movel_probability: float) -> tuple[dict, int]:
    """One random task: {"points": [[x, y, z, roll, pitch, yaw] [m, deg]], "q_rad", "commands"}; rejected draws."""
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    n = int(rng.integers(N_POINTS[0], N_POINTS[1] + 1))
    pts, qs, rejected = [], [], 0
    while len(pts) < n:
        q = rng.uniform(lo, hi)
        pos, rpy = robot.hand_position_rpy(q)
        if pts and np.linalg.norm(pos - np.array(pts[-1][:3])) < MIN_HAND_DISTANCE_M:
            rejected += 1
            continue
        pose = np.r_[pos, np.mod(np.radians(rpy), 2 * math.pi)]
        try:
            ql = robot.listing_inverse_kinematics(pose)
        except Exception:  # noqa: BLE001 (the listing cannot reach this configuration: draw again)
            rejected += 1
            continue
        if np.max(np.abs(np.remainder(ql - q + math.pi, 2 * math.pi) - math.pi)) > SAME_CONFIG_RAD:
            rejected += 1
            continue
        pts.append([float(x) for x in pos] + [float(x) for x in rpy])
        qs.append(q.tolist())
    cmds = ["MOVEL" if rng.random() < movel_probability else "MOVEA" for _ in range(n - 1)]
    return {"points": pts, "q_rad": qs, "commands": cmds}, rejected


def project_task(task: dict):
    """The task as the project's Task: point J + 1 carries the command of segment J."""
    from trajopt.core.tasks import Task, ViaPoint

    pts = tuple(ViaPoint(position_m=tuple(p[:3]), rpy_deg=tuple(p[3:]),
                         command=task["commands"][k - 1] if k else "MOVEA", name=f"P{k + 1}")
                for k, p in enumerate(task["points"]))
    return Task(pts, name=f"campaign-{task.get('id', 0)}")


def run_oracle(task: dict, variant: str, timeout_s: float) -> dict:
    """The thesis program on the task: outcome (planned / refused / loops / stopped) and its numbers."""
    work = tempfile.mkdtemp(prefix="oracle-campaign-")
    try:
        res = _oracle.run(task["points"], task["commands"] + ["MOVEA"], variant, keep=work, timeout_s=timeout_s)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if res.get("timeout"):
        return {"outcome": "loops", "message": f"no result within {timeout_s:g} s"}
    if not res["ok"]:
        msg = res["message"]
        if "accessible" in msg:
            return {"outcome": "refused", "message": "INVKIN: Le point suivant n'est pas accessible"}
        last = [line.strip() for line in msg.splitlines() if line.strip()]
        return {"outcome": "stopped", "message": last[-1] if last else "no output"}
    tau_max = np.array([150.0, 300.0, 300.0, 50.0, 25.0, 25.0])  # the program's TORMAX [N m]
    return {"outcome": "planned", "ttotal_s": float(res["ttotal"]), "btime_s": list(res["btime"]),
            "tlent_s": [float(x) for x in res["tlent"][:len(task["commands"])]],
            "lent": list(res["lent"][:len(task["commands"])]), "iterations": int(res["iterations"]),
            "lpoint": [bool(x) for x in res["lpoint"][:len(task["commands"])]],
            "peak_torque_ratio": (np.abs(res["tau"]).max(axis=0) / tau_max).tolist()}


def run_project(task: dict, variant: str) -> dict:
    """The project's planner on the task (through the registry)."""
    from trajopt.bench.registry import solve
    from trajopt.core.errors import TrajoptError
    from trajopt.planner import PlannerOptions

    try:
        res = solve("ap", _robot, project_task(task), PlannerOptions(variant=variant))
    except TrajoptError as exc:
        return {"outcome": type(exc).__name__, "message": str(exc)}
    if res.trajectory is None:
        return {"outcome": str(res.status), "message": res.message}
    d = res.diagnostics
    _, q, qd, qdd = res.trajectory.sample(TORQUE_SAMPLE_S)
    tau = _robot.inverse_dynamics_batch(q, qd, qdd)
    return {"outcome": "planned", "ttotal_s": float(res.duration_s), "tlent_s": list(d.segment_durations_s),
            "lent": list(d.limiting_joints), "iterations": int(d.iterations_phase1 + d.iterations_phase2),
            "iterations_phase1": d.iterations_phase1, "iterations_phase2": d.iterations_phase2,
            "lpoint": [j + 1 in d.rectified_segments for j in range(len(task["commands"]))],
            "peak_torque_ratio": (np.abs(tau).max(axis=0) / _robot.limits.tau_max_nm).tolist(),
            "notes": "; ".join(d.notes)}


def classify(o: dict, p: dict) -> str:
    """Agreement class of one (task, variant) pair."""
    if o["outcome"] == "planned" and p["outcome"] == "planned":
        rel = abs(p["ttotal_s"] / o["ttotal_s"] - 1.0)
        same_lent = o["lent"] == p["lent"]
        if rel <= TIME_REL_TARGET and same_lent:
            return "both plan, agree"
        if not same_lent:
            return "both plan, other limiting joint"
        return "both plan, time differs > 0.5%"
    if o["outcome"] == "planned":
        return "oracle plans, project fails"
    if p["outcome"] == "planned":
        return f"oracle {o['outcome']}, project plans"
    return f"both fail (oracle {o['outcome']})"


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, list | tuple):
        return ";".join(_fmt(v) for v in x)
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)


def run_one(args) -> list[dict]:
    """Both variants of one task: two rows."""
    task, timeout_s = args
    rows = []
    for pv, ov in VARIANTS:
        t0 = time.perf_counter()
        o = run_oracle(task, ov, timeout_s)
        t1 = time.perf_counter()
        p = run_project(task, pv)
        t2 = time.perf_counter()
        cls = classify(o, p)
        rel = (p["ttotal_s"] / o["ttotal_s"] - 1.0) if (o["outcome"] == p["outcome"] == "planned") else None
        rows.append({"task": task["id"], "variant": pv, "oracle_variant": ov, "n_points": len(task["points"]),
                     "commands": _fmt(task["commands"]), "class": cls,
                     "oracle_outcome": o["outcome"], "project_outcome": p["outcome"],
                     "oracle_message": o.get("message", ""), "project_message": p.get("message", ""),
                     "oracle_time_s": o.get("ttotal_s"), "project_time_s": p.get("ttotal_s"), "time_rel_err": rel,
                     "oracle_segment_s": _fmt(o.get("tlent_s")), "project_segment_s": _fmt(p.get("tlent_s")),
                     "oracle_limiting": _fmt(o.get("lent")), "project_limiting": _fmt(p.get("lent")),
                     "oracle_rectified": _fmt(o.get("lpoint")), "project_rectified": _fmt(p.get("lpoint")),
                     "oracle_iterations": o.get("iterations"), "project_iterations": p.get("iterations"),
                     "project_iterations_phase1": p.get("iterations_phase1"),
                     "project_iterations_phase2": p.get("iterations_phase2"),
                     "oracle_peak_torque_ratio": _fmt(o.get("peak_torque_ratio")),
                     "project_peak_torque_ratio": _fmt(p.get("peak_torque_ratio")),
                     "project_notes": p.get("notes", ""),
                     "oracle_wall_s": t1 - t0, "project_wall_s": t2 - t1,
                     "_oracle": o})
    return rows


def summary_table(df: pd.DataFrame) -> str:
    """Markdown: counts per class and variant, worst and median relative time error where both plan."""
    lines = ["| variant | class | pairs | worst rel. time error | median rel. time error |",
             "|---|---|---:|---:|---:|"]
    for v, g in df.groupby("variant", sort=False):
        for cls, h in g.groupby("class"):
            e = h["time_rel_err"].dropna().abs()
            worst = f"{e.max():.2e}" if len(e) else ""
            med = f"{e.median():.2e}" if len(e) else ""
            lines.append(f"| {v} | {cls} | {len(h)} | {worst} | {med} |")
    lines.append("")
    lines.append("| variant | pairs | same success/failure | both plan | within 0.5% and same limiting joints | "
                 "within 1% | worst rel. error | median rel. error |")
    lines.append("|---|---:|---:|---:|---:|---:|---:|---:|")
    for v, g in df.groupby("variant", sort=False):
        same = ((g.oracle_outcome == "planned") == (g.project_outcome == "planned")).sum()
        both = g[(g.oracle_outcome == "planned") & (g.project_outcome == "planned")]
        e = both.time_rel_err.abs()
        good = (both["class"] == "both plan, agree").sum()
        lines.append(f"| {v} | {len(g)} | {same} ({100 * same / len(g):.1f}%) | {len(both)} | {good} "
                     f"({100 * good / max(len(both), 1):.1f}%) | {(e <= TIME_REL_ALL).sum()} | "
                     f"{e.max():.2e} | {e.median():.2e} |")
    return "\n".join(lines) + "\n"


def write_fixtures(tasks: list[dict], rows: list[dict], folder: Path, n: int, rng: np.random.Generator) -> None:
    """A seeded sample of n tasks with the program's outputs, as JSON (tests/test_planner_campaign.py)."""
    by_task: dict[int, dict] = {}
    for r in rows:
        by_task.setdefault(r["task"], {})[r["variant"]] = r["_oracle"]
    planned = [t for t in tasks if any(o["outcome"] == "planned" for o in by_task[t["id"]].values())]
    others = [t for t in tasks if t not in planned]
    k = min(len(planned), (3 * n) // 4)
    pick = list(rng.choice(len(planned), size=k, replace=False)) if k else []
    sample = [planned[i] for i in sorted(pick)]
    m = min(len(others), n - k)
    sample += [others[i] for i in sorted(rng.choice(len(others), size=m, replace=False))] if m else []
    out = {"source": "experiments/oracle_campaign/run.py: the thesis's program (tetreault_asea.F, repaired, "
                     "builds main and eqfix) run by /work/shared/oracle/oracle.py on random IRB-6 tasks",
           "variants": {pv: ov for pv, ov in VARIANTS},
           "tasks": [{"id": t["id"], "points": t["points"], "commands": t["commands"],
                      "oracle": {pv: by_task[t["id"]][pv] for pv, _ in VARIANTS}} for t in sample]}
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "campaign_sample.json").write_text(json.dumps(out, indent=1))
    print(f"{len(sample)} fixture tasks in {folder / 'campaign_sample.json'}")


def main(argv=None) -> int:
    """Run the campaign; see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int_in(1), default=300)
    ap.add_argument("--seed", type=int_in(0), default=11)
    ap.add_argument("--jobs", type=int_in(1, 256), default=2)
    ap.add_argument("--movel-probability", type=number_in(0.0, 1.0), default=0.5)
    ap.add_argument("--timeout", type=number_in(0.0, low_open=True), default=3.0,
                    help="[s] the program loops when it takes longer")
    ap.add_argument("--oracle", type=existing_folder, default=None,
                    help=f"the thesis's program (default $TRAJOPT_ORACLE or {FALLBACK_ORACLE})")
    ap.add_argument("--out", type=output_folder, default=HERE / "results")
    ap.add_argument("--fixtures", type=output_folder, default=None,
                    help="write a sample of the tasks with the program's outputs here")
    ap.add_argument("--n-fixtures", type=int_in(0), default=60)
    a = ap.parse_args(argv)
    a.oracle = str(a.oracle or DEFAULT_ORACLE)  # a given --oracle is a folder (checked by argparse)
    if not (Path(a.oracle) / "oracle.py").exists():
        print(f"the thesis's program is not at {a.oracle} (oracle.py); give --oracle DIR or $TRAJOPT_ORACLE. "
              "Nothing to do.")
        return 0
    if shutil.which("gfortran") is None:
        print("gfortran is not installed (apt-get install -y gfortran); the thesis's program cannot be built. "
              "Nothing to do.")
        return 0
    _init_worker(a.oracle)
    for _, ov in VARIANTS:
        _oracle.build(ov)
    rng = np.random.default_rng(a.seed)
    tasks, rejected = [], 0
    for k in range(a.tasks):
        t, r = draw_task(rng, _robot, a.movel_probability)
        t["id"] = k
        tasks.append(t)
        rejected += r
    print(f"{len(tasks)} tasks drawn (seed {a.seed}); {rejected} configurations drawn again (too close, or not "
          "the thesis program's inverse-kinematics branch)")
    t0 = time.perf_counter()
    with mp.Pool(a.jobs, initializer=_init_worker, initargs=(a.oracle,)) as pool:
        rows = [r for rs in pool.imap(run_one, [(t, a.timeout) for t in tasks], chunksize=4) for r in rs]
    wall = time.perf_counter() - t0
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    df = pd.DataFrame([{k: v for k, v in r.items() if k != "_oracle"} for r in rows])
    df.to_csv(out / "campaign.csv", index=False)
    table = summary_table(df)
    (out / "summary.md").write_text(f"Campaign: {a.tasks} tasks, seed {a.seed}, MOVEL probability "
                                    f"{a.movel_probability}, {a.jobs} processes, {wall:.0f} s.\n\n" + table)
    print(table)
    print(f"{len(df)} rows in {out / 'campaign.csv'} ({wall:.0f} s on {a.jobs} processes)")
    if a.fixtures:
        write_fixtures(tasks, rows, Path(a.fixtures), a.n_fixtures, np.random.default_rng(a.seed + 1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
