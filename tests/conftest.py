import os
from pathlib import Path

from trajopt.core.processes import SINGLE_THREAD_ENV

# One thread of OpenMP / BLAS per test process, as the package's own workers run (reproduce's rows, the suites' jobs),
# set before numpy, Pinocchio or CasADi's IPOPT/MUMPS load. xdist runs one test process per core, and MUMPS's
# OpenMP threads on top of that made two threads per core spin against each other: on 2 cores, from a clean cache,
# 415 s for the test command (user 653 s, sys 153 s) against 369 s with one thread (user 672 s, sys 39 s); the
# ap_plus tests took 1.4-2.8x as long. A variable the caller sets is kept.
for _name, _value in SINGLE_THREAD_ENV.items():
    os.environ.setdefault(_name, _value)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

# CasADi's stage functions are compiled as they are for users (where a C compiler is found), but at -O0 (10-50 s per
# robot and transcription instead of 1-3 min) into the test run's own cache, shared by the xdist workers and
# the tests' subprocesses, kept between local runs (a clean clone compiles once); tests/test_casadi.py checks the
# compiled path against CasADi's virtual machine.
os.environ.setdefault("TRAJOPT_CASADI_OPT_LEVEL", "0")
os.environ.setdefault("TRAJOPT_CACHE_DIR", str(Path(__file__).resolve().parents[1] / ".pytest_cache" / "trajopt"))

from trajopt.core.robots import irb6  # noqa: E402


@pytest.fixture(scope="session")
def robot():
    return irb6()


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def random_state(rng, robot):
    """A random joint state inside the joint limits, with speeds up to 3 rad/s, accelerations up to 10 rad/s^2."""
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    q = lo + (hi - lo) * rng.uniform(0.05, 0.95, size=6)
    return q, rng.uniform(-3.0, 3.0, 6), rng.uniform(-10.0, 10.0, 6)


# The longest files first (``--no-loadscope-reorder`` keeps this order; xdist would order by number of tests), so
# that no long file starts last on a worker while the other idles. Measured 2026-12-24 (twenty-fourth session) on 2
# workers in a clean clone, one thread per process: test_ap_plus 142 s, reproduce's quick table 79 s (the IRB-6's
# 4-check libraries compiled in it), test_casadi 72 s, test_suite_dask 68 s, the any-robot check 48 s, the notebooks
# 6-27 s each (99 s in all); every other file under 30 s.
LONGEST_FIRST = ("test_ap_plus", "test_reproduce", "test_casadi", "test_suite_dask", "test_any_robot",
                 "test_notebooks")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items):
    """One xdist group per test file (``--dist loadgroup``) and one per notebook, the longest first.

    A file's module fixtures are computed once on one worker (as with ``--dist loadfile``), while the notebooks,
    which are one file, spread over the workers."""
    def rank(item) -> int:
        stem = Path(str(item.fspath)).stem
        return LONGEST_FIRST.index(stem) if stem in LONGEST_FIRST else len(LONGEST_FIRST)

    items.sort(key=rank)  # stable: the order inside a file is kept
    for item in items:
        path = Path(str(item.fspath))
        name = f"{path.stem}[{item.callspec.id}]" if path.stem == "test_notebooks" and hasattr(item, "callspec") \
            else path.stem
        item.add_marker(pytest.mark.xdist_group(name))
