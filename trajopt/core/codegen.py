"""Compiled CasADi functions: C code for a function and the derivatives IPOPT asks of it, cached on disk.

The time-optimal transcription (:mod:`baselines.casadi_optimal`) maps one SX *stage* function over all its
intervals, and ``ap_plus``'s knot-state programme (:mod:`trajopt.planner.plus.knot_states`) one SX *sample*
function over its samples. CasADi's virtual machine evaluates such a function's exact-Hessian terms slowly (60-70 %
of an IPOPT solve); compiled, they run about 10x faster (``benchmarks/README.md``). :func:`compiled` generates C
code for the function and the three derivative functions an exact-Hessian solve through a ``map`` needs
(``jac_f``, ``adj1_f``, ``jac_adj1_f``: CasADi's names, which it looks up in an external library), compiles it
once with the system's C compiler and loads it with ``casadi.external``.

The library's name holds a SHA-256 of the serialised function, the CasADi version and the compiler flags, so a
library is reused exactly when it computes the same thing (the robot's inertias and the limits baked into the
function are part of it) and never when anything changed. The stage function does not depend on the number of
nodes or on the via points (those are the map's size and the NLP's bounds), so one library serves every task of
a robot, constraint set and transcription. Libraries are written to a temporary name and renamed into place, under
a file lock of its own, so concurrent processes (suite workers, parallel tests) compile a library once, never load a
half-written one, and compile different libraries at the same time.

``stage_code = "auto"`` (the default of :class:`~baselines.casadi_optimal.TimeOptimalProblem`) compiles when a C
compiler is found; ``$TRAJOPT_CASADI_STAGE_CODE`` (``compiled`` / ``vm``) overrides that for a process and its
children; ``$TRAJOPT_CASADI_OPT_LEVEL`` sets the compiler's optimisation level (the test suite compiles at -O0 into a
cache of its own, and checks the compiled path against the virtual machine).

Cache folder: ``$TRAJOPT_CACHE_DIR/casadi`` if set, else ``$XDG_CACHE_HOME/trajopt/casadi`` (default
``~/.cache/trajopt/casadi``).
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from .errors import InvalidInputError, SolverError
from .files import writable_folder
from .processes import run_as_group

DEFAULT_OPT_LEVEL = "1"  # -O1: the Hessian runs 1.8x faster than at -O0, for 3x to 5x the compile
OPT_LEVELS = ("0", "1", "2", "3")
LINK_FLAGS = ("-shared", "-fPIC")
OPT_LEVEL_ENV = "TRAJOPT_CASADI_OPT_LEVEL"  # the compiler's -O level for new libraries (the tests take 0)
COMPILE_TIMEOUT_S = 1800.0  # [s] a compilation that takes longer is a failure (about 1 min is usual)
CACHE_ENV = "TRAJOPT_CACHE_DIR"
VM_HINT = "use stage_code = 'vm' (or $TRAJOPT_CASADI_STAGE_CODE=vm)"  # where compiling fails
LIBRARY_FORMAT = "2"  # in every library key; raised when the generated layout changes (2: symbols keyed)
STAGE_CODES = ("auto", "compiled", "vm")  # auto: compiled when a C compiler is found, else CasADi's virtual machine
STAGE_CODE_ENV = "TRAJOPT_CASADI_STAGE_CODE"  # "compiled" or "vm": what "auto" means in this process (and children)


def c_compiler() -> str | None:
    """Path of the C compiler (``$CC``, else ``cc``, else ``gcc``), or None when there is none."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and (path := shutil.which(name)):
            return path
    return None


class SetupError(InvalidInputError):
    """A setting of the machine the compiled stage cannot work with.

    ``$TRAJOPT_CASADI_STAGE_CODE`` or ``$TRAJOPT_CASADI_OPT_LEVEL`` set to an unknown value, a cache folder that
    cannot be made or written.
    """


class CompileError(SolverError):
    """The stage function could not be compiled or loaded: the machine's set-up, not the problem.

    No compiler, a failed compilation, a library that does not load; ``stage_code = "vm"`` avoids compiling.
    """


def resolve_stage_code(option: str) -> str:
    """``compiled`` or ``vm`` for a ``stage_code`` option.

    ``auto`` takes ``$TRAJOPT_CASADI_STAGE_CODE`` if set, else ``compiled`` when a C compiler is found.

    Raises:
        InvalidInputError: an unknown option. SetupError: an unknown environment value.
    """
    if option not in STAGE_CODES:
        raise InvalidInputError(f"stage_code must be one of {list(STAGE_CODES)}, got {option!r}")
    if option != "auto":
        return option
    env = os.environ.get(STAGE_CODE_ENV, "").strip()
    if env:
        if env not in ("compiled", "vm"):
            raise SetupError(f"${STAGE_CODE_ENV} must be 'compiled' or 'vm', got {env!r}")
        return env
    return "compiled" if c_compiler() is not None else "vm"


