"""The iSAM2 back end: the only code that builds gtsam factors.

Variables: poses ``x<i>`` (Pose2, one per step, chained by BetweenFactorPose2 odometry), ambiguous features
``l<j>`` (Point2, identity decided by the front end's association) and uniquely identified markers
``m<id>`` (Point2), all observed through BearingRangeFactor2D.

Cost model (measured on Victoria Park, gtsam 4.3 from Python): an ``update`` is ~0.2 ms at the median but
relinearization makes a heavy tail; ``calculateEstimate()`` of the whole graph costs milliseconds, while
``calculateEstimatePose2/Point2(key)`` only triggers the (wildfire-limited) back-substitution once per update
and is then ~1 us per key. So poses without observations are kept pending and enter the graph together with
the next observation's factors (one update), and only the values the front end needs are asked for.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from time import perf_counter as _now

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lmslam.errors import LmslamError
from lmslam.slam.config import SlamConfig
from lmslam.slam.jacobians import compose

FloatArray = NDArray[np.float64]

# gtsam.Symbol keys, computed without the wrapper call: character in the top 8 bits, index below.
_X, _L, _M = (ord(c) << 56 for c in "xlm")


class SlamFailure(LmslamError):
    """The back end could not solve (an indeterminant system, a missing key, ...): one type to catch."""


_INDEX_MASK = (1 << 56) - 1


def key_index(key: int) -> int:
    """The index part of a key (feature id, marker id or pose index)."""
    return key & _INDEX_MASK


def is_feature_key(key: int) -> bool:
    return key >> 56 == _L >> 56


def pose_key(i: int) -> int:
    return _X | i


def feature_key(j: int) -> int:
    return _L | j


def marker_key(marker_id: int) -> int:
    return _M | marker_id


@contextmanager
def _gtsam_errors(what: str) -> Iterator[None]:
    """Re-raise what gtsam's C++ throws (pybind11 maps it to these) as SlamFailure, naming the operation."""
    try:
        yield
    except (RuntimeError, ValueError, IndexError) as err:
        why = " ".join(str(err).split())  # gtsam's messages span lines; the CLI prints one
        if len(why) > 160:
            why = why[:157] + "..."
        raise SlamFailure(f"gtsam failed in {what}: {why or type(err).__name__}") from err


class _NoiseCache:
    """gtsam noise models keyed by the covariance's bytes: data sets and simulators reuse a few matrices,
    and building a model per factor would cost more than the factor itself."""

    def __init__(self, make: Callable[[FloatArray], gtsam.noiseModel.Base]) -> None:
        self._make = make
        self._models: dict[bytes, gtsam.noiseModel.Base] = {}

    def __call__(self, cov: FloatArray) -> gtsam.noiseModel.Base:
        key = cov.tobytes()
        model = self._models.get(key)
        if model is None:
            if len(self._models) >= 256:  # covariances that vary per step: do not grow without bound
                self._models.clear()
            with _gtsam_errors("building a noise model"):
                model = self._make(cov)
            self._models[key] = model
        return model


def _gaussian(cov: FloatArray) -> gtsam.noiseModel.Base:
    d = np.diag(cov)
    # odometry's covariance, new every step, is diagonal: it needs no eigendecomposition
    if np.count_nonzero(cov) == np.count_nonzero(d):  # diagonal, or a zero on it (not positive definite)
        if not np.all((d > 0.0) & (d < np.inf)):
            raise SlamFailure(f"covariance is not positive definite: {cov.tolist()}")
        return gtsam.noiseModel.Diagonal.Sigmas(np.sqrt(d))
    if not np.all(np.isfinite(cov)) or np.any(np.linalg.eigvalsh(cov) <= 0.0):
        raise SlamFailure(f"covariance is not positive definite: {cov.tolist()}")
    return gtsam.noiseModel.Gaussian.Covariance(cov)


def _bearing_range(cov: FloatArray) -> gtsam.noiseModel.Base:
    """The model of a [range, bearing] covariance in gtsam's BearingRange order, (bearing, range)."""
    return _gaussian(cov[::-1, ::-1].copy())


def _robust(
    base: Callable[[FloatArray], gtsam.noiseModel.Base], kernel: str, scale: float
) -> Callable[[FloatArray], gtsam.noiseModel.Base]:
    """The model ``base`` makes, under the M-estimator ``kernel`` ("none": as it is)."""
    if kernel == "none":
        return base
    estimators = gtsam.noiseModel.mEstimator
    loss = (estimators.Huber if kernel == "huber" else estimators.Cauchy).Create(scale)

    def make(cov: FloatArray) -> gtsam.noiseModel.Base:
        return gtsam.noiseModel.Robust.Create(loss, base(cov))

    return make


