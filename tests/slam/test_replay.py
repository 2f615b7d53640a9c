"""End-to-end replays of the first 1500 poses of Victoria Park (a few seconds in all), and of pose graphs
with loop closures against gtsam's batch optimum."""

import dataclasses

import gtsam
import numpy as np
import pytest

from lmslam.datasets import LandmarkDataset, load_dataset, victoria_park
from lmslam.geometry import (
    accumulate,
    between,
    from_range_bearing,
    inverse_transform_points,
    to_range_bearing,
    transform_points,
)
from lmslam.slam import LandmarkSLAM, MarkerObservations, SlamConfig, SlamFailure, replay
from lmslam.slam.jacobians import predict
from lmslam.slam.replay import _weak_step, calibrate_odometry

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


#: Once around a 10 m square in 1 m steps, turning left at each corner.
_SQUARE_STEPS = np.tile([1.0, 0.0, 0.0], (40, 1))
_SQUARE_STEPS[9::10, 2] = np.pi / 2


def _square_with_a_loop_closure(loop: bool) -> LandmarkDataset:
    """40 poses once around a 10 m square back to the start, 8 landmarks beside it, noisy odometry and
    observations, and (if ``loop``) a loop closure from the last pose to the first."""
    rng = np.random.default_rng(5)
    steps = _SQUARE_STEPS
    truth = accumulate(steps)
    odo_sd, obs_sd = np.array([0.05, 0.05, 0.02]), np.array([0.1, 0.02])
    marks = np.array([[5.0, -2], [12, 5], [5, 12], [-2, 5], [2, 2], [8, 8], [12, -2], [-2, 12]])
    pose, lm, z = [], [], []
    for t in range(1, len(truth)):
        rb = to_range_bearing(inverse_transform_points(truth[t], marks))
        for j in np.flatnonzero(rb[:, 0] < 6.0):
            pose.append(t), lm.append(j), z.append(rb[j] + rng.normal(0, obs_sd))
    loops = {}
    if loop:
        back = between(truth[-1], truth[0]) + rng.normal(0, odo_sd / 5)
        loops = {"loop_pose": [[40, 0]], "loop_z": [back], "loop_cov": [np.diag((odo_sd / 5) ** 2)]}
    obs_cov = np.tile(np.diag(obs_sd**2), (len(pose), 1, 1))
    return LandmarkDataset("square", None, steps + rng.normal(0, odo_sd, steps.shape),
                           np.tile(np.diag(odo_sd**2), (40, 1, 1)), np.array(pose), np.array(lm), np.array(z),
                           obs_cov, np.arange(41), **loops)  # fmt: skip


def _batch_optimum(data: LandmarkDataset) -> np.ndarray:
    """The data set's whole factor graph, built here independently of the replay, by Levenberg-Marquardt
    from dead reckoning: the path the replay must end at."""
    graph, initial = gtsam.NonlinearFactorGraph(), gtsam.Values()
    x = lambda i: gtsam.symbol("x", int(i))  # noqa: E731
    graph.add(gtsam.PriorFactorPose2(x(0), gtsam.Pose2(), gtsam.noiseModel.Isotropic.Sigma(3, 1e-3)))
    path = data.dead_reckoning()
    for i, p in enumerate(path):
        initial.insert(x(i), gtsam.Pose2(*p))
    edges = [(k, k + 1, data.odometry[k], data.odometry_cov[k]) for k in range(len(data.odometry))]
    edges += [(i, j, z, c) for (i, j), z, c in zip(data.loop_pose, data.loop_z, data.loop_cov, strict=True)]
    for i, j, z, c in edges:
        noise = gtsam.noiseModel.Gaussian.Covariance(c)
        graph.add(gtsam.BetweenFactorPose2(x(i), x(j), gtsam.Pose2(*z), noise))
    for t, j, (r, b), c in zip(data.obs_pose, data.obs_landmark, data.obs_z, data.obs_cov, strict=True):
        key = gtsam.symbol("l", int(j))
        if not initial.exists(key):
            initial.insert(key, transform_points(path[t], from_range_bearing([r, b])))
        noise = gtsam.noiseModel.Diagonal.Sigmas(np.sqrt(np.diag(c))[::-1])
        graph.add(gtsam.BearingRangeFactor2D(x(t), key, gtsam.Rot2(b), r, noise))
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(1e-12)
    return gtsam.utilities.extractPose2(gtsam.LevenbergMarquardtOptimizer(graph, initial, params).optimize())


