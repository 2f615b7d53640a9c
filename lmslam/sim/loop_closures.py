"""Simulated place recognition (``SimConfig.loop_closures``, beyond the paper): at which steps the robot
recognises a place it passed before, and the noisy relative pose its scan matcher reports (pure numpy)."""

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
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Loop closures ``(pairs (K, 2), z (K, 3), cov (K, 3, 3))`` along a path: at step ``t``, the earlier pose
    nearest to the true pose among those at least ``min_gap_m`` of travel back, if within ``radius_m``, is
    recognised with ``probability``; ``z`` is pose ``t`` seen from it, with body-frame noise. ``travelled``
    (metres driven up to each pose) does not decrease. Sorted by ``t``."""
    pairs: list[tuple[int, int]] = []
    if config.probability > 0.0:
        back = np.searchsorted(travelled, travelled - config.min_gap_m, side="right")  # poses far enough back
        for t in np.flatnonzero(back > 0).tolist():
            d = np.hypot(*(true_path[: back[t], :2] - true_path[t, :2]).T)
            k = int(np.argmin(d))
            if d[k] <= config.radius_m and rng.random() < config.probability:
                pairs.append((k, t))
    index = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    sigma = np.asarray(config.sigma, dtype=np.float64)
    noise = rng.normal(0.0, sigma, (len(index), 3))
    z = compose(between(true_path[index[:, 0]], true_path[index[:, 1]]), noise)
    return index, z, np.tile(np.diag(sigma**2), (len(index), 1, 1))
