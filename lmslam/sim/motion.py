"""Odometry: the true body-frame motion of each step corrupted by Gaussian noise that grows with the
step's translation and rotation (the model and its parameters are documented on ``MotionNoise``)."""

from __future__ import annotations

import numpy as np

from lmslam.geometry import between, compose, inverse
from lmslam.sim.config import MotionNoise


def true_steps(path: np.ndarray) -> np.ndarray:
    """(T-1, 3) body-frame increments ``(dx, dy, dtheta)`` between consecutive poses of ``path`` (T, 3)."""
    path = np.asarray(path, dtype=float)
    return between(path[:-1], path[1:])


def odometry_covariance(steps: np.ndarray, noise: MotionNoise) -> np.ndarray:
    """(n, 3, 3) diagonal covariance of the odometry of each true step (n, 3)."""
    steps = np.asarray(steps, dtype=float).reshape(-1, 3)
    d = np.hypot(steps[:, 0], steps[:, 1])
    turn = np.abs(steps[:, 2])
    var = np.empty((len(steps), 3))
    var[:, 0] = noise.along**2 * d + noise.along_per_rad**2 * turn + noise.floor_xy**2
    var[:, 1] = noise.across**2 * d + noise.floor_xy**2
    var[:, 2] = noise.rot_per_m**2 * d + noise.rot_per_rad**2 * turn + noise.floor_theta**2
    cov = np.zeros((len(steps), 3, 3))
    cov[:, [0, 1, 2], [0, 1, 2]] = var
    return cov


def noisy_odometry(
    steps: np.ndarray, noise: MotionNoise, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Odometry readings (n, 3) of the true steps and their covariances (n, 3, 3). The noise ``n`` of each
    reading is drawn from its covariance in the frame of the step's end, where the SLAM back end
    (gtsam's BetweenFactorPose2) and the local map read it: ``reading = step (+) n^-1``, so that
    ``reading^-1 (+) step = n``. (Adding ``n`` to the step's components instead puts the translation
    noise in the start frame: its whitened error then grows with the step's turn, chi^2 4.2 instead of 3
    for a quarter turn.)"""
    cov = odometry_covariance(steps, noise)
    sigma = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
    n = rng.standard_normal(sigma.shape) * sigma
    return compose(np.asarray(steps, dtype=float).reshape(-1, 3), inverse(n)), cov
