"""The shared trajectory type: derivatives, sampling, CSV."""

import numpy as np
import pytest

from trajopt.core.errors import InvalidInputError
from trajopt.core.trajectory import Trajectory, quintic_hermite_piece, read_csv

FD_STEP_S = 1e-6
FD_TOL = 1e-6


def _random_quintic_trajectory(rng, n_pieces=4, n=6):
    durations = rng.uniform(0.2, 0.7, n_pieces)
    states = rng.normal(size=(n_pieces + 1, 3, n))
    states[0, 1:] = 0.0
    states[-1, 1:] = 0.0
    coeffs = np.array([quintic_hermite_piece(*states[k], *states[k + 1], durations[k]) for k in range(n_pieces)])
    via = np.concatenate([[0.0], np.cumsum(durations)])
    return Trajectory.from_pieces(durations, coeffs, via), states, via


def test_quintic_pieces_interpolate_and_are_c2(rng):
    traj, states, via = _random_quintic_trajectory(rng)
    np.testing.assert_allclose(traj.q(via), states[:, 0], atol=1e-12)
    np.testing.assert_allclose(traj.qd(via), states[:, 1], atol=1e-10)
    np.testing.assert_allclose(traj.qdd(via), states[:, 2], atol=1e-8)
    assert traj.knot_jumps().max() < 1e-8


def test_derivatives_match_finite_differences(rng):
    traj, _, _ = _random_quintic_trajectory(rng)
    t = rng.uniform(0.01, traj.duration_s - 0.01, 50)
    h = FD_STEP_S
    np.testing.assert_allclose(traj.qd(t), (traj.q(t + h) - traj.q(t - h)) / (2 * h), atol=FD_TOL)
    np.testing.assert_allclose(traj.qdd(t), (traj.qd(t + h) - traj.qd(t - h)) / (2 * h), atol=1e-4)


def test_sampling_contains_every_knot(rng):
    traj, _, via = _random_quintic_trajectory(rng)
    t = traj.sample_times(0.01)
    for knot in traj.breakpoints_s:
        assert np.any(t == knot)
    assert np.all(np.diff(t) > 0) and np.max(np.diff(t)) <= 0.01 + 1e-12
    assert t[0] == 0.0 and t[-1] == traj.duration_s


def test_csv_header_and_round_trip(tmp_path, rng):
    traj, _, _ = _random_quintic_trajectory(rng)
    path = traj.to_csv(tmp_path / "traj.csv")
    header = path.read_text().splitlines()[0]
    assert header == "t," + ",".join([f"q{i}" for i in range(1, 7)] + [f"v{i}" for i in range(1, 7)]
                                     + [f"a{i}" for i in range(1, 7)])
    t, q, v, a = read_csv(path)
    assert abs(np.diff(t[:3]).max() - 1e-3) < 1e-9  # 1 ms default
    np.testing.assert_allclose(q, traj.q(t), atol=1e-8)
    np.testing.assert_allclose(a, traj.qdd(t), rtol=1e-8, atol=1e-6)


def test_bad_trajectories_are_rejected():
    with pytest.raises(InvalidInputError, match="increase"):
        Trajectory(np.array([0.0, 1.0, 1.0]), np.zeros((2, 6, 4)), np.array([0.0, 1.0]))
    with pytest.raises(InvalidInputError, match="finite"):
        Trajectory(np.array([0.0, 1.0]), np.full((1, 6, 4), np.nan), np.array([0.0, 1.0]))
    with pytest.raises(InvalidInputError, match="breakpoints"):
        Trajectory(np.array([0.0, 1.0]), np.zeros((2, 6, 4)), np.array([0.0, 1.0]))


def test_time_scaling_divides_speeds_and_accelerations(rng):
    traj, _, _ = _random_quintic_trajectory(rng)
    k = 1.37
    slow = traj.time_scaled(k)
    t = rng.uniform(0.0, traj.duration_s, 40)
    assert slow.duration_s == pytest.approx(k * traj.duration_s, rel=1e-15)
    np.testing.assert_allclose(slow.q(k * t), traj.q(t), atol=1e-12)
    np.testing.assert_allclose(slow.qd(k * t), traj.qd(t) / k, atol=1e-11)
    np.testing.assert_allclose(slow.qdd(k * t), traj.qdd(t) / k**2, atol=1e-10)
    np.testing.assert_allclose(slow.via_times_s, k * traj.via_times_s, rtol=1e-15)
    with pytest.raises(InvalidInputError, match="factor"):
        traj.time_scaled(0.0)


def test_position_range_is_exact_between_samples():
    """Per piece, the ends and the derivative's real roots: the range contains every dense sample and is reached."""
    from trajopt.core.trajectory import Trajectory

    rng = np.random.default_rng(3)
    for degree in (1, 3, 5):
        K, n = 7, 4
        h = rng.uniform(0.05, 0.4, K)
        traj = Trajectory(np.concatenate([[0.0], np.cumsum(h)]), rng.normal(size=(K, n, degree + 1)),
                          np.array([0.0, h.sum()]), continuity_order=0)
        lo, hi = traj.position_range()
        # every piece sampled densely in its own local time, both ends included (the pieces need not join)
        q = np.concatenate([np.stack([np.polynomial.polynomial.polyval(np.linspace(0.0, h[k], 20_001),
                                                                      traj.coefficients[k, i]) for i in range(n)],
                                     axis=1) for k in range(K)])
        assert np.all(q.min(axis=0) >= lo - 1e-12) and np.all(q.max(axis=0) <= hi + 1e-12)
        # the samples come within the sampling error of the exact extrema (step <= 2e-5 s, |q''| < 1e3 rad/s^2)
        np.testing.assert_allclose(q.min(axis=0), lo, atol=1e-7)
        np.testing.assert_allclose(q.max(axis=0), hi, atol=1e-7)


