"""Suite configuration: task generators, method entries (with options, sweeps and sources), constraint sets.

A suite file is TOML::

    name = "irb6"
    constraint_sets = ["torque", "torque+speed"]   # the sets jobs are made in (and compared in)

    [settings]
    timeout_s = 600            # per job [s]; a job past it is a row with status "timeout"
    memory_limit_mb = 4000     # per job executor (address space) [MiB]; past it the job is "crashed"
    store_trajectories = false # keep every job's trajectory in the store (large)

    [[generators]]             # one or more; every generator gives n_tasks tasks
    name = "irb6-joint"
    robot = "irb6"
    seed = 1
    n_tasks = 60
    n_points = [3, 6]          # an integer, or [min, max] drawn per task
    movel_fraction = 0.5       # fraction of segments asked as MOVEL (the rest MOVEA)
    space = "joint"            # "joint" (q_rad points) or "cartesian" (poses, solved by IK in each job)

    [[methods]]                # one entry per method variant of the table
    key = "ap_listing"         # the name the report uses
    method = "ap"              # registry name (trajopt methods)
    options = { variant = "listing" }
    # constraint_sets = ["torque"]      # default: the suite's (those the method enforces)
    # sweep = { epsilon = [0.0, 0.5, 1.0] }  # one job per value (an option sweep)
    # source = "ap_listing"              # a derived entry: the source entry's job of the same task
    # use = "retime"                     # retime | warm_start | via_speeds | deviation_bound
    # optimum = true                     # this entry's jobs are T* of their task and constraint set

A method that enforces none of the suite's sets (ILA: ``speed+acceleration``) runs once in its own set and is
compared in that set's comparison set (``torque+speed``), as the table's rows are.
"""

from __future__ import annotations

import itertools
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...core.errors import InvalidInputError, fmt_number
from ...core.result import ConstraintSet

USES = ("retime", "warm_start", "via_speeds", "deviation_bound")
SPACES = ("joint", "cartesian")
TOP_KEYS = {"name", "description", "constraint_sets", "settings", "generators", "methods"}
SETTINGS_KEYS = {"timeout_s", "memory_limit_mb", "store_trajectories"}
# beyond these a value is a mistake: 1e300 s and 1e18 MiB overflowed the job executor (every job "crashed", exit 0),
# and 1e15 draws per point made the generator run for days before refusing an impossible bound
MAX_TIMEOUT_S = 7.0 * 24 * 3600  # [s] a week per job
MAX_MEMORY_LIMIT_MB = 16 * 1024 * 1024  # [MiB] 16 TiB
MAX_DRAWS = 1_000_000  # configurations per via point (10,000 by default)
GENERATOR_KEYS = {"name", "robot", "seed", "n_tasks", "n_points", "movel_fraction", "space", "margin",
                  "min_hand_distance_m", "max_gravity_ratio", "max_draws", "obstacles", "obstacle_radius_m"}
METHOD_KEYS = {"key", "method", "options", "constraint_sets", "sweep", "source", "use", "optimum"}
# method keys and generator names label jobs, task names, report rows and file names: no separators, not empty
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")
MAX_TASKS_PER_GENERATOR = 10_000  # a suite of 10,000 tasks x a dozen methods is already weeks of compute here
MAX_GENERATED_POINTS = 200  # via points per generated task at most (1e30 reached numpy as an int64 overflow)


@dataclass(frozen=True)
class Settings:
    """Run settings of a suite.

    Attributes:
        timeout_s: wall-time limit of one job [s] (its source included); past it the job is a ``timeout`` row.
        memory_limit_mb: address-space limit of the process running a job [MiB]; a job past it is ``crashed``.
        store_trajectories: keep each job's trajectory (compressed) in the store.
    """

    timeout_s: float = 600.0
    memory_limit_mb: int = 4000
    store_trajectories: bool = False


