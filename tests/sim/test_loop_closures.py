"""Simulated place recognition: which poses are recognised, rightly or by aliasing, and what the scan
matcher reports."""

import numpy as np
import pytest

from lmslam.errors import ConfigError
from lmslam.geometry import accumulate, between, wrap_angle
from lmslam.sim.config import LoopClosures
from lmslam.sim.loop_closures import simulate


def _out_and_back() -> tuple[np.ndarray, np.ndarray]:
    """12 m out along x in 0.5 m steps, a half turn on the spot, and back."""
    steps = np.array([[0.5, 0.0, 0.0]] * 24 + [[0.0, 0.0, np.pi]] + [[0.5, 0.0, 0.0]] * 24)
    path = accumulate(steps)
    travelled = np.concatenate([[0.0], np.cumsum(np.abs(steps[:, 0]))])
    return path, travelled


def rngs(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The streams of true recognitions and of aliasing."""
    return np.random.default_rng(seed), np.random.default_rng(seed + 100)


def test_the_way_back_recognises_the_way_out() -> None:
    path, travelled = _out_and_back()
    config = LoopClosures(probability=1.0, radius_m=0.3, min_gap_m=10.0, sigma=(1e-9, 1e-9, 1e-9))
    pairs, z, cov, false = simulate(path, travelled, config, *rngs(0))
    assert not false.any()
    # pose 25 + k is back at x = 12 - 0.5 k, where pose 24 - k was k metres of travel earlier
    assert pairs.tolist() == [[24 - k, 25 + k] for k in range(10, 25)]
    error = z - between(path[pairs[:, 0]], path[pairs[:, 1]])
    error[:, 2] = wrap_angle(error[:, 2])  # a half turn reads as pi or -pi
    np.testing.assert_allclose(error, 0.0, atol=1e-8)
    np.testing.assert_allclose(cov, np.tile(np.eye(3) * 1e-18, (len(pairs), 1, 1)))


def test_probability_thins_the_recognitions_and_zero_turns_them_off() -> None:
    path, travelled = _out_and_back()
    every = simulate(path, travelled, LoopClosures(probability=1.0), *rngs(1))[0]
    some = simulate(path, travelled, LoopClosures(probability=0.5), *rngs(1))[0]
    none = simulate(path, travelled, LoopClosures(probability=0.0), *rngs(1))[0]
    assert len(none) == 0 < len(some) < len(every)
    assert {tuple(p) for p in some.tolist()} <= {tuple(p) for p in every.tolist()}


def test_aliasing_takes_other_places_for_one_passed_before() -> None:
    """Where nothing is recognised, perceptual aliasing pairs the pose with one far from it, and reports a
    relative pose as a match looks; the true recognitions and their noise stay those without aliasing."""
    path, travelled = _out_and_back()
    config = LoopClosures(probability=0.5, radius_m=0.3, false_probability=1.0)
    pairs, z, cov, false = simulate(path, travelled, config, *rngs(2))
    true_only = LoopClosures(probability=0.5, radius_m=0.3)
    alone = simulate(path, travelled, true_only, np.random.default_rng(2), np.random.default_rng(4))
    assert pairs[~false].tolist() == alone[0].tolist() and np.array_equal(z[~false], alone[1])
    # every other step with a pose 10 m of travel back gets a false one
    first = int(np.flatnonzero(travelled >= 10.0)[0])
    assert pairs[:, 1].tolist() == list(range(first, len(path)))
    assert false.sum() == len(path) - first - len(alone[0]) > 0 and 0 < len(alone[0])
    earlier, later = pairs[false].T
    assert (np.hypot(*(path[earlier, :2] - path[later, :2]).T) > 0.3).all()
    assert (travelled[later] - travelled[earlier] >= 10.0).all()
    assert (np.hypot(z[false, 0], z[false, 1]) < 0.3 + 5 * 0.05).all()  # as a match looks, with the noise
    assert len(cov) == len(pairs)


def test_aliasing_needs_place_recognition() -> None:
    with pytest.raises(ConfigError, match="needs loop_closures.probability > 0"):
        LoopClosures(probability=0.0, false_probability=0.1)


def test_the_matchers_noise_is_drawn_in_the_frame_of_the_earlier_pose() -> None:
    """``z = between(earlier, later) (+) n``: seen from the true relative pose (a half turn here), z is the
    generator's draw itself, not the draw with x and y turned."""
    path, travelled = _out_and_back()
    sigma = (0.1, 0.05, 0.02)
    config = LoopClosures(probability=1.0, radius_m=0.3, min_gap_m=10.0, sigma=sigma)
    pairs, z, _, _ = simulate(path, travelled, config, *rngs(3))
    rng = np.random.default_rng(3)
    rng.random(len(pairs))  # one draw per step within radius_m: every one is recognised
    n = rng.normal(0.0, sigma, (len(pairs), 3))
    np.testing.assert_allclose(between(between(path[pairs[:, 0]], path[pairs[:, 1]]), z), n, atol=1e-9)


def test_a_false_match_is_uniform_in_the_disc_and_in_heading() -> None:
    """A straight run never comes back, so every step 10 m on is aliased: its z spreads evenly over the disc
    of radius_m (a quarter within half the radius, not a half) and over every heading."""
    steps = np.tile([0.5, 0.0, 0.0], (400, 1))
    path = accumulate(steps)
    travelled = np.concatenate([[0.0], np.cumsum(steps[:, 0])])
    config = LoopClosures(probability=0.5, radius_m=2.0, false_probability=1.0, sigma=(1e-6, 1e-6, 1e-6))
    _, z, _, false = simulate(path, travelled, config, *rngs(4))
    assert false.all() and len(z) == 381
    r = np.hypot(z[:, 0], z[:, 1])
    assert r.max() < 2.0 + 1e-4 and 0.18 < np.mean(r < 1.0) < 0.32  # 0.25; sd 0.02
    assert np.abs(z[:, 2]).max() > 3.0 and np.std(z[:, 2]) > 1.5  # uniform in (-pi, pi): sd 1.81
