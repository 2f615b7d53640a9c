"""lmslam.sim.replay_deployment on a small synthetic recorded run (two laps of a circle)."""

import dataclasses
import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from lmslam.datasets import LandmarkDataset, write_g2o
from lmslam.errors import ConfigError
from lmslam.geometry import between, from_range_bearing, inverse_transform_points, to_range_bearing
from lmslam.policy.baselines import AlwaysPolicy, EquidistantPolicy, NeverPolicy
from lmslam.sim.interfaces import DecisionState, EpisodeInfo
from lmslam.sim.replay_deployment import (
    STREAMS,
    ReplayDeployment,
    ReplayDeploymentConfig,
    detector_radius,
    view,
)
from lmslam.slam import SlamConfig

RADIUS, POSES = 10.0, 151  # two laps of a 10 m circle, ~0.84 m per step
R = np.diag([0.05**2, 0.01**2])


def circle_run(tmp: Path, loop_closures: bool = False) -> Path:
    """A recorded run: odometry along two laps, range-bearing observations of 12 landmarks (true ids); with
    ``loop_closures``, each pose of the second lap also sees its twin of the first one lap back."""
    rng = np.random.default_rng(0)
    a = np.linspace(0.0, 4 * np.pi, POSES)
    path = np.stack([RADIUS * np.cos(a), RADIUS * np.sin(a), a + np.pi / 2], axis=1)
    odometry = np.array([between(path[i], path[i + 1]) for i in range(POSES - 1)])
    odometry += rng.normal(0, [0.01, 0.005, 0.002], odometry.shape)
    landmarks = np.stack([13 * np.cos(np.arange(12) * np.pi / 6), 13 * np.sin(np.arange(12) * np.pi / 6)], 1)
    obs_pose, obs_lm, obs_z = [], [], []
    for t in range(POSES):
        rb = to_range_bearing(inverse_transform_points(np.repeat(path[t][None], 12, 0), landmarks))
        for j in np.flatnonzero((rb[:, 0] < 6.0) & (np.abs(rb[:, 1]) < 1.3)):
            obs_pose.append(t)
            obs_lm.append(j)
            obs_z.append(rb[j] + rng.normal(0, [0.05, 0.01]))
    data = LandmarkDataset(
        name="circle", path=None, odometry=odometry,
        odometry_cov=np.repeat(np.diag([0.01**2, 0.005**2, 0.002**2])[None], POSES - 1, 0),
        obs_pose=np.array(obs_pose), obs_landmark=np.array(obs_lm) + 1000, obs_z=np.array(obs_z),
        obs_cov=np.repeat(R[None], len(obs_pose), 0), pose_ids=np.arange(POSES),
    )  # fmt: skip
    if loop_closures:
        lap = (POSES - 1) // 2
        pairs = np.stack([np.arange(lap), np.arange(lap) + lap], axis=1)
        z = np.array([between(path[i], path[j]) for i, j in pairs])
        cov = np.repeat(np.diag([0.05, 0.05, 0.02])[None] ** 2, lap, 0)
        data = dataclasses.replace(data, loop_pose=pairs, loop_z=z, loop_cov=cov)
    return write_g2o(data, tmp / "circle.g2o")


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory) -> ReplayDeployment:
    file = circle_run(tmp_path_factory.mktemp("run"))
    config = ReplayDeploymentConfig(decision_every_m=5.0, radius_m=4.0, fov_deg=180.0, min_range_m=0.5)
    return ReplayDeployment.prepare(str(file), config, SlamConfig())


class Recorder:
    """Drops at the decision points listed; keeps every state it was shown."""

    name = "recorder"

    def __init__(self, drop_at: set[int]) -> None:
        self.drop_at, self.states = drop_at, []

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        self.info = info

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        self.states.append(state)
        return state.step in self.drop_at


def test_decision_points_follow_the_reference_path(deployment: ReplayDeployment) -> None:
    ref = deployment.reference.path
    assert ref.shape == (POSES, 3)
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref[:, :2], axis=0).T))])
    poses = deployment.decision_poses()
    assert len(poses) == math.floor(travelled[-1] / 5.0 + 1e-9)  # one per 5 m
    assert np.all(np.floor(travelled[poses] / 5.0) > np.floor(travelled[poses - 1] / 5.0))
    assert deployment.info().expected_decisions == len(poses)
    # the reference run sees every landmark in view of the circle: the data set's own detection rate
    assert 0.5 < deployment.reference.detection_rate <= 1.0


