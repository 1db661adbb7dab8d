"""Jobs: one (task, method entry, option values, constraint set); their keys; running and measuring one.

A job's key is the SHA-256 (first 20 hex digits) of its inputs as canonical JSON: the package version, the
robot, the task (every point exactly, its command), the method, its option values, the constraint set, and for
a derived job its use and its source job's key. The same inputs give the same key on any machine.

**Derived jobs** (TOPP-RA on AP's path, CasADi at AP's deviation, ...) run their source inside the same job:
the source is computed again (it is deterministic) rather than read from the store, so that a job is
self-contained (any worker, any order, no wait on another job) at the price of the source's compute time,
which for the sources of the default suites (AP, ILA: well under a second) is small. The source's result is
validated as its own job is, and the derived job's row carries only the derived method's compute time.

Every job's row is measured with the shared validator in its result's ``constraint_set.comparison_set``:
verdict, ``duration_feasible_s`` (:func:`trajopt.core.validation.feasible_duration_s`), peak ratios and the
hand's maximum deviation. T* and ``ratio_to_optimum`` are joined at export time (:mod:`.store`).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import traceback
import zlib
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ...core.errors import InvalidInputError, TrajoptError
from ...core.result import ConstraintSet
from .config import MethodEntry, SuiteConfig
from .generators import GeneratedTask, generate_tasks, task_from_dict, task_to_dict

KEY_DIGITS = 20
# statuses a row can have besides trajopt.core.result.Status's
RUNNER_STATUSES = ("timeout", "crashed", "source_failed")
PROBE_DEVIATION_M = 0.01  # [m] the bound a ``deviation_bound`` entry's options are checked with before any run


def package_version() -> str:
    """The version of the package (part of every job key)."""
    from ... import __version__

    return __version__


def _plain(value: Any) -> Any:
    """A JSON-able copy of an option value (floats exact)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in sorted(value.items())}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclass(frozen=True)
class Job:
    """One unit of work.

    Attributes:
        key: hash of the inputs (see the module docstring).
        robot: robot name.
        task_id: the task's id.
        task: the task as plain data (:func:`~.generators.task_to_dict`).
        entry: the method entry's key.
        method: registry name.
        options: option values (the entry's and the sweep's).
        constraint_set: the set the method runs in.
        variant: the swept values as text (``epsilon=0.1``), empty without a sweep.
        optimum: T* of its task and comparison set.
        source: the source job (derived jobs), as a Job.
        use: how the source is used.
        n_points: via points of the task.
    """

    key: str
    robot: str
    task_id: str
    task: dict[str, Any]
    entry: str
    method: str
    options: dict[str, Any]
    constraint_set: str
    variant: str = ""
    optimum: bool = False
    source: Job | None = None
    use: str | None = None
    n_points: int = 0

    @property
    def compared_in(self) -> str:
        """The constraint set the job's row is validated and ratioed in."""
        return ConstraintSet(self.constraint_set).comparison_set.value

    def to_dict(self) -> dict[str, Any]:
        """The job as plain data (what is sent to a worker)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Job:
        """The inverse of :meth:`to_dict`."""
        d = dict(d)
        if d.get("source") is not None:
            d["source"] = cls.from_dict(d["source"])
        return cls(**d)


def job_key(robot: str, task: dict, method: str, options: dict, constraint_set: str, source_key: str | None,
            use: str | None) -> str:
    """The key of a job: SHA-256 of its inputs and the package version, first KEY_DIGITS hex digits."""
    payload = {"version": package_version(), "robot": robot, "points": task["points"], "method": method,
               "options": _plain(options), "constraint_set": constraint_set, "source": source_key, "use": use}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_DIGITS]


def _sets_of(entry: MethodEntry, suite_sets: tuple[str, ...]) -> list[str]:
    from ..registry import get_method

    spec = get_method(entry.method)
    enforced = [c.value for c in spec.constraint_sets]
    wanted = list(entry.constraint_sets) if entry.constraint_sets is not None else list(suite_sets)
    if "constraint_set" in entry.options:
        wanted = [str(entry.options["constraint_set"])]
    known = {c.value for c in ConstraintSet}
    unknown = [c for c in wanted if c not in known]
    if unknown:
        raise InvalidInputError(f"method entry {entry.key!r}: unknown constraint set {unknown[0]!r:.40}; valid sets: "
                                f"{', '.join(sorted(known))}")
    sets = [c for c in wanted if c in enforced]
    if not sets:  # e.g. ILA (speed+acceleration): its own set, if it is compared in one of the wanted sets
        sets = [c for c in enforced if ConstraintSet(c).comparison_set.value in wanted]
    if not sets:
        raise InvalidInputError(f"method entry {entry.key!r}: {entry.method} enforces "
                                f"{', '.join(enforced)}, none of the sets {', '.join(wanted)}")
    return sets


def _variant_label(values: dict[str, Any]) -> str:
    return ",".join(f"{k}={v}" for k, v in sorted(values.items()))


def generated_tasks(config: SuiteConfig) -> list[GeneratedTask]:
    """Every task of the suite: the explicit ones, then each generator's, from its own seeded Generator."""
    from ...core.robots import make_robot

    tasks = [GeneratedTask(t.name, t.robot, t, 0, "explicit") for t in config.tasks]
    robots: dict[str, Any] = {}
    for g in config.generators:
        robot = robots.setdefault(g.robot, make_robot(g.robot))
        tasks.extend(generate_tasks(robot, np.random.default_rng(g.seed), g))
    ids = [t.task_id for t in tasks]
    if len(set(ids)) != len(ids):
        raise InvalidInputError(f"suite {config.name!r}: task names repeat; give explicit tasks distinct names")
    return tasks


