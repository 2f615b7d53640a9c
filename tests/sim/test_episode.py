import concurrent.futures
import multiprocessing
import pickle
from types import SimpleNamespace

import numpy as np
import pytest

from lmslam.config import identity, replace
from lmslam.errors import ConfigError
from lmslam.policy.baselines import AlwaysPolicy, EquidistantPolicy, NeverPolicy
from lmslam.sim import episode as episode_module
from lmslam.sim.episode import EpisodeConfig, episode_steps, plan_episode, run_episode, run_seeds
from lmslam.sim.interfaces import DECISION_COLUMNS, DecisionState, EpisodeInfo, EpisodeResult
from lmslam.slam import SlamFailure
from lmslam.world.types import Environment, Place

from .maps import manhattan

ENV = manhattan(rows=3, n_features=40, seed=1)
CONFIG = replace(EpisodeConfig(), **{"sim.battery.capacity_m": 30.0})
COL = {c: i for i, c in enumerate(DECISION_COLUMNS)}


def _arrays(result: EpisodeResult) -> dict:
    return {k: v for k, v in vars(result).items() if k not in ("wall_s", "timings")}


def _assert_same(a: EpisodeResult, b: EpisodeResult) -> None:
    da, db = _arrays(a), _arrays(b)
    assert da.keys() == db.keys()
    for key in da:
        if isinstance(da[key], np.ndarray):
            assert np.array_equal(da[key], db[key], equal_nan=True), key
        elif isinstance(da[key], float) and np.isnan(da[key]):
            assert np.isnan(db[key]), key
        else:
            assert da[key] == db[key], key


def _run_in_child(seed: int) -> EpisodeResult:
    return run_episode(ENV, EquidistantPolicy(), CONFIG, seed)


def test_same_seed_same_episode_in_any_process() -> None:
    a = run_episode(ENV, EquidistantPolicy(), CONFIG, 11)
    b = run_episode(ENV, EquidistantPolicy(), CONFIG, 11)
    _assert_same(a, b)
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        c = pool.submit(_run_in_child, 11).result()
    _assert_same(a, c)
    d = run_episode(ENV, EquidistantPolicy(), CONFIG, 12)
    assert not np.array_equal(a.true_path[:5], d.true_path[:5])


def test_episode_result_contents() -> None:
    r = run_episode(ENV, AlwaysPolicy(), CONFIG, 3)
    assert not r.failed and r.reason == ""
    assert r.environment == ENV.name and r.policy == "always" and r.seed == 3
    t = r.steps + 1
    assert r.true_path.shape == r.odom_path.shape == r.est_path.shape == (t, 3)
    assert 28.0 < r.distance_m <= 30.0  # the battery also pays for turning
    np.testing.assert_allclose(r.odom_path[0], r.true_path[0])
    assert r.observations > 0 and r.E >= 0 and r.E == int(r.E)
    assert 0 <= r.E_unrecognised <= r.E and r.E_unrecognised == int(r.E_unrecognised)
    assert np.isfinite([r.trans_err, r.rot_err, r.ate]).all()
    # Always drops at its first five decision points, one metre apart, at the robot's true positions.
    assert r.markers_dropped == 5 and r.decisions.shape == (5, 5)
    assert r.decisions[:, COL["drop"]].tolist() == [1.0] * 5
    assert r.decisions[:, COL["markers_left"]].tolist() == [5.0, 4.0, 3.0, 2.0, 1.0]
    assert np.isinf(r.decisions[0, COL["nearest_marker_m"]])
    assert np.all(np.isfinite(r.decisions[2:, COL["nearest_marker_m"]]))
    assert np.all(r.decisions[1:, COL["nearest_marker_m"]] < 1.5)
    assert r.markers_true.shape == r.markers_est.shape == (5, 2)
    assert (
        np.min(np.linalg.norm(r.true_path[:, None, :2] - r.markers_true[None], axis=2), axis=0).max() < 1e-12
    )
    assert np.nanmax(np.linalg.norm(r.markers_est - r.markers_true, axis=1)) < 1.0
    assert set(r.decisions[:, COL["place"]]) <= {float(Place.CORRIDOR), float(Place.JUNCTION)}
    assert r.features_true.shape == (40, 2) and r.features_est.shape[1] == 2
    assert r.timings["total"] == r.wall_s and r.timings["plan"] > 0


def final_estimates(monkeypatch: pytest.MonkeyPatch) -> list:
    """The SLAM estimates the episodes run from here on end with, in order."""
    estimates = []
    original = episode_module.LandmarkSLAM.finish

    def spy(self):  # noqa: ANN001
        estimates.append(original(self))
        return estimates[-1]

    monkeypatch.setattr(episode_module.LandmarkSLAM, "finish", spy)
    return estimates


def keeping_to_the_end(steps):  # noqa: ANN001, ANN201
    """The result of an ``episode_steps`` generator told to keep at every decision."""
    try:
        next(steps)
        while True:
            steps.send(False)
    except StopIteration as stop:
        return stop.value


