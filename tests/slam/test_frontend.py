"""LandmarkSLAM on small synthetic scenes whose answers are known."""

from dataclasses import dataclass

import numpy as np
import pytest

from lmslam import association
from lmslam.errors import ConfigError
from lmslam.metrics import association_error
from lmslam.slam import LandmarkSLAM, SlamConfig, SlamFailure
from lmslam.slam.frontend import _checked_assignment, _largest_eig, _nis, _quad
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


_SEEN = np.array([[2.0, 0.1]])
_BAD_STEPS = {  # step(...) keyword arguments refused, each with what its error says
    "z of shape (3,)": ({"z": [1.0, 2.0, 3.0]}, ValueError, "z must"),
    "z with a NaN": ({"z": [[np.nan, 0.1]]}, ValueError, "z must"),
    "true_ids of the wrong length": ({"true_ids": [1, 2]}, ValueError, "true_ids"),
    "float true_ids": ({"true_ids": [0.5]}, ValueError, "true_ids"),
    "marker_ids without marker_z": ({"marker_ids": [1]}, ValueError, "marker_ids"),
    "marker_z without marker_ids": ({"marker_z": [[1.0, 0.0]]}, ValueError, "marker_ids"),
    "a negative marker id": ({"marker_z": [[1.0, 0.0]], "marker_ids": [-1]}, ValueError, "marker_ids"),
    "marker_z with a NaN": ({"marker_z": [[np.nan, 0.0]], "marker_ids": [0]}, ValueError, "marker_z"),
    "z_cov of the wrong shape": ({"z_cov": np.eye(3)}, ValueError, "z_cov"),
    "z_cov with an inf": ({"z_cov": np.full((1, 2, 2), np.inf)}, ValueError, "z_cov"),
    "odometry of shape (2,)": ({"odometry": [1.0, 0.0]}, ValueError, "odometry"),
    "odometry_cov of shape (2, 2)": ({"odometry_cov": np.eye(2)}, ValueError, "odometry_cov"),
    "odometry_cov not positive definite": ({"odometry_cov": -ODO}, SlamFailure, "not positive definite"),
    "a loop closure to no pose": ({"loop_closures": [(0, 5, np.zeros(3), ODO)]}, ValueError, "poses"),
}


@pytest.mark.parametrize("what", list(_BAD_STEPS))
def test_a_step_refused_changes_nothing(what: str) -> None:
    """A caller who catches a refused step and goes on gets the run without that call: no extra pose, no
    observation recorded, the same final estimate."""
    bad, error, match = _BAD_STEPS[what]

    def run(with_bad_call: bool) -> tuple[list[int], object]:
        slam = LandmarkSLAM(SlamConfig(association="nn"), R)
        slam.step([1.0, 0.0, 0.0], ODO, _SEEN, true_ids=[0])
        counts = [slam.n_poses]
        if with_bad_call:
            call = {"odometry": [1.0, 0.0, 0.0], "odometry_cov": ODO, "z": _SEEN, "true_ids": [0], **bad}
            with pytest.raises(error, match=match):
                slam.step(**call)
        counts.append(slam.n_poses)
        slam.step([1.0, 0.0, 0.0], ODO, np.array([[1.0, 0.1]]), true_ids=[0])
        counts.append(slam.n_poses)
        return counts, slam.finish()

    (counts, est), (counts_ref, ref) = run(True), run(False)
    assert counts == counts_ref == [2, 2, 3]
    np.testing.assert_array_equal(est.path, ref.path)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(est.true_ids, ref.true_ids)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(est.est_ids, ref.est_ids)  # type: ignore[attr-defined]


def test_a_gt_step_without_true_ids_changes_nothing() -> None:
    slam = LandmarkSLAM(SlamConfig(association="gt"), R)
    with pytest.raises(ValueError, match="needs true_ids"):
        slam.step([1.0, 0.0, 0.0], ODO, _SEEN)
    assert slam.n_poses == 1
    slam.step([1.0, 0.0, 0.0], ODO, _SEEN, true_ids=[3])
    assert slam.n_poses == 2 and slam.finish().path.shape == (2, 3)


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


def test_closed_form_2x2_helpers_equal_numpy() -> None:
    rng = np.random.default_rng(5)
    L = rng.normal(size=(20, 2, 2))
    S = L @ L.transpose(0, 2, 1) + 0.1 * np.eye(2)  # correlated covariances
    v = rng.normal(size=(20, 2))
    np.testing.assert_allclose(_nis(v, S), [x @ np.linalg.solve(s, x) for x, s in zip(v, S, strict=True)])
    np.testing.assert_allclose(_quad(v, S), [x @ s @ x for x, s in zip(v, S, strict=True)])
    np.testing.assert_allclose(_largest_eig(S), np.linalg.eigvalsh(S)[:, 1])


