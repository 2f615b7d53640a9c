"""LandmarkSLAM on small synthetic scenes whose answers are known."""

from dataclasses import dataclass

import numpy as np
import pytest

from lmslam import association
from lmslam.errors import ConfigError
from lmslam.metrics import association_error
from lmslam.slam import LandmarkSLAM, SlamConfig, SlamFailure
from lmslam.slam.jacobians import compose, predict

R = np.diag([0.03, 0.01]) ** 2  # [range, bearing]
ODO = np.diag([0.01, 0.005, 0.005]) ** 2


@dataclass
class Scene:
    landmarks: np.ndarray
    poses: np.ndarray  # (T+1, 3) true
    odometry: np.ndarray  # (T, 3) measured
    obs: list[tuple[np.ndarray, np.ndarray]]  # per step: true ids, z


def circle_scene(seed: int, steps: int = 250, radius: float = 5.0, sensor: float = 3.0) -> Scene:
    """Two laps of a circle through a jittered 4 m grid of landmarks, with noisy odometry and sensing."""
    rng = np.random.default_rng(seed)
    g = np.arange(-8.0, 8.1, 4.0)
    landmarks = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2) + rng.uniform(-0.5, 0.5, (len(g) ** 2, 2))
    v = 2 * np.pi * radius / 125
    u = np.array([v, 0.0, v / radius])
    poses = [np.array([radius, 0.0, np.pi / 2])]
    odometry, obs = [], []
    for _ in range(steps):
        poses.append(np.array(compose(tuple(poses[-1]), tuple(u))))
        odometry.append(u + rng.normal(0, np.sqrt(np.diag(ODO))))
        z, _, _ = predict(poses[-1], landmarks)
        ids = np.flatnonzero(z[:, 0] <= sensor)
        obs.append((ids, z[ids] + rng.normal(0, np.sqrt(np.diag(R)), (len(ids), 2))))
    return Scene(landmarks, np.array(poses), np.array(odometry), obs)


def run(scene: Scene, config: SlamConfig) -> tuple[LandmarkSLAM, np.ndarray]:
    slam = LandmarkSLAM(config, R, prior_pose=scene.poses[0])
    for u, (ids, z) in zip(scene.odometry, scene.obs, strict=True):
        est = slam.step(u, ODO, z, ids)
        assert est.shape == (len(ids),)
    return slam, slam.finish().path


@pytest.mark.parametrize("method", ["gt", "nn", "jcbb"])
def test_circle_scene_is_mapped_without_association_errors(method: str) -> None:
    scene = circle_scene(seed=1)
    slam, path = run(scene, SlamConfig(association=method))
    estimate = slam.finish()
    seen = np.unique(np.concatenate([ids for ids, _ in scene.obs]))
    assert association_error(estimate.true_ids, estimate.est_ids) == 0
    assert len(estimate.feature_ids) == len(seen)
    assert (estimate.est_ids >= 0).mean() > 0.9
    # one estimated feature per true one, and it sits where the landmark is
    pairs = {(int(t), int(e)) for t, e in zip(estimate.true_ids, estimate.est_ids, strict=True) if e >= 0}
    assert len({e for _, e in pairs}) == len(pairs) == len(seen)
    for t, e in pairs:
        assert np.linalg.norm(estimate.features[e] - scene.landmarks[t]) < 0.3
    assert path.shape == (len(scene.poses), 3)
    assert np.abs(path[:, :2] - scene.poses[:, :2]).max() < 0.5


def test_same_input_same_output() -> None:
    scene = circle_scene(seed=2, steps=120)
    a, pa = run(scene, SlamConfig())
    b, pb = run(scene, SlamConfig())
    np.testing.assert_array_equal(a.finish().est_ids, b.finish().est_ids)
    np.testing.assert_array_equal(pa, pb)