def test_e_unrecognised_is_the_part_of_e_from_features_taken_for_new(monkeypatch: pytest.MonkeyPatch) -> None:
    from lmslam.metrics import association_error_parts

    estimates = final_estimates(monkeypatch)
    r = run_episode(ENV, NeverPolicy(), CONFIG, 7)
    unrecognised, mismatched = association_error_parts(estimates[0].true_ids, estimates[0].est_ids)
    assert (r.E, r.E_unrecognised) == (unrecognised + mismatched, unrecognised)
    assert unrecognised != mismatched > 0  # seed 7 makes errors of both kinds, in other numbers


def test_the_pose_errors_use_the_configured_relations() -> None:
    from lmslam.metrics import pose_errors

    config = replace(CONFIG, **{"evaluation.relation_every": 2, "evaluation.relation_distance_m": 4.0})
    r = run_episode(ENV, NeverPolicy(), config, 4)
    expected = pose_errors(r.true_path, r.est_path, 2, 4.0)  # pairs chosen along the true path
    assert (r.trans_err, r.rot_err, r.ate) == pytest.approx(expected, rel=1e-9)
    default = run_episode(ENV, NeverPolicy(), CONFIG, 4)
    by_default = pose_errors(default.true_path, default.est_path, 1, 10.0)
    assert (default.trans_err, default.rot_err, default.ate) == pytest.approx(by_default, rel=1e-9)
    assert default.trans_err != pytest.approx(r.trans_err, rel=1e-3)


def test_the_distance_and_observations_are_the_whole_episodes() -> None:
    r = run_episode(ENV, NeverPolicy(), CONFIG, 3)
    plan = plan_episode(ENV, CONFIG.sim, 3)
    assert r.distance_m == pytest.approx(np.hypot(*np.diff(r.true_path[:, :2], axis=0).T).sum())
    assert plan.obs_start[1] > 0  # the start pose sees features too, and they count
    assert r.observations == len(plan.obs_ids) == plan.obs_start[-1]


def test_with_true_associations_every_observation_is_used() -> None:
    r = run_episode(ENV, NeverPolicy(), replace(CONFIG, **{"slam.association": "gt"}), 3)
    assert r.observations > 0 and r.observations_used == r.observations and r.E == 0


def test_decision_cadence_and_battery() -> None:
    plan = plan_episode(ENV, CONFIG.sim, 5)
    gaps = np.diff(plan.travelled[plan.decision_poses])
    assert np.all(np.abs(gaps - 1.0) <= CONFIG.sim.step_length + 1e-9)
    assert plan.decision_poses.size == int(np.floor(plan.travelled[-1] + 1e-9))
    r = run_episode(ENV, NeverPolicy(), CONFIG, 5)
    assert len(r.decisions) == plan.decision_poses.size  # never: asked at every decision point
    battery = r.decisions[:, COL["battery"]]
    assert np.all(np.diff(battery) < 0) and 0 <= battery.min() and battery.max() < 100
    assert plan.battery[-1] < 100 * (CONFIG.sim.step_length + 0.5) / 30  # empty up to the last step


def test_the_start_heading_is_drawn_from_the_whole_circle() -> None:
    headings = np.array([plan_episode(ENV, CONFIG.sim, seed).true_path[0, 2] for seed in range(20)])
    quadrant = np.floor((headings + np.pi) / (np.pi / 2)).astype(int)
    assert set(quadrant.tolist()) == {0, 1, 2, 3}


def test_markers_are_observed_with_identity_after_the_drop(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple] = []
    original = episode_module.LandmarkSLAM.step

    def spy(self, odometry, odometry_cov, z, true_ids=None, marker_z=None, marker_ids=None, **kw):  # noqa: ANN001, ANN003
        calls.append(
            (None if marker_ids is None else marker_ids.copy(), None if marker_z is None else marker_z)
        )
        return original(self, odometry, odometry_cov, z, true_ids, marker_z, marker_ids, **kw)

    monkeypatch.setattr(episode_module.LandmarkSLAM, "step", spy)
    r = run_episode(ENV, AlwaysPolicy(), CONFIG, 3)
    plan = plan_episode(ENV, CONFIG.sim, 3)
    first_drop = int(plan.decision_poses[0])
    before = [c[0] for c in calls[:first_drop]]  # steps reaching poses 1..first_drop
    assert all(ids is None for ids in before)
    seen = [c for c in calls[first_drop:] if c[0] is not None]
    assert seen and seen[0][0].tolist() == [0]
    ranges = np.concatenate([c[1][:, 0] for c in seen])
    assert ranges.min() > 0 and ranges.max() < CONFIG.sim.detector.radius + 0.3
    assert sorted({int(i) for c in seen for i in c[0]}) == list(range(r.markers_dropped))


