import os

import numpy as np
import pytest

# CasADi's stage functions run on its virtual machine in the tests (and their subprocesses): compiling them costs
# about a minute per robot and transcription on a clean machine; tests/test_casadi.py checks the compiled path
# (the default where a C compiler is found) against this one.
os.environ.setdefault("TRAJOPT_CASADI_STAGE_CODE", "vm")

from trajopt.core.robots import irb6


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
