"""The robot's sensors: a range-bearing landmark detector with a circular field of view, and a laser.

The detector sees a landmark when it lies within ``Detector.radius`` of the robot, at least
``min_range`` away, and the straight line to it crosses only free cells (the landmark's own cell is not
checked, so a feature mounted in a wall cell is seen from the side it faces, never through the wall).
Candidates come from a k-d tree of the landmarks (``FeatureIndex``), so the cost per pose depends on the
landmarks near the robot and the radius, not on the size of the map or the number of landmarks.
Measurements are ``[range, bearing]`` (bearing in the robot frame, wrapped to [-pi, pi)) with independent
Gaussian noise of ``range_sigma`` and ``bearing_sigma``; a measured range below ``min_range`` is not reported.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from lmslam.geometry import inverse_transform_points, to_range_bearing, wrap_angle
from lmslam.sim.config import Detector, Laser
from lmslam.sim.raycast import cast_rays, line_of_sight
from lmslam.world.types import OccupancyMap


class FeatureIndex:
    """A spatial index of fixed landmarks (the environment's features), built once per environment."""

    def __init__(self, points: np.ndarray) -> None:
        self.points = np.asarray(points, dtype=float).reshape(-1, 2)
        self._tree = cKDTree(self.points) if len(self.points) else None

    def within(self, xy: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """All (query, landmark) index pairs with the landmark within ``radius`` of query point ``xy[i]``,
        sorted by query then landmark."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self._tree is None or len(xy) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        hits = self._tree.query_ball_point(xy, radius, return_sorted=True)
        counts = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
        query = np.repeat(np.arange(len(xy)), counts)
        landmark = np.fromiter((i for h in hits for i in h), dtype=np.int64, count=int(counts.sum()))
        return query, landmark


def covariance(config: Detector) -> np.ndarray:
    """(2, 2) range-bearing measurement covariance R of the detector."""
    return np.diag([config.range_sigma**2, config.bearing_sigma**2])


def visible(
    occupancy: OccupancyMap,
    config: Detector,
    poses: np.ndarray,
    points: np.ndarray,
    query: np.ndarray,
    landmark: np.ndarray,
) -> np.ndarray:
    """(m,) which candidate pairs (pose ``query[i]``, landmark ``landmark[i]``) the detector sees: in range,
    beyond ``min_range`` and in line of sight."""
    start = poses[query, :2]
    end = points[landmark]
    dist = np.hypot(*(end - start).T)
    ok = (dist <= config.radius) & (dist >= config.min_range)
    if ok.any():
        idx = np.flatnonzero(ok)
        ok[idx] = line_of_sight(
            occupancy.free, occupancy.resolution, occupancy.origin_xy, start[idx], end[idx], include_end=False
        )
    return ok


def measure(
    config: Detector, poses: np.ndarray, points: np.ndarray, rng: np.random.Generator | None
) -> tuple[np.ndarray, np.ndarray]:
    """(m, 2) range-bearing measurements of ``points[i]`` from ``poses[i]``, noisy when ``rng`` is given, and
    (m,) which of them the detector reports: not those whose measured range falls below ``min_range``. Like
    a true landmark that close, such a reading has no usable bearing, and its factor would be near-singular
    (a range of 8e-6 m, under a range noise of 0.3 m, once left iSAM2 no finite marginal)."""
    z = to_range_bearing(inverse_transform_points(poses, points)).reshape(-1, 2)
    if rng is not None and len(z):
        noise = rng.standard_normal((len(z), 2)) * (config.range_sigma, config.bearing_sigma)
        z = z + noise
        z[:, 1] = wrap_angle(z[:, 1])
    return z, z[:, 0] >= config.min_range


def laser_scan(occupancy: OccupancyMap, pose: np.ndarray, config: Laser) -> tuple[np.ndarray, np.ndarray]:
    """Ranges (beams,) and robot-frame bearings (beams,) of a noise-free laser scan from ``pose``: the beams
    span ``fov_deg`` centred on the heading (a 360 degree scan does not repeat its first beam)."""
    half = np.deg2rad(config.fov_deg) / 2
    if config.fov_deg >= 360:
        angles = -np.pi + 2 * np.pi * np.arange(config.beams) / config.beams
    else:
        angles = np.linspace(-half, half, config.beams) if config.beams > 1 else np.zeros(1)
    ranges = cast_rays(
        occupancy.free,
        occupancy.resolution,
        occupancy.origin_xy,
        pose[:2],
        pose[2] + angles,
        config.max_range,
    )
    return ranges, angles