def test_readings_whose_noisy_range_falls_below_min_range_are_not_reported(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The features' and the markers' alike: a marker is seen one step (0.5 m) after its drop, at the
    edge of this min range, so half of those readings fall below it."""
    config = replace(CONFIG, **{"sim.detector.range_sigma": 0.5, "sim.detector.min_range": 0.5})
    marker_ranges: list[np.ndarray] = []
    original = episode_module.LandmarkSLAM.step

    def spy(self, odometry, odometry_cov, z, true_ids=None, marker_z=None, marker_ids=None, **kw):  # noqa: ANN001, ANN003
        if marker_z is not None:
            marker_ranges.append(marker_z[:, 0])
        return original(self, odometry, odometry_cov, z, true_ids, marker_z, marker_ids, **kw)

    monkeypatch.setattr(episode_module.LandmarkSLAM, "step", spy)
    r = run_episode(ENV, AlwaysPolicy(), config, 9)
    plan = plan_episode(ENV, config.sim, 9)
    assert len(plan.obs_z) > 50 and plan.obs_z[:, 0].min() >= 0.5
    assert r.markers_dropped == 5 and len(marker_ranges) > 0
    assert np.concatenate(marker_ranges).min() >= 0.5


def marker_sightings(monkeypatch: pytest.MonkeyPatch) -> list[tuple[int, int]]:
    """(pose, marker id) of every marker observation the SLAM gets from here on (the pose a step adds)."""
    sighted: list[tuple[int, int]] = []
    original = episode_module.LandmarkSLAM.step

    def spy(self, odometry, odometry_cov, z, true_ids=None, marker_z=None, marker_ids=None, **kw):  # noqa: ANN001, ANN003
        sighted.extend((self.n_poses, int(i)) for i in ([] if marker_ids is None else marker_ids))
        return original(self, odometry, odometry_cov, z, true_ids, marker_z, marker_ids, **kw)

    monkeypatch.setattr(episode_module.LandmarkSLAM, "step", spy)
    return sighted


def test_marker_returns_are_the_sightings_after_a_detector_diameter_away(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    sighted = marker_sightings(monkeypatch)
    config = replace(CONFIG, **{"sim.battery.capacity_m": 120.0})
    r = run_episode(ENV, AlwaysPolicy(), config, 4)
    travelled = plan_episode(ENV, config.sim, 4).travelled
    away = 2 * config.sim.detector.radius
    expected = 0
    for marker in range(r.markers_dropped):
        poses = sorted(p for p, i in sighted if i == marker)
        expected += sum(travelled[b] - travelled[a] >= away for a, b in zip(poses, poses[1:], strict=False))
    assert r.marker_returns == expected > 0


def test_marker_returns_are_counted_from_the_poses_the_markers_were_seen_at(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    got = marker_sightings(monkeypatch)
    counted: list[list[tuple[int, int]]] = []
    original_returns = episode_module.marker_returns

    def count(pose_idx, marker_ids, travelled, min_gap_m):  # noqa: ANN001
        counted.append(list(zip(pose_idx, marker_ids, strict=True)))
        return original_returns(pose_idx, marker_ids, travelled, min_gap_m)

    monkeypatch.setattr(episode_module, "marker_returns", count)
    run_episode(ENV, AlwaysPolicy(), CONFIG, 3)
    assert len(got) > 0 and counted == [got]


def test_generator_form_matches_run_episode() -> None:
    plan = plan_episode(ENV, CONFIG.sim, 8)
    steps = episode_steps(ENV, CONFIG, 8, policy_name="equidistant")
    policy = EquidistantPolicy()
    rng = episode_module.policy_rng(plan)
    policy.reset(EpisodeInfo(markers=5, expected_decisions=plan.decision_poses.size), rng)
    states: list[DecisionState] = []
    try:
        state = next(steps)
        while True:
            states.append(state)
            state = steps.send(policy.act(state, rng))
    except StopIteration as stop:
        result = stop.value
    _assert_same(result, run_episode(ENV, EquidistantPolicy(), CONFIG, 8))
    assert [s.step for s in states] == list(range(len(states)))
    assert all(s.scan_ranges is None and s.pose_cov is None for s in states)


def test_the_policy_is_told_the_markers_and_the_decision_points_of_its_episode() -> None:
    class Recorder:
        name = "recorder"

        def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
            self.info = info

        def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
            return False

    policy = Recorder()
    config = replace(CONFIG, **{"sim.markers": 3})
    r = run_episode(ENV, policy, config, 5)
    assert policy.info == EpisodeInfo(markers=3, expected_decisions=len(r.decisions))


def test_the_policy_draws_from_one_stream_through_reset_and_act() -> None:
    class Draws:
        name = "draws"

        def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
            self.drawn = [rng.random()]

        def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
            self.drawn.append(rng.random())
            return False

    policy = Draws()
    r = run_episode(ENV, policy, CONFIG, 5)
    expected = episode_module.policy_rng(plan_episode(ENV, CONFIG.sim, 5)).random(len(r.decisions) + 1)
    assert policy.drawn == expected.tolist()


def test_scan_and_pose_cov_only_on_request() -> None:
    steps = episode_steps(ENV, CONFIG, 2, needs_scan=True, needs_pose_cov=True)
    state = next(steps)
    assert state.scan_ranges is not None and state.scan_ranges.shape == (CONFIG.sim.laser.beams,)
    assert state.scan_angles is not None and state.pose_cov is not None and state.pose_cov.shape == (3, 3)
    assert np.all(np.linalg.eigvalsh(state.pose_cov) > 0)
    assert state.scan_ranges.min() > 0 and state.scan_ranges.max() <= CONFIG.sim.laser.max_range
    steps.close()


@pytest.mark.parametrize("needs", ["needs_scan", "needs_pose_cov"])
def test_a_policy_gets_the_scan_or_the_pose_covariance_it_asks_for(needs: str) -> None:
    class Asks:
        name = "asks"

        def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
            self.states: list[DecisionState] = []

        def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
            self.states.append(state)
            return False

    policy = Asks()
    setattr(policy, needs, True)
    run_episode(ENV, policy, CONFIG, 5)
    n, scan = len(policy.states), needs == "needs_scan"
    assert n > 0
    assert [s.scan_ranges is not None for s in policy.states] == [scan] * n
    assert [s.pose_cov is not None for s in policy.states] == [not scan] * n


def test_place_is_hidden_where_the_environment_does_not_distinguish_it() -> None:
    env = Environment(ENV.name, ENV.map, ENV.places, ENV.features, place_classes=())
    r = run_episode(env, NeverPolicy(), CONFIG, 4)
    assert set(r.decisions[:, COL["place"]]) == {-1.0}


def test_policies_share_trajectory_odometry_and_feature_measurements() -> None:
    a = run_episode(ENV, NeverPolicy(), CONFIG, 6)
    b = run_episode(ENV, AlwaysPolicy(), CONFIG, 6)
    assert np.array_equal(a.true_path, b.true_path) and np.array_equal(a.odom_path, b.odom_path)
    assert a.observations == b.observations


def test_a_sensor_draw_redraws_the_measurements_alone() -> None:
    a = run_episode(ENV, AlwaysPolicy(), CONFIG, 6)
    b = run_episode(ENV, AlwaysPolicy(), replace(CONFIG, **{"sim.sensor_draw": 1}), 6)
    c = run_episode(ENV, AlwaysPolicy(), replace(CONFIG, **{"sim.sensor_draw": 0}), 6)
    assert np.array_equal(a.true_path, b.true_path) and np.array_equal(a.odom_path, b.odom_path)
    _assert_same(a, c)  # draw 0 is the seed's own
    pa = plan_episode(ENV, CONFIG.sim, 6)
    pb = plan_episode(ENV, replace(CONFIG.sim, sensor_draw=1), 6)
    assert np.array_equal(pa.obs_ids, pb.obs_ids)  # the same features in view ...
    assert not np.allclose(pa.obs_z, pb.obs_z)  # ... measured with other noise
    assert set(episode_module.episode_streams(6, 2)) == {*episode_module.STREAMS, "loop_closures", "aliasing"}
    # A redraw of seed 6 is no other seed's own draw (SeedSequence([6, 1]) was that of 6 + 2**32).
    states = [
        tuple(ss.generate_state(4))
        for streams in (episode_module.episode_streams(6, 1), episode_module.episode_streams(6 + 2**32))
        for ss in streams.values()
    ]
    assert len(set(states)) == len(states)
    assert "sensor_draw" not in identity(CONFIG.sim)  # at 0, finished runs keep their fingerprints
    with pytest.raises(ConfigError, match="sensor_draw"):
        replace(CONFIG, **{"sim.sensor_draw": -1})


def test_a_sensor_draw_is_none_of_the_seeds_streams_nor_their_children() -> None:
    """Its spawn keys are of a length of their own, so also a policy that spawns from its stream gets no
    measurement noise of a redraw."""
    own = list(episode_module.episode_streams(6).values())
    taken = {tuple(ss.generate_state(4)) for s in own for ss in [s, *s.spawn(8)]}
    for draw in range(1, 8):
        streams = episode_module.episode_streams(6, draw)
        redrawn = {tuple(streams[name].generate_state(4)) for name in episode_module.SENSOR_STREAMS}
        assert len(redrawn) == 4 and not redrawn & taken, draw


def fail_at_step(monkeypatch: pytest.MonkeyPatch, at: int, error: Exception) -> None:
    """The SLAM's ``at``-th step raises ``error``."""
    original = episode_module.LandmarkSLAM.step
    count = {"n": 0}

    def failing(self, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003
        count["n"] += 1
        if count["n"] == at:
            raise error
        return original(self, *args, **kwargs)

    monkeypatch.setattr(episode_module.LandmarkSLAM, "step", failing)


def test_failed_slam_is_returned_not_raised(monkeypatch: pytest.MonkeyPatch) -> None:
    fail_at_step(monkeypatch, 20, SlamFailure("IndeterminantLinearSystem near variable x19"))
    r = run_episode(ENV, AlwaysPolicy(), CONFIG, 1)
    assert r.failed and "IndeterminantLinearSystem" in r.reason and "SlamFailure" in r.reason
    assert np.isnan(r.E) and np.isnan(r.trans_err) and r.est_path.shape == (0, 3)
    assert r.true_path.shape[0] == r.steps + 1 and r.markers_dropped == 5
    pickle.dumps(r)


def test_a_runtime_error_of_gtsam_is_a_failed_episode(monkeypatch: pytest.MonkeyPatch) -> None:
    fail_at_step(monkeypatch, 10, RuntimeError("Attempting to retrieve value with key 'x9', which is absent"))
    r = run_episode(ENV, NeverPolicy(), CONFIG, 1)
    assert r.failed and r.reason.startswith("RuntimeError: Attempting to retrieve")
    assert np.isnan(r.E) and r.E_to_go is None


def test_the_timings_include_the_slam_phases_also_when_it_failed(monkeypatch: pytest.MonkeyPatch) -> None:
    phases = {"slam.step", "slam.association", "slam.update", "slam.estimate"}
    r = run_episode(ENV, NeverPolicy(), CONFIG, 1)
    assert phases <= r.timings.keys() and r.timings["slam.step"] > 0
    assert r.timings["slam.step"] <= r.timings["total"]
    fail_at_step(monkeypatch, 1, SlamFailure("IndeterminantLinearSystem near variable x0"))
    failed = run_episode(ENV, NeverPolicy(), CONFIG, 1)
    assert failed.failed and phases <= failed.timings.keys()


def test_run_seeds_are_prefix_stable() -> None:
    assert run_seeds(4, 3) == run_seeds(4, 10)[:3]
    assert len(set(run_seeds(4, 100))) == 100 and run_seeds(5, 3) != run_seeds(4, 3)


def test_planned_observations_are_in_range_in_sight_and_noisy() -> None:
    from lmslam.geometry import inverse_transform_points, to_range_bearing, wrap_angle
    from lmslam.sim.raycast import line_of_sight

    plan = plan_episode(ENV, CONFIG.sim, 9)
    det = CONFIG.sim.detector
    pose_of = np.repeat(np.arange(plan.steps + 1), np.diff(plan.obs_start))
    points = ENV.features[plan.obs_ids]
    exact = to_range_bearing(inverse_transform_points(plan.true_path[pose_of], points))
    assert np.all((exact[:, 0] <= det.radius) & (exact[:, 0] >= det.min_range))
    assert plan.obs_z[:, 0].min() >= det.min_range  # nor is a noisy reading below it reported
    occ = ENV.map
    assert line_of_sight(
        occ.free, occ.resolution, occ.origin_xy, plan.true_path[pose_of, :2], points, False
    ).all()
    # Complete: every feature in range and in sight of a pose is observed there (brute force over all pairs).
    t, f = np.meshgrid(np.arange(plan.steps + 1), np.arange(len(ENV.features)), indexing="ij")
    t, f = t.ravel(), f.ravel()
    d = np.linalg.norm(plan.true_path[t, :2] - ENV.features[f], axis=1)
    t, f = t[(d <= det.radius) & (d >= det.min_range)], f[(d <= det.radius) & (d >= det.min_range)]
    clear = line_of_sight(
        occ.free, occ.resolution, occ.origin_xy, plan.true_path[t, :2], ENV.features[f], False
    )
    expected = set(zip(t[clear].tolist(), f[clear].tolist(), strict=True))
    assert expected == set(zip(pose_of.tolist(), plan.obs_ids.tolist(), strict=True))
    assert (~clear).sum() > 0  # walls did hide some features
    err = plan.obs_z - exact
    err[:, 1] = wrap_angle(err[:, 1])
    assert len(err) > 100
    np.testing.assert_allclose(err.std(axis=0), [det.range_sigma, det.bearing_sigma], rtol=0.2)


@pytest.mark.parametrize("fixed", [True, False])
def test_smoothing_with_true_associations_beats_dead_reckoning(fixed: bool) -> None:
    """With true associations the smoothed path must be better than odometry. A single Gauss-Newton step
    per iSAM2 update diverges after long loops (the estimate ended metres worse than dead reckoning); the
    default dogleg steps iterated to convergence do not. The ``fixed=False`` case documents the failure."""
    slam = {"slam.association": "gt"}
    if not fixed:
        slam |= {"slam.optimizer": "gauss-newton", "slam.max_iterations": 0}
    config = replace(EpisodeConfig(), **{"sim.markers": 0, "sim.battery.capacity_m": 150.0, **slam})
    worse = 0
    for seed in run_seeds(7, 8):
        r = run_episode(ENV, NeverPolicy(), config, seed)
        est = np.hypot(*(r.est_path[:, :2] - r.true_path[:, :2]).T)
        odo = np.hypot(*(r.odom_path[:, :2] - r.true_path[:, :2]).T)
        worse += int(est.max() > odo.max())
    assert (worse == 0) if fixed else (worse > 0)


def test_e_to_go_is_the_part_of_e_made_after_each_decision(monkeypatch: pytest.MonkeyPatch) -> None:
    from lmslam.metrics import association_error

    estimates = final_estimates(monkeypatch)
    checked = 0
    for seed in range(4):
        r = run_episode(ENV, EquidistantPolicy(), CONFIG, seed)
        plan = plan_episode(ENV, CONFIG.sim, seed)
        est = estimates[-1]
        assert np.array_equal(est.true_ids, plan.obs_ids)  # the SLAM saw the plan's observations in order
        steps = plan.decision_poses[: len(r.decisions)]
        assert len(r.E_to_go) == len(r.decisions) and r.E_to_go.min() >= 0
        for k, t in enumerate(steps):
            n = plan.obs_start[t + 1]  # the observations through the decision's step made E of that prefix
            assert r.E_to_go[k] == r.E - association_error(est.true_ids[:n], est.est_ids[:n])
        checked += int(r.E_to_go[0] > r.E_to_go[-1])
    assert checked  # some episode made errors between its first and last decision


def test_the_last_plan_is_reused_only_for_the_same_environment_config_and_seed() -> None:
    """The paired critic's twins replay their episode's seed in the same worker (lmslam.learn.paired)."""
    a = plan_episode(ENV, CONFIG.sim, 21)
    again = plan_episode(ENV, CONFIG.sim, 21)
    assert again.true_path is a.true_path and again.wall_s == 0.0 < a.wall_s
    other_seed = plan_episode(ENV, CONFIG.sim, 22)
    redraw = replace(CONFIG.sim, sensor_draw=1)
    redrawn = plan_episode(ENV, redraw, 22)
    other_world = plan_episode(manhattan(rows=3, n_features=40, seed=2), redraw, 22)
    assert other_seed.true_path is not a.true_path and redrawn.obs_z is not other_seed.obs_z
    assert not np.array_equal(other_world.obs_ids, redrawn.obs_ids)
    _assert_same(run_episode(ENV, AlwaysPolicy(), CONFIG, 21), run_episode(ENV, AlwaysPolicy(), CONFIG, 21))


def test_the_wall_time_counts_a_plan_made_before_the_episode() -> None:
    plan = replace(plan_episode(ENV, CONFIG.sim, 5), wall_s=1000.0)
    r = keeping_to_the_end(episode_steps(ENV, CONFIG, 5, plan=plan))
    assert r.timings["plan"] == 1000.0
    assert 1000.0 < r.wall_s == r.timings["total"] < 1000.0 + 600.0


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"sim.navigation.plan_resolution": 1e6}, "sim.navigation.plan_resolution"),  # one cell for the map
        ({"sim.battery.turn_cost_m_per_rad": 1e9}, "sim.battery"),  # empty at the first turn
        ({"evaluation.relation_every": 1000}, "evaluation.relation_every"),  # no two anchors
        # only the start within the goal radius: once a task that went nowhere, and the route never ended
        ({"sim.navigation.clearance_weight": 2e6, "sim.navigation.min_goal_distance": 0.0},
         "sim.navigation.goal_radius_m"),
    ],
)  # fmt: skip
def test_a_config_that_leaves_no_episode_to_run_is_one_error_naming_its_key(changes, key) -> None:
    from lmslam.world import load_environment

    config = replace(EpisodeConfig(), **{"sim.battery.capacity_m": 8.0, **changes})
    with pytest.raises(ConfigError) as err:
        run_episode(load_environment("manhattan-2"), AlwaysPolicy(), config, 1)
    assert err.value.key == key


