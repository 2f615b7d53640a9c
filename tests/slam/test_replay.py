"""End-to-end replays of the first 1500 poses of Victoria Park (a few seconds in all)."""

import dataclasses

import numpy as np
import pytest

from lmslam.datasets import LandmarkDataset, victoria_park
from lmslam.slam import MarkerObservations, SlamConfig, SlamFailure, replay
from lmslam.slam.jacobians import predict
from lmslam.slam.replay import calibrate_odometry

POSES = 1500


@pytest.fixture(scope="module")
def data() -> LandmarkDataset:
    return victoria_park().slice(POSES)


@pytest.fixture(scope="module")
def gt_result(data: LandmarkDataset):  # type: ignore[no-untyped-def]
    return replay(data, SlamConfig(association="gt"))


def test_gt_replay_has_no_association_error(data: LandmarkDataset, gt_result) -> None:  # type: ignore[no-untyped-def]
    r = gt_result
    assert r.E == 0 and r.wrong_associations == 0
    assert r.poses == POSES and r.estimate.path.shape == (POSES, 3)
    assert r.observations == r.observations_used == data.n_observations
    assert r.landmarks_created == r.landmarks_true == len(np.unique(data.obs_landmark))
    assert set(r.summary()) >= {"E", "poses", "observations", "landmarks_true", "landmarks_created"}


def test_nn_replay_stays_below_measured_bounds(data: LandmarkDataset) -> None:
    # measured: E = 75 with the data set's own noise, 56 with the calibrated heading noise (x1.2 margin)
    raw = replay(data, SlamConfig(association="nn"))
    assert raw.E <= 90
    scale = calibrate_odometry(data)
    assert scale[:2] == (1.0, 1.0) and scale[2] > 3.0  # the data set understates its heading noise
    calibrated = replay(data, SlamConfig(association="nn", odometry_noise_scale=scale))
    assert calibrated.E <= 68
    assert calibrated.observations_used > 0.8 * data.n_observations


def test_jcbb_is_not_worse_than_nn(data: LandmarkDataset) -> None:
    scale = calibrate_odometry(data)
    nn = replay(data, SlamConfig(association="nn", odometry_noise_scale=scale))
    jcbb = replay(data, SlamConfig(association="jcbb", odometry_noise_scale=scale))
    assert jcbb.E <= nn.E


def test_marker_observations_enter_as_known_landmarks(data: LandmarkDataset, gt_result) -> None:  # type: ignore[no-untyped-def]
    path = gt_result.path
    placed = {3: path[200, :2] + [2.0, 1.0], 8: path[900, :2] + [-1.5, 2.0]}
    pose, ids, zs = [], [], []
    for mid, xy in placed.items():
        for t in range(POSES):
            z, _, _ = predict(path[t], xy[None])
            if z[0, 0] <= 10.0:
                pose.append(t)
                ids.append(mid)
                zs.append(z[0])
    markers = MarkerObservations(np.array(pose), np.array(ids), np.array(zs))
    r = replay(data, SlamConfig(association="gt"), marker_observations=markers)
    assert set(r.estimate.markers) == set(placed)
    for mid, xy in placed.items():
        assert np.linalg.norm(r.estimate.markers[mid] - xy) < 1.0
    assert r.E == 0


def test_varying_observation_noise_is_used(data: LandmarkDataset) -> None:
    scaled = data.obs_cov * np.where(np.arange(data.n_observations) % 2, 1.0, 2.0)[:, None, None]
    r = replay(dataclasses.replace(data, obs_cov=scaled), SlamConfig(association="gt"))
    assert r.E == 0 and r.landmarks_created == r.landmarks_true


def _line_of_poses(step_sigma: np.ndarray) -> LandmarkDataset:
    """12 poses 1 m apart along x, each seeing the landmarks at (3, 1.5), (6, -1), (9, 1.2) within 3 m."""
    n = len(step_sigma) + 1
    marks = np.array([[3.0, 1.5], [6.0, -1.0], [9.0, 1.2]])
    pose, lm, z = [], [], []
    for t in range(n):
        for j, (mx, my) in enumerate(marks):
            if abs(mx - t) <= 3:
                pose.append(t), lm.append(j), z.append([np.hypot(mx - t, my), np.arctan2(my, mx - t)])
    cov = np.array([np.diag([s**2, s**2, (2 * s) ** 2]) for s in step_sigma])
    return LandmarkDataset("line", None, np.tile([1.0, 0.0, 0.0], (n - 1, 1)), cov, np.array(pose),
                           np.array(lm), np.array(z), np.tile(np.diag([0.01, 1e-4]), (len(pose), 1, 1)),
                           np.arange(n))  # fmt: skip


def test_a_step_far_weaker_than_the_rest_is_named_when_the_estimate_breaks_down() -> None:
    sigma = np.full(11, 0.01)
    assert replay(_line_of_poses(sigma), SlamConfig(association="nn")).E == 0
    sigma[4] = 100.0  # 1e4 times the others: weak, but the association still copes
    assert replay(_line_of_poses(sigma), SlamConfig(association="nn")).E == 0
    sigma[4] = 1e6  # each matrix on its own is fine; against the rest it is numerically singular
    with pytest.raises(SlamFailure, match=r"step from pose 4 to 5 has a standard deviation in x of 1e\+06 m, "
                                          r"1e\+08 times the data set's median step \(0.01 m\)"):  # fmt: skip
        replay(_line_of_poses(sigma), SlamConfig(association="nn"))
