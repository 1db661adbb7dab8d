"""Figures of a suite report: T/T* against deviation, empirical CDFs of T/T*, the epsilon-sweep frontier.

The only module of the suite package that imports matplotlib (figures are saved with
:func:`trajopt.bench.plotting.save`, atomically).
"""

from __future__ import annotations

import matplotlib.pyplot as plt  # headless machines fall back to Agg by themselves
import numpy as np
from matplotlib.ticker import FormatStrFormatter


def _legend(ax, **kwargs) -> None:
    """A legend when something is labelled (a suite whose every job failed has nothing to plot: no warning)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kwargs)


def _plain_log_ticks(axis) -> None:
    axis.set_major_formatter(FormatStrFormatter("%.3g"))
    axis.set_minor_formatter(FormatStrFormatter("%.3g"))


def _ok(df):
    from ..metrics import require_columns

    require_columns(df, ("method", "compared_in", "status", "ratio_to_optimum", "max_deviation_cm"), "suite plot")
    return df[(df["status"] == "ok") & np.isfinite(df["ratio_to_optimum"].astype(float))]


def _label(method: str, compared_in: str) -> str:
    return f"{method} ({compared_in})"


def plot_ratio_vs_deviation(df, title: str = ""):
    """T/T* (on the feasible duration) against the hand's maximum deviation [cm], one colour per method."""
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ok = _ok(df)
    for (method, cs), g in ok.groupby(["method", "compared_in"]):
        ax.scatter(g["max_deviation_cm"], g["ratio_to_optimum"], s=12, alpha=0.7, label=_label(method, cs))
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("max hand deviation from the straight segments [cm]")
    ax.set_ylabel("T / T* (feasible duration over the shortest CasADi motion)")
    ax.set_yscale("log")
    _plain_log_ticks(ax.yaxis)
    ax.grid(alpha=0.3, which="both")
    _legend(ax, fontsize=7, loc="best")
    ax.set_title(title or "time ratio against deviation")
    fig.tight_layout()
    return fig


def plot_ratio_ecdf(df, title: str = ""):
    """Empirical CDF of T/T* per method (only jobs with a ratio: refusals are not in the curves)."""
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ok = _ok(df)
    for (method, cs), g in ok.groupby(["method", "compared_in"]):
        x = np.sort(g["ratio_to_optimum"].to_numpy(dtype=float))
        y = np.arange(1, len(x) + 1) / len(x)
        ax.step(x, y, where="post", label=f"{_label(method, cs)}, n = {len(x)}")
    ax.axvline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xscale("log")
    _plain_log_ticks(ax.xaxis)
    ax.set_xlabel("T / T*")
    ax.set_ylabel("fraction of tasks")
    ax.grid(alpha=0.3, which="both")
    _legend(ax, fontsize=7, loc="lower right")
    ax.set_title(title or "empirical CDF of T / T*")
    fig.tight_layout()
    return fig


def plot_sweep_frontier(df, title: str = "", max_tasks: int = 8):
    """Epsilon sweep: AP's time against deviation per task, the deviation-bounded optimum on the same axes.

    Each AP job is drawn at the deviation it achieved; each frontier job at its bound (that same deviation).

    Args:
        df: suite rows with ``method`` in {``ap_eps``, ``casadi_frontier``} (the sweep's entries), ``epsilon``.
        title: figure title.
        max_tasks: tasks drawn (the first ones by name).
    """
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ok = df[df["status"] == "ok"].copy()
    # a frontier job is drawn at its bound: the deviation its source AP job achieved
    dev = ok.set_index("job_key")["max_deviation_cm"]
    ok["bound_cm"] = ok["source_key"].map(dev)
    tasks = sorted(ok["task"].unique())[:max_tasks]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, task in enumerate(tasks):
        c = colors[k % len(colors)]
        ap = ok[(ok["task"] == task) & (ok["method"] == "ap_eps")].sort_values("epsilon")
        fr = ok[(ok["task"] == task) & (ok["method"] == "casadi_frontier")].sort_values("bound_cm")
        ax.plot(ap["max_deviation_cm"], ap["duration_feasible_s"], "o", color=c, ms=4,
                label=f"{task}: AP (epsilon 0 to 1)")
        if len(fr):
            ax.plot(fr["bound_cm"], fr["duration_feasible_s"], "x-", color=c, lw=1.2, ms=5,
                    label=f"{task}: optimum, deviation bounded by AP's")
    ax.set_xlabel("max hand deviation from the straight segments [cm]")
    ax.set_ylabel("feasible motion time [s]")
    ax.grid(alpha=0.3)
    _legend(ax, fontsize=6, loc="best")
    ax.set_title(title or "shape factor: time against deviation, with the deviation-bounded optimum")
    fig.tight_layout()
    return fig