def test_simulated_loop_closures_join_the_episode_and_change_nothing_else() -> None:
    """Place recognition (beyond the paper) adds pose pairs from its own random stream: the route, odometry
    and measurements stay those of the seed, and at probability 0 (the default) nothing changes."""
    on = replace(CONFIG, **{"sim.battery.capacity_m": 60.0, "sim.loop_closures.probability": 1.0})
    off = replace(on, **{"sim.loop_closures.probability": 0.0})
    p_on, p_off = plan_episode(ENV, on.sim, 3), plan_episode(ENV, off.sim, 3)
    for key in ("true_path", "odometry", "obs_ids", "obs_z"):
        assert np.array_equal(getattr(p_on, key), getattr(p_off, key)), key
    assert len(p_off.loop_pose) == 0 < len(p_on.loop_pose)
    earlier, later = p_on.loop_pose.T
    gap = np.hypot(*(p_on.true_path[earlier, :2] - p_on.true_path[later, :2]).T)
    assert gap.max() <= on.sim.loop_closures.radius_m
    assert (p_on.travelled[later] - p_on.travelled[earlier]).min() >= on.sim.loop_closures.min_gap_m
    a, b = run_episode(ENV, NeverPolicy(), on, 3), run_episode(ENV, NeverPolicy(), on, 3)
    _assert_same(a, b)
    without = run_episode(ENV, NeverPolicy(), off, 3)
    assert not a.failed and not np.array_equal(a.est_path, without.est_path)
    assert a.loop_closures == len(p_on.loop_pose) and without.loop_closures == 0  # the result counts them
    assert "loop_closures" not in identity(off.sim) and "loop_closures" in identity(on.sim)
    # aliasing adds false ones from a stream of its own: the true ones stay, with their measurements
    aliased = plan_episode(ENV, replace(on.sim, **{"loop_closures.false_probability": 0.5}), 3)
    assert aliased.loop_false.any() and not p_on.loop_false.any()
    assert np.array_equal(aliased.loop_pose[~aliased.loop_false], p_on.loop_pose)
    assert np.array_equal(aliased.loop_z[~aliased.loop_false], p_on.loop_z)
    with pytest.raises(ConfigError, match="loop_closures.probability"):
        replace(CONFIG, **{"sim.loop_closures.probability": 1.5})