@dataclass(frozen=True)
class GeneratorConfig:
    """A seeded random task generator (see :func:`trajopt.bench.suite.generators.generate_tasks`).

    Attributes:
        name: generator name; tasks are called ``<name>-<index>``.
        robot: robot name (``trajopt.core.robots.make_robot``).
        seed: seed of the ``numpy.random.Generator`` the tasks are drawn from.
        n_tasks: number of tasks.
        n_points: (min, max) via points per task, drawn uniformly per task.
        movel_fraction: probability that a segment is asked as MOVEL (else MOVEA).
        space: ``joint`` (points given as joint vectors) or ``cartesian`` (hand poses, IK in each job).
        margin: fraction of each joint range kept free at both ends when drawing configurations.
        min_hand_distance_m: smallest distance between consecutive hand positions [m].
        max_gravity_ratio: largest |gravity torque| / torque limit at rest of any motor at a via point.
        max_draws: configurations drawn per via point (and placements per obstacle) before the generator gives up
            (an error).
        obstacles: spheres per task (improvement 4 of ``ap_plus``; 0: none, and no extra draws, so the tasks of a
            generator without them are unchanged). Each lies across the straight line of a random segment's hand
            positions and keeps every via point's hand ``OBSTACLE_POINT_CLEARANCE_M`` out of it
            (:func:`trajopt.bench.suite.generators.draw_obstacle`).
        obstacle_radius_m: (min, max) radius [m] of the spheres, drawn uniformly.
    """

    name: str
    robot: str = "irb6"
    seed: int = 0
    n_tasks: int = 10
    n_points: tuple[int, int] = (3, 5)
    movel_fraction: float = 0.5
    space: str = "joint"
    margin: float = 0.1
    min_hand_distance_m: float = 0.2
    max_gravity_ratio: float = 0.8
    max_draws: int = 10000
    obstacles: int = 0
    obstacle_radius_m: tuple[float, float] = (0.05, 0.15)

    def __post_init__(self):
        where = f"generator {self.name!r}"
        lo, hi = self.n_points
        if not (2 <= lo <= hi <= MAX_GENERATED_POINTS):
            raise InvalidInputError(f"{where}: n_points must be in [2, {MAX_GENERATED_POINTS}] (and min <= max), got "
                                    f"{self.n_points!r:.60}")
        if not NAME_PATTERN.fullmatch(self.name):
            raise InvalidInputError(f"{where}: a generator name must be letters, digits and _ . + - (not starting "
                                    "with a sign or a dot), since it names the tasks")
        if not 1 <= self.n_tasks <= MAX_TASKS_PER_GENERATOR:
            raise InvalidInputError(f"{where}: n_tasks must be in [1, {MAX_TASKS_PER_GENERATOR}], got {self.n_tasks}; "
                                    "split a larger campaign into several generators or suites")
        if self.seed < 0:
            raise InvalidInputError(f"{where}: seed must be >= 0 (a numpy.random seed), got {self.seed}")
        if not 0.0 <= self.movel_fraction <= 1.0:
            raise InvalidInputError(f"{where}: movel_fraction must be in [0, 1], got {self.movel_fraction}")
        if self.space not in SPACES:
            raise InvalidInputError(f"{where}: space must be one of {', '.join(SPACES)}, got {self.space!r}")
        if not 0.0 <= self.margin < 0.5:
            raise InvalidInputError(f"{where}: margin must be in [0, 0.5), got {self.margin}")
        if not (math.isfinite(self.min_hand_distance_m) and self.min_hand_distance_m >= 0.0):
            raise InvalidInputError(f"{where}: min_hand_distance_m must be >= 0, got {self.min_hand_distance_m}")
        if not self.max_gravity_ratio > 0.0:
            raise InvalidInputError(f"{where}: max_gravity_ratio must be > 0, got {self.max_gravity_ratio}")
        if self.obstacles < 0:
            raise InvalidInputError(f"{where}: obstacles must be >= 0 (spheres per task), got {self.obstacles}")
        r_lo, r_hi = self.obstacle_radius_m
        if not (math.isfinite(r_hi) and 0.0 < r_lo <= r_hi):
            raise InvalidInputError(f"{where}: obstacle_radius_m must be [min, max] with 0 < min <= max [m], got "
                                    f"{list(self.obstacle_radius_m)}")


