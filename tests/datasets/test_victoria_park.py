"""Victoria Park as read here against gtsam.load2D on the same file: counts, deltas, noise, measurements."""

import gtsam
import numpy as np
import pytest

from lmslam.datasets import victoria_park
from lmslam.datasets.victoria_park import victoria_park_path
from lmslam.errors import MissingDataError
from lmslam.geometry import wrap_angle


@pytest.fixture(scope="module")
def load2d() -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
    return gtsam.load2D(str(victoria_park_path()))


def test_counts() -> None:
    d = victoria_park()
    assert (d.n_poses, d.n_landmarks, d.n_observations) == (6969, 151, 3640)
    assert d.name == "victoria-park"
    assert np.any(np.diff(d.pose_ids) > 1)  # ids are not contiguous ...
    assert len(np.intersect1d(d.pose_ids, d.landmark_ids)) == 0  # ... landmark ids fill the gaps
    assert np.diff(d.obs_offsets).max() == 2
    assert victoria_park() is d  # cached


def test_factor_and_value_counts_match_load2d(load2d: tuple) -> None:
    graph, values = load2d
    d = victoria_park()
    assert graph.size() == 10608 == len(d.odometry) + d.n_observations
    assert values.size() == 7120 == d.n_poses + d.n_landmarks


def test_odometry_and_its_noise_match_load2d(load2d: tuple) -> None:
    graph, _ = load2d
    d = victoria_park()
    between = [graph.at(k) for k in range(graph.size()) if isinstance(graph.at(k), gtsam.BetweenFactorPose2)]
    assert len(between) == len(d.odometry)
    keys = np.array([f.keys() for f in between])
    np.testing.assert_array_equal(keys, np.column_stack([d.pose_ids[:-1], d.pose_ids[1:]]))
    ref = np.array([[f.measured().x(), f.measured().y(), f.measured().theta()] for f in between])
    np.testing.assert_allclose(d.odometry, ref, rtol=0, atol=1e-15)
    sigmas = np.array([f.noiseModel().sigmas() for f in between])
    np.testing.assert_allclose(np.sqrt(np.diagonal(d.odometry_cov, axis1=1, axis2=2)), sigmas, rtol=1e-12)
    np.testing.assert_allclose(sigmas, np.tile([0.01, 0.002, 0.002], (len(sigmas), 1)), rtol=1e-12)


def test_observations_match_load2d(load2d: tuple) -> None:
    graph, _ = load2d
    d = victoria_park()
    br = [graph.at(k) for k in range(graph.size()) if isinstance(graph.at(k), gtsam.BearingRangeFactor2D)]
    assert len(br) == d.n_observations
    pose = np.array([f.keys()[0] for f in br])
    lm = np.array([gtsam.Symbol(f.keys()[1]).index() for f in br])
    order = np.argsort(np.searchsorted(d.pose_ids, pose), kind="stable")
    np.testing.assert_array_equal(d.pose_ids[d.obs_pose], pose[order])
    np.testing.assert_array_equal(d.obs_landmark, lm[order])
    rng = np.array([br[k].measured().range() for k in order])
    bearing = np.array([br[k].measured().bearing().theta() for k in order])
    np.testing.assert_allclose(d.obs_z[:, 0], rng, rtol=1e-12)
    np.testing.assert_allclose(wrap_angle(d.obs_z[:, 1] - bearing), 0.0, atol=1e-12)
    # gtsam's order is [bearing, range]; ours is [range, bearing]
    sig = np.array([br[k].noiseModel().sigmas() for k in order])
    np.testing.assert_allclose(sig, np.tile([0.2, np.sqrt(0.4)], (len(sig), 1)), rtol=1e-12)
    np.testing.assert_allclose(np.sqrt(np.diagonal(d.obs_cov, axis1=1, axis2=2)), sig[:, ::-1], rtol=1e-12)
    assert np.all(d.obs_cov[:, 0, 1] == 0.0)


def test_dead_reckoning_matches_load2d_initial_values(load2d: tuple) -> None:
    _, values = load2d
    d = victoria_park()
    ref = np.array([[p.x(), p.y(), p.theta()] for p in (values.atPose2(int(k)) for k in d.pose_ids)])
    path = d.dead_reckoning()
    np.testing.assert_allclose(path[:, :2], ref[:, :2], atol=1e-9)
    np.testing.assert_allclose(wrap_angle(path[:, 2] - ref[:, 2]), 0.0, atol=1e-9)


@pytest.mark.parametrize("error", [RuntimeError, ValueError])
def test_a_gtsam_without_the_file_is_missing_data(error: type, monkeypatch: pytest.MonkeyPatch) -> None:
    def not_there(name: str) -> str:
        raise error(f"{name} not found")

    monkeypatch.setattr(gtsam, "findExampleDataFile", not_there)
    with pytest.raises(MissingDataError, match="victoria_park.txt"):
        victoria_park_path()
