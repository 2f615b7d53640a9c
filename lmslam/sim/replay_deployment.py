"""Deploying markers along a *recorded* run (the paper's Victoria Park experiment, Sec. V-E).

A data set such as Victoria Park has no deployed markers, so, as the paper did, their observations are
simulated and added to the recorded ones:

* **Where the robot really was.** The data set has no ground-truth trajectory; the estimate with the
  ground-truth data associations (``association = "gt"``, as used by iSAM) stands in for it: the
  *reference* path. Markers lie where the robot was on the reference path when it dropped them, pose
  errors are measured against the reference path, and the reference's landmark estimates are the "true"
  features of the figures.
* **Decision points** come every ``decision_every_m`` metres travelled along the reference path, while
  markers are left, with the same ``DecisionState`` and ``Policy`` interface as the simulator: battery =
  the share of the run's length still ahead (the recorded run ends where its battery would), markers left,
  the distance from the robot to the nearest marker and the markers' offsets in the robot frame, no place
  class (``NO_PLACE``: outdoors there is none, as in the paper). Because the recorded run is replayed as a
  batch, the distance is measured on the reference path (where the markers truly are relative to the
  robot) rather than between online estimates as in the simulator.
* **Marker observations** are simulated from the next pose on, with the data set's sensor model: a
  marker is in view of a reference pose when its range is at most ``radius_m`` (0 = the largest range the
  data set observes) and at least ``min_range_m`` and its bearing within ``fov_deg`` (0 = twice the
  largest bearing the data set observes); in view, it is detected with ``detection_probability`` (1 by
  default: every pose in view; 0 = the data set's own rate, the share of in-view (pose, landmark) pairs of
  the reference run that the data set observes, about 0.16 in Victoria Park, whose tree detector is
  sparse), and measured with Gaussian noise of the data set's own range-bearing covariance; a reading
  whose noisy range falls below ``min_range_m`` is not reported.
* The run with the observations added is replayed with ``lmslam.slam.replay`` and scored (E, relative
  pose errors and ATE against the reference path).

Seeds: ``SeedSequence(seed)`` gives independent streams for the marker-measurement noise and the policy,
so the same seed gives the same episode in any process.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from lmslam.config import check_number, replace
from lmslam.datasets import LandmarkDataset, load_dataset
from lmslam.errors import ConfigError
from lmslam.geometry import inverse_transform_points, to_range_bearing
from lmslam.metrics import association_error_after, association_error_parts, marker_returns, pose_errors
from lmslam.sim.interfaces import DECISION_COLUMNS, DecisionState, EpisodeInfo, EpisodeResult, Policy
from lmslam.slam import MarkerObservations, SlamConfig, SlamFailure, replay
from lmslam.world.types import NO_PLACE

#: Names of the random streams derived from an episode seed, in spawn order.
STREAMS = ("markers", "policy")


@dataclass(frozen=True)
class ReplayDeploymentConfig:
    """Markers, decision cadence and the simulated marker detector of a replayed run."""

    markers: int = 5
    decision_every_m: float = 10.0  # metres along the reference path between decision points
    radius_m: float = 0.0  # marker detection range; 0 = the data set's largest observed range
    fov_deg: float = 0.0  # field of view centred on the heading; 0 = twice the largest observed bearing
    min_range_m: float = 1.0  # closer than this the bearing of a marker is meaningless
    detection_probability: float = 1.0  # per in-view pose; 0 = the data set's own detection rate
    poses: int = 0  # replay only the first ``poses`` poses (0 = all): for short trials
    relation_distance_m: float = 50.0  # pose-error relations also span this distance along the path

    def __post_init__(self) -> None:
        if self.markers < 0:
            raise ConfigError("deployment.markers", f"must be >= 0, got {self.markers}")
        if self.poses < 0 or self.poses == 1:
            raise ConfigError("deployment.poses", f"must be 0 (all) or >= 2, got {self.poses}")
        for key in ("decision_every_m", "relation_distance_m"):
            check_number(f"deployment.{key}", getattr(self, key), above=0.0)
        check_number("deployment.radius_m", self.radius_m, at_least=0.0)  # 0: the data set's own reach
        check_number("deployment.min_range_m", self.min_range_m, above=0.0)
        if not 0 <= self.detection_probability <= 1:
            raise ConfigError(
                "deployment.detection_probability", f"must lie in [0, 1], got {self.detection_probability}"
            )
        if not 0 <= self.fov_deg <= 360:
            raise ConfigError("deployment.fov_deg", f"must lie in [0, 360], got {self.fov_deg}")


@cache
def dataset_slice(name: str, poses: int) -> LandmarkDataset:
    """The data set (cached per process), cut to its first ``poses`` poses when asked."""
    data = load_dataset(name)
    return data.slice(poses) if 0 < poses < data.n_poses else data


def detector_radius(data: LandmarkDataset, config: ReplayDeploymentConfig) -> float:
    """The marker detector's range: ``config.radius_m``, or the data set's largest observed range."""
    return config.radius_m or (float(data.obs_z[:, 0].max()) if data.n_observations else 10.0)


def view(
    data: LandmarkDataset, config: ReplayDeploymentConfig, poses: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(range-bearing (m, 2), in view (m,)) of ``points[i]`` from ``poses[i]`` for the marker detector."""
    z = data.obs_z
    radius = detector_radius(data, config)
    half = (
        math.radians(config.fov_deg) / 2
        if config.fov_deg
        else (float(np.abs(z[:, 1]).max()) if len(z) else math.pi)
    )
    rb = to_range_bearing(inverse_transform_points(poses, points)).reshape(-1, 2)
    return rb, (rb[:, 0] <= radius) & (rb[:, 0] >= config.min_range_m) & (np.abs(rb[:, 1]) <= half)