@dataclass(frozen=True)
class MethodEntry:
    """One method variant of a suite.

    Attributes:
        key: the entry's name (report rows, job labels).
        method: registry name of the method.
        options: option values (names as ``trajopt methods`` lists them; plain TOML values).
        constraint_sets: sets to run in (None: the suite's).
        sweep: option name -> values; one job per combination (an option sweep).
        source: key of the entry this one is derived from (its job of the same task and set).
        use: how the source feeds this entry: ``retime`` (re-time its path), ``warm_start``, ``via_speeds``
            (impose its via-point joint speeds), ``deviation_bound`` (bound the hand's deviation by the
            source's measured maximum deviation, warm-started from it).
        optimum: the entry's jobs are T* of their task and comparison set.
    """

    key: str
    method: str
    options: Mapping[str, Any] = field(default_factory=dict)
    constraint_sets: tuple[str, ...] | None = None
    sweep: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)
    source: str | None = None
    use: str | None = None
    optimum: bool = False

    def __post_init__(self):
        if not NAME_PATTERN.fullmatch(self.key):
            raise InvalidInputError(f"method entry {self.key!r}: a key must be letters, digits and _ . + - (not "
                                    "starting with a sign or a dot), since it names report rows and files")
        if (self.source is None) != (self.use is None):
            raise InvalidInputError(f"method entry {self.key!r}: give source and use together (use: "
                                    f"{', '.join(USES)})")
        if self.use is not None and self.use not in USES:
            raise InvalidInputError(f"method entry {self.key!r}: use must be one of {', '.join(USES)}, got "
                                    f"{self.use!r}")

    def variants(self) -> list[dict[str, Any]]:
        """The swept option values of each job of this entry (one empty dict without a sweep)."""
        if not self.sweep:
            return [{}]
        names = sorted(self.sweep)
        return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(self.sweep[n] for n in names))]


