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
