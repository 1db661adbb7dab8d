"""How a derived row or job takes its input from its source's result (the table's rows and the suites' jobs).

``retime``: TOPP re-times the source's path; ``warm_start``: CasADi starts from the source's trajectory;
``via_speeds``: CasADi with the source's via-point joint speeds imposed; ``deviation_bound``: CasADi with the hand
kept within the source's measured deviation [cm] from the lines.
"""

from __future__ import annotations

from typing import Any

from ..core.errors import InvalidInputError
from ..core.result import Result

SOURCE_USES = ("retime", "warm_start", "via_speeds", "deviation_bound")


def derived_options(values: dict[str, Any], use: str, source: Result, *,
                    source_deviation_cm: float | None = None) -> dict[str, Any]:
    """``values`` with what the source's result provides for ``use`` (a new dict)."""
    if source.trajectory is None:
        raise InvalidInputError(f"the source has no trajectory ({source.status.value}: {source.message})")
    out = dict(values)
    traj = source.trajectory
    if use == "retime":
        out["reference_trajectory"] = traj
        out["reference_visits_via_points"] = source.visits_via_points
    elif use == "warm_start":
        out["warm_start"] = traj
    elif use == "via_speeds":
        v = traj.qd(traj.via_times_s)
        v[[0, -1]] = 0.0  # rest (the source is at rest to round-off)
        out["via_velocities_rad_s"] = v
        out["warm_start"] = traj
    elif use == "deviation_bound":
        if source_deviation_cm is None:
            raise InvalidInputError("deviation_bound needs the source's measured deviation")
        out["max_deviation_m"] = float(source_deviation_cm) / 100.0
        out["warm_start"] = traj
    else:
        raise InvalidInputError(f"unknown source use {use!r}; valid: {', '.join(SOURCE_USES)}")
    return out