@dataclass(frozen=True)
class SuiteConfig:
    """A suite: generators, method entries, constraint sets and settings (see the module docstring).

    Attributes:
        name: suite name.
        generators: the task generators.
        methods: the method entries (sources before the entries derived from them).
        constraint_sets: the sets jobs are made in.
        settings: run settings.
        description: free text (shown in the report).
        tasks: explicit tasks (``Task`` objects) besides the generated ones (the epsilon sweep's thesis task).
    """

    name: str
    generators: tuple[GeneratorConfig, ...]
    methods: tuple[MethodEntry, ...]
    constraint_sets: tuple[str, ...] = ("torque",)
    settings: Settings = Settings()
    description: str = ""
    tasks: tuple[Any, ...] = ()

    def __post_init__(self):
        keys = [m.key for m in self.methods]
        dup = sorted({k for k in keys if keys.count(k) > 1})
        if dup:
            raise InvalidInputError(f"suite {self.name!r}: method keys must be unique, repeated: {', '.join(dup)}")
        seen: set[str] = set()
        for m in self.methods:
            if m.source is not None and m.source not in seen:
                raise InvalidInputError(f"suite {self.name!r}: method entry {m.key!r} names source {m.source!r}, "
                                        "which is not an earlier entry")
            seen.add(m.key)
        for cs in self.constraint_sets:
            ConstraintSet(cs)
        if not self.generators and not self.tasks:
            raise InvalidInputError(f"suite {self.name!r}: no [[generators]] (no task to run)")
        names = [g.name for g in self.generators]
        if len(set(names)) != len(names):
            raise InvalidInputError(f"suite {self.name!r}: generator names must be unique")

    def entry(self, key: str) -> MethodEntry:
        """The method entry called ``key``."""
        for m in self.methods:
            if m.key == key:
                return m
        raise InvalidInputError(f"suite {self.name!r} has no method entry {key!r}")

    @classmethod
    def from_toml(cls, path: str | Path) -> SuiteConfig:
        """Read a suite file; every problem is an InvalidInputError naming the file and the key."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise InvalidInputError(f"cannot read suite file {path}: {exc}") from None
        return cls.from_dict(data, where=str(path), default_name=path.stem)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "suite", default_name: str = "suite") -> SuiteConfig:
        """Build from the TOML's tables (checking names and types; options are checked by the registry)."""
        _unknown(where, "", data, TOP_KEYS)
        sets = tuple(_str_list(where, "constraint_sets", data.get("constraint_sets", ["torque"])))
        if not sets:
            raise InvalidInputError(f"{where}: constraint_sets is empty; give at least one of "
                                    f"{', '.join(c.value for c in ConstraintSet)} (or leave it out: torque)")
        for cs in sets:
            if cs not in {c.value for c in ConstraintSet}:
                raise InvalidInputError(f"{where}: constraint_sets: unknown set {cs!r}; valid: "
                                        f"{', '.join(c.value for c in ConstraintSet)}")
        s = data.get("settings", {})
        _table(where, "settings", s)
        _unknown(where, "settings.", s, SETTINGS_KEYS)
        timeout_s = _num(where, "settings.timeout_s", s.get("timeout_s", 600.0), lo=0.0, hi=MAX_TIMEOUT_S)
        if timeout_s <= 0.0:
            raise InvalidInputError(f"{where}: settings.timeout_s must be > 0 s (a job's wall-time limit), got "
                                    f"{s.get('timeout_s')!r}")
        settings = Settings(timeout_s=timeout_s,
                            memory_limit_mb=int(_num(where, "settings.memory_limit_mb", s.get("memory_limit_mb", 4000),
                                                     lo=100, hi=MAX_MEMORY_LIMIT_MB)),
                            store_trajectories=_bool(where, "settings.store_trajectories",
                                                     s.get("store_trajectories", False)))
        for part in ("generators", "methods"):
            if not isinstance(data.get(part, []), list):
                raise InvalidInputError(f"{where}: {part} must be an array of tables ([[{part}]] entries), got "
                                        f"{data.get(part)!r:.40}")
        gens = []
        for k, g in enumerate(data.get("generators", [])):
            label = f"generators[{k}]"
            _table(where, label, g)
            _unknown(where, label + ".", g, GENERATOR_KEYS)
            n_points = g.get("n_points", [3, 5])
            if isinstance(n_points, int) and not isinstance(n_points, bool):
                n_points = [n_points, n_points]
            if not (isinstance(n_points, list) and len(n_points) == 2 and all(
                    isinstance(x, int) and not isinstance(x, bool) for x in n_points)):
                raise InvalidInputError(f"{where}: {label}.n_points must be an integer or [min, max], got "
                                        f"{n_points!r:.60}")
            if "obstacle_radius_m" in g and not g.get("obstacles"):
                raise InvalidInputError(f"{where}: {label}.obstacle_radius_m is given but obstacles is "
                                        f"{g.get('obstacles', 0)!r}; set obstacles (spheres per task) or remove it")
            gens.append(GeneratorConfig(
                name=_text(where, label + ".name", g.get("name", f"gen{k}")),
                robot=_text(where, label + ".robot", g.get("robot", "irb6")),
                seed=_seed(where, label + ".seed", g.get("seed", 0)),
                n_tasks=int(_num(where, label + ".n_tasks", g.get("n_tasks", 10), integer=True)),
                n_points=(n_points[0], n_points[1]),
                movel_fraction=_num(where, label + ".movel_fraction", g.get("movel_fraction", 0.5)),
                space=_text(where, label + ".space", g.get("space", "joint")),
                margin=_num(where, label + ".margin", g.get("margin", 0.1)),
                min_hand_distance_m=_num(where, label + ".min_hand_distance_m", g.get("min_hand_distance_m", 0.2)),
                max_gravity_ratio=_num(where, label + ".max_gravity_ratio", g.get("max_gravity_ratio", 0.8)),
                max_draws=int(_num(where, label + ".max_draws", g.get("max_draws", 10000), integer=True, lo=1,
                                   hi=MAX_DRAWS)),
                obstacles=int(_num(where, label + ".obstacles", g.get("obstacles", 0), integer=True, lo=0)),
                obstacle_radius_m=_radius_range(where, label + ".obstacle_radius_m",
                                                g.get("obstacle_radius_m", [0.05, 0.15]))))
        methods = []
        for k, m in enumerate(data.get("methods", [])):
            label = f"methods[{k}]"
            _table(where, label, m)
            _unknown(where, label + ".", m, METHOD_KEYS)
            if "key" not in m or "method" not in m:
                raise InvalidInputError(f"{where}: {label} needs key and method")
            options = m.get("options", {})
            _table(where, label + ".options", options)
            sweep = m.get("sweep", {})
            _table(where, label + ".sweep", sweep)
            for name, values in sweep.items():
                if not isinstance(values, list) or not values:
                    raise InvalidInputError(f"{where}: {label}.sweep.{name} must be a non-empty list of values")
                if name in options:  # one of the two would silently win
                    raise InvalidInputError(f"{where}: {label} gives {name} in both options and sweep; give it once")
            cs = m.get("constraint_sets")
            for ref in ("source", "use"):
                if ref in m and not isinstance(m[ref], str):
                    raise InvalidInputError(f"{where}: {label}.{ref} must be a string, got {m[ref]!r:.40}")
            methods.append(MethodEntry(
                key=_text(where, label + ".key", m["key"]), method=_text(where, label + ".method", m["method"]),
                options=dict(options),
                constraint_sets=None if cs is None else tuple(_str_list(where, label + ".constraint_sets", cs)),
                sweep={n: tuple(v) for n, v in sweep.items()}, source=m.get("source"), use=m.get("use"),
                optimum=_bool(where, label + ".optimum", m.get("optimum", False))))
        if not methods:
            raise InvalidInputError(f"{where}: no [[methods]] entry")
        return cls(name=_text(where, "name", data.get("name", default_name)), generators=tuple(gens),
                   methods=tuple(methods), constraint_sets=sets, settings=settings,
                   description=_text(where, "description", data.get("description", "")))


