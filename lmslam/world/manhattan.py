"""The paper's Manhattan-like world (Sec. V-B, Fig. 1): ``rows`` x ``rows`` square blocks separated by
streets, with a street all around. Blocks are buildings (they block the sensor); the robot drives in
the streets. It is a grid map like any other so that planners, ray casting and plots treat it alike.

Its place classes are exact, by construction: a street crossing where three or four streets meet is a
junction, every other street cell (the four outer corners included, which are turns) is corridor. The
paper's robot "is able to discern the spatial features corridor and junction" there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lmslam.config import check_number
from lmslam.errors import ConfigError
from lmslam.world.types import NO_PLACE, OccupancyMap, Place


@dataclass(frozen=True)
class ManhattanConfig:
    """Geometry of the Manhattan world. Defaults: 6 x 6 blocks of 4 m, 2 m streets (38 m square), so
    that a 2 m detector in a street sees both of its sides and features along it."""

    rows: int = 6
    block_m: float = 4.0
    street_m: float = 2.0
    resolution: float = 0.1
    wall_m: float = 0.2  # thickness of the boundary wall around the outer street

    def __post_init__(self) -> None:
        if self.rows < 1:
            raise ConfigError("generator.rows", f"must be >= 1, got {self.rows}")
        for key in ("block_m", "street_m", "resolution", "wall_m"):
            check_number(f"generator.{key}", getattr(self, key), above=0.0)
        for key in ("block_m", "street_m", "wall_m"):
            cells = getattr(self, key) / self.resolution
            if abs(cells - round(cells)) > 1e-6:
                raise ConfigError(f"generator.{key}", f"{getattr(self, key)} m is not a whole number of "
                                  f"{self.resolution} m cells")

    @property
    def size_m(self) -> float:
        """Side of the street area (walls excluded)."""
        return self.rows * self.block_m + (self.rows + 1) * self.street_m


def manhattan_world(config: ManhattanConfig = ManhattanConfig()) -> tuple[OccupancyMap, np.ndarray]:
    """The map (origin such that the street area starts at (0, 0)) and its exact place classes."""
    res = config.resolution
    block = int(round(config.block_m / res))
    street = int(round(config.street_m / res))
    wall = int(round(config.wall_m / res))
    period = block + street
    n = config.rows * period + street
    k = np.arange(n)
    in_street = (k % period) < street  # along one axis
    index = k // period  # which street (0..rows) a street cell belongs to
    free_core = in_street[:, None] | in_street[None, :]
    crossing = in_street[:, None] & in_street[None, :]
    outer = (index == 0) | (index == config.rows)
    corner = crossing & outer[:, None] & outer[None, :]
    places_core = np.where(free_core, int(Place.CORRIDOR), NO_PLACE).astype(np.int8)
    places_core[crossing & ~corner] = Place.JUNCTION
    free = np.zeros((n + 2 * wall, n + 2 * wall), dtype=bool)
    free[wall:wall + n, wall:wall + n] = free_core
    places = np.full(free.shape, NO_PLACE, dtype=np.int8)
    places[wall:wall + n, wall:wall + n] = places_core
    source = (f"manhattan(rows={config.rows}, block_m={config.block_m}, street_m={config.street_m}, "
              f"resolution={res})")
    occ = OccupancyMap(free=free, resolution=res, origin_xy=(-wall * res, -wall * res), source=source)
    return occ, places
