"""Figures of chapter 4: hand paths in three views (figs. 4.2-4.5, 4.7) and motor torques (fig. 4.6).

The only module of the core package that imports matplotlib.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # headless machines fall back to Agg by themselves
import numpy as np

from ..core.errors import InvalidInputError
from ..core.trajectory import Trajectory

VIEWS = (("x", "y", 0, 1), ("x", "z", 0, 2), ("y", "z", 1, 2))
# Fixed margins (figure fractions) of the path and per-joint figures. ``tight_layout`` computed the same layout from
# every tick label's extent and took 40 % of a figure's time: 0.94 s against 0.57 s per pair of path and torque
# figures (``trajopt reproduce`` draws 28 pairs).
HAND_PATH_MARGINS = {"left": 0.06, "right": 0.99, "bottom": 0.13, "top": 0.88, "wspace": 0.3}



class HandPathFigure:
    """The hand's Cartesian path [m] in three projections, with the via points and the straight segments.

    The figure, its axes and labels are made once; :meth:`show` draws a trajectory on them, replacing the previous
    one's lines, so that a batch of rows draws its figures on one figure, whose tick objects are made once
    (``trajopt reproduce``'s figure workers, with :class:`MotorTorqueFigure`: 0.43-0.46 s per row's pair of figures
    instead of 0.72-0.97 s with new figures; the same PNG bytes).
    """

    def __init__(self, ax=None):
        if ax is None:
            fig, ax = plt.subplots(1, 3, figsize=(13, 4.2))
            fig.subplots_adjust(**HAND_PATH_MARGINS)
        self.fig, self.axes = ax[0].figure, list(ax)
        for a, (n1, n2, _, _) in zip(self.axes, VIEWS, strict=True):
            a.set_xlabel(f"{n1} [m]")
            a.set_ylabel(f"{n2} [m]")
            a.set_aspect("equal", adjustable="datalim")
            a.grid(alpha=0.3)
        self._title = self.fig.suptitle("")
        self._artists: list = []

    def show(self, robot, trajectory: Trajectory, via_points_q, title: str = "", step_s: float = 5e-3):
        """Draw ``trajectory``'s hand path (sampled every ``step_s`` [s]) and the via points; return the figure."""
        t = trajectory.sample_times(step_s)
        hand = robot.hand_positions(trajectory.q(t))
        via = robot.hand_positions(np.asarray(via_points_q))
        for artist in self._artists:
            artist.remove()
        self._artists = []
        for a, (_, _, i, j) in zip(self.axes, VIEWS, strict=True):
            self._artists += a.plot(via[:, i], via[:, j], "k--", lw=0.8, label="straight segments")
            # the colour named: an axis's colour cycle moves on with every line drawn on it
            self._artists += a.plot(hand[:, i], hand[:, j], color="C0", lw=1.6, label="hand")
            self._artists += a.plot(via[:, i], via[:, j], "ko", ms=4)
            self._artists += [a.annotate(f"{k + 1}", (p[i], p[j]), textcoords="offset points", xytext=(4, 4))
                              for k, p in enumerate(via)]
            a.relim()
            a.autoscale_view()
        self._artists.append(self.axes[0].legend(loc="best", fontsize=8))
        self._title.set_text(title)
        return self.fig


def check_plotted(robot, trajectory, label: str = "the trajectory") -> Trajectory:
    """The trajectory to plot, checked against the robot.

    Raises:
        InvalidInputError: None (a failed result has none), another type, or another number of joints.
    """
    if trajectory is None:
        raise InvalidInputError(f"{label}: no trajectory to plot (a result whose status is not ok has none); plot the "
                                "results that succeeded")
    if not isinstance(trajectory, Trajectory):
        raise InvalidInputError(f"{label}: expected a Trajectory, got {type(trajectory).__name__}")
    if trajectory.n_joints != robot.nq:
        raise InvalidInputError(f"{label}: the trajectory has {trajectory.n_joints} joints, the robot "
                                f"{getattr(robot, 'name', '')} has {robot.nq}")
    return trajectory


def plot_hand_path(robot, trajectory: Trajectory, via_points_q, title: str = "", ax=None, step_s: float = 5e-3):
    """Three projections of the hand's Cartesian path [m] with the via points and the straight segments."""
    return HandPathFigure(ax).show(robot, check_plotted(robot, trajectory), via_points_q, title, step_s)


