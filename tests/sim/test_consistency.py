"""The front end's pose covariance against the true pose error (the NEES must follow chi2_3)."""

import numpy as np
import pytest
from scipy import stats

from lmslam.config import replace
from lmslam.metrics import nees_summary, pose_nees
from lmslam.sim.consistency import episode_pose_nees
from lmslam.sim.episode import EpisodeConfig
from lmslam.world import load_environment


def test_pose_nees_on_hand_made_cases() -> None:
    est = np.array([[0.0, 0.0, np.pi / 2], [1.0, 1.0, 0.0]])
    true = np.array([[0.0, 2.0, np.pi / 2], [1.0, 1.0, 0.3]])  # 2 m ahead in the body frame; 0.3 rad turned
    covs = np.array([np.diag([4.0, 1.0, 1.0]), np.diag([1.0, 1.0, 0.09])])
    np.testing.assert_allclose(pose_nees(true, est, covs), [1.0, 1.0])
    with pytest.raises(ValueError, match="body_covs"):
        pose_nees(true, est, covs[:1])
    assert nees_summary([0.0, 1.0, 17.0]) == {"beyond_999": pytest.approx(1 / 3), "median": 1.0, "poses": 3}


@pytest.mark.parametrize(
    ("rebuild", "tail"),
    [({}, 0.10), ({"slam.local_map_scans": 1}, 0.05), ({"slam.local_map_drift": 0.3}, 0.05)],
)
def test_the_local_map_keeps_the_pose_covariance_consistent(rebuild: dict, tail: float) -> None:
    # With the true associations, these 10 Manhattan runs (2981 poses), measured: 4.6 % of the poses beyond
    # chi2_3(0.999) with the robocentric local map rebuilt from iSAM2 every 50 scans (the default; median NEES
    # 2.07, chi2_3's is 2.37), 0.4 % rebuilt every scan, 0.7 % rebuilt once its pose moved 0.3 by its
    # updates. A world-frame local map gave 32 % at the default (median 6.8): bench/bench_episode.py reports
    # these and their cost.
    config = replace(EpisodeConfig(), **{"slam.association": "gt", **rebuild})
    env = load_environment("manhattan")
    nees = np.concatenate([episode_pose_nees(env, config, seed) for seed in range(10)])
    assert np.mean(nees > stats.chi2.ppf(0.999, 3)) < tail
    assert 1.5 < np.median(nees) < 3.5


def test_every_observation_of_the_plan_reaches_the_slam(monkeypatch: pytest.MonkeyPatch) -> None:
    """The scan at the start pose too: the features first seen there start the map."""
    from lmslam.sim import consistency
    from lmslam.sim.episode import plan_episode
    from lmslam.slam import LandmarkSLAM

    fed = []

    class Recording(LandmarkSLAM):
        def observe(self, z, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
            fed.append(np.asarray(z))
            return super().observe(z, *args, **kwargs)

        def step(self, odometry, odometry_cov, z, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
            fed.append(np.asarray(z))
            return super().step(odometry, odometry_cov, z, *args, **kwargs)

    monkeypatch.setattr(consistency, "LandmarkSLAM", Recording)
    config = replace(EpisodeConfig(), **{"slam.association": "gt", "sim.battery.capacity_m": 20.0})
    env = load_environment("manhattan")
    plan = plan_episode(env, config.sim, 0)
    assert plan.obs_start[1] > 0  # the start pose sees features
    nees = episode_pose_nees(env, config, 0)
    assert len(nees) == plan.steps and len(fed) == plan.steps + 1
    np.testing.assert_array_equal(np.concatenate(fed), plan.obs_z)
