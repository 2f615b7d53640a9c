"""One simulated episode: the robot runs random navigation tasks with online SLAM and asks a deployment
policy, at regular decision points, whether to drop one of its markers (paper Sec. IV-B, V).

Semantics
---------
* **Start and end.** The robot starts at a uniformly random reachable place with a random heading and
  follows random navigation tasks (``lmslam.sim.navigation``) in steps of ``SimConfig.step_length`` metres
  until the battery is empty (Gymnasium's ``terminated``). The SLAM prior is the true start pose.
* **Each motion step** t = 1..T: true motion -> odometry = true body-frame step plus noise
  (``lmslam.sim.motion``) -> detector observations of the environment features (range-bearing, no
  identity; their true index kept for evaluation) and of the deployed markers (with identity) from the
  true pose t, and the loop closures of simulated place recognition (``SimConfig.loop_closures``, off by
  default) -> ``LandmarkSLAM.step``. The features seen from the start pose go to
  ``LandmarkSLAM.observe``. ``steps`` counts motion steps; paths hold T + 1 poses.
* **Decision points.** After the SLAM step of every pose at which the distance travelled passes a
  multiple of ``SimConfig.decision_every_m`` (1 m by default), and only while markers are left, the
  policy answers drop (True) or keep. A dropped marker lies at the robot's *true* position; the detector
  sees it from the next pose on (never at a range below ``Detector.min_range``, where the bearing is
  undefined). Why 1 m: the learned policies of the paper's Fig. 4 take p(drop | s) anywhere in [0, 1],
  so how often a state is offered matters. One decision per metre asks about 150 times per episode for
  5 markers, so a drop probability of 0.1 or 0.3 in a state is really acted on (and learnable), yet not
  so often that any p(drop) > 0 drops at once on entering a state (as a decision at every 5 cm would);
  consecutive markers still land at distinct places (half the 2 m detector radius, two steps apart); and
  the short place classes are offered: 97 % of the doorway and junction passages of fr079-a and 88 % of
  the junction crossings of manhattan contain a decision point (10 default episodes each).
* **The state** (``DecisionState``): battery percent, markers left, distance from the current *estimated*
  pose to the nearest deployed marker's *estimate* (inf while none is deployed; a marker has an estimate
  from its first observation, normally one step after the drop), the place class at the robot's true
  position (``NO_PLACE`` where the environment does not distinguish that class), the markers' estimates in
  the robot frame; the laser scan and the pose covariance only when the policy asks (``needs_scan``,
  ``needs_pose_cov``), because the loop is the hot path of learning.
* **Everything the decisions do not change is computed up front** (``plan_episode``): the true path,
  odometry, and every feature observation, in a few vectorised calls. ``EpisodeInfo.expected_decisions``
  is therefore the exact number of decision points of the episode: the battery's life time is known to
  the robot (its percentage is observable), and the time-based baselines plan with it.
* **Seeds.** ``SeedSequence(seed).spawn`` gives independent streams for the navigation tasks, the
  odometry noise, the feature-measurement noise, the marker-measurement noise and the policy, so the same
  seed gives the same episode in any process, and two policies run with the same seed see the same
  trajectory, odometry and feature measurements (common random numbers for comparisons). Place
  recognition and its aliasing have a stream each, the children after these.
  ``SimConfig.sensor_draw`` > 0 redraws the two measurement streams and those two alone.
* **Failure.** A ``SlamFailure`` (the back end's, or the front end's when its covariance breaks down
  numerically), or any other error gtsam raises, ends the episode with
  ``failed=True`` and the reason; it never propagates to the caller. An association method of one's own
  that raises is an error of the caller's, not a failed episode (a ConfigError naming it).

``episode_steps`` is the inverted-control form (a generator that yields each ``DecisionState`` and
receives the decision through ``send``) used by the Gymnasium environment and the learner;
``run_episode`` drives it with a ``Policy``.
"""

from __future__ import annotations

import numbers
import time
import weakref
from collections.abc import Callable, Generator
from dataclasses import dataclass, field, replace

import numpy as np