def test_the_newest_pose_enters_the_back_end_at_its_estimate(monkeypatch: pytest.MonkeyPatch) -> None:
    # A reset commits the newest pose before its scan. It must start where the local map predicts it, which
    # is close to where iSAM2 then puts it. The back end's fallback chains odometry from the last initial
    # value it was given: with a reset every scan, that is dead reckoning from the start.
    from lmslam.slam import backend as backend_module

    scene = circle_scene(seed=3, steps=125)
    scene.odometry[:, 0] *= 1.08  # odometry 8 % too long
    corrections: list[float] = []
    flush = backend_module.Backend.flush

    def spy(self: backend_module.Backend, initial: dict | None = None) -> None:
        pending = bool(self._pending_odometry)
        flush(self, initial)
        if pending:  # the newest pose went in, at _last_initial
            moved = np.subtract(self.pose_tuple(self.n_poses - 1)[:2], self._last_initial[:2])
            corrections.append(float(np.hypot(*moved)))

    monkeypatch.setattr(backend_module.Backend, "flush", spy)
    run(scene, SlamConfig(association="gt", local_map_scans=1))
    assert len(corrections) == len(scene.odometry) - 1  # every pose but the last, which finish() commits
    # measured: median 0.005 m, largest 0.10 (the loop closure); from dead reckoning 0.62 and 0.93
    assert np.median(corrections) < 0.02 and max(corrections) < 0.3


def _two_looks(offset_sigmas: float, **config: float) -> tuple[np.ndarray, int]:
    """See a landmark at 2 m, then (not moving) an observation offset in range by ``offset_sigmas``."""
    slam = LandmarkSLAM(SlamConfig(**config), R)
    assert list(slam.observe(np.array([[2.0, 0.3]]))) == [0]
    z = np.array([[2.0 + offset_sigmas * np.sqrt(R[0, 0]), 0.3]])
    est = slam.step(np.zeros(3), ODO, z)
    return est, slam.n_features


def test_new_feature_rule_has_a_no_mans_land_between_the_two_gates() -> None:
    # innovation variance ~ 2 R (the feature's own uncertainty from one look plus R): NIS ~ offset^2 / 2
    assert _two_looks(1.0) == ([0], 1)  # NIS 0.5: paired
    assert _two_looks(4.2) == ([-1], 1)  # NIS ~ 9: outside chi2_2(0.95) = 6, inside chi2_2(0.999) = 13.8
    assert _two_looks(7.0) == ([1], 2)  # NIS ~ 25: a new feature
    assert _two_looks(4.2, new_feature_confidence=0.95) == ([1], 2)  # one gate: every observation is used


def test_rival_test_drops_a_pairing_with_a_close_second() -> None:
    def second_look(**config: float) -> int:
        slam = LandmarkSLAM(SlamConfig(**config), R)
        slam.observe(np.array([[2.0, 0.3], [2.0, 0.36]]))  # two features 12 cm apart (6 bearing sigmas)
        return int(slam.step(np.zeros(3), ODO, np.array([[2.0, 0.332]]))[0])

    assert second_look() == 1  # plain NN: the nearer one
    assert second_look(pairing_margin=2.0) == -1  # the other is less than 2 NIS worse: ambiguous


def test_markers_are_known_landmarks() -> None:
    scene = circle_scene(seed=3, steps=130)
    marker = np.array([5.5, 2.0])
    slam = LandmarkSLAM(SlamConfig(), R, prior_pose=scene.poses[0])
    for t, (u, (ids, z)) in enumerate(zip(scene.odometry, scene.obs, strict=True)):
        zm, _, _ = predict(scene.poses[t + 1], marker[None])
        seen = zm[:, 0] <= 3.0
        slam.step(u, ODO, z, ids, marker_z=zm[seen], marker_ids=np.array([7])[seen])
    assert set(slam.marker_estimates()) == {7}
    np.testing.assert_allclose(slam.marker_estimates()[7], marker, atol=0.1)
    estimate = slam.finish()
    np.testing.assert_allclose(estimate.markers[7], marker, atol=0.1)
    assert len(estimate.features) == len(np.unique(np.concatenate([ids for ids, _ in scene.obs])))