def test_states_and_marker_observations(deployment: ReplayDeployment) -> None:
    policy = Recorder({2, 6})
    rows, drops = deployment.decide(policy, np.random.default_rng(1))
    poses = deployment.decision_poses()
    assert list(drops) == [poses[2], poses[6]]
    battery = rows[:, 0]
    assert battery[0] < 100 and np.all(np.diff(battery) < 0) and battery[-1] >= 0
    assert list(rows[:3, 1]) == [5, 5, 5] and rows[3, 1] == 4 and np.all(rows[:, 3] == -1)
    ref = deployment.reference.path
    s = policy.states[4]  # after the first drop: the distance on the reference path
    assert s.nearest_marker_m == pytest.approx(np.hypot(*(ref[poses[4], :2] - ref[drops[0], :2])))
    assert math.isinf(policy.states[0].nearest_marker_m)

    obs = deployment.marker_observations(drops, np.random.default_rng(2))
    assert set(obs.ids.tolist()) == {0, 1}
    for j, t in enumerate(drops):
        mine = obs.ids == j
        assert obs.pose[mine].min() > t  # from the next pose on
        rb = to_range_bearing(
            inverse_transform_points(ref[obs.pose[mine]], np.repeat(ref[t, :2][None], mine.sum(), 0))
        )
        assert np.all(rb[:, 0] <= 4.0) and np.all(rb[:, 0] >= 0.5) and np.all(np.abs(rb[:, 1]) <= np.pi / 2)
        resid = obs.z[mine] - rb
        assert (
            np.abs(resid[:, 0]).max() < 5 * 0.05 and np.abs(resid[:, 1]).max() < 5 * 0.01
        )  # the data set's R


def test_episode_scores_and_is_reproducible(deployment: ReplayDeployment) -> None:
    never = deployment.run(NeverPolicy(), 3)
    always = deployment.run(AlwaysPolicy(), 3)
    assert not never.failed and never.markers_dropped == 0 and always.markers_dropped == 5
    assert never.loop_closures == 0
    assert np.isfinite([never.E, never.trans_err, never.rot_err, never.ate]).all()
    assert always.markers_true.shape == (5, 2) and np.isfinite(always.markers_est).all()
    assert np.allclose(always.markers_est, always.markers_true, atol=1.0)
    again = pickle.loads(pickle.dumps(deployment)).run(EquidistantPolicy(), 4)  # in another "process"
    first = deployment.run(EquidistantPolicy(), 4)
    assert (again.E, again.trans_err, again.markers_dropped) == (
        first.E,
        first.trans_err,
        first.markers_dropped,
    )
    assert deployment("circle", NeverPolicy(), 3).E == never.E  # the learner's runner interface
    # the part of E after each decision: all of it before the first observation, never growing, >= 0
    for r in (never, always, first):
        assert len(r.E_to_go) == len(r.decisions) and r.E_to_go[0] <= r.E
        assert np.all(np.diff(r.E_to_go) <= 0) and r.E_to_go.min() >= 0