from lmslam.config import check_number
from lmslam.errors import ConfigError, LmslamError
from lmslam.geometry import accumulate, inverse_transform_points
from lmslam.metrics import (
    ErrorTally,
    association_error_after,
    association_error_parts,
    marker_returns,
    pose_errors,
)
from lmslam.plugins import class_spec, guarded, is_user_code
from lmslam.sim import loop_closures, motion, navigation, sensors
from lmslam.sim.config import SimConfig
from lmslam.sim.interfaces import (
    DECISION_COLUMNS,
    DecisionState,
    EpisodeInfo,
    EpisodeResult,
    Policy,
    check_policy,
)
from lmslam.slam import LandmarkSLAM, SlamEstimate, SlamFailure, loop_closures_by_pose
from lmslam.slam.config import SlamConfig
from lmslam.world.types import NO_PLACE, Environment

#: Names of the independent random streams derived from an episode seed, in spawn order.
STREAMS = ("tasks", "motion", "features", "markers", "policy")


@dataclass(frozen=True)
class EvaluationConfig:
    """Which pose pairs the relative errors use (Burgard et al. 2009): every pose with the next
    (``relation_every`` apart), and each such pose with the first pose ``relation_distance_m`` further
    along the true path, which exposes the drift and the wrong associations that neighbours hide."""

    relation_every: int = 1
    relation_distance_m: float = 10.0

    def __post_init__(self) -> None:
        if self.relation_every < 1:
            raise ConfigError("evaluation.relation_every", f"must be >= 1, got {self.relation_every}")
        check_number("evaluation.relation_distance_m", self.relation_distance_m, above=0.0)


@dataclass(frozen=True)
class EpisodeConfig:
    """Everything that defines an episode besides the environment, the policy and the seed."""

    sim: SimConfig = field(default_factory=SimConfig)
    slam: SlamConfig = field(default_factory=SlamConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)


@dataclass(frozen=True, eq=False)
class EpisodePlan:
    """The part of an episode no decision can change (see the module docstring)."""

    seed: int
    true_path: np.ndarray  # (T+1, 3)
    odometry: np.ndarray  # (T, 3) noisy body-frame steps
    odometry_cov: np.ndarray  # (T, 3, 3)
    battery: np.ndarray  # (T+1,) percent left at each pose
    travelled: np.ndarray  # (T+1,) metres driven up to each pose
    decision_poses: np.ndarray  # (d,) pose index of each decision point
    obs_start: np.ndarray  # (T+2,) feature observations of pose t are rows obs_start[t]:obs_start[t+1]
    obs_ids: np.ndarray  # (M,) true feature index of each observation
    obs_z: np.ndarray  # (M, 2) noisy range-bearing
    loop_pose: np.ndarray  # (K, 2) place recognition's pose pairs (earlier, t), sorted by t
    loop_z: np.ndarray  # (K, 3) pose t seen from the earlier one, noisy
    loop_cov: np.ndarray  # (K, 3, 3)
    loop_false: np.ndarray  # (K,) bool: perceptual aliasing's, between poses apart
    streams: dict[str, np.random.SeedSequence]
    wall_s: float

    @property
    def steps(self) -> int:
        return int(self.odometry.shape[0])


_FEATURE_INDEX: weakref.WeakKeyDictionary[Environment, sensors.FeatureIndex] = weakref.WeakKeyDictionary()


def _feature_index(environment: Environment) -> sensors.FeatureIndex:
    if environment not in _FEATURE_INDEX:
        _FEATURE_INDEX[environment] = sensors.FeatureIndex(environment.features)
    return _FEATURE_INDEX[environment]


#: The streams ``SimConfig.sensor_draw`` redraws: the measurements, and what place recognition recognises,
#: rightly and by aliasing.
SENSOR_STREAMS = ("features", "markers", "loop_closures", "aliasing")


