"""The compiled-library cache of :mod:`trajopt.core.codegen` on tiny functions (compiled in well under a second)."""

import threading

import casadi as ca
import numpy as np
import pytest

from trajopt.core import codegen as casadi_codegen

pytestmark = pytest.mark.skipif(casadi_codegen.c_compiler() is None, reason="no C compiler")


def tiny(name: str, power: int) -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function(name, [x], [ca.vertcat(x[0] ** power, x[0] * x[1])])


def test_concurrent_requests_compile_a_library_once_and_agree(tmp_path):
    f = tiny("tiny", 3)
    out: list = [None] * 4

    def ask(i):
        out[i] = casadi_codegen.compiled(f, folder=tmp_path)

    threads = [threading.Thread(target=ask, args=(i,)) for i in range(len(out))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sum(built for _, _, built in out) == 1  # one compilation; the others waited and loaded it
    assert len({path for _, path, _ in out}) == 1
    x = np.array([1.5, -2.0])
    for g, _, _ in out:
        np.testing.assert_array_equal(np.array(g(x)).ravel(), np.array(f(x)).ravel())  # the same arithmetic


def test_stale_build_folders_of_a_library_are_removed_and_others_kept(tmp_path):
    f, g = tiny("tiny_a", 2), tiny("tiny_b", 2)
    name_a = f"tiny_a_{casadi_codegen.library_key(f)[:20]}"
    name_b = f"tiny_b_{casadi_codegen.library_key(g)[:20]}"
    stale = tmp_path / f".build-{name_a}-killed"  # left by a process killed while compiling tiny_a
    busy = tmp_path / f".build-{name_b}-running"  # another library compiling beside it, under its own lock
    stale.mkdir()
    busy.mkdir()
    _, path, built = casadi_codegen.compiled(f, folder=tmp_path)
    assert built and path.name == f"{name_a}.so"
    assert not stale.exists() and busy.exists()


def _gone(pid: int, wait_s: float = 5.0) -> bool:
    """The process has ended (absent, or a zombie not yet reaped by its new parent)."""
    import time
    from pathlib import Path

    t0 = time.monotonic()
    while time.monotonic() - t0 < wait_s:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            return True
        if state == "Z":
            return True
        time.sleep(0.05)
    return False


def test_an_interrupted_or_timed_out_compile_leaves_none_of_the_compilers_processes(tmp_path):
    """The compiler runs as a process group (trajopt.core.processes.run_as_group): after an interrupted plan had
    exited, `subprocess.run` had killed the driver `cc` only, and its `cc1` compiled on for up to a minute, orphaned
    (campaign 5). Here a shell stands for the driver and its `sleep` for cc1."""
    import signal
    import subprocess

    from trajopt.core.processes import run_as_group

    def tool(name: str) -> list[str]:
        return ["sh", "-c", f"sleep 60 & echo $! > {name}; wait"]

    with pytest.raises(subprocess.TimeoutExpired):
        run_as_group(tool("timed_out"), cwd=tmp_path, timeout_s=1.0)
    assert _gone(int((tmp_path / "timed_out").read_text()))

    def interrupt(signum, frame):  # what trajopt.core.interrupts does on SIGINT / SIGTERM
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    signal.setitimer(signal.ITIMER_REAL, 1.0)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_as_group(tool("interrupted"), cwd=tmp_path, timeout_s=60.0)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
    assert _gone(int((tmp_path / "interrupted").read_text()))
    done = run_as_group(["sh", "-c", "echo out; echo err >&2; exit 3"], cwd=tmp_path, timeout_s=10.0)
    assert (done.returncode, done.stdout, done.stderr) == (3, "out\n", "err\n")  # as subprocess.run's
