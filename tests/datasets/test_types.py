"""LandmarkDataset: validation, immutability, per-pose offsets, slicing, dead reckoning."""

import numpy as np
import pytest

from lmslam.datasets.types import LandmarkDataset
from lmslam.geometry import compose


def _dataset(obs_pose: list[int] | None = None) -> LandmarkDataset:
    obs_pose = [0, 0, 2, 3] if obs_pose is None else obs_pose
    m = len(obs_pose)
    return LandmarkDataset(
        name="toy",
        path=None,
        odometry=[[1.0, 0.0, 0.5], [1.0, 0.2, -0.1], [0.5, 0.0, 0.3]],
        odometry_cov=np.tile(np.eye(3) * 0.01, (3, 1, 1)),
        obs_pose=obs_pose,
        obs_landmark=list(range(m)),
        obs_z=np.column_stack([np.arange(1, m + 1), np.zeros(m)]),
        obs_cov=np.tile(np.eye(2), (m, 1, 1)),
        pose_ids=[10, 11, 13, 14],
    )


def test_offsets_slices_and_counts() -> None:
    d = _dataset()
    assert (d.n_poses, d.n_observations, d.n_landmarks) == (4, 4, 4)
    assert d.obs_offsets.tolist() == [0, 2, 2, 3, 4]
    assert d.obs_slice(0) == slice(0, 2) and d.obs_slice(1) == slice(2, 2)
    s = d.slice(3)
    assert (s.n_poses, s.n_observations, s.name) == (3, 3, "toy[:3]")
    assert s.pose_ids.tolist() == [10, 11, 13] and s.odometry.shape == (2, 3)
    one = d.slice(1)
    assert one.odometry.shape == (0, 3) and one.n_observations == 2
    with pytest.raises(ValueError, match="n_poses"):
        d.slice(5)


def test_dead_reckoning_chains_odometry() -> None:
    d = _dataset()
    path = d.dead_reckoning((1.0, 2.0, 0.0))
    pose = np.array([1.0, 2.0, 0.0])
    for k in range(3):
        pose = compose(pose, d.odometry[k])
    np.testing.assert_allclose(path[-1], pose, atol=1e-12)


def test_arrays_are_read_only_and_typed() -> None:
    d = _dataset()
    assert d.obs_pose.dtype == np.int64 and d.odometry.dtype == np.float64
    with pytest.raises(ValueError):
        d.odometry[0, 0] = 3.0


@pytest.mark.parametrize("obs_pose", [[0, 2, 1, 3], [0, 0, 2, 4], [-1, 0, 1, 2]])
def test_rejects_bad_observation_poses(obs_pose: list[int]) -> None:
    with pytest.raises(ValueError, match="obs_pose"):
        _dataset(obs_pose)


def test_rejects_inconsistent_shapes() -> None:
    d = _dataset()
    with pytest.raises(ValueError, match="odometry_cov"):
        LandmarkDataset(
            "x",
            None,
            d.odometry,
            d.odometry_cov[:2],
            d.obs_pose,
            d.obs_landmark,
            d.obs_z,
            d.obs_cov,
            d.pose_ids,
        )


@pytest.mark.parametrize("pairs", [[[0, 0]], [[0, 5]], [[-1, 1]]], ids=["same pose", "beyond", "negative"])
def test_rejects_bad_loop_closures(pairs: list[list[int]]) -> None:
    d = _dataset()
    with pytest.raises(ValueError, match="loop_pose: must be pairs of different pose indices"):
        type(d)("x", None, d.odometry, d.odometry_cov, d.obs_pose, d.obs_landmark, d.obs_z, d.obs_cov,
                d.pose_ids, loop_pose=pairs, loop_z=[[1.0, 0, 0]], loop_cov=[np.eye(3)])  # fmt: skip


def test_rejects_pose_ids_that_do_not_increase() -> None:
    d = _dataset()
    with pytest.raises(ValueError, match="pose_ids: must increase"):
        type(d)("x", None, d.odometry, d.odometry_cov, d.obs_pose, d.obs_landmark, d.obs_z, d.obs_cov,
                [10, 11, 11, 14])  # fmt: skip


def test_rejects_negative_landmark_ids() -> None:
    d = _dataset()
    with pytest.raises(ValueError, match="obs_landmark: ids must be >= 0"):
        type(d)("x", None, d.odometry, d.odometry_cov, d.obs_pose, [0, -1, 2, 3], d.obs_z, d.obs_cov,
                d.pose_ids)  # fmt: skip


def test_slice_needs_at_least_one_pose() -> None:
    with pytest.raises(ValueError, match=r"slice: n_poses must be in 1\.\.4, got 0"):
        _dataset().slice(0)
