"""Benchmark: ``ap_plus`` beside the thesis planner, TOPP-RA on its path and CasADi, with the ablation table.

On the thesis task (case B, torque set) every combination of the three improvements of ``ap_plus`` (1 dynamic
knot speeds, 2 non-zero E/F, 3 the deviation bound ``--bound-cm``) is planned and validated (the one validator, 1 %
tolerance, no scaling); beside them the thesis planner (``ap``), TOPP-RA on its path, and CasADi's optimum with
the hand within the bound and free (T*), each with its plan time, in one run. The ablation gives each
improvement's gain two ways: added alone to the exact timing of the thesis's path family (all off), and removed
alone from all on. The same table is then made on ``--random`` seeded random IRB-6 tasks the thesis planner can
plan (medians of the durations and of the ratios to all-off).

Run: ``python benchmarks/bench_ap_plus.py [--bound-cm 3] [--random 5] [--nodes 40] [--out FILE.md]``.
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from trajopt.bench.registry import solve
from trajopt.cli.arguments import int_in, number_in, output_file
from trajopt.core.errors import TrajoptError
from trajopt.core.robots import irb6
from trajopt.core.tasks import Task, ViaPoint, thesis_task
from trajopt.core.validation import validate
from trajopt.planner import PlannerOptions, plan_ap, step1_shape_constraints

AP_ROBUST = dict(keep_position_limits=True, rescale_torque_ratio=1.0, phase2_time_convergence=True)
NAMES = ("speeds", "E/F", "bound")


def configs(bound_m: float) -> dict[tuple[bool, bool, bool], dict]:
    """The 8 combinations of the improvements, as ap_plus option values."""
    return {flags: {"dynamic_via_speeds": flags[0], "boundary_accelerations": flags[1],
                    "max_deviation_m": bound_m if flags[2] else None}
            for flags in itertools.product((False, True), repeat=3)}


def label(flags) -> str:
    """'1+2+3' style label of a combination ('none' when all off)."""
    on = [str(i + 1) for i, f in enumerate(flags) if f]
    return "+".join(on) if on else "none"


def run(robot, task, name, options) -> dict:
    """Plan, validate, time one method; a failure is a row with its message."""
    t0 = time.perf_counter()
    res = solve(name, robot, task, options)
    wall = time.perf_counter() - t0
    if not res.ok:
        return {"T": np.nan, "pass": False, "ok": False, "dev": np.nan, "plan": wall, "why": res.message,
                "res": res}
    rep = validate(res.trajectory, robot, task.joint_points(robot), constraint_set=res.constraint_set,
                   require_via=res.visits_via_points)
    return {"T": res.duration_s, "pass": rep.passed, "ok": True, "dev": rep.max_deviation_cm, "plan": wall,
            "why": "; ".join(rep.failures), "res": res}


def ablation_lines(T: dict) -> list[str]:
    """Each improvement's gain [s]: added to all-off, and removed from all-on (and its share of the total)."""
    none, full = (False,) * 3, (True,) * 3
    total = T[none] - T[full]
    lines = [f"total gain all-off -> all-on: {total:+.4f} s ({T[none]:.4f} -> {T[full]:.4f} s)", "",
             "| improvement | added to all-off [s] | removed from all-on [s] | share (removed) |", "|---|---|---|---|"]
    for i, name in enumerate(NAMES):
        add = list(none)
        add[i] = True
        rem = list(full)
        rem[i] = False
        g_add, g_rem = T[none] - T[tuple(add)], T[tuple(rem)] - T[full]
        lines.append(f"| {i + 1} {name} | {g_add:+.4f} | {g_rem:+.4f} | {100 * g_rem / total:.0f} % |")
    return lines


def thesis_table(robot, bound_m: float, nodes: int) -> list[str]:
    """The thesis task, case B: every combination, AP, TOPP-RA on AP, CasADi bounded and free."""
    task = thesis_task()
    out = [f"## Thesis task, case B, torque set, bound {100 * bound_m:g} cm", "",
           "| row | T [s] | validator | max dev [cm] | plan time [s] | T / T*_bound |", "|---|---|---|---|---|---|"]
    ap = run(robot, task, "ap", {})
    topp = run(robot, task, "toppra", {"reference_trajectory": ap["res"].trajectory, "n_grid": 400})
    dev = run(robot, task, "casadi", {"max_deviation_m": bound_m, "n_nodes_per_phase": nodes,
                                      "warm_start": ap["res"].trajectory})
    free = run(robot, task, "casadi", {"n_nodes_per_phase": nodes, "warm_start": ap["res"].trajectory})
    t_bound = dev["T"]
    rows = [("ap (thesis planner)", ap), ("toppra on ap's path", topp),
            (f"casadi, dev <= {100 * bound_m:g} cm (T*_bound)", dev), ("casadi, free (T*)", free)]
    T = {}
    for flags, opts in configs(bound_m).items():
        r = run(robot, task, "ap_plus", opts)
        T[flags] = r["T"]
        rows.append((f"ap_plus {label(flags)}", r))
    for name, r in rows:
        verdict = "pass" if r["pass"] else "FAIL " + r["why"]
        out.append(f"| {name} | {r['T']:.4f} | {verdict} | {r['dev']:.2f} | {r['plan']:.3f} | "
                   f"{r['T'] / t_bound:.3f} |")
    out += ["", "Improvements: 1 dynamic knot speeds, 2 non-zero E/F, 3 the deviation bound (off: the thesis's "
            "step 5).", ""] + ablation_lines(T)
    return out


