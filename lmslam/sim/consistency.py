"""Is the front end's pose covariance honest? Run an episode's plan through the SLAM (no markers) and compare
the newest pose after every step with the truth (`lmslam.metrics.pose_nees`).

Why it matters: the association gates are built from that covariance; one too small makes features seen
again fall outside them (taken for new ones) whatever the deployment. With ``slam.association = "gt"`` the
test isolates the estimator from association errors.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lmslam.metrics import pose_nees
from lmslam.sim import sensors
from lmslam.sim.episode import EpisodeConfig, plan_episode
from lmslam.slam import LandmarkSLAM
from lmslam.world.types import Environment


def episode_pose_nees(environment: Environment, config: EpisodeConfig, seed: int) -> NDArray[np.float64]:
    """(T,) NEES of the estimate of pose t right after step t of episode ``seed``, t = 1..T."""
    plan = plan_episode(environment, config.sim, seed)
    slam = LandmarkSLAM(config.slam, sensors.covariance(config.sim.detector), prior_pose=plan.true_path[0])
    slam.observe(plan.obs_z[: plan.obs_start[1]], plan.obs_ids[: plan.obs_start[1]])
    est, covs = np.empty((plan.steps, 3)), np.empty((plan.steps, 3, 3))
    for t in range(1, plan.steps + 1):
        lo, hi = plan.obs_start[t], plan.obs_start[t + 1]
        slam.step(plan.odometry[t - 1], plan.odometry_cov[t - 1], plan.obs_z[lo:hi], plan.obs_ids[lo:hi])
        est[t - 1], covs[t - 1] = slam.current_pose(), slam.current_pose_cov()
    return pose_nees(plan.true_path[1:], est, covs)
