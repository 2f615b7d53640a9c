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
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Loop closures ``(pairs (K, 2), z (K, 3), cov (K, 3, 3), false (K,))`` along a path, sorted by ``t``.

    At step ``t`` the earlier pose nearest to the true pose among those at least ``min_gap_m`` of travel
    back, if within ``radius_m``, is recognised with ``probability``, and ``z`` is pose ``t`` seen from it
    with body-frame noise. Where nothing is recognised, with ``false_probability`` a pose of those farther
    than ``radius_m`` is taken for the place instead (``false``): ``z`` is then drawn as a match looks,
    uniform within ``radius_m`` and in heading, with the same noise. ``travelled`` (metres driven up to each
    pose) does not decrease."""
    pairs: list[tuple[int, int]] = []
    aliased: list[bool] = []
    if config.probability > 0.0 or config.false_probability > 0.0:
        back = np.searchsorted(travelled, travelled - config.min_gap_m, side="right")  # poses far enough back
        for t in np.flatnonzero(back > 0).tolist():
            d = np.hypot(*(true_path[: back[t], :2] - true_path[t, :2]).T)
            k = int(np.argmin(d))
            if config.probability > 0.0 and d[k] <= config.radius_m and rng.random() < config.probability:
                pairs.append((k, t))
                aliased.append(False)
            elif config.false_probability > 0.0 and rng.random() < config.false_probability:
                elsewhere = np.flatnonzero(d > config.radius_m)
                if len(elsewhere):
                    pairs.append((int(rng.choice(elsewhere)), t))
                    aliased.append(True)
    index = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    false = np.array(aliased, dtype=bool)
    sigma = np.asarray(config.sigma, dtype=np.float64)
    noise = rng.normal(0.0, sigma, (len(index), 3))
    relative = between(true_path[index[:, 0]], true_path[index[:, 1]])
    if false.any():  # as a match looks: within radius_m, any heading
        r = config.radius_m * np.sqrt(rng.random(int(false.sum())))
        bearing, heading = rng.uniform(-np.pi, np.pi, (2, int(false.sum())))
        relative[false] = np.stack([r * np.cos(bearing), r * np.sin(bearing), heading], axis=1)
    z = compose(relative, noise)
    return index, z, np.tile(np.diag(sigma**2), (len(index), 1, 1)), false
