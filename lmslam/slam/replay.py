"""Replay a recorded data set through `LandmarkSLAM` and score its data association (Sec. IV-A, V-E)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from time import perf_counter
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lmslam.datasets import LandmarkDataset
from lmslam.metrics import association_error, wrong_associations
from lmslam.slam.backend import SlamFailure
from lmslam.slam.config import SlamConfig
from lmslam.slam.frontend import LandmarkSLAM, SlamEstimate, loop_closures_by_pose

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]


@dataclass(frozen=True, eq=False)
class MarkerObservations:
    """Observations of uniquely identified markers added to a data set (the paper's simulated deployed
    landmarks in Victoria Park): ``pose`` (K,) pose index, ``ids`` (K,) marker id, ``z`` (K, 2) [range,
    bearing], seen with the data set's own range-bearing noise."""

    pose: IntArray
    ids: IntArray
    z: FloatArray

    def __post_init__(self) -> None:
        pose = np.asarray(self.pose, dtype=int).reshape(-1)
        ids = np.asarray(self.ids, dtype=int).reshape(-1)
        z = np.asarray(self.z, dtype=float).reshape(-1, 2)
        if not len(pose) == len(ids) == len(z):
            raise ValueError(
                f"MarkerObservations: lengths of pose, ids, z differ: {len(pose)}, {len(ids)}, {len(z)}"
            )
        order = np.argsort(pose, kind="stable")
        object.__setattr__(self, "pose", pose[order])
        object.__setattr__(self, "ids", ids[order])
        object.__setattr__(self, "z", z[order])


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """Scores and estimate of one replay; ``summary()`` is the JSON the CLI prints."""

    dataset: str
    association: str
    E: int
    poses: int
    loop_closures: int
    observations: int
    observations_used: int
    landmarks_true: int
    landmarks_created: int
    wrong_associations: int
    wall_s: float
    estimate: SlamEstimate = field(repr=False)  # kilobytes of arrays
    timings: dict[str, float] = field(default_factory=dict, repr=False)

    @property
    def path(self) -> FloatArray:
        return self.estimate.path

    @property
    def features(self) -> FloatArray:
        return self.estimate.features

    def summary(self) -> dict[str, Any]:
        return {
            "dataset": self.dataset,
            "association": self.association,
            "E": self.E,
            "poses": self.poses,
            "loop_closures": self.loop_closures,
            "observations": self.observations,
            "observations_used": self.observations_used,
            "landmarks_true": self.landmarks_true,
            "landmarks_created": self.landmarks_created,
            "wrong_associations": self.wrong_associations,
            "wall_s": round(self.wall_s, 4),
            "timings": {k: round(v, 4) for k, v in self.timings.items()},
        }


def _run(
    dataset: LandmarkDataset, config: SlamConfig, markers: MarkerObservations | None, show: bool
) -> LandmarkSLAM:
    """Feed the data set, pose by pose in chain order with its loop closures, to a new `LandmarkSLAM` (not
    finished)."""
    from lmslam.progress import progress

    R = np.array(dataset.obs_cov[0]) if dataset.n_observations else np.diag([1.0, 0.01])
    constant = bool(np.all(dataset.obs_cov == R))
    marker_off = None if markers is None else np.searchsorted(markers.pose, np.arange(dataset.n_poses + 1))

    def scan(t: int) -> dict[str, ArrayLike]:
        sl = dataset.obs_slice(t)
        args: dict[str, ArrayLike] = {"z": dataset.obs_z[sl], "true_ids": dataset.obs_landmark[sl]}
        if not constant:
            args["z_cov"] = dataset.obs_cov[sl]
        if marker_off is not None and markers is not None and marker_off[t] < marker_off[t + 1]:
            ms = slice(int(marker_off[t]), int(marker_off[t + 1]))
            args["marker_z"], args["marker_ids"] = markers.z[ms], markers.ids[ms]
        return args

    slam = LandmarkSLAM(config, R)
    if dataset.obs_offsets[1] > 0 or (marker_off is not None and marker_off[1] > 0):
        slam.observe(**scan(0))  # type: ignore[arg-type]
    odometry, odometry_cov = dataset.odometry, dataset.odometry_cov
    # each loop closure joins the trajectory when its later pose does, before that pose's scan
    closing = loop_closures_by_pose(dataset.loop_pose, dataset.loop_z, dataset.loop_cov)
    poses = progress(
        range(1, dataset.n_poses), desc=f"replay {config.association}", unit="pose", quiet=not show
    )
    for t in poses:
        try:
            slam.step(odometry[t - 1], odometry_cov[t - 1], **scan(t),  # type: ignore[arg-type]
                      loop_closures=closing.get(t, ()))  # fmt: skip
        except SlamFailure as err:
            raise SlamFailure(f"{err}{_weak_step(dataset, t)}") from err
    return slam