def expand_jobs(config: SuiteConfig, tasks: list[GeneratedTask] | None = None, *,
                check_options: bool = True) -> list[Job]:
    """Every job of the suite, sources before the jobs derived from them.

    Args:
        config: the suite.
        tasks: the suite's tasks (default: :func:`generated_tasks`).
        check_options: build each entry's options once through the registry, so that a wrong option name or
            value is an InvalidInputError before anything runs (the sweep turns it off to keep a bad value
            as a row with its error).
    """
    from ..registry import get_method

    tasks = generated_tasks(config) if tasks is None else tasks
    if check_options:
        for entry in config.methods:
            spec = get_method(entry.method)
            # a ``deviation_bound`` entry gets its bound from its source's result at run time: checked with a
            # placeholder bound, so that options needing one (``local_deviation_margins``) are checked too
            bound = {"max_deviation_m": PROBE_DEVIATION_M} if entry.use == "deviation_bound" else {}
            needed = {"deviation_bound": "max_deviation_m", "retime": "reference_trajectory",
                      "warm_start": "warm_start", "via_speeds": "via_velocities_rad_s"}.get(entry.use or "")
            fields = {f.name for f in spec.option_fields()}
            if needed is not None and needed not in fields:  # (named the internal option the use sets)
                from ..registry import methods_with_option

                raise InvalidInputError(f"method entry {entry.key!r}: use = {entry.use!r} needs a method taking "
                                        f"{needed} ({', '.join(methods_with_option(needed))}), not {entry.method!r}")
            if entry.options.get("warm_first_solve") is True and entry.use != "warm_start":
                raise InvalidInputError(f"method entry {entry.key!r}: warm_first_solve = true needs a warm start: give "
                                        "it a source and use = 'warm_start', or drop the option")
            for values in entry.variants():
                spec.make_options({**entry.options, **values, **bound})
    jobs: list[Job] = []
    for gt in tasks:
        data = task_to_dict(gt.task)
        by_entry: dict[str, dict[str, list[Job]]] = {}
        for entry in config.methods:
            per_set: dict[str, list[Job]] = {}
            for cs in _sets_of(entry, config.constraint_sets):
                sources: list[Job | None] = [None]
                if entry.source is not None:
                    src_sets = by_entry.get(entry.source, {})
                    cs_cmp = ConstraintSet(cs).comparison_set.value
                    sources = list(src_sets.get(cs) or src_sets.get(cs_cmp) or next(iter(src_sets.values()), []))
                    if not sources:
                        continue
                for src in sources:
                    for values in entry.variants():
                        options = {**entry.options, **values, "constraint_set": cs}
                        key = job_key(gt.robot, data, entry.method, options, cs,
                                      src.key if src is not None else None, entry.use)
                        label = _variant_label(values) or (src.variant if src is not None else "")
                        job = Job(key, gt.robot, gt.task_id, data, entry.key, entry.method, options, cs, label,
                                  entry.optimum, src, entry.use, len(gt.task.points))
                        per_set.setdefault(cs, []).append(job)
                        jobs.append(job)
            by_entry[entry.key] = per_set
    return jobs


# ------------------------------------------------------------------------------------------- running one job
_ROBOTS: dict[str, Any] = {}


def _robot(name: str):
    from ...core.robots import make_robot

    if name not in _ROBOTS:
        _ROBOTS[name] = make_robot(name)
    return _ROBOTS[name]


@dataclass
class Measured:
    """A job's result and its validation (kept in memory for a derived job's use)."""

    result: Any
    row: dict[str, Any] = field(default_factory=dict)


def _measure(robot, res) -> dict[str, Any]:
    from ...core.validation import feasible_duration_s, validate

    row: dict[str, Any] = {"status": res.status.value, "message": res.message,
                           "compute_time_s": res.compute_time_s, "compared_in": res.constraint_set.comparison_set.value}
    row |= _resolution(res.diagnostics)
    if not res.planned or res.trajectory is None:  # validation_failed: measured too (its trajectory is kept)
        return row
    cs = res.constraint_set.comparison_set
    rep = res.validation  # the method boundary's check, when it was made in this set
    if rep is None or rep.constraint_set is not cs:
        rep = validate(res.trajectory, robot, res.via_points_q, constraint_set=cs, require_via=res.visits_via_points,
                       obstacles=res.obstacles)
    row |= {"verdict": "pass" if rep.passed else "fail", "duration_s": res.duration_s,
            "duration_feasible_s": feasible_duration_s(res.trajectory, robot, constraint_set=cs, report=rep),
            "max_deviation_cm": rep.max_deviation_cm, "peak_torque_ratio": float(np.max(rep.peak_torque_ratio)),
            "peak_speed_ratio": float(np.max(rep.peak_speed_ratio)),
            "failures": "; ".join(rep.failures)[:500]}
    return row