def test_e_to_go_is_e_made_after_each_decision_pose(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from lmslam.metrics import association_error
    from lmslam.sim import replay_deployment as module

    # a gate so narrow that the clean run makes association errors all along (E 47 here)
    config = ReplayDeploymentConfig(decision_every_m=5.0, radius_m=4.0, fov_deg=180.0, min_range_m=0.5)
    slam = SlamConfig(confidence=0.5, new_feature_confidence=0.5)
    deployment = ReplayDeployment.prepare(str(circle_run(tmp_path)), config, slam)

    replays = []
    original = module.replay

    def spy(*args, **kwargs):  # noqa: ANN002, ANN003
        replays.append(original(*args, **kwargs))
        return replays[-1]

    monkeypatch.setattr(module, "replay", spy)
    r = deployment.run(NeverPolicy(), 3)
    est = replays[-1].estimate
    obs_pose = deployment.data.obs_pose
    for k, t in enumerate(deployment.decision_poses()[: len(r.decisions)]):
        n = int(np.sum(obs_pose <= t))  # the observations up to the decision's pose made E of that prefix
        assert r.E_to_go[k] == r.E - association_error(est.true_ids[:n], est.est_ids[:n])
    assert r.E_to_go[0] > r.E_to_go[-1]  # errors were made between the first and the last decision


def test_a_noisy_range_below_min_range_is_not_reported(
    deployment: ReplayDeployment, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a range noise of 1 m: of the markers in view (0.5 to 4 m away), some read closer than min_range_m
    data = deployment.data
    cov = np.repeat(np.diag([1.0, 0.01**2])[None], data.n_observations, 0)
    noisy = dataclasses.replace(data, obs_cov=cov)
    monkeypatch.setattr(ReplayDeployment, "data", property(lambda self: noisy))
    drops = deployment.decision_poses()[[2, 6]]
    obs = deployment.marker_observations(drops, np.random.default_rng(2))
    ref = deployment.reference.path
    in_view = 0
    for t in drops:
        later = ref[t + 1 :]
        marker = np.repeat(ref[t, :2][None], len(later), 0)
        in_view += int(view(noisy, deployment.config, later, marker)[1].sum())
    assert len(obs.z) > 0 and obs.z[:, 0].min() >= 0.5
    assert 0.5 * in_view < len(obs.z) < in_view


def test_bad_config_names_the_key() -> None:
    with pytest.raises(ConfigError, match="deployment.decision_every_m"):
        ReplayDeploymentConfig(decision_every_m=0.0)
    with pytest.raises(ConfigError, match="deployment.detection_probability"):
        ReplayDeploymentConfig(detection_probability=1.5)
    with pytest.raises(ConfigError, match="deployment.poses"):
        ReplayDeploymentConfig(poses=1)
    with pytest.raises(ConfigError, match="deployment.min_range_m"):
        ReplayDeploymentConfig(min_range_m=0.0)


def test_a_data_sets_loop_closures_reach_the_slam_and_are_counted(
    tmp_path: Path, deployment: ReplayDeployment
) -> None:
    config = ReplayDeploymentConfig(decision_every_m=5.0, radius_m=4.0, fov_deg=180.0, min_range_m=0.5)
    closed = ReplayDeployment.prepare(str(circle_run(tmp_path, loop_closures=True)), config, SlamConfig())
    result = closed.run(NeverPolicy(), 3)
    assert not result.failed and result.loop_closures == closed.data.n_loop_closures == (POSES - 1) // 2
    assert not np.allclose(result.est_path, deployment.run(NeverPolicy(), 3).est_path)  # the same run without


def test_more_bad_config_names_the_key() -> None:
    with pytest.raises(ConfigError, match="deployment.fov_deg"):
        ReplayDeploymentConfig(fov_deg=361.0)
    with pytest.raises(ConfigError, match="deployment.markers"):
        ReplayDeploymentConfig(markers=-1)
    assert ReplayDeploymentConfig(fov_deg=360.0, markers=0).fov_deg == 360.0


def test_the_default_detector_reaches_as_far_and_as_wide_as_the_data_set_observes(
    deployment: ReplayDeployment,
) -> None:
    data = deployment.data
    reach, wide = data.obs_z[:, 0].max(), np.abs(data.obs_z[:, 1]).max()
    config = ReplayDeploymentConfig(min_range_m=0.5)  # radius_m = fov_deg = 0: the data set's own
    assert detector_radius(data, config) == reach and detector_radius(data, deployment.config) == 4.0
    pose = np.zeros((6, 3))
    rb = np.array([[0.99 * reach, 0.0], [1.01 * reach, 0.0], [2.0, 0.99 * wide], [2.0, 1.01 * wide],
                   [2.0, -0.99 * wide], [2.0, -1.01 * wide]])  # fmt: skip
    _, seen = view(data, config, pose, from_range_bearing(rb))
    assert seen.tolist() == [True, False, True, False, True, False]


def test_battery_and_marker_offsets_at_each_decision(deployment: ReplayDeployment) -> None:
    policy = Recorder({1, 3})
    rows, drops = deployment.decide(policy, np.random.default_rng(1))
    ref, poses = deployment.reference.path, deployment.decision_poses()
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref[:, :2], axis=0).T))])
    np.testing.assert_allclose(rows[:, 0], 100.0 * (1.0 - travelled[poses[: len(rows)]] / travelled[-1]))
    s = policy.states[5]  # two markers behind: their offsets in the robot's frame
    np.testing.assert_allclose(s.marker_offsets, inverse_transform_points(ref[poses[5]], ref[drops, :2]))
    assert not np.allclose(s.marker_offsets, ref[drops, :2] - ref[poses[5], :2], atol=0.1)


def test_a_detection_probability_of_0_takes_the_data_sets_own_rate(deployment: ReplayDeployment) -> None:
    config = dataclasses.replace(deployment.config, detection_probability=0.0)
    own = dataclasses.replace(deployment, config=config)
    rate = deployment.reference.detection_rate
    assert own.detection_probability == rate < 1.0 and deployment.detection_probability == 1.0
    drops = deployment.decision_poses()[[2, 6]]
    every = deployment.marker_observations(drops, np.random.default_rng(5))
    some = own.marker_observations(drops, np.random.default_rng(5))
    assert 0.5 * rate * len(every.z) < len(some.z) < len(every.z)


def test_the_streams_are_spawned_in_their_documented_order(deployment: ReplayDeployment) -> None:
    class Seen(Recorder):
        def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
            self.state = rng.bit_generator.state

    policy = Seen(set())
    deployment.run(policy, 9)
    streams = dict(zip(STREAMS, np.random.SeedSequence(9).spawn(2), strict=True))
    assert policy.state == np.random.default_rng(streams["policy"]).bit_generator.state


def test_bearings_stay_wrapped_with_a_view_all_round(
    deployment: ReplayDeployment, monkeypatch: pytest.MonkeyPatch
) -> None:
    # markers behind the robot (bearing near pi) with a bearing noise of 0.5 rad: some cross pi
    data = deployment.data
    cov = np.repeat(np.diag([0.05**2, 0.5**2])[None], data.n_observations, 0)
    noisy = dataclasses.replace(data, obs_cov=cov)
    monkeypatch.setattr(ReplayDeployment, "data", property(lambda self: noisy))
    wide = dataclasses.replace(deployment, config=dataclasses.replace(deployment.config, fov_deg=360.0))
    obs = wide.marker_observations(deployment.decision_poses()[[2, 6]], np.random.default_rng(2))
    assert len(obs.z) > 20 and np.abs(obs.z[:, 1]).max() <= np.pi
    assert np.abs(obs.z[:, 1]).max() > 2.5  # some from behind