def test_each_loop_closure_reaches_the_slam_at_its_later_pose(monkeypatch: pytest.MonkeyPatch) -> None:
    given: list[tuple[int, int, int]] = []  # (pose added, earlier, later) of every loop closure
    original = episode_module.LandmarkSLAM.step

    def spy(self, *args, loop_closures=(), **kw):  # noqa: ANN001, ANN002, ANN003
        given.extend((self.n_poses, int(i), int(j)) for i, j, *_ in loop_closures)
        return original(self, *args, loop_closures=loop_closures, **kw)

    monkeypatch.setattr(episode_module.LandmarkSLAM, "step", spy)
    config = replace(CONFIG, **{"sim.battery.capacity_m": 60.0, "sim.loop_closures.probability": 1.0})
    r = run_episode(ENV, NeverPolicy(), config, 3)
    assert len(given) == r.loop_closures > 0
    assert [(j, i, j) for i, j in r.loop_pose.tolist()] == given


def test_the_result_marks_the_loop_closures_of_perceptual_aliasing() -> None:
    config = replace(
        CONFIG,
        **{"sim.battery.capacity_m": 40.0, "sim.loop_closures.probability": 1.0,
           "sim.loop_closures.false_probability": 0.5},
    )  # fmt: skip
    plan = plan_episode(ENV, config.sim, 3)
    r = run_episode(ENV, NeverPolicy(), config, 3)
    assert np.array_equal(r.loop_pose, plan.loop_pose) and np.array_equal(r.loop_false, plan.loop_false)
    assert 0 < r.false_loop_closures < r.loop_closures