class Backend:
    """iSAM2 over poses, features and markers, with pending odometry and batched updates.

    Poses are indexed ``0..n_poses-1``; ``add_odometry`` appends one. Factors and initial values collect
    until ``flush``, which runs at most one ``ISAM2.update``.
    """

    def __init__(self, config: SlamConfig, prior_pose: ArrayLike, prior_sigmas: ArrayLike) -> None:
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(config.relinearize_threshold)
        params.relinearizeSkip = config.relinearize_skip
        params.setFactorization(config.factorization)
        if config.optimizer == "dogleg":
            step: gtsam.ISAM2DoglegParams | gtsam.ISAM2GaussNewtonParams = gtsam.ISAM2DoglegParams()
        else:
            step = gtsam.ISAM2GaussNewtonParams()
        step.setWildfireThreshold(config.wildfire_threshold)
        params.setOptimizationParams(step)
        self._isam = gtsam.ISAM2(params)
        self._max_iterations = config.max_iterations
        self._threshold = config.relinearize_threshold
        self._odometry_noise = _NoiseCache(_gaussian)
        self._measurement_noise = _NoiseCache(_bearing_range)
        # the constraints that may be wrong (a feature's association, a data set's loop closure) are robust
        self._feature_noise = _NoiseCache(_robust(_bearing_range, config.robust_kernel, config.robust_scale))
        self._loop_noise = _NoiseCache(_robust(_gaussian, config.robust_kernel, config.robust_scale))
        self._graph = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        self._pending_odometry: list[tuple[tuple[float, float, float], gtsam.noiseModel.Base]] = []
        self.timings: dict[str, float] = {"update": 0.0, "estimate": 0.0, "marginal": 0.0}
        sigmas = np.asarray(prior_sigmas, dtype=float)
        pose = gtsam.Pose2(*(float(v) for v in np.asarray(prior_pose, dtype=float)))
        with _gtsam_errors("the prior"):
            self._graph.add(
                gtsam.PriorFactorPose2(pose_key(0), pose, self._odometry_noise(np.diag(sigmas**2)))
            )
            self._values.insert(pose_key(0), pose)
        self.n_poses = 1
        #: Poses already in iSAM2 (the others wait in ``_pending_odometry``).
        self.n_committed = 0
        self._last_initial: tuple[float, float, float] = (pose.x(), pose.y(), pose.theta())

    # --- building -----------------------------------------------------------------------------------------
    def add_odometry(self, odometry: tuple[float, float, float], cov: FloatArray) -> int:
        """Append pose ``n_poses`` linked to the previous one; returns its index (in the graph at flush).
        A covariance that is not positive definite fails here, not at the flush."""
        self._pending_odometry.append((odometry, self._odometry_noise(cov)))
        self.n_poses += 1
        return self.n_poses - 1

    def add_loop_closure(self, i: int, j: int, z: tuple[float, float, float], cov: FloatArray) -> None:
        """A pose-to-pose constraint beside the odometry: pose ``j`` seen from pose ``i`` (both added), under
        the configured robust kernel (place recognition's loop closures can be false)."""
        self._graph.add(
            gtsam.BetweenFactorPose2(pose_key(i), pose_key(j), gtsam.Pose2(*z), self._loop_noise(cov))
        )

    def add_point(self, key: int, xy: FloatArray) -> None:
        """Initial value of a new feature or marker."""
        self._values.insert(key, np.asarray(xy, dtype=float))

    def add_range_bearing(self, pose: int, key: int, z: FloatArray, cov: FloatArray) -> None:
        """A [range, bearing] observation of point ``key`` from pose index ``pose`` (a feature's under the
        configured robust kernel)."""
        noise = (self._feature_noise if is_feature_key(key) else self._measurement_noise)(cov)
        self._graph.add(
            gtsam.BearingRangeFactor2D(pose_key(pose), key, gtsam.Rot2(float(z[1])), float(z[0]), noise)
        )

    def flush(self, initial: dict[int, tuple[float, float, float]] | None = None) -> None:
        """One iSAM2 update with everything pending. A pending pose starts at ``initial[i]`` when given, else
        at the previous pose's initial value composed with its odometry."""
        if self._pending_odometry:
            first = self.n_poses - len(self._pending_odometry)
            pose = self._last_initial
            for k, (u, noise) in enumerate(self._pending_odometry):
                i = first + k
                given = initial.get(i) if initial else None
                pose = given if given is not None else compose(pose, u)
                self._graph.add(
                    gtsam.BetweenFactorPose2(pose_key(i - 1), pose_key(i), gtsam.Pose2(*u), noise)
                )
                self._values.insert(pose_key(i), gtsam.Pose2(*pose))
            self._last_initial = pose
            self._pending_odometry.clear()
        if self._graph.size() == 0 and self._values.size() == 0:
            return
        t0 = _now()
        with _gtsam_errors("ISAM2.update"):
            self._isam.update(self._graph, self._values)
            for _ in range(self._max_iterations):  # relinearize now what a loop closure moved
                if not np.abs(self._isam.getDelta().vector()).max(initial=0.0) > self._threshold:
                    break
                self._isam.update(force_relinearize=True)
        self.timings["update"] += _now() - t0
        self._graph = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        self.n_committed = self.n_poses

    # --- queries (committed variables only) ---------------------------------------------------------------
    def pose_tuple(self, i: int) -> tuple[float, float, float]:
        t0 = _now()
        with _gtsam_errors(f"the estimate of pose {i}"):
            p = self._isam.calculateEstimatePose2(pose_key(i))
        self.timings["estimate"] += _now() - t0
        return (p.x(), p.y(), p.theta())

    def point(self, key: int) -> FloatArray:
        t0 = _now()
        with _gtsam_errors(f"the estimate of {gtsam.DefaultKeyFormatter(key)}"):
            xy: FloatArray = self._isam.calculateEstimatePoint2(key)
        self.timings["estimate"] += _now() - t0
        return xy

    def points(self, keys: Sequence[int]) -> FloatArray:
        """(n, 2) estimates of ``keys``."""
        out = np.empty((len(keys), 2))
        t0 = _now()
        with _gtsam_errors("point estimates"):
            for r, key in enumerate(keys):
                out[r] = self._isam.calculateEstimatePoint2(key)
        self.timings["estimate"] += _now() - t0
        return out

    def joint_marginal(self, keys: Sequence[int]) -> FloatArray:
        """The joint marginal covariance of ``keys`` (one gtsam call), blocks in ``keys`` order."""
        t0 = _now()
        with _gtsam_errors("ISAM2.jointMarginalCovariance"):
            cov: FloatArray = self._isam.jointMarginalCovariance(gtsam.KeyVector(keys)).fullMatrix()
        self.timings["marginal"] += _now() - t0
        if not math.isfinite(cov.sum()):  # seen once: a feature observed at a range of 8e-6 m
            raise SlamFailure(
                "ISAM2.jointMarginalCovariance gave non-finite values: the system is near-singular"
                " (an observation at almost zero range, or a diverged estimate)"
            )
        return cov

    def estimate(self) -> gtsam.Values:
        """The full estimate with a complete back-substitution (for the end of a run, not per step)."""
        self.flush()
        t0 = _now()
        with _gtsam_errors("ISAM2.calculateBestEstimate"):
            values = self._isam.calculateBestEstimate()
        self.timings["estimate"] += _now() - t0
        return values

    def residual_variance(self, values: gtsam.Values) -> dict[str, FloatArray]:
        """Mean squared whitened residual per component at ``values``: "odometry" (dx, dy, dtheta),
        "measurement" (range, bearing) and, where there are any, "loop_closure" (dx, dy, dtheta; one between
        consecutive poses counts as odometry), over every factor in the graph. Near 1 where the stated noise
        fits the data, far below where it is overstated, far above where understated (compare kinds with each
        other: the residuals of a smoothing solution are smaller than the noise by the redundancy)."""
        sums = {"odometry": np.zeros(3), "measurement": np.zeros(2)}
        counts = dict.fromkeys(sums, 0)
        with _gtsam_errors("residuals"):
            factors = self._isam.getFactorsUnsafe()
            for k in range(factors.size()):
                factor = factors.at(k)
                if isinstance(factor, gtsam.BetweenFactorPose2):
                    a, b = (key_index(key) for key in factor.keys())
                    kind, order = ("odometry" if abs(b - a) == 1 else "loop_closure"), slice(None)
                elif isinstance(factor, gtsam.BearingRangeFactor2D):
                    kind, order = "measurement", slice(None, None, -1)  # gtsam: bearing, range
                else:
                    continue
                error = np.asarray(factor.whitenedError(values))[order]
                sums[kind] = sums.get(kind, np.zeros(3)) + error**2
                counts[kind] = counts.get(kind, 0) + 1
        return {kind: sums[kind] / max(counts[kind], 1) for kind in sums}
