"""Reading a task file: one checker of its schema, whose messages name the file, the point and the key as written.

A task file is TOML::

    robot = "irb6"                      # or urdf = "arm.urdf" (relative to the file) with end_effector = "frame"
    [[points]]
    position_m = [0.715, 0.0, 0.85]     # with rpy_deg = [roll, pitch, yaw]
    rpy_deg = [0.0, 135.0, 0.0]
    command = "MOVEL"                   # MOVEA or MOVEL: the command that moves to this point
    [[points]]
    q_deg = [0.0, 97.4, 290.3, 72.8, -90.0, 90.0]   # or q_rad; one value per joint
    name = "P2"
    [[obstacles]]                       # optional: spheres the hand keeps out of (ap_plus plans around them)
    center_m = [0.9, 0.0, 1.3]
    radius_m = 0.1
    name = "post"

Every problem is an :class:`~trajopt.core.errors.InvalidInputError` with one line: the file, the point's number
(1-based) and name, the key as the user wrote it, and the value in the user's units, rounded.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from .errors import InvalidInputError, fmt_number, fmt_values
from .files import path_exists

TOP_KEYS = ("robot", "urdf", "end_effector", "points", "obstacles")
POINT_KEYS = ("position_m", "rpy_deg", "q_deg", "q_rad", "command", "name")
OBSTACLE_KEYS = ("center_m", "radius_m", "name")
MAX_FILE_BYTES = 10_000_000  # a task file larger than this is not a task file
MAX_ABS_VALUE = 1e6  # |number| above this in a point is refused (no pose or angle is that large)
COMMANDS = ("MOVEA", "MOVEL")


def read_task_text(path: Path) -> str:
    """The file's text, or a clear error (missing, a folder, too large, not UTF-8, binary)."""
    if not path_exists(path, "task file"):
        raise InvalidInputError(f"task file {path} does not exist")
    if path.is_dir():
        raise InvalidInputError(f"task file {path} is a folder; give a .toml file")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InvalidInputError(f"task file {path} has {size} bytes; a task file is a small TOML file")
        raw = path.read_bytes()
    except OSError as exc:
        raise InvalidInputError(f"cannot read task file {path}: {exc.strerror}") from None
    if b"\x00" in raw:
        raise InvalidInputError(f"task file {path} is a binary file, not TOML text")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidInputError(f"task file {path} is not UTF-8 text (byte {exc.start}); save it as UTF-8") from None


def parse_toml(path: Path, text: str) -> dict[str, Any]:
    """The TOML document, or the parser's message on one line."""
    if not text.strip():
        raise InvalidInputError(f"task file {path} is empty; it needs [[points]] tables (see trajopt plan --help)")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInputError(f"task file {path} is not valid TOML: {exc}") from None


def _numbers(where: str, key: str, value: Any, size: int | None) -> tuple[float, ...]:
    """A list of finite numbers as written (no booleans, no strings), of the given length."""
    if not isinstance(value, list):
        raise InvalidInputError(f"{where}: {key} must be a list of {size or 'joint'} numbers, got "
                                f"{fmt_number(value) if not isinstance(value, dict) else 'a table'}")
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float):
            shown = (f"'{v}'" if isinstance(v, str) else "a list" if isinstance(v, list)
                     else str(v).lower() if isinstance(v, bool) else fmt_number(v))
            raise InvalidInputError(f"{where}: {key} must hold numbers only, got {shown}")
    bad = [v for v in value if not math.isfinite(v) or abs(v) > MAX_ABS_VALUE]
    if bad:
        raise InvalidInputError(f"{where}: {key} holds {fmt_number(bad[0])}; give finite values below "
                                f"{MAX_ABS_VALUE:g} in magnitude")
    if size is not None and len(value) != size:
        raise InvalidInputError(f"{where}: {key} must have {size} values, got {len(value)}: {fmt_values(value)}")
    if not value:
        raise InvalidInputError(f"{where}: {key} is empty")
    return tuple(float(v) for v in value)


def _entry(path: Path, kind: str, k: int, entry: Any, keys, expected: str) -> tuple[str, str]:
    """(name, where) of the k-th ``kind`` table of a file: a table, its name text, no unknown key."""
    if not isinstance(entry, dict):
        raise InvalidInputError(f"{path}: {kind} {k}: each {kind} is {expected}, got {fmt_number(entry)}")
    name = entry.get("name", f"{kind} {k}")
    if not isinstance(name, str):
        raise InvalidInputError(f"{path}: {kind} {k}: name must be text, got {fmt_number(name)}")
    where = f"{path}: {kind} {k}" + (f" ({name})" if "name" in entry else "")
    unknown = sorted(set(entry) - set(keys))
    if unknown:
        raise InvalidInputError(f"{where}: unknown key {unknown[0]!r}; valid keys: {', '.join(keys)}")
    return name, where