def test_bad_construction_sampling_and_csv_raise_the_package_error(tmp_path):
    ok = (np.array([0.0, 1.0]), np.zeros((1, 6, 4)))
    with pytest.raises(InvalidInputError, match="must be real numbers"):
        Trajectory(["a", "b"], ok[1], [0.0, 1.0])
    with pytest.raises(InvalidInputError, match=r"via times must be .* within \[0, 1\] s, got \[0, 5\]"):
        Trajectory(*ok, np.array([0.0, 5.0]))
    with pytest.raises(InvalidInputError, match="via times must be finite"):
        Trajectory(*ok, np.array([0.0, np.nan]))
    with pytest.raises(InvalidInputError, match="via times must be finite, non-decreasing"):
        Trajectory(*ok, np.array([0.6, 0.4]))
    Trajectory(*ok, np.array([0.0, 1.0 + 1e-10]))  # round-off beyond the last breakpoint is accepted
    with pytest.raises(InvalidInputError, match="continuity_order must be 0"):
        Trajectory(*ok, np.array([0.0, 1.0]), continuity_order=7)
    traj = Trajectory(*ok, np.array([0.0, 1.0]))
    with pytest.raises(InvalidInputError, match="times must be finite, got \\[nan\\]"):
        traj.evaluate([np.nan])
    with pytest.raises(InvalidInputError, match="sample step must be a number > 0 \\[s\\], got 'a'"):
        traj.sample("a")
    for order in (-1, 1.0, True, "1"):  # -1 gave the positions, as if it were 0
        with pytest.raises(InvalidInputError, match=r"derivative must be an integer >= 0 .*, got "):
            traj.evaluate([0.5], order)
    with pytest.raises(InvalidInputError, match="side must be 'left' or 'right', got 'middle'"):
        traj.evaluate([0.5], 0, side="middle")
    for name, text, message in (("missing.csv", None, "No such file"), ("empty.csv", "", "not a trajectory CSV"),
                                ("letters.csv", "t,q1,v1,a1\n0,abc,0,0\n", "could not convert"),
                                ("short.csv", "t,q1,v1,a1\n0,1\n", "not a trajectory CSV"),
                                ("header.csv", "x,y,z,w\n0,1,2,3\n", "not a trajectory CSV")):
        if text is not None:
            (tmp_path / name).write_text(text)
        with pytest.raises(InvalidInputError, match=message):
            read_csv(tmp_path / name)


def test_csv_is_written_in_chunks_with_the_bytes_of_one_block(tmp_path):
    """to_csv takes its samples in pieces (a motion longer than ``MAX_SAMPLES`` samples is written, not refused after
    its plan: ILA with t_acc_s = 2000 s failed after 108 s of work); the file is the same as one savetxt block."""
    from trajopt.core.trajectory import SAMPLE_CHUNK, quintic_hermite_piece

    q0, q1 = np.zeros(2), np.array([1.0, -0.5])
    c = quintic_hermite_piece(q0, np.zeros(2), np.zeros(2), q1, np.zeros(2), np.zeros(2), 2.0)
    traj = Trajectory([0.0, 2.0], c[None], [0.0, 2.0])
    step = 2.0 / (2.5 * SAMPLE_CHUNK)  # three chunks
    traj.to_csv(tmp_path / "chunked.csv", step_s=step)
    t, q, v, a = traj.sample(step)
    assert len(t) > 2 * SAMPLE_CHUNK
    np.savetxt(tmp_path / "block.csv", np.column_stack([t, q, v, a]), delimiter=",", comments="", fmt="%.10g",
               header="t,q1,q2,v1,v2,a1,a2")
    assert (tmp_path / "chunked.csv").read_bytes() == (tmp_path / "block.csv").read_bytes()


def test_complex_huge_or_jointless_trajectories_are_refused():
    """Complex coefficients lost their imaginary parts with a warning only, breakpoints at 1e308 made the duration inf
    (sampling then raised OverflowError), a 0-joint trajectory wrote a CSV that could not be read back."""
    c = np.zeros((1, 2, 4))
    with pytest.raises(InvalidInputError, match="must be real numbers"):
        Trajectory([0.0, 1.0], c + 1j, [0.0, 1.0])
    with pytest.raises(InvalidInputError, match="must be real numbers"):
        Trajectory(np.array([0.0, 1.0 + 0j]), c, [0.0, 1.0])
    with pytest.raises(InvalidInputError, match=r"breakpoints must lie within \+-1e\+09 s, got 1e\+308 s"):
        Trajectory([-1e308, 1e308], c, [-1e308, 1e308])
    with pytest.raises(InvalidInputError, match="at least one joint"):
        Trajectory([0.0, 1.0], np.zeros((1, 0, 4)), [0.0, 1.0])
    with pytest.raises(InvalidInputError, match="continuity_order must be 0"):
        Trajectory([0.0, 1.0], c, [0.0, 1.0], continuity_order=2.0)
    assert Trajectory([0.0, 1.0], c, [0.0, 1.0], continuity_order=np.int64(1)).continuity_order == 1