@pytest.mark.parametrize("answer", [[0, 0], [2, -1], [-2, 0], [0.0, 1.0]])
def test_a_method_of_ones_own_must_pair_distinct_candidates_in_range(answer: list) -> None:
    # 2 observations, 2 candidates: a candidate twice, index 2 (= n), below -1, or floats are refused
    with pytest.raises(ConfigError, match="method 'mine' must return 2 integers in -1..1"):
        _checked_assignment(np.array(answer), 2, 2, "mine")
    assert _checked_assignment(np.array([1, -1]), 2, 2, "mine").tolist() == [1, -1]
    with pytest.raises(ConfigError, match=r"return 1 integer in -1\.\.0 for 1 observation and 1 candidate,"):
        _checked_assignment(np.array([1]), 1, 1, "mine")


def test_rival_test_keeps_a_pairing_without_a_close_second() -> None:
    # one feature, observed again within 1 sigma: nothing competes with the pairing, whatever the margin
    assert _two_looks(1.0, pairing_margin=2.0) == ([0], 1)
    assert _two_looks(1.0, pairing_margin=np.inf) == ([0], 1)


def test_gt_observations_of_one_new_id_in_one_scan_make_one_feature() -> None:
    slam = LandmarkSLAM(SlamConfig(association="gt"), R)
    est = slam.observe(np.array([[2.0, 0.3], [2.01, 0.3]]), true_ids=np.array([5, 5]))
    assert est.tolist() == [0, 0] and slam.n_features == 1
    assert slam.finish().features.shape == (1, 2)