def test_decision_points_fall_on_every_whole_metre_despite_round_off(monkeypatch: pytest.MonkeyPatch) -> None:
    # 0.1 m steps along a street: the metres driven add up to 0.9999999999999999 at pose 10, which is
    # the first metre all the same
    x = 0.5 + np.concatenate([[0.0], np.cumsum(np.full(60, 0.1))])
    path = np.column_stack([x, np.full(61, 1.0), np.zeros(61)])
    monkeypatch.setattr(episode_module, "_LAST_PLAN", [])
    monkeypatch.setattr(episode_module.navigation, "follow", lambda *args: (path, x - 0.5))
    plan = plan_episode(ENV, CONFIG.sim, 3)
    assert plan.decision_poses.tolist() == [10, 20, 30, 40, 50, 60]
    np.testing.assert_allclose(plan.battery, 100.0 * (1.0 - (x - 0.5) / 30.0))


def test_the_state_shows_the_battery_at_the_decision_pose() -> None:
    r = run_episode(ENV, NeverPolicy(), CONFIG, 5)
    plan = plan_episode(ENV, CONFIG.sim, 5)
    assert r.decisions[:, COL["battery"]].tolist() == plan.battery[plan.decision_poses].tolist()


def test_the_drop_column_records_the_decisions() -> None:
    never = run_episode(ENV, NeverPolicy(), CONFIG, 5)
    assert len(never.decisions) > 0 and not never.decisions[:, COL["drop"]].any()
    r = run_episode(ENV, EquidistantPolicy(), CONFIG, 5)
    drop = r.decisions[:, COL["drop"]]
    assert set(drop.tolist()) == {0.0, 1.0} and drop.sum() == r.markers_dropped
    # markers_left falls by one after each drop
    left = r.decisions[:, COL["markers_left"]]
    np.testing.assert_array_equal(left, CONFIG.sim.markers - np.r_[0.0, np.cumsum(drop)[:-1]])


