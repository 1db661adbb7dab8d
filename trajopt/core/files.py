"""Atomic file output: a file is written under a temporary name in its folder, then renamed into place.

A reader (or a run killed half-way) never sees a half-written table, summary, trajectory or figure.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from .errors import InvalidInputError


def _process_umask() -> int:
    """The process's umask, read once at import.

    os.umask can only be read by setting it, which is not thread-safe: another thread creating a file in between
    would get mode 0666 (reproduce writes figures from a second thread).
    """
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _process_umask()


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it to ``path``, on error remove it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes the file private (0600); give it the mode a plain open() would
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def check_out_dir(out_dir: str | Path) -> Path:
    """Refuse an empty output path or one that is (or lies under) a file, before any work is done."""
    if str(out_dir).strip() == "":
        raise InvalidInputError("--out: give an output folder (got an empty path)")
    out = Path(out_dir)
    for parent in (out, *out.parents):
        if parent.exists() and not parent.is_dir():
            raise InvalidInputError(f"--out {out}: {parent} is a file, not a folder; choose another output folder")
    return out


def prepare_out_dir(out_dir: str | Path, owned: Iterable[str]) -> Path:
    """Check and create the output folder, and remove what an earlier run wrote there (the ``owned`` names).

    Files of the user's in the folder are left alone; so is everything not named in ``owned``, except the
    temporary files of an owned output left by a run killed mid-write. An owned name may be a file in a subfolder
    (``figures/path_ap_a.png``): the user's other files there are kept.
    """
    out = check_out_dir(out_dir)
    owned = tuple(owned)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInputError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    for name in owned:  # the temporary files of atomic_path (".NAME.XXXX.tmp..."), beside the name they were for
        p = out / name
        for leftover in p.parent.glob(f".{p.name}.*.tmp*") if p.parent.is_dir() else ():
            leftover.unlink()
    for name in owned:
        p = out / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()
    return out
