"""The one in-memory form of a landmark SLAM data set, whatever file it came from."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lmslam.geometry import accumulate


def _frozen(a: ArrayLike, dtype: type, shape: tuple[int | None, ...], name: str) -> NDArray:
    arr: NDArray = np.array(a, dtype=dtype)
    if arr.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, arr.shape, strict=True)):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"LandmarkDataset.{name}: expected shape {want}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class LandmarkDataset:
    """An odometry chain with range-bearing observations of landmarks whose true ids are known, and
    optionally loop closures: pose-to-pose constraints beside the odometry (scan matching's, say).

    Poses are indexed ``0..N-1`` in chain order; ``pose_ids`` keeps the file's own ids, which increase
    along it. Observations are
    sorted by pose (stable, so the file's order within a pose is kept). ``obs_z`` is ``[range, bearing]``
    and ``obs_cov`` is its covariance in that same order (gtsam's ``BearingRange`` uses the opposite
    order: swap when building factors). Arrays are read-only so a cached data set can be shared safely.
    """

    name: str
    path: Path | None
    odometry: NDArray[np.float64]  # (N-1, 3) body-frame [dx, dy, dtheta] from pose k to k+1
    odometry_cov: NDArray[np.float64]  # (N-1, 3, 3)
    obs_pose: NDArray[np.int64]  # (M,) pose index
    obs_landmark: NDArray[np.int64]  # (M,) true landmark id (>= 0)
    obs_z: NDArray[np.float64]  # (M, 2) [range, bearing]
    obs_cov: NDArray[np.float64]  # (M, 2, 2) covariance of [range, bearing]
    pose_ids: NDArray[np.int64]  # (N,) ids in the source file
    loop_pose: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 2), np.int64))  # (K, 2) i, j
    loop_z: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) j in i's frame
    loop_cov: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3, 3)))  # (K, 3, 3)

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "pose_ids", _frozen(self.pose_ids, np.int64, (None,), "pose_ids"))
        n = len(self.pose_ids)
        if n == 0:
            raise ValueError("LandmarkDataset: needs at least one pose")
        if np.any(np.diff(self.pose_ids) <= 0):  # the readers' trajectory order, so a written file reads back
            raise ValueError("LandmarkDataset.pose_ids: must increase along the trajectory")
        put(self, "odometry", _frozen(self.odometry, np.float64, (n - 1, 3), "odometry"))
        put(self, "odometry_cov", _frozen(self.odometry_cov, np.float64, (n - 1, 3, 3), "odometry_cov"))
        put(self, "obs_pose", _frozen(self.obs_pose, np.int64, (None,), "obs_pose"))
        m = len(self.obs_pose)
        put(self, "obs_landmark", _frozen(self.obs_landmark, np.int64, (m,), "obs_landmark"))
        put(self, "obs_z", _frozen(self.obs_z, np.float64, (m, 2), "obs_z"))
        put(self, "obs_cov", _frozen(self.obs_cov, np.float64, (m, 2, 2), "obs_cov"))
        if m and (self.obs_pose.min() < 0 or self.obs_pose.max() >= n or np.any(np.diff(self.obs_pose) < 0)):
            raise ValueError("LandmarkDataset.obs_pose: must be sorted pose indices in 0..N-1")
        if m and self.obs_landmark.min() < 0:
            raise ValueError("LandmarkDataset.obs_landmark: ids must be >= 0 (-1 means 'not associated')")
        put(self, "loop_pose", _frozen(self.loop_pose, np.int64, (None, 2), "loop_pose"))
        pairs = self.loop_pose
        put(self, "loop_z", _frozen(self.loop_z, np.float64, (len(pairs), 3), "loop_z"))
        put(self, "loop_cov", _frozen(self.loop_cov, np.float64, (len(pairs), 3, 3), "loop_cov"))
        if len(pairs) and (pairs.min() < 0 or pairs.max() >= n or np.any(pairs[:, 0] == pairs[:, 1])):
            raise ValueError("LandmarkDataset.loop_pose: must be pairs of different pose indices in 0..N-1")

    @property
    def n_poses(self) -> int:
        return len(self.pose_ids)

    @property
    def n_observations(self) -> int:
        return len(self.obs_pose)

    @property
    def n_loop_closures(self) -> int:
        return len(self.loop_pose)

    @cached_property
    def landmark_ids(self) -> NDArray[np.int64]:
        """Sorted distinct true landmark ids."""
        ids = np.unique(self.obs_landmark)
        ids.setflags(write=False)
        return ids

    @property
    def n_landmarks(self) -> int:
        return len(self.landmark_ids)

    @cached_property
    def obs_offsets(self) -> NDArray[np.int64]:
        """``(N + 1,)``: the observations of pose ``i`` are ``obs_offsets[i]:obs_offsets[i + 1]``."""
        off = np.searchsorted(self.obs_pose, np.arange(self.n_poses + 1)).astype(np.int64)
        off.setflags(write=False)
        return off

    def obs_slice(self, pose: int) -> slice:
        """Index range of the observations made at pose index ``pose``."""
        return slice(int(self.obs_offsets[pose]), int(self.obs_offsets[pose + 1]))

    def dead_reckoning(self, start: ArrayLike = (0.0, 0.0, 0.0)) -> NDArray[np.float64]:
        """``(N, 3)`` path obtained by chaining the odometry from ``start``."""
        return accumulate(self.odometry, start)

    def slice(self, n_poses: int) -> LandmarkDataset:
        """The first ``n_poses`` poses with their odometry, observations and the loop closures among them (for
        short end-to-end runs)."""
        if not 1 <= n_poses <= self.n_poses:
            raise ValueError(f"slice: n_poses must be in 1..{self.n_poses}, got {n_poses}")
        m = int(self.obs_offsets[n_poses])
        loops = self.loop_pose.max(axis=1, initial=0) < n_poses
        return LandmarkDataset(
            name=f"{self.name}[:{n_poses}]",
            path=self.path,
            odometry=self.odometry[: n_poses - 1],
            odometry_cov=self.odometry_cov[: n_poses - 1],
            obs_pose=self.obs_pose[:m],
            obs_landmark=self.obs_landmark[:m],
            obs_z=self.obs_z[:m],
            obs_cov=self.obs_cov[:m],
            pose_ids=self.pose_ids[:n_poses],
            loop_pose=self.loop_pose[loops],
            loop_z=self.loop_z[loops],
            loop_cov=self.loop_cov[loops],
        )

    def without_loop_closures(self) -> LandmarkDataset:
        """The same data set with odometry and observations only: what the landmarks find on their own."""
        return dataclasses.replace(
            self, loop_pose=self.loop_pose[:0], loop_z=self.loop_z[:0], loop_cov=self.loop_cov[:0]
        )

    def __repr__(self) -> str:
        return (
            f"LandmarkDataset({self.name!r}, poses={self.n_poses}, observations={self.n_observations}, "
            f"landmarks={self.n_landmarks}, loop_closures={self.n_loop_closures})"
        )
