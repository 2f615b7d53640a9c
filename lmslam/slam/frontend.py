"""The SLAM front end: candidate selection, predicted measurements and their joint covariance, association,
the new-feature rule, and the bookkeeping of which feature every observation went to.

One ``step`` per robot pose. The front end predicts with a `LocalMap` (a robocentric EKF over the newest
pose and the landmarks near it) that starts from *one* iSAM2 ``jointMarginalCovariance`` call over the newest
pose and the nearby landmarks; pending factors reach iSAM2 in one update when the local map is *reset*: when
a scan may involve a landmark outside it (a candidate found by the spatial index under a conservative
covariance bound, a known marker, a true id's feature for ``"gt"``), every ``local_map_scans`` scans so that
the smoothed, relinearised iSAM2 estimate flows back, once the local map's updates have moved its pose by
``local_map_drift``, or after a data set's loop closure (`close_loop`), which can move every landmark. A scan
with observations

1. moves the local map by the odometry composed since the last scan (the pose through ``Ad``, as Pose2
   covariances live in the body frame, and the landmarks into the new robot frame),
2. resets it if needed (above),
3. forms ``z_hat`` and the individual blocks of ``C = H Sigma H^T`` for all local features, keeps those
   inside the ambiguity gate of some observation as candidates, and runs the association on their joint
   ``C`` (``lmslam.association.method(name)``, or the true ids for ``"gt"``),
4. applies the rival test and the new-feature rule (see `SlamConfig`), updates the local map, queues the
   factors for iSAM2 and records the true and estimated feature of every observation.

A marker seen again updates the local map together with the scan's pairings, after the association. Updating
with it first (its identity is known) was measured on 60 Manhattan runs with Always and Uncertainty: it
changed E in 11 and 21 of them, the means within noise (paired p 0.51 both), so the simpler order stays.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from time import perf_counter

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lmslam.association.gating import NotACovariance, chi2_threshold, innovations
from lmslam.errors import ConfigError
from lmslam.plugins import brief, guarded
from lmslam.results import plural
from lmslam.slam.backend import (
    Backend,
    SlamFailure,
    feature_key,
    is_feature_key,
    key_index,
    marker_key,
    pose_key,
)
from lmslam.slam.config import SlamConfig
from lmslam.slam.index import FeatureIndex
from lmslam.slam.jacobians import adjoint_inverse, compose, invert
from lmslam.slam.local_map import LocalMap

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]
BoolArray = NDArray[np.bool_]
Pose = tuple[float, float, float]


@dataclass(frozen=True, eq=False)
class SlamEstimate:
    """The final estimate of a run and the association record of every ambiguous observation."""

    path: FloatArray  # (T, 3) pose estimates [x, y, theta], one per pose (the prior pose first)
    feature_ids: IntArray  # (q,) estimated feature ids, 0..q-1 in order of creation
    features: FloatArray  # (q, 2) their positions
    markers: dict[int, FloatArray] = field(default_factory=dict)  # marker id -> (2,) position
    true_ids: IntArray = field(
        default_factory=lambda: np.empty(0, dtype=int)
    )  # (N,) per observation, -1 unknown
    est_ids: IntArray = field(
        default_factory=lambda: np.empty(0, dtype=int)
    )  # (N,) estimated feature, -1 unused


def _matrix(value: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not math.isfinite(arr.sum()):  # NaN and inf propagate into the sum (one call, the per-step hot path)
        raise ValueError(f"{name} contains non-finite values")
    return arr


def _loop_closure(
    i: int, j: int, z: ArrayLike, cov: ArrayLike, n_poses: int
) -> tuple[int, int, Pose, FloatArray]:
    """A loop closure's arguments, checked: two different integer pose indices below ``n_poses``, a
    relative pose and a symmetric positive-definite covariance."""
    integer = all(isinstance(k, int | np.integer) and not isinstance(k, bool) for k in (i, j))
    if not (integer and 0 <= i < n_poses and 0 <= j < n_poses and i != j):
        raise ValueError(f"close_loop: poses must be two different integer indices in 0..{n_poses - 1}, "
                         f"got {i!r} and {j!r}")  # fmt: skip
    u = _matrix(z, (3,), "z")
    c = _matrix(cov, (3, 3), "cov")
    symmetric = np.abs(c - c.T).max() <= 1e-9 * np.abs(c).max()  # to round-off: an inverse need not be exact
    if not (symmetric and np.linalg.eigvalsh(c)[0] > 0.0):
        raise ValueError(f"close_loop: cov must be symmetric positive definite, got {c.tolist()}")
    return int(i), int(j), (float(u[0]), float(u[1]), float(u[2])), c


#: `LandmarkSLAM.step`'s ``loop_closures``: (pose i, pose j, j seen from i, its covariance).
LoopClosure = tuple[int, int, FloatArray, FloatArray]


def loop_closures_by_pose(pairs: IntArray, z: FloatArray, cov: FloatArray) -> dict[int, list[LoopClosure]]:
    """Loop closures ``pairs`` (K, 2), ``z`` (K, 3), ``cov`` (K, 3, 3) grouped by their later pose, in their
    order: what `LandmarkSLAM.step` takes at that pose."""
    out: dict[int, list[LoopClosure]] = {}
    for (i, j), zk, ck in zip(pairs.tolist(), z, cov, strict=True):
        out.setdefault(max(i, j), []).append((i, j, zk, ck))
    return out


def _largest_eig(S: FloatArray) -> FloatArray:
    """Largest eigenvalue of each symmetric 2x2 matrix in ``S`` (..., 2, 2), in closed form."""
    a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
    half = 0.5 * (a - c)
    return 0.5 * (a + c) + np.sqrt(half * half + b * b)


def _quad(v: FloatArray, S: FloatArray) -> FloatArray:
    """v^T S v for 2-vectors v (..., 2) and 2x2 S broadcastable to (..., 2, 2)."""
    x, y = v[..., 0], v[..., 1]
    return S[..., 0, 0] * x * x + 2.0 * S[..., 0, 1] * x * y + S[..., 1, 1] * y * y


def _observations(value: ArrayLike | None, name: str) -> FloatArray:
    if value is None:
        return np.empty((0, 2))
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        return arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite with shape (m, 2) [range, bearing], got {arr.shape}")
    return arr


def _ids(value: ArrayLike | None, m: int, name: str) -> IntArray | None:
    if value is None:
        return None
    arr = np.asarray(value).reshape(-1)
    if len(arr) != m or (m and not np.issubdtype(arr.dtype, np.integer)):
        raise ValueError(f"{name} must be {m} integers, got {arr.shape} {arr.dtype}")
    return arr.astype(int)


def _nis(nu: FloatArray, S: FloatArray) -> FloatArray:
    """nu[..., :]^T S^-1 nu for 2-vectors nu (..., 2) and 2x2 S broadcastable to (..., 2, 2)."""
    a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
    x, y = nu[..., 0], nu[..., 1]
    return (c * x * x - 2.0 * b * x * y + a * y * y) / (a * c - b * b)


def _checked_assignment(a: object, m: int, n: int, name: str) -> IntArray:
    """An association method's answer as the front end uses it, or a ConfigError naming the method: one
    candidate index in -1..n-1 per observation, no candidate twice (a method of one's own may err)."""
    out = np.asarray(a)
    pairs = out[out >= 0] if out.shape == (m,) and out.dtype.kind in "iu" else None
    if pairs is None or (out < -1).any() or (pairs >= n).any() or np.unique(pairs).size != pairs.size:
        raise ConfigError("association", f"method {name!r} must return {plural(m, 'integer')} in -1..{n - 1} "
                          f"for {plural(m, 'observation')} and {plural(n, 'candidate')}, none twice; got "
                          f"{brief(out)}")  # fmt: skip
    return out.astype(int, copy=False)


class LandmarkSLAM:
    """Incremental landmark SLAM with unknown data association for ambiguous features and known identity for
    markers. See the module docstring for what one ``step`` does, `SlamConfig` for the rules."""

    def __init__(
        self,
        config: SlamConfig,
        range_bearing_cov: ArrayLike,
        prior_pose: Sequence[float] = (0.0, 0.0, 0.0),
        prior_sigmas: Sequence[float] = (1e-3, 1e-3, 1e-3),
    ) -> None:
        self.config = config
        self._R = _matrix(range_bearing_cov, (2, 2), "range_bearing_cov")
        self._R_stacks: dict[int, FloatArray] = {}
        from lmslam.association import jcbb, method, nearest_neighbour

        self._method: Callable[..., IntArray] | None = method(config.association)
        # the shipped methods are tested; only a method of one's own has its answers checked (per scan)
        self._own_method = self._method not in (None, nearest_neighbour, jcbb)
        if self._method is not None:  # a broken estimate met in a method of one's own is a failed episode too
            numerical = (np.linalg.LinAlgError, NotACovariance)
            what = f"method {config.association!r}"
            self._method = guarded(self._method, "association", what, passes=numerical)
        self._wide = chi2_threshold(2, config.new_feature_confidence)
        scale = np.sqrt(np.asarray(config.odometry_noise_scale, dtype=float))
        self._odometry_scale = None if np.all(scale == 1.0) else scale
        prior = _matrix(prior_pose, (3,), "prior_pose")
        sigmas = _matrix(prior_sigmas, (3,), "prior_sigmas")
        self._backend = Backend(config, prior, sigmas)
        start: Pose = (float(prior[0]), float(prior[1]), float(prior[2]))
        self._local = LocalMap(start, np.diag(sigmas**2))
        self._local_feature = np.zeros(0, dtype=bool)  # per local slot: an ambiguous feature (not a marker)
        self._init: dict[int, Pose] = {0: start}  # initial values of poses not yet in iSAM2
        self._U: Pose = (0.0, 0.0, 0.0)  # odometry composed since the last scan ...
        self._A = np.eye(3)  # ... Ad(U^-1) ...
        self._Q = np.zeros((3, 3))  # ... and its noise in the newest body frame
        self._index = FeatureIndex()
        self._feature_cov = np.empty((0, 2, 2))  # upper bounds of the feature marginals
        self._feature_lam = np.empty(0)  # their largest eigenvalues
        self._gt: dict[int, int] = {}  # true id -> feature id ("gt")
        self._markers: dict[int, FloatArray] = {}  # marker id -> last known position
        self._reach = 0.0  # the longest range observed so far
        self._true: list[IntArray] = []
        self._est: list[IntArray] = []
        self._scans_since_reset = 0
        self._scans_since_refresh = 0
        self._loop_closed = False  # a loop closure waits for the next scan (`close_loop`)
        # features outside the local map: none yet (see `_reset`)
        self._outside_centre, self._outside_radius, self._outside_sd = np.zeros(2), 0.0, 0.0
        self._final: gtsam.Values | None = None
        self._timings: dict[str, float] = {"step": 0.0, "reset": 0.0, "candidates": 0.0, "association": 0.0}

    # --- public API ---------------------------------------------------------------------------------------
    @property
    def timings(self) -> dict[str, float]:
        """Cumulative seconds: ``step`` (all of it), ``reset`` (local map resets, gtsam calls included),
        ``candidates``, ``association`` (the method call), and the back end's ``update``, ``estimate``,
        ``marginal``."""
        return {**self._timings, **self._backend.timings}

    @property
    def n_poses(self) -> int:
        return self._backend.n_poses

    @property
    def n_features(self) -> int:
        return len(self._index)

    def step(
        self,
        odometry: ArrayLike,
        odometry_cov: ArrayLike,
        z: ArrayLike,
        true_ids: ArrayLike | None = None,
        marker_z: ArrayLike | None = None,
        marker_ids: ArrayLike | None = None,
        z_cov: ArrayLike | None = None,
        loop_closures: Iterable[LoopClosure] = (),
    ) -> IntArray:
        """Add one pose reached by ``odometry`` (body-frame [dx, dy, dtheta], covariance (3, 3)) and the
        observations made there: ``z`` (m, 2) [range, bearing] of ambiguous features (their ``true_ids`` when
        known), ``marker_z`` (k, 2) of markers with known ``marker_ids``. Returns the estimated feature id of
        each ambiguous observation, -1 where it was not used. The same as `move`, `close_loop` for each of
        ``loop_closures`` (found at this pose, by scan matching say) and `observe`.

        ``z_cov`` (m, 2, 2), optional, replaces ``range_bearing_cov`` for this scan's feature factors (data
        sets whose noise varies); the association gets one R per scan, their mean.
        """
        t0 = perf_counter()
        # every argument is checked before anything changes, so that a step refused changes nothing
        loops = [_loop_closure(*loop, self.n_poses + 1) for loop in loop_closures]
        scan = self._scan(z, true_ids, marker_z, marker_ids, z_cov)
        i = self._move(odometry, odometry_cov)  # checks its own arguments before it adds the pose
        for loop in loops:
            self._add_loop_closure(*loop)
        est = self._observe(i, *scan)
        self._timings["step"] += perf_counter() - t0
        return est

    def move(self, odometry: ArrayLike, odometry_cov: ArrayLike) -> int:
        """Add one pose reached by ``odometry`` (as in `step`) without observing there; returns its index."""
        t0 = perf_counter()
        i = self._move(odometry, odometry_cov)
        self._timings["step"] += perf_counter() - t0
        return i

    def _move(self, odometry: ArrayLike, odometry_cov: ArrayLike) -> int:
        """`move` untimed: its arguments are checked before the pose is added (a covariance that is not
        positive definite fails in the back end before it changes anything)."""
        u_arr = _matrix(odometry, (3,), "odometry")
        u: Pose = (float(u_arr[0]), float(u_arr[1]), float(u_arr[2]))
        cov = _matrix(odometry_cov, (3, 3), "odometry_cov")
        if self._odometry_scale is not None:
            cov = self._odometry_scale * cov * self._odometry_scale[:, None]
        i = self._backend.add_odometry(u, cov)
        A = adjoint_inverse(u)
        self._A = A @ self._A
        self._Q = A @ self._Q @ A.T + cov
        self._U = compose(self._U, u)
        return i

    def close_loop(self, i: int, j: int, z: ArrayLike, cov: ArrayLike) -> None:
        """A loop closure (scan matching's, say): pose ``j`` seen from pose ``i`` (body-frame [dx, dy,
        dtheta], covariance (3, 3), not scaled by ``odometry_noise_scale``), both poses added already. It
        reaches iSAM2 at the next scan with observations (or at `finish`), which rebuilds the local map and
        re-reads every feature position, since a closed loop can move them all."""
        self._add_loop_closure(*_loop_closure(i, j, z, cov, self.n_poses))

    def _add_loop_closure(self, i: int, j: int, z: Pose, cov: FloatArray) -> None:
        self._backend.add_loop_closure(i, j, z, cov)
        self._loop_closed = True

    def observe(
        self,
        z: ArrayLike,
        true_ids: ArrayLike | None = None,
        marker_z: ArrayLike | None = None,
        marker_ids: ArrayLike | None = None,
        z_cov: ArrayLike | None = None,
    ) -> IntArray:
        """Observations made at the newest pose without moving (e.g. at the prior pose); as in `step`."""
        t0 = perf_counter()
        est = self._observe(self.n_poses - 1, *self._scan(z, true_ids, marker_z, marker_ids, z_cov))
        self._timings["step"] += perf_counter() - t0
        return est

    def current_pose(self) -> FloatArray:
        """(3,) estimate of the newest pose."""
        return np.array(compose(self._local.pose, self._U))

    def current_pose_cov(self) -> FloatArray:
        """(3, 3) covariance of the newest pose in its body frame."""
        cov: FloatArray = self._A @ self._local.pose_cov @ self._A.T + self._Q
        return cov

    def marker_estimates(self) -> dict[int, FloatArray]:
        """Current estimate of every marker observed so far, by marker id."""
        local = self._local
        out = {}
        for mid in self._markers:
            slot = local.slot.get(marker_key(mid))
            out[mid] = local.xy[slot].copy() if slot is not None else self._backend.point(marker_key(mid))
        return out

    def finish(self) -> SlamEstimate:
        """Commit what is pending and return the full estimate (a complete back-substitution)."""
        self._backend.flush(self._init)
        self._init = {}
        values = self._final = self._backend.estimate()
        path = gtsam.utilities.extractPose2(values)
        points = gtsam.utilities.extractPoint2(values).reshape(-1, 2)  # key order: features l*, markers m*
        q = self.n_features
        features, marker_xy = points[:q], points[q:]
        markers = {mid: marker_xy[r] for r, mid in enumerate(sorted(self._markers))}
        return SlamEstimate(
            path=path,
            feature_ids=np.arange(q),
            features=features,
            markers=markers,
            true_ids=np.concatenate(self._true) if self._true else np.empty(0, dtype=int),
            est_ids=np.concatenate(self._est) if self._est else np.empty(0, dtype=int),
        )

    def covariance(
        self, poses: Sequence[int] = (), features: Sequence[int] = (), markers: Sequence[int] = ()
    ) -> FloatArray:
        """The joint marginal covariance of the final estimate's ``poses`` (indices), ``features`` (estimated
        ids, as `SlamEstimate.feature_ids`) and ``markers`` (ids), after `finish`: one square matrix, 3
        rows per pose (x, y, theta in the pose's own frame, gtsam's convention), then 2 per feature and per
        marker (x, y, world frame), in the order given. The map's uncertainty, for a figure or a test of
        its own, without rebuilding the graph."""
        if self._final is None:
            raise RuntimeError("covariance() needs finish() first")
        keys = []
        for kind, ids, n, key in (("pose", poses, self.n_poses, pose_key),
                                  ("feature", features, self.n_features, feature_key)):  # fmt: skip
            bad = [int(i) for i in ids if not 0 <= int(i) < n]
            if bad:
                raise ValueError(f"{kind} {bad[0]} does not exist: there are {n} {kind}s, 0 to {n - 1}")
            keys += [key(int(i)) for i in ids]
        unseen = sorted(set(map(int, markers)) - set(self._markers))
        if unseen:
            raise ValueError(f"marker {unseen[0]} was never observed (observed: {sorted(self._markers)})")
        keys += [marker_key(int(m)) for m in markers]
        if len(set(keys)) != len(keys):
            raise ValueError("each pose, feature and marker at most once")
        return self._backend.joint_marginal(keys) if keys else np.zeros((0, 0))

    def residual_variance(self) -> dict[str, FloatArray]:
        """Mean squared whitened residuals of the final estimate per noise component (after `finish`), see
        `lmslam.slam.backend.Backend.residual_variance`."""
        if self._final is None:
            raise RuntimeError("residual_variance() needs finish() first")
        return self._backend.residual_variance(self._final)

    # --- one scan -----------------------------------------------------------------------------------------
    def _scan(
        self,
        z: ArrayLike,
        true_ids: ArrayLike | None,
        marker_z: ArrayLike | None,
        marker_ids: ArrayLike | None,
        z_cov: ArrayLike | None,
    ) -> tuple[FloatArray, IntArray | None, FloatArray, IntArray | None, FloatArray | None]:
        """A scan's arguments checked, before anything changes (a ValueError, the state as it was):
        observations, true ids, marker observations, marker ids and per-observation covariances."""
        zs = _observations(z, "z")
        m = len(zs)
        truth = _ids(true_ids, m, "true_ids")
        mz = _observations(marker_z, "marker_z")
        mids = _ids(marker_ids, len(mz), "marker_ids")
        if len(mz) and (mids is None or mids.min() < 0):
            raise ValueError("marker_z needs marker_ids, integers >= 0")
        if self._method is None and m and truth is None:
            raise ValueError("association 'gt' needs true_ids")
        covs = None if z_cov is None else _matrix(z_cov, (m, 2, 2), "z_cov")
        return zs, truth, mz, mids, covs

    def _observe(
        self,
        i: int,
        zs: FloatArray,
        truth: IntArray | None,
        mz: FloatArray,
        mids: IntArray | None,
        z_cov: FloatArray | None,
    ) -> IntArray:
        """The scan at pose ``i``, its arguments checked by `_scan`."""
        m = len(zs)
        covs = self._R_stack(m) if z_cov is None else z_cov
        est = np.full(m, -1, dtype=int)
        if m or len(mz):
            R = self._R if z_cov is None or m == 0 else covs.mean(axis=0)
            try:
                est = self._process_scan(i, zs, truth, covs, R, mz, mids)
            except (np.linalg.LinAlgError, NotACovariance) as err:  # the estimate broke down numerically
                raise SlamFailure(f"front end at pose {i}: {err}") from err
        self._true.append(truth if truth is not None else np.full(m, -1, dtype=int))
        self._est.append(est)
        return est

    def _process_scan(
        self,
        i: int,
        zs: FloatArray,
        truth: IntArray | None,
        covs: FloatArray,
        R: FloatArray,
        mz: FloatArray,
        mids: IntArray | None,
    ) -> IntArray:
        """Steps 1-4 of the module docstring for a scan with observations; the estimated feature ids."""
        m = len(zs)
        local = self._local
        local.move(self._U, self._A, self._Q)
        self._U, self._A, self._Q = (0.0, 0.0, 0.0), np.eye(3), np.zeros((3, 3))
        self._reach = max(self._reach, float(zs[:, 0].max(initial=0.0)), float(mz[:, 0].max(initial=0.0)))
        involved = self._involved(zs, truth, covs, mids)
        missing = any(k not in local.slot for k in involved)
        stale = local.drift > self.config.local_map_drift
        if missing or stale or self._loop_closed or self._scans_since_reset >= self.config.local_map_scans:
            self._reset(i, involved)
        est = self._associate(zs, truth, R) if m else np.full(0, -1, dtype=int)
        self._commit(i, zs, est, truth, covs, mz, mids)
        self._init[i] = self._local.pose
        self._scans_since_reset += 1
        return est

    def _involved(
        self, z: FloatArray, truth: IntArray | None, covs: FloatArray, mids: IntArray | None
    ) -> list[int]:
        """Known keys this scan may involve. A reset rebuilds the local map from scratch, so it must get all
        of them, not only those missing now (a marker seen last scan may otherwise drop out of it)."""
        needed = [
            marker_key(mid) for mid in (mids.tolist() if mids is not None else []) if mid in self._markers
        ]
        if len(z):
            if self._method is None:
                assert truth is not None
                needed += [feature_key(self._gt[t]) for t in truth.tolist() if t in self._gt]
            else:
                needed += [feature_key(int(j)) for j in self._candidates(z, covs)]
        return list(dict.fromkeys(needed))

    def _candidates(self, z: FloatArray, covs: FloatArray) -> IntArray:
        """Features outside the local map whose innovation with some observation could lie in the ambiguity
        gate, whatever the (unknown) correlation of pose and feature.

        Along the innovation's direction v, its standard deviation is at most sigma_obs(v) + sigma_feature(v)
        (S_obs: the observed point's covariance from the pose and R; S_feature: a cached upper bound of the
        feature's marginal, information only grows), so NIS >= |d|^2 / (sigma_obs(v) + sigma_feature(v))^2.
        ``candidate_slack`` widens the gate against stale cached positions. The spatial index is asked for a
        disc that holds every feature this can let through.
        """
        t0 = perf_counter()
        out = np.empty(0, dtype=int)
        if self._outside_sd > 0.0:
            local = self._local
            points, Jp, Jz = invert(np.array(local.pose), z)
            S_obs = Jp @ local.pose_cov @ Jp.transpose(0, 2, 1) + Jz @ covs @ Jz.transpose(0, 2, 1)
            root_gate = np.sqrt(self._wide * self.config.candidate_slack)
            radii = root_gate * (np.sqrt(_largest_eig(S_obs)) + self._outside_sd)
            # every feature outside the local map is farther than _outside_radius from _outside_centre
            centre_dist = np.hypot(
                points[:, 0] - self._outside_centre[0], points[:, 1] - self._outside_centre[1]
            )
            near = np.empty(0, dtype=int)
            if np.any(centre_dist + radii > self._outside_radius):
                near = self._index.query(points, radii)
            if near.size:
                keys = local.slot
                near = near[[feature_key(int(j)) not in keys for j in near]]
            if near.size:
                d = self._index.xy[near][None] - points[:, None]  # (m, n, 2)
                dist = np.sqrt((d * d).sum(axis=2))
                v = d / np.maximum(dist, 1e-12)[..., None]
                sd_obs = np.sqrt(_quad(v, S_obs[:, None]))
                sd_feat = np.sqrt(_quad(v, self._feature_cov[near][None]))
                inside = dist <= root_gate * (sd_obs + sd_feat)
                inside &= _nis(d, 2.0 * (S_obs[:, None] + self._feature_cov[near][None])) <= root_gate**2
                out = near[inside.any(axis=0)]
        self._timings["candidates"] += perf_counter() - t0
        return out

    def _reset(self, i: int, needed: list[int]) -> None:
        """Commit everything pending (one iSAM2 update) and restart the local map from one joint marginal over
        the newest pose, the keys the scan involves and every landmark near the robot."""
        t0 = perf_counter()
        backend, local = self._backend, self._local
        self._remember_local()
        # the newest pose enters iSAM2 now, before its scan: start it at the local map's prediction (without
        # it the back end dead-reckons from the last initial value it was given, metres off after a while)
        self._init[i] = local.pose
        backend.flush(self._init)
        self._init = {}
        self._scans_since_refresh += self._scans_since_reset
        if self._loop_closed or self._scans_since_refresh >= self.config.index_refresh_scans:
            self._refresh_index()
        self._loop_closed = False
        pose = backend.pose_tuple(i)
        radius = self.config.local_map_scale * self._reach
        near = self._index.query(np.array([pose[:2]]), np.array([radius]))
        outside = np.ones(len(self._index), dtype=bool)
        outside[near] = False
        keys = [feature_key(int(j)) for j in near]
        keys += [marker_key(mid) for mid, xy in self._markers.items() if np.hypot(*(xy - pose[:2])) <= radius]
        keys = list(dict.fromkeys(keys + needed))
        sigma = backend.joint_marginal([pose_key(i), *keys])
        xy = backend.points(keys)
        local.reset(pose, sigma, keys, xy)
        is_feature = np.array([is_feature_key(k) for k in keys], dtype=bool)
        self._local_feature = is_feature
        feats = np.array([key_index(k) for k, f in zip(keys, is_feature, strict=True) if f], dtype=int)
        if feats.size:
            self._index.move(feats, xy[is_feature])
            self._set_feature_cov(feats, local.point_cov()[is_feature])
        # what `_candidates` needs to know about the features left outside: where they are not, how uncertain
        outside[[key_index(k) for k in keys if is_feature_key(k)]] = False
        self._outside_centre, self._outside_radius = np.array(pose[:2]), radius
        self._outside_sd = float(np.sqrt(self._feature_lam[outside].max())) if outside.any() else 0.0
        self._scans_since_reset = 0
        self._timings["reset"] += perf_counter() - t0

    def _associate(self, z: FloatArray, truth: IntArray | None, R: FloatArray) -> IntArray:
        """Estimated feature id per observation: paired, new, or -1 (ambiguous)."""
        local = self._local
        m = len(z)
        if self._method is None:
            assert truth is not None
            return np.array([self._gt.get(t, -2) for t in truth.tolist()], dtype=int)
        slots = np.flatnonzero(self._local_feature)
        if slots.size == 0:
            return np.full(m, -2, dtype=int)
        z_hat, Hl, C_diag = local.predict_all()
        nu = innovations(z, z_hat[slots])  # (m, n, 2)
        nis = _nis(nu, C_diag[slots][None] + R)
        wide = nis <= self._wide
        keep = wide.any(axis=0)
        cands = slots[keep]
        if cands.size == 0:
            return np.full(m, -2, dtype=int)
        C = local.innovation_cov(cands, Hl[cands])
        C = 0.5 * (C + C.T)
        t0 = perf_counter()
        a = self._method(z, z_hat[cands], C, R, self.config.confidence)  # type: ignore[misc]
        self._timings["association"] += perf_counter() - t0
        if self._own_method:
            a = _checked_assignment(a, m, cands.size, self.config.association)
        a = np.where(self._distinct(a, nis[:, keep], wide[:, keep]), a, -1)
        ids = np.array([key_index(local.keys[s]) for s in cands.tolist()], dtype=int)
        paired = np.where(a >= 0, ids[np.maximum(a, 0)], -1)
        # the new-feature rule: -2 marks "unpaired, outside every ambiguity gate"
        return np.where((paired < 0) & ~wide.any(axis=1), -2, paired)

    def _distinct(self, a: IntArray, nis: FloatArray, compatible: BoolArray) -> BoolArray:
        """Which pairings ``a`` survive the rival test: every other candidate of the observation, and every
        other observation of the candidate, inside the ambiguity gate must be at least ``pairing_margin``
        (in NIS, i.e. twice the log-likelihood ratio) worse than the pairing."""
        keep = a >= 0
        margin = self.config.pairing_margin
        if margin == 0.0:
            return keep
        for i in np.flatnonzero(keep).tolist():
            j = int(a[i])
            limit = nis[i, j] + margin
            rivals = compatible[i] & (nis[i] < limit)
            rivals[j] = False
            if rivals.any():
                keep[i] = False
                continue
            rivals = compatible[:, j] & (nis[:, j] < limit)
            rivals[i] = False
            keep[i] = not rivals.any()
        return keep

    def _commit(
        self,
        i: int,
        z: FloatArray,
        est: IntArray,
        truth: IntArray | None,
        covs: FloatArray,
        mz: FloatArray,
        mids: IntArray | None,
    ) -> None:
        """Update the local map with the pairings and known markers, then add new features and markers; queue
        every factor for iSAM2. ``est`` -2 entries (new features) are replaced by their new ids; with ``"gt"``
        a second observation of a new true id in the same scan joins the first one's feature (its factor is
        queued, the local map skips it)."""
        local, backend = self._local, self._backend
        slots, obs, noise = [], [], []
        for k in np.flatnonzero(est >= 0).tolist():
            slots.append(local.slot[feature_key(int(est[k]))])
            obs.append(z[k])
            noise.append(covs[k])
        new_markers = []
        for k, mid in enumerate(mids.tolist() if mids is not None else []):
            slot = local.slot.get(marker_key(mid))
            if slot is None:
                new_markers.append(k)
            else:
                slots.append(slot)
                obs.append(mz[k])
                noise.append(self._R)
        if slots:
            local.update(np.array(slots), np.array(obs), np.array(noise))
        for k in np.flatnonzero(est == -2).tolist():
            if self._method is None:
                assert truth is not None
                if int(truth[k]) in self._gt:
                    est[k] = self._gt[int(truth[k])]
                    continue
                self._gt[int(truth[k])] = len(self._index)
            j = len(self._index)
            key = feature_key(j)
            xy = local.augment(key, z[k], covs[k])
            self._index.add(xy[None])
            cov = local.point_cov(np.array([local.n - 1]))[0]
            self._feature_cov = np.concatenate([self._feature_cov, cov[None]])
            self._feature_lam = np.append(self._feature_lam, _largest_eig(cov))
            self._local_feature = np.append(self._local_feature, True)
            backend.add_point(key, xy)
            est[k] = j
        for k in new_markers:
            mid = int(mids[k])  # type: ignore[index]
            if marker_key(mid) in local.slot:  # seen twice in this scan
                continue
            xy = local.augment(marker_key(mid), mz[k], self._R)
            self._local_feature = np.append(self._local_feature, False)
            self._markers[mid] = xy
            backend.add_point(marker_key(mid), xy)
        for k in np.flatnonzero(est >= 0).tolist():
            backend.add_range_bearing(i, feature_key(int(est[k])), z[k], covs[k])
        for k, mid in enumerate(mids.tolist() if mids is not None else []):
            backend.add_range_bearing(i, marker_key(mid), mz[k], self._R)

    # --- bookkeeping --------------------------------------------------------------------------------------
    def _remember_local(self) -> None:
        """Before a reset: keep the local map's feature estimates and marginals (index, bounds)."""
        local = self._local
        if local.n == 0:
            return
        is_feature = self._local_feature
        feats = np.array([key_index(k) for k, f in zip(local.keys, is_feature, strict=True) if f], dtype=int)
        if feats.size:
            self._index.move(feats, local.xy[is_feature])
            self._set_feature_cov(feats, local.point_cov()[is_feature])
        for k, f in zip(local.keys, is_feature.tolist(), strict=True):
            if not f:
                self._markers[key_index(k)] = local.xy[local.slot[k]].copy()

    def _R_stack(self, m: int) -> FloatArray:
        """(m, 2, 2) copies of the sensor covariance (cached: scans have a handful of observations)."""
        stack = self._R_stacks.get(m)
        if stack is None:
            stack = self._R_stacks[m] = np.repeat(self._R[None], m, axis=0)
        return stack

    def _set_feature_cov(self, ids: IntArray, cov: FloatArray) -> None:
        self._feature_cov[ids] = cov
        self._feature_lam[ids] = _largest_eig(cov)

    def _refresh_index(self) -> None:
        """Re-read every feature position from the back end (all committed right after a flush)."""
        self._scans_since_refresh = 0
        if len(self._index):
            self._index.reset(self._backend.points([feature_key(j) for j in range(len(self._index))]))