def episode_streams(seed: int, sensor_draw: int = 0) -> dict[str, np.random.SeedSequence]:
    """The independent seed sequences of an episode, by name (``STREAMS``); ``sensor_draw`` > 0 replaces
    the sensor streams (``SENSOR_STREAMS``) with independent ones, the others unchanged."""
    streams = dict(zip(STREAMS, np.random.SeedSequence(seed).spawn(len(STREAMS)), strict=True))
    # the children after STREAMS (spawn keys of length one, unlike the sensor draws'), added later: the
    # others stay; aliasing has its own, so that the true recognitions are the same with and without it
    streams["loop_closures"] = np.random.SeedSequence(seed, spawn_key=(len(STREAMS),))
    streams["aliasing"] = np.random.SeedSequence(seed, spawn_key=(len(STREAMS) + 1,))
    if sensor_draw:
        # A spawn key of length two: no other episode's streams have it (``SeedSequence([seed, draw])``
        # would be those of the 64-bit seed ``seed + draw * 2**32``).
        fresh = np.random.SeedSequence(seed, spawn_key=(len(STREAMS), sensor_draw)).spawn(len(SENSOR_STREAMS))
        streams.update(zip(SENSOR_STREAMS, fresh, strict=True))
    return streams


#: The most runs one root seed gives (days of episodes on one core): more was numpy's traceback (1e20), or
#: gigabytes of seeds before the first episode.
MAX_RUNS = 10**6


def run_seeds(seed: int, n: int) -> list[int]:
    """Episode seeds of ``n`` runs derived from one root ``seed``: well spread, and the first ``m`` are the
    same for every ``n >= m`` (so adding runs keeps the earlier ones)."""
    if n > MAX_RUNS:
        raise LmslamError(f"{n} runs from one root seed: at most {MAX_RUNS}")
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(n, np.uint32)]


#: The last plan made in this process, by environment, sim config and seed: the paired critic's twins
#: (``lmslam.learn.paired``) run their episode's seed again in the same worker, and a plan is 13 % of a
#: manhattan episode's time (``make bench``). Plans are read-only.
_LAST_PLAN: list[tuple[weakref.ref[Environment], SimConfig, int, EpisodePlan]] = []


def plan_episode(environment: Environment, sim: SimConfig, seed: int) -> EpisodePlan:
    """Navigation, odometry and feature observations of episode ``seed`` (independent of any decision).
    The plan of the previous call is reused, with ``wall_s`` 0, when the arguments are the same."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ConfigError("seed", f"an episode's seed must be an integer >= 0, got {seed!r}")
    if _LAST_PLAN:
        ref, last_sim, last_seed, plan = _LAST_PLAN[0]
        if ref() is environment and last_seed == seed and last_sim == sim:
            return replace(plan, wall_s=0.0)
    plan = _make_plan(environment, sim, seed)
    _LAST_PLAN[:] = [(weakref.ref(environment), sim, seed, plan)]
    return plan


def _make_plan(environment: Environment, sim: SimConfig, seed: int) -> EpisodePlan:
    t0 = time.perf_counter()
    streams = episode_streams(seed, sim.sensor_draw)
    rng_tasks = np.random.default_rng(streams["tasks"])
    planner = navigation.planner_for(environment.map, sim.navigation)
    tasks = navigation.random_route(planner, sim.battery.capacity_m, rng_tasks)
    heading = float(rng_tasks.uniform(-np.pi, np.pi))
    true_path, drained = navigation.follow(tasks, heading, sim.step_length, sim.battery)
    if len(true_path) < 2:
        b = sim.battery
        raise ConfigError("sim.battery", f"empty before the first step (capacity_m {b.capacity_m:g}, "
                          f"turn_cost_m_per_rad {b.turn_cost_m_per_rad:g}): no episode to run")  # fmt: skip
    steps = motion.true_steps(true_path)
    odometry, odometry_cov = motion.noisy_odometry(
        steps, sim.motion, np.random.default_rng(streams["motion"])
    )
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(steps[:, 0], steps[:, 1]))])
    ticks = np.floor(travelled / sim.decision_every_m + 1e-9)
    decision_poses = np.flatnonzero(np.diff(ticks) > 0) + 1

    det = sim.detector
    pose_idx, feat_idx = _feature_index(environment).within(true_path[:, :2], det.radius)
    seen = sensors.visible(environment.map, det, true_path, environment.features, pose_idx, feat_idx)
    pose_idx, feat_idx = pose_idx[seen], feat_idx[seen]
    z, reported = sensors.measure(
        det, true_path[pose_idx], environment.features[feat_idx], np.random.default_rng(streams["features"])
    )
    pose_idx, feat_idx, z = pose_idx[reported], feat_idx[reported], z[reported]
    obs_start = np.searchsorted(pose_idx, np.arange(len(true_path) + 1))
    battery = 100.0 * np.clip(1.0 - drained / sim.battery.capacity_m, 0.0, 1.0)
    rngs = (np.random.default_rng(streams["loop_closures"]), np.random.default_rng(streams["aliasing"]))
    loops = loop_closures.simulate(true_path, travelled, sim.loop_closures, *rngs)
    return EpisodePlan(
        seed=seed,
        true_path=true_path,
        odometry=odometry,
        odometry_cov=odometry_cov,
        battery=battery,
        travelled=travelled,
        decision_poses=decision_poses,
        obs_start=obs_start,
        obs_ids=feat_idx,
        obs_z=z,
        loop_pose=loops[0],
        loop_z=loops[1],
        loop_cov=loops[2],
        loop_false=loops[3],
        streams=streams,
        wall_s=time.perf_counter() - t0,
    )


def episode_info(plan: EpisodePlan, config: EpisodeConfig) -> EpisodeInfo:
    """What a policy is told at the start of the episode of ``plan``."""
    return EpisodeInfo(markers=config.sim.markers, expected_decisions=int(plan.decision_poses.size))


def policy_rng(plan: EpisodePlan) -> np.random.Generator:
    """The policy's random stream of the episode of ``plan``."""
    return np.random.default_rng(plan.streams["policy"])