def _resolution(diagnostics: Any) -> dict[str, Any]:
    """A transcription's resolution (CasADi's diagnostics): nodes per phase of the reported solve, N-to-2N gap.

    The gap is None for a single solve (nothing to compare it with); both are absent for the other methods.
    """
    nodes = getattr(diagnostics, "n_nodes_per_phase", None)
    if nodes is None:
        return {}
    gap = float(getattr(diagnostics, "gap", math.nan))
    return {"nodes_per_phase": int(nodes), "resolution_gap": gap if math.isfinite(gap) else None}


def _options_for(job: Job, src: Measured | None) -> dict[str, Any]:
    from ..sources import derived_options

    if src is None or job.use is None:
        return dict(job.options)
    deviation = src.row.get("max_deviation_cm") if job.use == "deviation_bound" else None
    return derived_options(dict(job.options), job.use, src.result, source_deviation_cm=deviation)


def _run(job: Job) -> Measured:
    from ..registry import get_method

    robot = _robot(job.robot)
    task = task_from_dict(job.task)
    src = None
    if job.source is not None:
        src = _run(job.source)
        if not src.result.ok or src.result.trajectory is None:
            return Measured(None, {"status": "source_failed", "compared_in": job.compared_in,
                                   "message": f"source {job.source.entry} ({job.source.key}): "
                                              f"{src.row['status']}: {src.row.get('message', '')}"[:1000]})
        if job.use == "deviation_bound" and not math.isfinite(src.row.get("max_deviation_cm", math.nan)):
            return Measured(None, {"status": "source_failed", "compared_in": job.compared_in,
                                   "message": f"source {job.source.entry}: no measured deviation"})
    spec = get_method(job.method)
    res = spec.run(robot, task, spec.make_options(_options_for(job, src)))
    return Measured(res, _measure(robot, res))


def run_job(job_data: dict[str, Any], store_trajectory: bool = False) -> dict[str, Any]:
    """Run one job (plain data in, a plain row out); every failure is a row with its status and message."""
    t0 = time.perf_counter()
    job = Job.from_dict(job_data)
    try:
        m = _run(job)
        row = dict(m.row)
        if store_trajectory and m.result is not None and m.result.ok and m.result.trajectory is not None:
            row["trajectory"] = trajectory_to_bytes(m.result.trajectory)
        if m.result is not None and m.result.options is not None and hasattr(m.result.options, "epsilon"):
            row["epsilon"] = float(m.result.options.epsilon)
    except InvalidInputError as exc:
        row = {"status": "invalid_input", "message": str(exc)[:1000], "compared_in": job.compared_in}
    except TrajoptError as exc:
        row = {"status": "solver_failed", "message": f"{type(exc).__name__}: {exc}"[:1000],
               "compared_in": job.compared_in}
    except MemoryError:
        row = {"status": "crashed", "message": "out of memory (the job's memory limit)", "compared_in": job.compared_in}
    except Exception as exc:  # a bug or a foreign library's error: kept as a row, never lost
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        what = "out of memory (the job's memory limit, settings.memory_limit_mb)" if _out_of_memory(exc) else \
            "unexpected error"
        row = {"status": "crashed", "message": f"{what}: {tb}"[:1000], "compared_in": job.compared_in}
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _out_of_memory(exc: BaseException) -> bool:
    """True for a library that could not load or allocate under the address-space limit (not a MemoryError).

    E.g. ``ImportError: libcasadi.so.3.7: failed to map segment from shared object`` at a 120 MiB limit.
    """
    text = str(exc).lower()
    return isinstance(exc, ImportError | OSError) and ("failed to map segment" in text
                                                       or "cannot allocate memory" in text)


def trajectory_to_bytes(traj) -> bytes:
    """A trajectory as compressed bytes (breakpoints, coefficients, via times; exact)."""
    import io

    buf = io.BytesIO()
    np.savez(buf, breakpoints_s=traj.breakpoints_s, coefficients=traj.coefficients, via_times_s=traj.via_times_s,
             continuity_order=np.array(traj.continuity_order))
    return zlib.compress(buf.getvalue())


def trajectory_from_bytes(data: bytes):
    """The inverse of :func:`trajectory_to_bytes`."""
    import io

    from ...core.trajectory import Trajectory

    z = np.load(io.BytesIO(zlib.decompress(data)))
    return Trajectory(z["breakpoints_s"], z["coefficients"], z["via_times_s"], int(z["continuity_order"]))
