"""Atomic file output: a file is written under a temporary name in its folder, then renamed into place.

A reader (or a run killed half-way) never sees a half-written table, summary, trajectory or figure. A run holds its
output folder (:func:`claim_out_dir`): a second run into the same folder at the same time is refused, since its
clean-up would delete the first run's files and temporaries and the two runs' files would mix.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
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
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    except OSError as exc:  # a read-only or full file system, a folder of another user's, one removed meanwhile
        if exc.errno in (errno.ENOSPC, errno.EIO):  # the command line's one line for a full or failing device
            raise
        raise InvalidInputError(f"cannot write {shown_path(path)}: {exc.strerror}; choose another output "
                                "folder") from None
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


def writable_folder(folder: str | Path) -> bool:
    """True when new files can be made in ``folder`` (write and search permission, a file system not read-only)."""
    return os.access(folder, os.W_OK | os.X_OK)


def path_exists(path: Path, what: str) -> bool:
    """``path.exists()``, with a path the system refuses (a name over 255 bytes, a path over 4096) one error.

    ``Path.exists`` answers False for a missing path but raises ``OSError`` (ENAMETOOLONG) for one too long.
    """
    try:
        return path.exists()
    except OSError as exc:
        raise InvalidInputError(f"{what} {shown_path(path)}: {exc.strerror}; choose a shorter path") from None


SHOWN_PATH_CHARS = 250  # a path longer than this is shown by its two ends in a message (one of 4096 would be 4096)


def shown_path(path: str | Path) -> str:
    """A path for a message: whole, or its two ends and its length when longer than ``SHOWN_PATH_CHARS``."""
    text = str(path)
    return text if len(text) <= SHOWN_PATH_CHARS else f"{text[:40]}...{text[-30:]} ({len(text)} characters)"


def check_out_dir(out_dir: str | Path) -> Path:
    """Refuse a bad output path before any work is done.

    Refused: an empty path, one too long for the system, one that is (or lies under) a file or a dangling symbolic
    link, and one whose nearest existing folder cannot be written.
    """
    if str(out_dir).strip() == "":
        raise InvalidInputError("--out: give an output folder (got an empty path)")
    out = Path(out_dir)
    for parent in (out, *out.parents):
        exists = path_exists(parent, "--out")
        if not exists and parent.is_symlink():  # the folder could not be made through it
            raise InvalidInputError(f"--out {out}: {parent} is a symbolic link to {os.readlink(parent)}, which does "
                                    "not exist; create it, or choose another output folder")
        if exists:
            if not parent.is_dir():
                raise InvalidInputError(f"--out {out}: {parent} is a file, not a folder; choose another output folder")
            # the nearest folder that exists must take new files (a read-only mount, another user's folder): found
            # before the work, not at the first write after it
            if not writable_folder(parent):
                raise InvalidInputError(f"--out {out}: {'the folder' if parent == out else parent} is not writable; "
                                        "choose another output folder")
            break
    return out


@contextlib.contextmanager
def locked_out_dir(out_dir: str | Path) -> Iterator[Path]:
    """Check and create the output folder and hold it for the block: another claim of it is refused.

    The lock is the folder's own (``flock`` on the folder, nothing written into it): it ends with the block, or with
    the process however it ends (SIGKILL included), so a killed run never leaves a folder locked. Two claims of one
    folder are refused in one process too (two threads writing into it).
    """
    out = check_out_dir(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    except OSError as exc:
        raise InvalidInputError(f"--out {shown_path(out)}: cannot create the folder ({exc.strerror})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise
            raise InvalidInputError(f"--out {shown_path(out)}: another trajopt run is writing into this folder; wait "
                                    "for it to end, or choose another folder") from None
        yield out
    finally:
        os.close(fd)  # the lock ends here


@contextlib.contextmanager
def claim_out_dir(out_dir: str | Path, owned: Iterable[str]) -> Iterator[Path]:
    """Hold the output folder for the block (:func:`locked_out_dir`) and first remove what an earlier run wrote.

    The ``owned`` names are removed (:func:`remove_owned`) under the lock, so never while another run writes them.
    """
    with locked_out_dir(out_dir) as out:
        remove_owned(out, owned)
        yield out


def remove_owned(out: Path, owned: Iterable[str]) -> None:
    """Remove what an earlier run wrote in the folder ``out`` (the ``owned`` names); call it holding the folder.

    Files of the user's in the folder are left alone; so is everything not named in ``owned``, except the
    temporary files of an owned output left by a run killed mid-write. An owned name may be a file in a subfolder
    (``figures/path_ap_a.png``): the user's other files there are kept.
    """
    owned = tuple(owned)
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