def _place(environment: Environment, xy: np.ndarray) -> int:
    place = environment.place_at(xy)
    return place if place in environment.place_classes else NO_PLACE


def episode_steps(
    environment: Environment,
    config: EpisodeConfig,
    seed: int,
    *,
    needs_scan: bool = False,
    needs_pose_cov: bool = False,
    plan: EpisodePlan | None = None,
    policy_name: str = "",
    on_decision: Callable[[float], None] | None = None,
) -> Generator[DecisionState, bool, EpisodeResult]:
    """Run episode ``seed``, yielding a ``DecisionState`` at each decision point with markers left and
    receiving the drop decision through ``send``; returns the ``EpisodeResult`` (``StopIteration.value``).
    ``plan`` (from ``plan_episode`` with the same arguments) saves recomputing it. ``on_decision`` is
    called at each decision point, before the yield, with E made so far: the ground truth, so it stays out of
    the state a policy sees (the Gymnasium environment's per-step reward)."""
    sim = config.sim
    det = sim.detector
    t_start = time.perf_counter()
    if plan is None:
        plan = plan_episode(environment, sim, seed)
    else:  # planned before this call: count its time too
        t_start -= plan.wall_s
    every = config.evaluation.relation_every
    if len(plan.true_path) <= every:  # no two anchors of a relation (lmslam.metrics.relations)
        n = len(plan.true_path)
        why = f"{every} is not below the episode's {n} poses: no relation for the pose error"
        raise ConfigError("evaluation.relation_every", why)
    rng_markers = np.random.default_rng(plan.streams["markers"])
    decision_at = set(plan.decision_poses.tolist())
    markers_xy: list[np.ndarray] = []
    sighted_at: list[int] = []  # pose and marker id of every marker observation
    sighted_ids: list[int] = []
    rows: list[tuple[float, float, float, float, float]] = []
    decided_at: list[int] = []  # the step of every decision row
    timings = {"plan": plan.wall_s, "decide": 0.0}
    n_decisions = 0
    failed, reason = False, ""
    slam = None
    estimate = None
    tally = ErrorTally() if on_decision is not None else None
    try:
        slam = LandmarkSLAM(
            config.slam,
            sensors.covariance(det),
            prior_pose=plan.true_path[0],
        )
        est = slam.observe(plan.obs_z[: plan.obs_start[1]], plan.obs_ids[: plan.obs_start[1]])
        if tally is not None:
            tally.add(plan.obs_ids[: plan.obs_start[1]], est)
        closing = loop_closures_by_pose(plan.loop_pose, plan.loop_z, plan.loop_cov)
        for t in range(1, plan.steps + 1):
            pose = plan.true_path[t]
            lo, hi = plan.obs_start[t], plan.obs_start[t + 1]
            marker_z = marker_ids = None
            in_disc = False
            if markers_xy:
                points = np.asarray(markers_xy)
                d = points - pose[:2]
                # most steps have no marker in the detector's disc: then no ray casting, nothing measured
                in_disc = bool((np.hypot(d[:, 0], d[:, 1]) <= det.radius).any())
            if in_disc:
                ids = np.arange(len(points))
                seen = sensors.visible(environment.map, det, pose[None], points, np.zeros_like(ids), ids)
                if seen.any():
                    marker_z, reported = sensors.measure(
                        det, np.repeat(pose[None], seen.sum(), 0), points[seen], rng_markers
                    )
                    marker_ids, marker_z = ids[seen][reported], marker_z[reported]
                    sighted_at += [t] * len(marker_ids)
                    sighted_ids += marker_ids.tolist()
            est = slam.step(
                plan.odometry[t - 1],
                plan.odometry_cov[t - 1],
                plan.obs_z[lo:hi],
                plan.obs_ids[lo:hi],
                marker_z,
                marker_ids,
                loop_closures=closing.get(t, ()),
            )
            if tally is not None:
                tally.add(plan.obs_ids[lo:hi], est)
            if t not in decision_at or len(markers_xy) >= sim.markers:
                continue
            t0 = time.perf_counter()
            state = _decision_state(
                environment, config, plan, slam, t, markers_xy, n_decisions, needs_scan, needs_pose_cov
            )
            timings["decide"] += time.perf_counter() - t0
            if on_decision is not None and tally is not None:
                on_decision(float(tally.E))
            drop = bool((yield state))
            rows.append((state.battery, state.markers_left, state.nearest_marker_m, state.place, float(drop)))
            decided_at.append(t)
            n_decisions += 1
            if drop:
                markers_xy.append(pose[:2].copy())
        t0 = time.perf_counter()
        estimate = slam.finish()
        timings["finish"] = time.perf_counter() - t0
    except (SlamFailure, RuntimeError) as err:
        failed, reason = True, f"{type(err).__name__}: {err}"
    if slam is not None:
        timings.update({f"slam.{k}": float(v) for k, v in slam.timings.items()})
    returns = marker_returns(sighted_at, sighted_ids, plan.travelled, 2 * det.radius)
    return _result(
        environment, config, plan, policy_name, estimate, failed, reason, markers_xy, returns, rows,
        decided_at, timings, t_start,
    )