def test_a_reset_keeps_the_markers_the_scan_observes() -> None:
    # A local map this small leaves a marker out of every rebuilt local map unless the reset is told the
    # scan observes it; it was then added to the graph a second time (gtsam: "key already exists").
    scene = circle_scene(seed=3, steps=40)
    marker = np.array([5.5, 2.0])
    slam = LandmarkSLAM(SlamConfig(local_map_scans=1, local_map_scale=0.01), R, prior_pose=scene.poses[0])
    for t, (u, (ids, z)) in enumerate(zip(scene.odometry, scene.obs, strict=True)):
        zm, _, _ = predict(scene.poses[t + 1], marker[None])
        slam.step(u, ODO, z, ids, marker_z=zm, marker_ids=np.array([7]))
    np.testing.assert_allclose(slam.finish().markers[7], marker, atol=0.1)


def test_pose_and_covariance_between_scans() -> None:
    slam = LandmarkSLAM(SlamConfig(), R, prior_pose=(1.0, 2.0, 0.5))
    covs = []
    for _ in range(3):
        slam.step(np.array([1.0, 0.0, 0.0]), ODO, np.empty((0, 2)))
        covs.append(slam.current_pose_cov())
    expected = (1.0 + 3 * np.cos(0.5), 2.0 + 3 * np.sin(0.5), 0.5)
    np.testing.assert_allclose(slam.current_pose(), expected, atol=1e-12)
    assert all(np.all(np.linalg.eigvalsh(c) > 0) for c in covs)
    assert covs[0][1, 1] < covs[1][1, 1] < covs[2][1, 1]  # the lateral uncertainty grows with the heading's
    assert slam.finish().path.shape == (4, 3)


def test_methods_are_looked_up_by_name(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []

    def greedy_first(z, z_hat, C, R, confidence=0.95):  # type: ignore[no-untyped-def]
        calls.append(len(z_hat))
        return np.zeros(len(z), dtype=int)

    monkeypatch.setitem(association.METHODS, "first", greedy_first)
    slam = LandmarkSLAM(SlamConfig(association="first"), R)
    slam.observe(np.array([[2.0, 0.3]]))
    assert list(slam.step(np.zeros(3), ODO, np.array([[2.01, 0.3]]))) == [0]
    assert calls == [1]


def test_bad_input() -> None:
    with pytest.raises(ConfigError, match="association"):
        LandmarkSLAM(SlamConfig(association="nope"), R)
    slam = LandmarkSLAM(SlamConfig(), R)
    with pytest.raises(ValueError, match="z must"):
        slam.step(np.zeros(3), ODO, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="odometry_cov"):
        slam.step(np.zeros(3), np.eye(2), np.empty((0, 2)))
    with pytest.raises(ValueError, match="true_ids"):
        LandmarkSLAM(SlamConfig(association="gt"), R).step(np.zeros(3), ODO, np.array([[1.0, 0.0]]))
    with pytest.raises(SlamFailure):
        slam.step(np.zeros(3), np.diag([1e-4, -1e-4, 1e-4]), np.array([[1.0, 0.0]]))


@pytest.mark.parametrize("method", ["nn", "jcbb"])
def test_a_numerically_broken_local_map_is_a_slam_failure(method: str) -> None:
    """A covariance gone indefinite fails the run as SlamFailure (an episode counted as failed), not as a
    ValueError from inside the association that would stop an experiment."""
    scene = circle_scene(0, steps=20)
    slam = LandmarkSLAM(SlamConfig(association=method), R, prior_pose=scene.poses[0])
    for u, (ids, z) in zip(scene.odometry[:-1], scene.obs[:-1], strict=True):
        slam.step(u, ODO, z, ids)
    P = slam._local.P
    P *= -1e3  # in place (the local map hands out a view of its covariance), beyond what a move adds
    ids, z = scene.obs[-1]
    with pytest.raises(SlamFailure, match="front end at pose 20: C must be positive semi-definite"):
        slam.step(scene.odometry[-1], ODO, z, ids)