def test_the_decision_state_by_hand() -> None:
    """Markers in the frame of the *estimated* pose, in id order; the place at the *true* pose."""

    class Slam:
        def current_pose(self) -> np.ndarray:
            return np.array([1.0, 2.0, np.pi / 2])  # on a street (corridor), facing +y

        def marker_estimates(self) -> dict:
            return {1: np.array([1.0, 5.0]), 0: np.array([4.0, 2.0])}  # 3 m ahead, 3 m to the right

    true_path = np.array([[0.0, 0.0, 0.0], [5.0, 1.0, 0.0]])
    plan = SimpleNamespace(true_path=true_path, battery=np.array([100.0, 80.0]))
    markers = [np.array([4.0, 2.0]), np.array([1.0, 5.0])]
    state = episode_module._decision_state(ENV, CONFIG, plan, Slam(), 1, markers, 7, False, False)  # type: ignore[arg-type]
    np.testing.assert_allclose(state.marker_offsets, [[0.0, -3.0], [3.0, 0.0]], atol=1e-12)
    assert state.nearest_marker_m == pytest.approx(3.0)
    assert state.place == Place.JUNCTION  # (5, 1) is a crossing of two streets, (1, 2) is not
    assert (state.battery, state.markers_left, state.step) == (80.0, 3, 7)
    assert state.scan_ranges is None and state.pose_cov is None