def joint_grid(n: int, *, sharex: bool = True, height_per_row_in: float = 3.0):
    """A figure with one axis per joint: 3 columns up to 6 joints (the IRB-6's 2 x 3), 4 beyond; spare axes hidden.

    Its margins are fixed (room for a suptitle, axis titles and labels), not computed by ``tight_layout``.

    Returns:
        (figure, list of the n axes).
    """
    ncols = 3 if n <= 6 else 4
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(13 if ncols == 3 else 16, height_per_row_in * nrows),
                             sharex=sharex, squeeze=False)
    flat = list(axes.flat)
    for a in flat[n:]:
        a.set_visible(False)
    for a in flat[max(0, n - ncols):n]:
        a.xaxis.set_tick_params(labelbottom=True)
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.2 / nrows + 0.02, top=1.0 - 0.24 / nrows - 0.02, wspace=0.25,
                        hspace=0.35)
    return fig, flat[:n]


def joint_title(ax, text: str) -> None:
    """A joint axis's title at a given height.

    That is where matplotlib places it (no tick labels above a joint axis), without placing it from every tick
    label's extent at each drawing (14 ms an axis).
    """
    ax.set_title(text, fontsize=9, y=1.0)


class MotorTorqueFigure:
    """The motor torques [N m] against their limits, via-point times dotted (fig. 4.6), one axis per motor.

    Made once per robot (axes, limits, labels); :meth:`show` draws a trajectory on it, replacing the previous one's
    lines (see :class:`HandPathFigure`).
    """

    def __init__(self, robot):
        lim = robot.limits.tau_max_nm
        self.fig, self.axes = joint_grid(robot.nq)
        self._lines = []
        for i, a in enumerate(self.axes):
            self._lines += a.plot([], [], lw=1.4)
            a.axhline(lim[i], color="r", lw=0.8)
            a.axhline(-lim[i], color="r", lw=0.8)
            joint_title(a, f"motor {i + 1} (|tau| <= {lim[i]:g} N m)")
            a.set_ylabel("torque [N m]")
            a.grid(alpha=0.3)
        for a in self.axes[-min(3 if robot.nq <= 6 else 4, robot.nq):]:
            a.set_xlabel("t [s]")
        self._title = self.fig.suptitle("")
        self._via_lines: list = []

    def show(self, robot, trajectory: Trajectory, title: str = "", step_s: float = 2e-3):
        """Draw ``trajectory``'s motor torques (sampled every ``step_s`` [s]); return the figure."""
        t, q, qd, qdd = trajectory.sample(step_s)
        tau = robot.inverse_dynamics_batch(q, qd, qdd)
        for line in self._via_lines:
            line.remove()
        self._via_lines = []
        for i, a in enumerate(self.axes):
            self._lines[i].set_data(t, tau[:, i])
            self._via_lines += [a.axvline(tv, color="k", ls=":", lw=0.8) for tv in trajectory.via_times_s[1:-1]]
            a.relim()
            a.autoscale_view()
        self._title.set_text(title)
        return self.fig


def plot_motor_torques(robot, trajectory: Trajectory, title: str = "", step_s: float = 2e-3):
    """The motor torques [N m] against their limits, via-point times dashed (fig. 4.6), one axis per motor."""
    return MotorTorqueFigure(robot).show(robot, check_plotted(robot, trajectory), title, step_s)