@dataclass(frozen=True, eq=False)
class Reference:
    """The ground-truth-association run: the stand-in for the true path and landmarks."""

    path: np.ndarray  # (N, 3)
    features: np.ndarray  # (q, 2)
    detection_rate: float  # share of in-view (pose, landmark) pairs the data set observes


def reference_run(dataset: str, config: ReplayDeploymentConfig, slam: SlamConfig) -> Reference:
    """Replay the data set with the ground-truth associations; measure its detection rate on that path."""
    data = dataset_slice(dataset, config.poses)
    result = replay(data, replace(slam, association="gt"))
    path = np.asarray(result.path, dtype=float)
    est = result.estimate
    features = np.asarray(est.features, dtype=float).reshape(-1, 2)
    true_of = dict(zip(est.est_ids.tolist(), est.true_ids.tolist(), strict=True))
    observed = set(zip(data.obs_pose.tolist(), data.obs_landmark.tolist(), strict=True))
    in_view = detected = 0
    for q, xy in zip(est.feature_ids.tolist(), features, strict=True):
        _, seen = view(data, config, path, np.repeat(xy[None], len(path), 0))
        in_view += int(seen.sum())
        detected += sum((int(t), true_of[q]) in observed for t in np.flatnonzero(seen))
    return Reference(path, features, detected / in_view if in_view else 1.0)