def check_point(path: Path, k: int, entry: Any) -> dict[str, Any]:
    """One ``[[points]]`` entry checked: the keys, their types, exactly one way of giving the point."""
    name, where = _entry(path, "point", k, entry, POINT_KEYS, "a [[points]] table with q_deg (or q_rad) or "
                         "position_m and rpy_deg")
    given = [key for key in ("q_deg", "q_rad") if key in entry]
    cartesian = [key for key in ("position_m", "rpy_deg") if key in entry]
    if len(given) > 1 or (given and cartesian):
        raise InvalidInputError(f"{where}: give the point one way only, got {' and '.join(given + cartesian)}")
    if not given and len(cartesian) < 2:
        missing = "rpy_deg" if cartesian == ["position_m"] else "position_m" if cartesian else "q_deg or position_m"
        raise InvalidInputError(f"{where}: missing {missing} (a point is q_deg, q_rad, or position_m with rpy_deg)")
    command = entry.get("command", "MOVEL")
    if not isinstance(command, str) or command.upper() not in COMMANDS:
        raise InvalidInputError(f"{where}: unknown command {fmt_number(command)}; valid: MOVEA, MOVEL")
    out: dict[str, Any] = {"name": name, "command": command.upper(), "where": where}
    if given:
        key = given[0]
        values = _numbers(where, key, entry[key], None)
        out["q_key"] = key
        out["q_rad"] = tuple(math.radians(v) for v in values) if key == "q_deg" else values
    else:
        out["position_m"] = _numbers(where, "position_m", entry["position_m"], 3)
        out["rpy_deg"] = _numbers(where, "rpy_deg", entry["rpy_deg"], 3)
    return out


def check_obstacles(path: Path, data: dict[str, Any]) -> list[dict[str, Any]]:
    """The ``[[obstacles]]`` entries checked: (center_m, radius_m, name) of each, in the file's order."""
    raw = data.get("obstacles", [])
    if not isinstance(raw, list):
        got = ("one [obstacles] table: write [[obstacles]], with double brackets, once per sphere"
               if isinstance(raw, dict) else f"{fmt_number(raw)}"[:60])
        raise InvalidInputError(f"{path}: obstacles must be [[obstacles]] tables, got {got}")
    out = []
    for k, entry in enumerate(raw, start=1):
        name, where = _entry(path, "obstacle", k, entry, OBSTACLE_KEYS,
                             "an [[obstacles]] table with center_m and radius_m")
        for key in ("center_m", "radius_m"):
            if key not in entry:
                raise InvalidInputError(f"{where}: missing {key} (an obstacle is a sphere: center_m = [x, y, z] and "
                                        "radius_m)")
        center = _numbers(where, "center_m", entry["center_m"], 3)
        r = entry["radius_m"]
        if isinstance(r, bool) or not isinstance(r, int | float):
            raise InvalidInputError(f"{where}: radius_m must be a number [m], got "
                                    f"{repr(r) if isinstance(r, str) else fmt_number(r)}")
        if not (math.isfinite(r) and 0.0 < r <= MAX_ABS_VALUE):
            raise InvalidInputError(f"{where}: radius_m must be a finite distance > 0 [m], got {fmt_number(r)}")
        out.append({"center_m": center, "radius_m": float(r), "name": name})
    return out


def check_top(path: Path, data: dict[str, Any]) -> tuple[str, str | None, str | None, list]:
    """The top-level keys checked: (robot name, URDF path or None, end effector or None, raw points)."""
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise InvalidInputError(f"{path}: unknown key {unknown[0]!r}; valid keys: {', '.join(TOP_KEYS)}")
    for key in ("robot", "urdf", "end_effector"):
        if key in data and not isinstance(data[key], str):
            raise InvalidInputError(f"{path}: {key} must be text, got {fmt_number(data[key])}")
    urdf, end_effector = data.get("urdf"), data.get("end_effector")
    if urdf is not None:
        if end_effector is None:
            raise InvalidInputError(f'{path}: urdf = "{urdf}" needs end_effector = "frame name" (the hand frame)')
        urdf_path = Path(urdf) if Path(urdf).is_absolute() else path.parent / urdf
        robot = data.get("robot", urdf_path.stem)
        urdf = str(urdf_path)
    else:
        if end_effector is not None:
            raise InvalidInputError(f'{path}: end_effector is only read with urdf = "path/to/arm.urdf"')
        from .robots import ROBOTS

        robot = data.get("robot", "irb6")
        if robot not in ROBOTS:
            raise InvalidInputError(f"{path}: unknown robot '{robot}'; valid: {', '.join(sorted(ROBOTS))}, or "
                                    'urdf = "path/to/arm.urdf" with end_effector')
    if "points" not in data:
        raise InvalidInputError(f"{path}: no [[points]] tables; a task needs at least two points")
    raw = data["points"]
    if not isinstance(raw, list):
        raise InvalidInputError(f"{path}: points must be [[points]] tables, got {fmt_number(raw)}")
    if len(raw) < 2:
        raise InvalidInputError(f"{path}: {len(raw)} point(s); a task needs at least two points")
    return robot, urdf, end_effector, raw
