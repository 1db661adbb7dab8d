"""The shape-factor sweep: AP case B over epsilon, with the CasADi deviation-bounded optimum as the frontier.

Rows are tidy (one per method and epsilon) and appended to the CSV as soon as they are computed, so an
interrupted sweep loses nothing; a rerun skips the rows already there; a failure is a row with its error.
"""

from __future__ import annotations

import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import InvalidInputError, TrajoptError

SWEEP_COLUMNS = ["kind", "variant", "epsilon", "bound_cm", "status", "error", "duration_s", "duration_feasible_s",
                 "max_deviation_cm",
                 "iterations_phase1", "iterations_phase2", "peak_torque_ratio", "peak_speed_ratio", "verdict",
                 "compute_time_s"]


@dataclass(frozen=True)
class SweepConfig:
    """Sweep settings.

    Attributes:
        epsilons: shape factors to plan with (dimensionless, in [0, 1]).
        variant: step-1 variant of the planner (``listing`` or ``text``).
        frontier: also solve the CasADi optimum with the deviation bound each AP row achieved.
        casadi_nodes_per_phase: transcription nodes per segment for the frontier.
    """

    epsilons: tuple[float, ...]
    variant: str = "listing"
    frontier: bool = True
    casadi_nodes_per_phase: int = 20

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepConfig:
        """Read ``epsilon_min``, ``epsilon_max``, ``n_epsilon`` (or ``epsilons``), ``variant``, ``frontier``..."""
        try:
            d = tomllib.loads(Path(path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise InvalidInputError(f"cannot read sweep config {path}: {exc}") from None
        if "epsilons" in d:
            eps = tuple(float(x) for x in d["epsilons"])
        else:
            eps = tuple(np.round(np.linspace(d.get("epsilon_min", 0.0), d.get("epsilon_max", 0.5),
                                             int(d.get("n_epsilon", 21))), 6).tolist())
        return cls(eps, str(d.get("variant", "listing")), bool(d.get("frontier", True)),
                   int(d.get("casadi_nodes_per_phase", 20)))


def _existing(path: Path):
    import pandas as pd

    if path.exists() and path.stat().st_size > 0:
        return pd.read_csv(path)
    return pd.DataFrame(columns=SWEEP_COLUMNS)


def _append(path: Path, row: dict) -> None:
    import pandas as pd

    new = not path.exists() or path.stat().st_size == 0
    pd.DataFrame([{c: row.get(c) for c in SWEEP_COLUMNS}]).to_csv(path, mode="a", header=new, index=False)


def _measured(robot, res, t0: float) -> dict:
    """The sweep columns of a result, validated in its comparison set (a failed method: its status)."""
    from ..core.validation import feasible_duration_s, validate

    if not res.ok:
        return {"status": "error", "error": f"{res.status.value}: {res.message}"}
    cs = res.constraint_set.comparison_set
    rep = validate(res.trajectory, robot, res.via_points_q, constraint_set=cs)
    return {"status": "ok", "duration_s": res.duration_s, "max_deviation_cm": rep.max_deviation_cm,
            "duration_feasible_s": feasible_duration_s(res.trajectory, robot, constraint_set=cs, report=rep),
            "peak_torque_ratio": float(rep.peak_torque_ratio.max()),
            "peak_speed_ratio": float(rep.peak_speed_ratio.max()), "verdict": "pass" if rep.passed else "fail",
            "compute_time_s": time.perf_counter() - t0}


def _ap_row(robot, task, eps: float, variant: str) -> dict:
    from .registry import solve

    t0 = time.perf_counter()
    res = solve("ap", robot, task, {"epsilon": eps, "variant": variant})
    row = _measured(robot, res, t0)
    if res.ok:
        d = res.diagnostics
        it = d.iterations if hasattr(d, "iterations") else d["iterations"]
        row |= {"iterations_phase1": it.get("phase1"), "iterations_phase2": it.get("phase2")}
    return row


def _frontier_row(robot, task, bound_cm: float, n_nodes: int, warm) -> dict:
    from .registry import solve

    t0 = time.perf_counter()
    res = solve("casadi", robot, task, {"constraint_set": "torque", "n_nodes_per_phase": n_nodes,
                                        "max_deviation_m": bound_cm / 100.0, "warm_start": warm})
    return _measured(robot, res, t0)


def run_epsilon_sweep(config: SweepConfig, out_csv: str | Path, *, progress=print):
    """Run (or complete) the sweep into ``out_csv``; return all rows as a DataFrame."""
    from ..core.robots import irb6
    from ..core.tasks import thesis_task
    from .registry import solve

    out_csv = Path(out_csv)
    out_csv.parent.mkdir(parents=True, exist_ok=True)
    robot = irb6()
    task = thesis_task("MOVEL")
    done = _existing(out_csv)
    have = {(r.kind, r.variant, round(float(r.epsilon), 6)) for r in done.itertuples()}
    for eps in config.epsilons:
        eps = round(float(eps), 6)
        for kind in ("ap", "casadi_frontier") if config.frontier else ("ap",):
            if (kind, config.variant, eps) in have:
                continue
            row = {"kind": kind, "variant": config.variant, "epsilon": eps}
            try:
                if kind == "ap":
                    row |= _ap_row(robot, task, eps, config.variant)
                    ap_dev = row["max_deviation_cm"]
                else:
                    ap = _existing(out_csv)
                    sel = ap[(ap.kind == "ap") & (ap.variant == config.variant) & np.isclose(ap.epsilon, eps)
                             & (ap.status == "ok")]
                    if sel.empty:
                        raise InvalidInputError(f"no successful AP row at epsilon = {eps} to take the bound from")
                    ap_dev = float(sel.max_deviation_cm.iloc[0])
                    row["bound_cm"] = ap_dev
                    warm = solve("ap", robot, task, {"epsilon": eps, "variant": config.variant}).trajectory
                    row |= _frontier_row(robot, task, ap_dev, config.casadi_nodes_per_phase, warm)
            except TrajoptError as exc:
                row |= {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
            _append(out_csv, row)
            detail = (f"T = {row['duration_s']:.4f} s, dev = {row['max_deviation_cm']:.2f} cm"
                      if row["status"] == "ok" else str(row.get("error", "")))
            progress(f"epsilon {eps:.3f} {kind:16s} {row['status']:5s} {detail}")
    return _existing(out_csv)
