"""How often the deployed markers were seen again: the loop closures a deployment offered the SLAM."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def marker_returns(pose_idx: ArrayLike, marker_ids: ArrayLike, travelled: ArrayLike, min_gap_m: float) -> int:
    """Times the robot came back into view of a deployed marker after driving at least ``min_gap_m``
    without seeing it; summed over markers.

    ``pose_idx[k]`` / ``marker_ids[k]`` are the pose and marker of sighting k; ``travelled[t]`` the metres
    driven up to pose t. The sightings right after a drop are no return, and neither is a marker lost for a
    step behind a corner or at the edge of the view: a gap of a detector diameter means the robot left. A
    marker can only correct drift when it is seen again after the robot has been away, so this count bounds
    what a deployment can do for the association.
    """
    poses = np.asarray(pose_idx, dtype=np.int64).reshape(-1)
    ids = np.asarray(marker_ids, dtype=np.int64).reshape(-1)
    dist = np.asarray(travelled, dtype=float).reshape(-1)
    if poses.shape != ids.shape:
        raise ValueError(f"pose_idx and marker_ids must have equal length, got {poses.shape} and {ids.shape}")
    if poses.size < 2:
        return 0
    order = np.lexsort((poses, ids))
    poses, ids = poses[order], ids[order]
    gap = dist[poses[1:]] - dist[poses[:-1]]
    return int(np.sum((ids[1:] == ids[:-1]) & (gap >= min_gap_m)))


def passes_around(pose_idx: ArrayLike, travelled: ArrayLike, at: int, min_gap_m: float) -> tuple[int, int]:
    """The robot's passes of a place before and after the one at pose ``at``, as (before, after).

    ``pose_idx`` are the poses that see the place, ``travelled`` as in `marker_returns`, whose rule splits
    them into passes: a gap of ``min_gap_m`` driven without seeing it. A marker dropped at pose ``at``
    would come back into view ``after`` times (`marker_returns` of its sightings), which only the route's
    future knows; ``before`` is how often the robot had been there already, which it could know.
    """
    poses = np.unique(np.append(np.asarray(pose_idx, dtype=np.int64).reshape(-1), int(at)))
    dist = np.asarray(travelled, dtype=float).reshape(-1)
    starts = np.flatnonzero(dist[poses[1:]] - dist[poses[:-1]] >= min_gap_m) + 1  # first sighting of a pass
    current = int(np.searchsorted(starts, np.searchsorted(poses, at), side="right"))
    return current, len(starts) - current