def test_final_markers_are_matched_to_their_ids_whatever_the_order_first_seen() -> None:
    slam = LandmarkSLAM(SlamConfig(), R)
    none = np.empty((0, 2))
    slam.observe(none, marker_z=np.array([[2.0, 0.0]]), marker_ids=np.array([9]))  # ahead, at (2, 0)
    slam.step(np.zeros(3), ODO, none, marker_z=np.array([[2.0, np.pi / 2]]), marker_ids=np.array([3]))
    markers = slam.finish().markers
    assert set(markers) == {3, 9}
    np.testing.assert_allclose(markers[9], [2.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(markers[3], [0.0, 2.0], atol=1e-6)


def test_marker_id_zero_is_a_marker_and_negative_ids_are_refused() -> None:
    slam = LandmarkSLAM(SlamConfig(), R)
    slam.observe(np.empty((0, 2)), marker_z=np.array([[2.0, 0.0]]), marker_ids=np.array([0]))
    np.testing.assert_allclose(slam.marker_estimates()[0], [2.0, 0.0], atol=1e-9)
    with pytest.raises(ValueError, match="marker_ids"):
        slam.observe(np.empty((0, 2)), marker_z=np.array([[2.0, 0.0]]), marker_ids=np.array([-1]))


def test_pose_covariance_after_two_steps_by_hand() -> None:
    # From a (nearly) exact prior, two 1 m steps straight ahead: the heading noise of the first step
    # (0.005^2) becomes lateral noise 1 m later, on top of the two steps' own lateral noise.
    slam = LandmarkSLAM(SlamConfig(), R, prior_sigmas=(1e-6, 1e-6, 1e-6))
    for _ in range(2):
        slam.step(np.array([1.0, 0.0, 0.0]), ODO, np.empty((0, 2)))
    cov = slam.current_pose_cov()
    np.testing.assert_allclose(np.diag(cov), [2e-4, 3 * 2.5e-5, 2 * 2.5e-5], rtol=1e-6)
    np.testing.assert_allclose(abs(cov[1, 2]), 2.5e-5, rtol=1e-6)
    assert cov[0, 1] == cov[0, 2] == 0.0


def test_the_final_marginals_by_hand() -> None:
    """As `test_pose_covariance_after_two_steps_by_hand`, now from the back end after finish: pose 2 in its
    own frame; a feature seen once, 2 m straight ahead of the (nearly exact) prior, has the range variance
    along x and (2 m x bearing sigma)^2 across; a marker seen so from pose 1 also carries pose 1's lateral
    and heading noise; the blocks come in the order asked."""
    slam = LandmarkSLAM(SlamConfig(association="gt"), R, prior_sigmas=(1e-6, 1e-6, 1e-6))
    slam.observe(z=[[2.0, 0.0]], true_ids=[0])
    slam.step(np.array([1.0, 0.0, 0.0]), ODO, np.empty((0, 2)), marker_z=[[2.0, 0.0]], marker_ids=[5])
    slam.step(np.array([1.0, 0.0, 0.0]), ODO, np.empty((0, 2)))
    with pytest.raises(RuntimeError, match="finish"):
        slam.covariance(poses=[2])
    slam.finish()
    pose = slam.covariance(poses=[2])
    np.testing.assert_allclose(np.diag(pose), [2e-4, 3 * 2.5e-5, 2 * 2.5e-5], rtol=1e-4)
    np.testing.assert_allclose(np.diag(slam.covariance(features=[0])), [9e-4, 4e-4], rtol=1e-4)
    marker = np.diag(slam.covariance(markers=[5]))  # pose 1: x 1e-4, y 2.5e-5, heading 2.5e-5 (x 2 m)
    np.testing.assert_allclose(marker, [9e-4 + 1e-4, 4e-4 + 2.5e-5 + 4 * 2.5e-5], rtol=1e-4)
    joint = slam.covariance(poses=[2, 0], features=[0], markers=[5])
    assert joint.shape == (10, 10) and np.allclose(joint, joint.T) and np.all(np.linalg.eigvalsh(joint) > 0)
    np.testing.assert_allclose(joint[:3, :3], pose, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(np.diag(joint[3:6, 3:6]), [1e-12] * 3, rtol=1e-3)  # pose 0: the prior
    assert slam.covariance().shape == (0, 0)
    for bad, why in (({"poses": [3]}, "pose 3 does not exist: there are 3 poses, 0 to 2"),
                     ({"features": [1]}, "feature 1 does not exist"),
                     ({"markers": [4]}, r"marker 4 was never observed \(observed: \[5\]\)"),
                     ({"poses": [1, 1]}, "at most once")):  # fmt: skip
        with pytest.raises(ValueError, match=why):
            slam.covariance(**bad)


def test_odometry_noise_scale_scales_each_variance() -> None:
    # D cov D with D = diag(sqrt(scale)): variances times the scale, covariances times sqrt(s_i s_j)
    odo = np.array([[1e-4, 2e-5, 0.0], [2e-5, 4e-5, 0.0], [0.0, 0.0, 1e-5]])
    slam = LandmarkSLAM(SlamConfig(odometry_noise_scale=(4.0, 1.0, 9.0)), R, prior_sigmas=(1e-6,) * 3)
    slam.step(np.array([1.0, 0.0, 0.0]), odo, np.empty((0, 2)))
    expected = np.array([[4e-4, 4e-5, 0.0], [4e-5, 4e-5, 0.0], [0.0, 0.0, 9e-5]])
    np.testing.assert_allclose(slam.current_pose_cov(), expected, rtol=1e-6, atol=1e-11)


def test_the_association_gates_with_the_scans_own_noise() -> None:
    # A second look 7 range sigmas off: a new feature under R (NIS ~ 25), but paired when the scan's z_cov
    # says its noise is 100 R (NIS ~ 49 / 101).
    for z_cov, expected in ((None, ([1], 2)), (100 * R[None], ([0], 1))):
        slam = LandmarkSLAM(SlamConfig(), R)
        slam.observe(np.array([[2.0, 0.3]]))
        est = slam.step(np.zeros(3), ODO, np.array([[2.0 + 7 * np.sqrt(R[0, 0]), 0.3]]), z_cov=z_cov)
        assert (est.tolist(), slam.n_features) == expected


def test_index_refreshes_every_index_refresh_scans_resets(monkeypatch: pytest.MonkeyPatch) -> None:
    # A reset every scan (local_map_scans 1) and a refresh every scan (index_refresh_scans 1)
    calls = {"reset": 0, "refresh": 0}
    reset, refresh = LandmarkSLAM._reset, LandmarkSLAM._refresh_index

    def spy_reset(self: LandmarkSLAM, *args: object) -> None:
        calls["reset"] += 1
        reset(self, *args)

    def spy_refresh(self: LandmarkSLAM) -> None:
        calls["refresh"] += 1
        refresh(self)

    monkeypatch.setattr(LandmarkSLAM, "_reset", spy_reset)
    monkeypatch.setattr(LandmarkSLAM, "_refresh_index", spy_refresh)
    slam = LandmarkSLAM(SlamConfig(local_map_scans=1, index_refresh_scans=1), R)
    slam.observe(np.array([[2.0, 0.3]]))
    for _ in range(6):
        slam.step(np.zeros(3), ODO, np.array([[2.0, 0.3]]))
    assert calls == {"reset": 6, "refresh": 6}