def test_loop_closures_reach_the_estimate() -> None:
    """With the true associations the replay ends at the batch optimum of its whole graph, loop closure
    included; the closure pulls the last pose back to the start."""
    closed, open_ = _square_with_a_loop_closure(True), _square_with_a_loop_closure(False)
    optimum = _batch_optimum(closed)
    # measured: 6e-6 (relinearising past 1 mm), 1.9e-3 with the default threshold of 0.1
    tight = replay(closed, SlamConfig(association="gt", relinearize_threshold=1e-3))
    np.testing.assert_allclose(tight.path, optimum, atol=2e-5)
    result = replay(closed, SlamConfig(association="gt"))
    assert result.summary()["loop_closures"] == 1
    np.testing.assert_allclose(result.path, optimum, atol=5e-3)
    gap = {name: float(np.hypot(*replay(d, SlamConfig(association="gt")).path[-1, :2]))
           for name, d in (("closed", closed), ("open", open_))}  # fmt: skip
    assert gap["closed"] < 0.05 < gap["open"]
    nn = replay(closed, SlamConfig(association="nn"))  # measured: every association right, 8 landmarks
    assert (nn.loop_closures, nn.E, nn.landmarks_created) == (1, 0, 8)


def test_gtsams_pose_graph_replays_to_its_optimum() -> None:
    """pose2example.txt has no landmarks: the replay ends at gtsam's pose-graph optimum (E 0 by
    construction)."""
    data = load_dataset(gtsam.findExampleDataFile("pose2example.txt"))
    result = replay(data, SlamConfig(association="nn", relinearize_threshold=1e-3))
    assert result.E == 0 and result.loop_closures == 2
    np.testing.assert_allclose(result.path, _batch_optimum(data), atol=1e-8)  # measured: 6e-10


def test_close_loop_refuses_unknown_poses() -> None:
    slam = LandmarkSLAM(SlamConfig(), np.diag([0.01, 1e-4]))
    slam.move([1.0, 0.0, 0.0], np.eye(3) * 1e-4)
    with pytest.raises(ValueError, match=r"two different integer indices in 0..1, got 0 and 2"):
        slam.close_loop(0, 2, [1.0, 0.0, 0.0], np.eye(3))
    with pytest.raises(ValueError, match="got 1 and 1"):
        slam.close_loop(1, 1, [1.0, 0.0, 0.0], np.eye(3))


def test_a_false_loop_closure_is_outvoted_under_a_robust_kernel() -> None:
    """Place recognition can close a loop falsely: under robust_kernel the closure is down-weighted like a
    wrong association (measured: median path error 6.9 m Gaussian, 0.22 m Cauchy)."""
    good = _square_with_a_loop_closure(True)
    bad = dataclasses.replace(good, loop_pose=np.vstack([good.loop_pose, [[5, 25]]]),  # truly 14 m apart
                              loop_z=np.vstack([good.loop_z, [[0.0, 0.0, 0.0]]]),
                              loop_cov=np.concatenate([good.loop_cov, good.loop_cov]))  # fmt: skip
    truth = accumulate(_SQUARE_STEPS)[:, :2]
    error = {kernel: np.median(np.hypot(*(replay(bad, SlamConfig(association="gt", robust_kernel=kernel))
                                          .path[:, :2] - truth).T))
             for kernel in ("none", "cauchy")}  # fmt: skip
    assert error["cauchy"] < 0.5 < 2.0 < error["none"]


@pytest.mark.parametrize(
    ("i", "j", "cov", "why"),
    [
        (0.5, 1, np.eye(3), "integer indices"),
        (False, True, np.eye(3), "integer indices"),
        ("0", 1, np.eye(3), "integer indices"),
        (0, 1, np.zeros((3, 3)), "symmetric positive definite"),
        (0, 1, np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "symmetric positive definite"),
    ],
)
def test_a_bad_loop_closure_in_a_step_changes_nothing(
    i: object, j: object, cov: np.ndarray, why: str
) -> None:
    slam = LandmarkSLAM(SlamConfig(), np.diag([0.01, 1e-4]))
    loops = [(i, j, np.zeros(3), cov)]
    with pytest.raises(ValueError, match=why):
        slam.step([1.0, 0.0, 0.0], np.eye(3) * 1e-4, np.zeros((0, 2)), loop_closures=loops)  # type: ignore[arg-type]
    assert slam.n_poses == 1  # checked before the pose was added