def _decision_state(
    environment: Environment,
    config: EpisodeConfig,
    plan: EpisodePlan,
    slam: LandmarkSLAM,
    t: int,
    markers_xy: list[np.ndarray],
    index: int,
    needs_scan: bool,
    needs_pose_cov: bool,
) -> DecisionState:
    pose = plan.true_path[t]
    nearest = np.inf
    offsets = np.zeros((0, 2))
    if markers_xy:
        est_pose = slam.current_pose()
        est = slam.marker_estimates()
        if est:
            offsets = inverse_transform_points(est_pose, np.asarray([est[i] for i in sorted(est)]))
            nearest = float(np.min(np.hypot(offsets[:, 0], offsets[:, 1])))
    ranges = angles = None
    if needs_scan:
        ranges, angles = sensors.laser_scan(environment.map, pose, config.sim.laser)
    return DecisionState(
        battery=float(plan.battery[t]),
        markers_left=config.sim.markers - len(markers_xy),
        nearest_marker_m=nearest,
        place=_place(environment, pose[:2]),
        step=index,
        scan_ranges=ranges,
        scan_angles=angles,
        marker_offsets=offsets,
        pose_cov=slam.current_pose_cov() if needs_pose_cov else None,
    )


def _result(
    environment: Environment,
    config: EpisodeConfig,
    plan: EpisodePlan,
    policy_name: str,
    estimate: SlamEstimate | None,
    failed: bool,
    reason: str,
    markers_xy: list[np.ndarray],
    returns: int,
    rows: list[tuple[float, float, float, float, float]],
    decided_at: list[int],
    timings: dict[str, float],
    t_start: float,
) -> EpisodeResult:
    nan = float("nan")
    markers_true = np.asarray(markers_xy, dtype=float).reshape(-1, 2)
    markers_est = np.full_like(markers_true, np.nan)
    est_path = np.zeros((0, 3))
    features_est = np.zeros((0, 2))
    e = unrecognised = trans = rot = abs_err = nan
    to_go = None
    used = 0
    if estimate is not None:
        t0 = time.perf_counter()
        used = int((estimate.est_ids >= 0).sum())
        est_path = np.asarray(estimate.path, dtype=float)
        features_est = np.asarray(estimate.features, dtype=float).reshape(-1, 2)
        for i, xy in estimate.markers.items():
            markers_est[int(i)] = xy
        parts = association_error_parts(estimate.true_ids, estimate.est_ids)
        e, unrecognised = float(sum(parts)), float(parts[0])
        # the SLAM saw the plan's observations in order: those through step t end at obs_start[t + 1]
        seen = plan.obs_start[np.asarray(decided_at, dtype=np.int64) + 1]
        to_go = association_error_after(estimate.true_ids, estimate.est_ids, seen)
        ev = config.evaluation
        trans, rot, abs_err = pose_errors(plan.true_path, est_path, ev.relation_every, ev.relation_distance_m)
        timings["metrics"] = time.perf_counter() - t0
    wall = time.perf_counter() - t_start
    timings["total"] = wall
    return EpisodeResult(
        seed=plan.seed,
        environment=environment.name,
        policy=policy_name,
        failed=failed,
        reason=reason,
        E=e,
        E_unrecognised=unrecognised,
        trans_err=trans,
        rot_err=rot,
        ate=abs_err,
        markers_dropped=len(markers_xy),
        marker_returns=returns,
        steps=plan.steps,
        distance_m=float(plan.travelled[-1]),
        observations=int(plan.obs_ids.size),
        observations_used=used,
        wall_s=wall,
        decisions=np.asarray(rows, dtype=float).reshape(-1, len(DECISION_COLUMNS)),
        true_path=plan.true_path,
        odom_path=accumulate(plan.odometry, plan.true_path[0]),
        est_path=est_path,
        features_true=np.asarray(environment.features, dtype=float).reshape(-1, 2),
        features_est=features_est,
        markers_true=markers_true,
        markers_est=markers_est,
        timings=timings,
        E_to_go=to_go,
        loop_pose=plan.loop_pose,
        loop_false=plan.loop_false,
    )


