"""Simulated place recognition (``SimConfig.loop_closures``, beyond the paper): at which steps the robot
recognises a place it passed before, rightly or by perceptual aliasing, and the noisy relative pose its scan
matcher reports (pure numpy)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lmslam.geometry import between, compose
from lmslam.sim.config import LoopClosures


def simulate(
    true_path: NDArray[np.float64],
    travelled: NDArray[np.float64],
    config: LoopClosures,
    rng: np.random.Generator,
    rng_aliasing: np.random.Generator,
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Loop closures ``(pairs (K, 2), z (K, 3), cov (K, 3, 3), false (K,))`` along a path, sorted by ``t``.

    At step ``t`` the earlier pose nearest to the true pose among those at least ``min_gap_m`` of travel
    back, if within ``radius_m``, is recognised with ``probability``, and ``z`` is pose ``t`` seen from it
    with body-frame noise (``rng``). At a step where nothing is recognised, with ``false_probability`` a
    pose of those farther than ``radius_m`` is taken for the place instead (``false``): ``z`` is then drawn
    as a match looks, uniform within ``radius_m`` and in heading, with the same noise. Aliasing draws from
    ``rng_aliasing`` alone, so the true recognitions are the same with it and without. ``travelled`` (metres
    driven up to each pose) does not decrease."""
    if config.probability == 0.0:  # no place recognition, so no aliasing either (LoopClosures): the default
        return np.zeros((0, 2), np.int64), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0, bool)
    back = np.searchsorted(travelled, travelled - config.min_gap_m, side="right")  # poses far enough back
    steps = np.flatnonzero(back > 0).tolist()
    sigma = np.asarray(config.sigma, dtype=np.float64)

    def gaps(t: int) -> NDArray[np.float64]:
        return np.hypot(*(true_path[: back[t], :2] - true_path[t, :2]).T)

    pairs: list[tuple[int, int]] = []
    for t in steps:
        d = gaps(t)
        k = int(np.argmin(d))
        if d[k] <= config.radius_m and rng.random() < config.probability:
            pairs.append((k, t))
    true = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    z = compose(between(true_path[true[:, 0]], true_path[true[:, 1]]), rng.normal(0.0, sigma, (len(true), 3)))

    wrong: list[tuple[int, int]] = []
    if config.false_probability > 0.0:
        recognised = set(true[:, 1].tolist())
        for t in steps:
            if t not in recognised and rng_aliasing.random() < config.false_probability:
                elsewhere = np.flatnonzero(gaps(t) > config.radius_m)
                if len(elsewhere):
                    wrong.append((int(rng_aliasing.choice(elsewhere)), t))
    false = np.array(wrong, dtype=np.int64).reshape(-1, 2)
    n = len(false)
    r = config.radius_m * np.sqrt(rng_aliasing.random(n))
    bearing, heading = rng_aliasing.uniform(-np.pi, np.pi, (2, n))
    looks = np.stack([r * np.cos(bearing), r * np.sin(bearing), heading], axis=1)  # as a match looks
    z_false = compose(looks, rng_aliasing.normal(0.0, sigma, (n, 3)))

    index = np.concatenate([true, false])
    order = np.argsort(index[:, 1], kind="stable")
    is_false = np.concatenate([np.zeros(len(true), bool), np.ones(n, bool)])[order]
    cov = np.tile(np.diag(sigma**2), (len(index), 1, 1))
    return index[order], np.concatenate([z, z_false])[order], cov, is_false