def plot_methods_joints(robot, trajectories, quantity: str = "torque", title: str = "", step_s: float = 2e-3):
    """Several methods' trajectories overlaid, one axis per joint (sized to the robot's number of joints).

    Args:
        robot: the robot (its limits are drawn in red).
        trajectories: mapping label -> :class:`~trajopt.core.trajectory.Trajectory`; a None (a failed result's)
            is drawn as a legend entry "label: no trajectory", so one failed method leaves the others' figure.
        quantity: ``"torque"`` (motor torques [N m] against the torque limits), ``"speed"`` (joint speeds
            [rad/s] against the speed limits) or ``"position"`` (joint positions [rad] against the position limits).
        title: figure title.
        step_s: sampling step [s].
    """
    if quantity not in ("torque", "speed", "position"):
        raise InvalidInputError(f"quantity must be 'torque', 'speed' or 'position', got {quantity!r}")
    if not hasattr(trajectories, "items"):
        raise InvalidInputError(f"trajectories must map labels to trajectories, got {type(trajectories).__name__}")
    lim = robot.limits
    fig, axes = joint_grid(robot.nq)
    for label, traj in trajectories.items():
        if traj is None:
            axes[0].plot([], [], " ", label=f"{label}: no trajectory")
            continue
        t, q, qd, qdd = check_plotted(robot, traj, str(label)).sample(step_s)
        y = robot.inverse_dynamics_batch(q, qd, qdd) if quantity == "torque" else qd if quantity == "speed" else q
        for i, a in enumerate(axes):
            line, = a.plot(t, y[:, i], lw=1.3, label=f"{label} ({traj.duration_s:.3f} s)")
            a.plot(traj.via_times_s, np.interp(traj.via_times_s, t, y[:, i]), "o", ms=3, color=line.get_color())
    bounds = {"torque": (-lim.tau_max_nm, lim.tau_max_nm), "speed": (-lim.qd_max_rad_s, lim.qd_max_rad_s),
              "position": (lim.q_lower_rad, lim.q_upper_rad)}[quantity]
    unit = {"torque": "torque [N m]", "speed": "speed [rad/s]", "position": "position [rad]"}[quantity]
    names = robot.motor_names if quantity == "torque" else robot.joint_names
    for i, a in enumerate(axes):
        for b in bounds:
            a.axhline(b[i], color="r", lw=0.8)
        joint_title(a, names[i])
        a.set_ylabel(unit)
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return fig


def plot_time_vs_deviation(df, frontier=None, title: str = "shape factor trade-off"):
    """Motion time [s] against max deviation [cm] (epsilon sweep), with an optional optimal frontier."""
    from .metrics import require_columns

    require_columns(df, ("max_deviation_cm", "duration_s", "epsilon"), "plot_time_vs_deviation (a sweep's table)")
    if frontier is not None:
        require_columns(frontier, ("max_deviation_cm", "duration_s"), "plot_time_vs_deviation's frontier")
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ok = df[df["status"] == "ok"] if "status" in df else df
    sc = ax.scatter(ok["max_deviation_cm"], ok["duration_s"], c=ok["epsilon"], cmap="viridis", label="AP (epsilon)")
    fig.colorbar(sc, ax=ax, label="epsilon")
    if frontier is not None and len(frontier):
        f = frontier.sort_values("max_deviation_cm")
        ax.plot(f["max_deviation_cm"], f["duration_s"], "r.-", label="CasADi optimum, same deviation bound")
    ax.set_xlabel("max deviation from straight segments [cm]")
    ax.set_ylabel("motion time [s]")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    fig.tight_layout()
    return fig


def save(fig, path: str | Path, *, close: bool = True) -> Path:
    """Save (atomically) and, unless ``close`` is False (a figure drawn again), close a figure.

    The format follows the file's suffix.
    """
    from ..core.files import atomic_path

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    formats = fig.canvas.get_supported_filetypes()
    problem = (f"matplotlib writes {', '.join(sorted(formats))}, not {fmt!r}; give one of those suffixes"
               if fmt not in formats else f"a folder; give a file name such as {path / 'figure.png'}"
               if path.is_dir() else "")
    if problem:
        if close:
            plt.close(fig)
        raise InvalidInputError(f"{path}: {problem}")
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format=fmt)
    finally:
        if close:
            plt.close(fig)
    return path


def plot_suboptimality(breakdown: list[dict], title: str = "where the thesis planner loses time (set: torque)"):
    """Stacked bars: optimum, via-speed loss, path loss, time-scaling loss [s], per case."""
    rows = [b for b in breakdown if "time_scaling_loss_s" in b]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    x = np.arange(len(rows))
    bottom = np.zeros(len(rows))
    for key, label in (("T_casadi_free_s", "CasADi free-path optimum"),
                       ("via_speed_loss_s", "via-point speeds (optimum with AP's via speeds)"),
                       ("path_loss_s", "path between via points (TOPP-RA on AP's path)"),
                       ("time_scaling_loss_s", "time scaling (AP vs TOPP-RA on its path)")):
        h = np.array([b[key] for b in rows])
        ax.bar(x, h, bottom=bottom, label=label)
        bottom = bottom + h
    ax.set_xticks(x, [f"AP case {b['case']}" for b in rows])
    ax.set_ylabel("motion time [s]")
    ax.legend()
    ax.set_title(title)
    fig.tight_layout()
    return fig