def test_observation_covariances_that_vary_reach_the_estimate() -> None:
    """Half the observations four times as uncertain in range and bearing: the replay ends at the batch
    optimum weighted by each observation's own covariance (measured: 3e-5; 0.2 m with the first one for
    all)."""
    data = _square_with_a_loop_closure(False)
    k = np.where(np.arange(data.n_observations) % 2, 1.0, 25.0)[:, None, None]
    varying = dataclasses.replace(data, obs_cov=data.obs_cov * k)
    path = replay(varying, SlamConfig(association="gt", relinearize_threshold=1e-3)).path
    np.testing.assert_allclose(between(path, _batch_optimum(varying)), 0.0, atol=2e-4)


def test_a_marker_seen_only_from_the_first_pose_enters_the_estimate() -> None:
    data = _square_with_a_loop_closure(False)
    assert data.obs_offsets[1] == 0  # the data set itself sees nothing from pose 0
    z = to_range_bearing(np.array([[3.0, 1.0]]))
    markers = MarkerObservations(np.array([0]), np.array([7]), z)
    r = replay(data, SlamConfig(association="gt"), marker_observations=markers)
    assert set(r.estimate.markers) == {7}
    assert np.linalg.norm(r.estimate.markers[7] - [3.0, 1.0]) < 0.05


def test_landmarks_created_counts_the_features_made_not_the_true_landmarks() -> None:
    """The true landmarks at (3, 1.5) and (9, 1.2) share an id here: nearest neighbour makes three
    features of what the data set calls two landmarks."""
    data = _line_of_poses(np.full(11, 0.01))
    shared = dataclasses.replace(data, obs_landmark=np.where(data.obs_landmark == 2, 0, data.obs_landmark))
    r = replay(shared, SlamConfig(association="nn"))
    assert (r.landmarks_created, r.landmarks_true) == (3, 2) == (len(r.estimate.feature_ids), 2)


def test_marker_observations_of_unequal_lengths_are_refused() -> None:
    with pytest.raises(ValueError, match="lengths of pose, ids, z differ: 2, 2, 3"):
        MarkerObservations(np.array([0, 1]), np.array([0, 0]), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="lengths of pose, ids, z differ: 2, 1, 2"):
        MarkerObservations(np.array([0, 1]), np.array([0]), np.zeros((2, 2)))


def test_only_the_steps_up_to_the_breakdown_are_named() -> None:
    sigma = np.full(11, 0.01)
    sigma[8] = 1e6
    data = _line_of_poses(sigma)
    assert _weak_step(data, 5) == ""  # the weak step comes later
    assert "step from pose 8 to 9" in _weak_step(data, 9)
    no_sideways = dataclasses.replace(data, odometry_cov=data.odometry_cov * np.c_[[1.0, 0.0, 1.0]])
    assert _weak_step(no_sideways, 9) == ""  # a median of 0 leaves nothing to compare with


def _with_more_heading_noise(seed: int) -> LandmarkDataset:
    """The square with heading noise 3 times what its odometry covariance states."""
    data = _square_with_a_loop_closure(False)
    noise = np.random.default_rng(seed).normal(0, [0.0, 0.0, 0.06], data.odometry.shape)
    return dataclasses.replace(data, odometry=data.odometry + noise)


def test_the_calibration_starts_from_the_stated_noise_and_never_scales_down() -> None:
    understated = _with_more_heading_noise(0)
    scale = calibrate_odometry(understated)  # measured: 5.3
    assert scale[:2] == (1.0, 1.0) and scale[2] > 3.0
    assert calibrate_odometry(understated, SlamConfig(odometry_noise_scale=(1.0, 1.0, 4.0))) == scale
    data = _square_with_a_loop_closure(False)
    overstated = dataclasses.replace(data, odometry_cov=data.odometry_cov * np.c_[[1.0, 1.0, 100.0]])
    assert calibrate_odometry(overstated) == (1.0, 1.0, 1.0)  # never down
    # the heading competes with the bearing, not the range: an overstated range changes nothing (measured 1.1)
    loose_range = dataclasses.replace(data, obs_cov=data.obs_cov * np.c_[[100.0, 1.0]])
    assert calibrate_odometry(loose_range)[2] < 2.0