def random_task(robot, rng) -> Task:
    """A Cartesian task of 3-5 points inside the joint ranges; MOVEL where eq. 3.17's point has an IK."""
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    m = 0.1 * (hi - lo)
    qs = rng.uniform(lo + m, hi - m, (int(rng.integers(3, 6)), 6))
    pts = [ViaPoint(position_m=tuple(p), rpy_deg=tuple(r), command="MOVEL", name=f"R{k + 1}")
           for k, (p, r) in enumerate(robot.hand_position_rpy(q) for q in qs)]
    ok = step1_shape_constraints(robot, Task(tuple(pts)).with_commands("MOVEA")).rectifiable
    pts = [pts[0]] + [ViaPoint(p.position_m, p.rpy_deg, None, "MOVEL" if ok[k] else "MOVEA", p.name)
                      for k, p in enumerate(pts[1:])]
    return Task(tuple(pts), name="random")


def random_table(robot, bound_m: float, n: int) -> list[str]:
    """Medians over seeded random tasks the thesis planner can plan."""
    cfg = configs(bound_m)
    durations = {f: [] for f in cfg}
    failures, plans, used = [], [], 0
    seed = 0
    while used < n and seed < 20 * n:
        task = random_task(robot, np.random.default_rng(seed))
        seed += 1
        try:
            ap = plan_ap(robot, task, PlannerOptions(**AP_ROBUST))
        except TrajoptError:
            continue
        used += 1
        for flags, opts in cfg.items():
            r = run(robot, task, "ap_plus", opts)
            durations[flags].append(r["T"])
            plans.append(r["plan"])
            if not r["pass"]:
                kind = "validator failed" if r["ok"] else f"{r['res'].status.value}"
                failures.append(f"seed {seed - 1} {label(flags)} ({kind}): {r['why']}")
        durations.setdefault("ap", []).append(ap.duration_s)
    D = {f: np.array(v, dtype=float) for f, v in durations.items()}
    # the medians are taken over the tasks every configuration planned (a refusal is a status, not a duration)
    both = np.all([np.isfinite(D[f]) for f in cfg], axis=0)
    none = D[(False,) * 3][both]
    out = [f"## {used} random IRB-6 tasks (seeds < {seed}), bound {100 * bound_m:g} cm on MOVEL segments", "",
           f"Medians over the {int(both.sum())} tasks every configuration planned; `planned` counts each row's.", "",
           "| row | planned | median T [s] | median T / T(none) |", "|---|---|---|---|",
           f"| ap (thesis planner, robust options) | {used} | {np.median(D['ap'][both]):.4f} | "
           f"{np.median(D['ap'][both] / none):.3f} |"]
    for flags in cfg:
        d = D[flags]
        out.append(f"| ap_plus {label(flags)} | {int(np.isfinite(d).sum())} | {np.median(d[both]):.4f} | "
                   f"{np.median(d[both] / none):.3f} |")
    out.append(f"\nap_plus plan time: median {np.median(plans):.3f} s, max {np.max(plans):.3f} s")
    med = {f: float(np.median(D[f][both] / none)) for f in cfg}
    out += ["", "Ablation on the medians of T / T(none):", ""] + ablation_lines(med)
    out.append("\nnot passed (refusals and validator failures): " + ("; ".join(failures) if failures else "none"))
    return out


def main(argv=None) -> None:
    """Run the benchmark and print (and optionally write) its markdown tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bound-cm", type=number_in(0.0, 100.0, low_open=True), default=3.0,
                    help="deviation bound of improvement 3 [cm]")
    ap.add_argument("--random", type=int_in(0), default=5, help="number of random tasks (0: none)")
    ap.add_argument("--nodes", type=int_in(2), default=40, help="CasADi nodes per phase")
    ap.add_argument("--out", type=output_file, default=None, help="markdown file to write")
    args = ap.parse_args(argv)
    robot = irb6()
    lines = thesis_table(robot, args.bound_cm / 100, args.nodes)
    print("\n".join(lines), flush=True)
    if args.random:
        more = [""] + random_table(robot, args.bound_cm / 100, args.random)
        print("\n".join(more), flush=True)
        lines += more
    text = "\n".join(lines)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
