"""Ambiguous point features: landmarks without identity at random places the robot can get near.

As the paper's simulations do ("we placed environment features at randomly sampled locations in the
maps", Sec. V-C; RFID tags on the floor of the real runs, Sec. V-A), features lie on reachable floor,
uniformly by area. A minimum spacing keeps two features from sitting on top of each other, which no
sensor could tell apart and which would make the association error meaningless there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lmslam.config import check_number
from lmslam.errors import ConfigError
from lmslam.world.types import OccupancyMap


@dataclass(frozen=True)
class FeatureConfig:
    """How many features an environment has (``count``, or ``density_per_m2`` of free floor when no
    count is given) and where they may lie."""

    count: int | None = None
    density_per_m2: float = 0.15
    min_separation_m: float = 0.5
    min_clearance_m: float = 0.0

    def __post_init__(self) -> None:
        if self.count is not None and self.count < 0:
            raise ConfigError("features.count", f"must be >= 0, got {self.count}")
        # 0 is valid for each: no features (a density), none kept apart, none kept off the walls
        for key in ("density_per_m2", "min_separation_m", "min_clearance_m"):
            check_number(f"features.{key}", getattr(self, key), at_least=0.0)

    def n_for(self, free_area_m2: float) -> int:
        """The feature count for a map with this much free floor."""
        return self.count if self.count is not None else int(round(self.density_per_m2 * free_area_m2))


def sample_features(occ: OccupancyMap, n: int, rng: np.random.Generator, min_separation_m: float = 0.5,
                    min_clearance_m: float = 0.0) -> np.ndarray:
    """``n`` world points (n, 2), uniform over the free cells at least ``min_clearance_m`` from an
    obstacle, no two closer than ``min_separation_m`` (greedy dart throwing, in draw order)."""
    from scipy import ndimage as ndi

    if n == 0:
        return np.zeros((0, 2))
    allowed = occ.free
    if min_clearance_m > 0:
        allowed = allowed & (ndi.distance_transform_edt(np.pad(occ.free, 1))[1:-1, 1:-1] * occ.resolution
                             >= min_clearance_m)
    cells = np.argwhere(allowed)
    if cells.shape[0] == 0:
        raise ConfigError("features.min_clearance_m", f"no free cell of {occ.source} is "
                          f"{min_clearance_m} m from an obstacle")
    area = cells.shape[0] * occ.resolution**2
    # Up front, since the candidate batches grow with n: a count that cannot fit fails now, not after
    # minutes and gigabytes. Only a true upper bound, so what is placed never changes.
    if min_separation_m > 0 and n > area / (math.pi * (min_separation_m / 2) ** 2):
        most = _most_spaced(allowed, occ.resolution, min_separation_m)
        if n > most:
            raise ConfigError("features.count", f"cannot place {n} features {min_separation_m} m apart on "
                              f"{area:.0f} m^2 of {occ.source} (at most {most} fit)")
    accepted = np.zeros((0, 2))
    stalled = 0
    while stalled < 5:
        batch = max(4 * (n - len(accepted)), 64)
        pick = cells[rng.integers(0, cells.shape[0], size=batch)]
        xy = occ.to_world(pick) + (rng.random((batch, 2)) - 0.5) * occ.resolution
        if min_separation_m > 0:
            xy = _spaced(xy, accepted, min_separation_m)
        accepted = np.concatenate([accepted, xy[: n - len(accepted)]])
        if len(accepted) == n:
            return accepted
        stalled = stalled + 1 if len(xy) == 0 else 0
    raise ConfigError("features.count", f"cannot place {n} features {min_separation_m} m apart on "
                      f"{area:.0f} m^2 of {occ.source} (placed {len(accepted)})")


def _most_spaced(allowed: np.ndarray, res: float, sep: float) -> int:
    """How many points, each anywhere in an ``allowed`` cell and no two closer than ``sep``, fit at most:
    the discs of radius sep/2 about them do not overlap and lie within sep/2 of an allowed cell, so their
    total area is at most that of the allowed cells grown by sep/2."""
    from scipy import ndimage as ndi

    r = sep / 2
    k = int(r / res) + 1  # a point within r of a cell lies in a cell at most k rows and columns away
    h, w = allowed.shape
    if k > max(h, w):  # grown beyond the grid: the grid's box grown by r holds the discs
        grown_m2 = (w * res + 2 * r) * (h * res + 2 * r)
    else:
        grown_m2 = float(ndi.maximum_filter(np.pad(allowed, k), size=2 * k + 1).sum()) * res**2
    return int(grown_m2 / (math.pi * r * r) * (1 + 1e-9))


def _spaced(candidates: np.ndarray, accepted: np.ndarray, sep: float) -> np.ndarray:
    """The candidates, in order, that keep ``sep`` from the accepted points and from earlier kept ones."""
    from scipy.spatial import cKDTree

    if len(accepted):
        dist, _ = cKDTree(accepted).query(candidates, k=1)
        candidates = candidates[dist >= sep]
    keep = np.ones(len(candidates), dtype=bool)
    pairs = cKDTree(candidates).query_pairs(sep, output_type="ndarray")
    for i, j in pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if len(pairs) else ():
        if keep[i]:
            keep[j] = False
    return candidates[keep]