@pytest.mark.parametrize("action", [2, -1, "yes", 0.5, None])
def test_a_drop_decision_must_be_a_bool_or_0_or_1(action: object) -> None:
    with pytest.raises(ConfigError, match="act\\(\\) must return True"):
        episode_module._decision(action, "mine")
    assert episode_module._decision(np.bool_(True), "m") is True and episode_module._decision(0, "m") is False


def test_marker_returns_count_gaps_of_a_detector_diameter(monkeypatch: pytest.MonkeyPatch) -> None:
    gaps = []
    original = episode_module.marker_returns

    def spy(pose_idx, marker_ids, travelled, min_gap_m):  # noqa: ANN001
        gaps.append(min_gap_m)
        return original(pose_idx, marker_ids, travelled, min_gap_m)

    monkeypatch.setattr(episode_module, "marker_returns", spy)
    run_episode(ENV, AlwaysPolicy(), CONFIG, 3)
    assert gaps == [2 * CONFIG.sim.detector.radius]


def test_e_to_go_counts_the_decision_steps_observations_as_made(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = []
    original = episode_module.association_error_after

    def spy(true_ids, est_ids, after):  # noqa: ANN001
        seen.append(np.asarray(after).tolist())
        return original(true_ids, est_ids, after)

    monkeypatch.setattr(episode_module, "association_error_after", spy)
    r = run_episode(ENV, EquidistantPolicy(), CONFIG, 2)
    plan = plan_episode(ENV, CONFIG.sim, 2)
    steps = plan.decision_poses[: len(r.decisions)]
    assert seen == [plan.obs_start[steps + 1].tolist()]


def test_each_decision_is_told_the_e_made_through_its_step() -> None:
    """``on_decision``'s E (the Gymnasium reward's) is the E that ``E_to_go`` leaves to the rest."""
    for seed in (4, 7):  # 7 re-maps, before its last decision, a feature first seen from the start pose
        told: list[float] = []
        r = keeping_to_the_end(episode_steps(ENV, CONFIG, seed, on_decision=told.append))
        assert len(told) == len(r.decisions)
        np.testing.assert_array_equal(told, r.E - r.E_to_go)
        assert told[-1] > 0


def test_a_negative_seed_is_one_error_naming_it() -> None:
    for seed in (-1, True, 1.5):
        with pytest.raises(ConfigError) as info:
            plan_episode(ENV, CONFIG.sim, seed)  # type: ignore[arg-type]
        assert info.value.key == "seed"


def test_relation_every_equal_to_the_poses_is_refused() -> None:
    config = replace(CONFIG, **{"sim.battery.capacity_m": 3.0})
    n = len(plan_episode(ENV, config.sim, 1).true_path)
    with pytest.raises(ConfigError) as info:
        run_episode(ENV, NeverPolicy(), replace(config, **{"evaluation.relation_every": n}), 1)
    assert info.value.key == "evaluation.relation_every"
    run_episode(ENV, NeverPolicy(), replace(config, **{"evaluation.relation_every": n - 1}), 1)


@pytest.mark.parametrize(
    ("key", "value"), [("evaluation.relation_every", 0), ("evaluation.relation_distance_m", 0.0)]
)
def test_an_evaluation_that_relates_no_poses_is_refused(key: str, value: float) -> None:
    with pytest.raises(ConfigError) as info:
        replace(CONFIG, **{key: value})
    assert info.value.key == key