#: A step this many times less certain than the data set's median step leaves a pose covariance whose
#: scales differ by its square: past about 1e6 (measured) double precision cannot tell it from singular.
WEAK_STEP_RATIO = 1e4


def _weak_step(dataset: LandmarkDataset, upto: int) -> str:
    """Why the estimate broke down at pose ``upto``, when a step before it is far less certain in x, y or
    heading than the data set's median step (every file check passes: each matrix on its own is fine);
    else nothing to add."""
    sd = np.sqrt(np.diagonal(dataset.odometry_cov, axis1=1, axis2=2))  # (N-1, 3)
    median = np.median(sd, axis=0)
    if not np.all(median > 0):
        return ""
    ratio = sd[:upto] / median
    k, c = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, c] < WEAK_STEP_RATIO:
        return ""
    a, b = (int(i) for i in dataset.pose_ids[k:k + 2])
    where = f" in {dataset.path}" if dataset.path is not None else ""
    what, unit = (("x", "m"), ("y", "m"), ("heading", "rad"))[c]
    return (f"; the step from pose {a} to {b}{where} has a standard deviation in {what} of {sd[k, c]:.3g} "
            f"{unit}, {ratio[k, c]:.2g} times the data set's median step ({median[c]:.3g} {unit}): a step "
            "that much weaker than the rest leaves a covariance too ill-conditioned to associate with")


def replay(
    dataset: LandmarkDataset,
    config: SlamConfig,
    marker_observations: MarkerObservations | None = None,
    progress: bool = False,
) -> ReplayResult:
    """Run the whole data set through `LandmarkSLAM` and score it against the data set's true landmark ids:
    E (Eq. 8-9), wrong associations, features created. ``progress`` shows a bar (`lmslam.progress`)."""
    t0 = perf_counter()
    slam = _run(dataset, config, marker_observations, progress)
    estimate = slam.finish()
    wall = perf_counter() - t0
    return ReplayResult(
        dataset=dataset.name,
        association=config.association,
        E=association_error(estimate.true_ids, estimate.est_ids),
        poses=len(estimate.path),
        loop_closures=dataset.n_loop_closures,
        observations=len(estimate.est_ids),
        observations_used=int((estimate.est_ids >= 0).sum()),
        landmarks_true=dataset.n_landmarks,
        landmarks_created=len(estimate.feature_ids),
        wrong_associations=wrong_associations(estimate.true_ids, estimate.est_ids),
        wall_s=wall,
        estimate=estimate,
        timings=slam.timings,
    )


def calibrate_odometry(
    dataset: LandmarkDataset, config: SlamConfig | None = None
) -> tuple[float, float, float]:
    """`SlamConfig.odometry_noise_scale` from the residuals of a ground-truth replay (one step of variance
    component estimation): the heading's variance is scaled by how much larger its mean squared whitened
    residual is than the bearing's, never down; translations stay as stated. Heading and bearing are the
    components that compete (both angles); an over-confident heading is what makes gated association fail on
    data sets that understate their odometry noise. Needs the data set's true ids, like E itself.
    """
    base = dataclasses.replace(config or SlamConfig(), association="gt", odometry_noise_scale=(1.0, 1.0, 1.0))
    slam = _run(dataset, base, None, show=False)
    slam.finish()
    res = slam.residual_variance()
    heading, bearing = float(res["odometry"][2]), float(res["measurement"][1])
    return (1.0, 1.0, max(1.0, round(heading / bearing, 1)) if bearing > 0.0 else 1.0)