def compiler_flags() -> tuple[str, ...]:
    """The compiler's flags: ``-O`` at ``$TRAJOPT_CASADI_OPT_LEVEL`` (default 1), shared and position-independent.

    Measured on the IRB-6's stage (4 torque checks per interval): -O0 compiles in 10 s and solves the thesis task at
    N = 10 in 0.50 s; -O1 takes 40-60 s and 0.38 s; the virtual machine 2.8 s. The level is part of a library's key.

    Raises:
        SetupError: a level other than 0-3.
    """
    level = os.environ.get(OPT_LEVEL_ENV, "").strip() or DEFAULT_OPT_LEVEL
    if level not in OPT_LEVELS:
        raise SetupError(f"${OPT_LEVEL_ENV} must be one of {list(OPT_LEVELS)}, got {level!r}")
    return (f"-O{level}", *LINK_FLAGS)


def cache_dir() -> Path:
    """The folder of the compiled libraries (see the module docstring)."""
    root = os.environ.get(CACHE_ENV)
    if root:
        return Path(root) / "casadi"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "trajopt" / "casadi"


def derivative_functions(f: ca.Function) -> list[ca.Function]:
    """``f`` and the derivatives an exact-Hessian NLP solve through ``f.map`` calls: jac_f, adj1_f, jac_adj1_f."""
    adj = f.reverse(1)
    return [f, f.jacobian(), adj, adj.jacobian()]


def library_key(f: ca.Function) -> str:
    """SHA-256 (hex) of what the library computes: the serialised function, CasADi's version, the flags, the format."""
    h = hashlib.sha256()
    h.update(f.serialize().encode())
    h.update(str(getattr(ca, "__version__", "")).encode())
    h.update(" ".join(compiler_flags()).encode())
    h.update(LIBRARY_FORMAT.encode())
    return h.hexdigest()


def compiled(f: ca.Function, *, folder: Path | None = None) -> tuple[ca.Function, Path, bool]:
    """``f`` (an SX function) as an external function of a compiled library (built once, then from the cache).

    Returns (function, library path, True if it was compiled by this call).

    Raises:
        CompileError: no C compiler, or the compilation failed (the compiler's last line is in the message);
            ``stage_code = "vm"`` avoids compiling.
        SetupError: the cache folder cannot be made or written.
    """
    folder = cache_dir() if folder is None else Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # $TRAJOPT_CACHE_DIR naming a file, a read-only home
        raise SetupError(f"the compiled-function cache {folder} cannot be made ({exc.strerror or exc}); set "
                         f"${CACHE_ENV} to a writable folder, or {VM_HINT}") from None
    # the library's symbols carry the key too: two libraries loaded in one process never share a name
    name = f"{f.name()}_{library_key(f)[:20]}"
    f = ca.Function(name, f.sx_in(), f.call(f.sx_in()))
    so = folder / f"{name}.so"
    built = False
    if not so.exists():
        cc = c_compiler()
        if cc is None:
            raise CompileError("casadi: no C compiler found ($CC, cc, gcc) to compile the stage function; install "
                               f"one, or {VM_HINT}")
        if not writable_folder(folder):
            raise SetupError(f"the compiled-function cache {folder} cannot be written; set ${CACHE_ENV} to a "
                             f"writable folder, or {VM_HINT}")
        # one lock per library: one compilation of it, whoever asks first, while other libraries compile beside it
        with open(folder / f".{name}.lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                for stale in folder.glob(f".build-{name}-*"):  # left by a process killed while compiling this one
                    shutil.rmtree(stale, ignore_errors=True)
                if not so.exists():
                    _compile(f, cc, so)
                    built = True
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)
    try:
        return ca.external(name, str(so)), so, built
    except RuntimeError as exc:
        raise CompileError(f"casadi: the compiled stage library {so} does not load ({str(exc).strip()[:200]}); delete "
                           f"it to compile it again, or {VM_HINT}") from None


def _compile(f: ca.Function, cc: str, so: Path) -> None:
    """Generate the C code of f and its derivatives in a temporary folder, compile, rename the library into place."""
    # a cache folder removed or replaced while it compiles: the compile's own error, not one from the clean-up
    with tempfile.TemporaryDirectory(dir=so.parent, prefix=f".build-{f.name()}-", ignore_cleanup_errors=True) as tmp:
        source = f"{f.name()}.c"
        gen = ca.CodeGenerator(source, {"with_header": False})
        for g in derivative_functions(f):
            gen.add(g)
        gen.generate(tmp + os.sep)
        out = Path(tmp) / so.name
        try:
            # the compiler's own children (cc1, as) end with it when the compile is interrupted or times out
            proc = run_as_group([cc, *compiler_flags(), source, "-o", str(out), "-lm"], cwd=tmp,
                                timeout_s=COMPILE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise CompileError(f"casadi: compiling the stage function took over {COMPILE_TIMEOUT_S:g} s; "
                               f"{VM_HINT}") from None
        if proc.returncode != 0 or not out.exists():
            tail = (proc.stderr.strip().splitlines() or ["no output"])[-1][:300]
            raise CompileError(f"casadi: {Path(cc).name} failed to compile the stage function ({tail}); "
                               f"{VM_HINT}")
        os.replace(out, so)