def run_episode(environment: Environment, policy: Policy, config: EpisodeConfig, seed: int) -> EpisodeResult:
    """Run episode ``seed`` with ``policy`` deciding at every decision point (see the module docstring).
    SLAM failures come back as ``EpisodeResult(failed=True, reason=...)``, never as exceptions."""
    check_policy(policy)
    plan = plan_episode(environment, config.sim, seed)
    rng = policy_rng(plan)
    spec = class_spec(policy)
    # a plugin's bug is one error naming it, not a failed episode
    guarded(policy.reset, "policy", f"policy {spec} reset()", policy)(episode_info(plan, config), rng)
    act = guarded(policy.act, "policy", f"policy {spec} act()", policy)
    who = f"policy {spec}" if is_user_code(policy) else policy.name  # where its answer is refused
    steps = episode_steps(
        environment,
        config,
        seed,
        needs_scan=bool(getattr(policy, "needs_scan", False)),
        needs_pose_cov=bool(getattr(policy, "needs_pose_cov", False)),
        plan=plan,
        policy_name=policy.name,
    )
    try:
        state = next(steps)
        while True:
            state = steps.send(_decision(act(state, rng), who))
    except StopIteration as stop:
        return stop.value


def _decision(action: object, name: str) -> bool:
    """A policy's answer as drop (True) or keep; anything but a bool or 0/1 is the policy's error (a string
    such as "no" would otherwise count as a drop)."""
    if isinstance(action, bool | np.bool_) or (isinstance(action, numbers.Integral) and action in (0, 1)):
        return bool(action)
    raise ConfigError("policy", f"{name}: act() must return True (drop) or False (keep), got {action!r}")