def _radius_range(where: str, label: str, value: Any) -> tuple[float, float]:
    """[min, max] radii [m] (or one number for both) of a generator's obstacles."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        value = [value, value]
    if not (isinstance(value, list) and len(value) == 2):
        raise InvalidInputError(f"{where}: {label} must be a radius [m] or [min, max], got {value!r}")
    lo = _num(where, label + "[0]", value[0], lo=0.0)
    return lo, _num(where, label + "[1]", value[1], lo=lo)


def _unknown(where: str, prefix: str, table: Mapping, valid: set[str]) -> None:
    unknown = sorted(set(table) - valid)
    if unknown:
        raise InvalidInputError(f"{where}: unknown key {prefix}{unknown[0]}; valid: {', '.join(sorted(valid))}")


def _table(where: str, label: str, value: Any) -> None:
    if not isinstance(value, Mapping):
        raise InvalidInputError(f"{where}: {label} must be a table, got {value!r}")


def _str_list(where: str, label: str, value: Any) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise InvalidInputError(f"{where}: {label} must be a list of strings, got {value!r}")
    return list(value)


def _bool(where: str, label: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise InvalidInputError(f"{where}: {label} must be true or false, got {value!r}")
    return value


def _text(where: str, label: str, value: Any) -> str:
    """A text of the suite file (a name, a key, a method), not a number or a table made into one."""
    if not isinstance(value, str):
        raise InvalidInputError(f"{where}: {label} must be a text (in quotes), got {fmt_number(value)}"[:200])
    return value


def _seed(where: str, label: str, value: Any) -> int:
    """A generator's seed: an integer >= 0 as written (1e30 is a float, not a seed)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidInputError(f"{where}: {label} must be an integer >= 0 (a numpy.random seed), got "
                                f"{fmt_number(value)}"[:200])
    return int(_num(where, label, value, integer=True, lo=0))


def _num(where: str, label: str, value: Any, *, integer: bool = False, lo: float | None = None,
         hi: float | None = None) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok and integer:
        ok = float(value).is_integer()
    if not ok:
        raise InvalidInputError(f"{where}: {label} must be a finite {'integer' if integer else 'number'}, got "
                                f"{value!r}")
    if lo is not None and value < lo:
        raise InvalidInputError(f"{where}: {label} must be >= {lo:g}, got {value!r}")
    if hi is not None and value > hi:
        raise InvalidInputError(f"{where}: {label} must be <= {fmt_number(hi)}, got {fmt_number(value)}")
    return float(value)