@dataclass(frozen=True, eq=False)
class ReplayDeployment:
    """Episodes of marker deployment along a recorded run (see the module docstring). Picklable; also the
    learner's ``Runner`` (``__call__(environment, policy, seed)``), so ``lmslam.learn.ActorCritic`` learns
    on it like on the simulator."""

    dataset: str  # a name or path for ``lmslam.datasets.load_dataset``
    config: ReplayDeploymentConfig
    slam: SlamConfig
    reference: Reference
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def prepare(cls, dataset: str, config: ReplayDeploymentConfig, slam: SlamConfig) -> ReplayDeployment:
        """Load the data set and compute its reference run (one ground-truth-association replay)."""
        return cls(dataset, config, slam, reference_run(dataset, config, slam))

    @property
    def data(self) -> LandmarkDataset:
        return dataset_slice(self.dataset, self.config.poses)

    @property
    def name(self) -> str:
        return self.data.name

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "_cache"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state, _cache={})

    # -- the fixed part of every episode -------------------------------------------------------------------
    def _travelled(self) -> np.ndarray:
        if "travelled" not in self._cache:
            steps = np.hypot(*np.diff(self.reference.path[:, :2], axis=0).T)
            self._cache["travelled"] = np.concatenate([[0.0], np.cumsum(steps)])
        return self._cache["travelled"]

    def decision_poses(self) -> np.ndarray:
        """Pose index of every decision point: where the distance travelled passes a multiple of
        ``decision_every_m``."""
        ticks = np.floor(self._travelled() / self.config.decision_every_m + 1e-9)
        return np.flatnonzero(np.diff(ticks) > 0) + 1

    @property
    def detection_probability(self) -> float:
        return self.config.detection_probability or self.reference.detection_rate

    def info(self) -> EpisodeInfo:
        return EpisodeInfo(markers=self.config.markers, expected_decisions=int(self.decision_poses().size))

    # -- one episode --------------------------------------------------------------------------------------
    def decide(self, policy: Policy, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Ask ``policy`` at every decision point while markers are left: (decision rows (d, 5) in
        ``DECISION_COLUMNS`` order, pose index of every drop (j,))."""
        c = self.config
        ref = self.reference.path
        total = max(float(self._travelled()[-1]), 1e-9)
        policy.reset(self.info(), rng)
        rows: list[tuple[float, float, float, float, float]] = []
        drops: list[int] = []
        for step, t in enumerate(self.decision_poses()):
            if len(drops) >= c.markers:
                break
            offsets = inverse_transform_points(ref[t], ref[drops, :2]).reshape(-1, 2)
            nearest = float(np.min(np.hypot(offsets[:, 0], offsets[:, 1]))) if drops else math.inf
            state = DecisionState(
                battery=100.0 * (1.0 - float(self._travelled()[t]) / total),
                markers_left=c.markers - len(drops),
                nearest_marker_m=nearest,
                place=NO_PLACE,
                step=step,
                marker_offsets=offsets,
            )
            drop = bool(policy.act(state, rng))
            rows.append((state.battery, state.markers_left, nearest, NO_PLACE, float(drop)))
            if drop:
                drops.append(int(t))
        return np.asarray(rows, dtype=float).reshape(-1, len(DECISION_COLUMNS)), np.asarray(drops, dtype=int)

    def marker_observations(self, drops: np.ndarray, rng: np.random.Generator) -> MarkerObservations:
        """Simulated observations of the markers dropped at reference poses ``drops`` (marker id = order
        of the drop), from the pose after each drop on."""
        ref, data = self.reference.path, self.data
        chol = np.linalg.cholesky(data.obs_cov.mean(axis=0) if data.n_observations else np.diag([0.1, 0.01]))
        pose_idx, ids, zs = [], [], []
        for j, t in enumerate(drops):
            later = np.arange(t + 1, len(ref))
            rb, seen = view(data, self.config, ref[later], ref[t, :2][None].repeat(len(later), 0))
            seen &= rng.random(len(later)) < self.detection_probability
            z = rb[seen] + rng.standard_normal((int(seen.sum()), 2)) @ chol.T
            z[:, 1] = (z[:, 1] + np.pi) % (2 * np.pi) - np.pi
            reported = z[:, 0] >= self.config.min_range_m  # as the simulator's detector (lmslam.sim.sensors)
            pose_idx.append(later[seen][reported])
            ids.append(np.full(int(reported.sum()), j))
            zs.append(z[reported])
        if not zs:
            return MarkerObservations(np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2)))
        return MarkerObservations(np.concatenate(pose_idx), np.concatenate(ids), np.concatenate(zs))

    def run(self, policy: Policy, seed: int) -> EpisodeResult:
        """One episode: decisions, simulated marker observations, replay, scores. SLAM failures come back as
        ``failed=True`` with the reason."""
        t0 = time.perf_counter()
        rng_markers, rng_policy = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
        decisions, drops = self.decide(policy, rng_policy)
        markers = self.marker_observations(drops, rng_markers)
        ref = self.reference.path
        markers_true = ref[drops, :2].reshape(-1, 2)
        nan = math.nan
        e = unrecognised = trans = rot = abs_err = nan
        est_path, features_est = np.zeros((0, 3)), np.zeros((0, 2))
        markers_est = np.full_like(markers_true, np.nan)
        failed, reason, observations, used = False, "", self.data.n_observations, 0
        timings: dict[str, float] = {}
        to_go = None
        try:
            result = replay(self.data, self.slam, markers)
        except SlamFailure as err:
            failed, reason = True, f"{type(err).__name__}: {err}"
        else:
            est_path = np.asarray(result.path, dtype=float)
            features_est = np.asarray(result.features, dtype=float).reshape(-1, 2)
            for i, xy in result.estimate.markers.items():
                markers_est[int(i)] = xy
            e = float(result.E)
            estimate = result.estimate
            used = int((estimate.est_ids >= 0).sum())
            unrecognised = float(association_error_parts(estimate.true_ids, estimate.est_ids)[0])
            # the replay saw the data set's observations in order; a drop at pose t is seen from t + 1 on
            decided_at = self.decision_poses()[: len(decisions)]
            before = np.searchsorted(self.data.obs_pose, decided_at, side="right")
            to_go = association_error_after(estimate.true_ids, estimate.est_ids, before)
            trans, rot, abs_err = pose_errors(ref, est_path, distance=self.config.relation_distance_m)
            timings = dict(result.timings)
        return EpisodeResult(
            seed=seed,
            environment=self.name,
            policy=policy.name,
            failed=failed,
            reason=reason,
            E=e,
            E_unrecognised=unrecognised,
            trans_err=trans,
            rot_err=rot,
            ate=abs_err,
            markers_dropped=len(drops),
            marker_returns=marker_returns(
                markers.pose, markers.ids, self._travelled(), 2 * detector_radius(self.data, self.config)
            ),
            steps=len(ref) - 1,
            distance_m=float(self._travelled()[-1]),
            observations=observations,
            observations_used=used,
            wall_s=time.perf_counter() - t0,
            decisions=decisions,
            true_path=ref,
            odom_path=self.data.dead_reckoning(ref[0]),
            est_path=est_path,
            features_true=self.reference.features,
            features_est=features_est,
            markers_true=markers_true,
            markers_est=markers_est,
            timings=timings,
            E_to_go=to_go,
            loop_pose=self.data.loop_pose,
            loop_false=np.zeros(self.data.n_loop_closures, bool),  # a data set's: not known to be false
        )

    def __call__(self, environment: str, policy: Policy, seed: int) -> EpisodeResult:
        """The learner's runner interface (``environment`` is this data set's name)."""
        return self.run(policy, seed)
