"""The world's data types, shared by every layer above it."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np


class Place(IntEnum):
    """The paper's spatial feature (Sec. IV-C): the abstract class of the robot's position."""

    ROOM = 0
    DOORWAY = 1
    CORRIDOR = 2
    JUNCTION = 3


#: Value of ``Environment.places`` outside free space.
NO_PLACE = -1


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """A 2-D grid of free cells. ``free[i, j]`` is row ``i`` counted from the *bottom* (y grows with i)
    and column ``j`` (x grows with j); cell (i, j) has its centre at
    ``origin_xy + ((j + 0.5) * resolution, (i + 0.5) * resolution)``. ROS images are flipped on load so
    that array rows and world y agree."""

    free: np.ndarray  # bool (H, W): floor a robot can reach
    resolution: float  # metres per cell
    origin_xy: tuple[float, float] = (0.0, 0.0)
    source: str = ""  # file or generator that made it, for error messages and reports

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.free.shape[0]), int(self.free.shape[1]))

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) in metres."""
        return (self.free.shape[1] * self.resolution, self.free.shape[0] * self.resolution)

    def to_cell(self, xy: np.ndarray) -> np.ndarray:
        """World (..., 2) xy -> integer (..., 2) (row, col); may fall outside the grid."""
        xy = np.asarray(xy, dtype=float)
        col = np.floor((xy[..., 0] - self.origin_xy[0]) / self.resolution).astype(np.int64)
        row = np.floor((xy[..., 1] - self.origin_xy[1]) / self.resolution).astype(np.int64)
        return np.stack([row, col], axis=-1)

    def to_world(self, cells: np.ndarray) -> np.ndarray:
        """Integer (..., 2) (row, col) -> world (..., 2) xy of the cell centres."""
        cells = np.asarray(cells)
        x = self.origin_xy[0] + (cells[..., 1] + 0.5) * self.resolution
        y = self.origin_xy[1] + (cells[..., 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """Boolean (...) whether each world point lies in a free cell (outside the grid is not free)."""
        rc = self.to_cell(xy)
        h, w = self.shape
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < h) & (rc[..., 1] >= 0) & (rc[..., 1] < w)
        out = np.zeros(inside.shape, dtype=bool)
        out[inside] = self.free[rc[..., 0][inside], rc[..., 1][inside]]
        return out


class ReadOnlyMeta(Mapping[str, Any]):
    """An environment's metadata, read-only all the way down (nested dicts too, arrays not writeable):
    `load_environment` shares one cached Environment with every caller in the process, so a caller's
    change would otherwise reach all the others."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, Any] | None = None) -> None:
        self._items = {key: _read_only(value) for key, value in (items or {}).items()}

    def __getitem__(self, key: str) -> Any:
        return self._items[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"ReadOnlyMeta(keys={list(self._items)})"


def _read_only(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        value.flags.writeable = False
    elif isinstance(value, Mapping):
        return ReadOnlyMeta(value)
    return value


@dataclass(frozen=True, eq=False)
class Environment:
    """A map, its place classes and its ambiguous point features: everything an episode runs in."""

    name: str
    map: OccupancyMap = field(repr=False)  # the arrays stay out of repr(): it would print kilobytes
    places: np.ndarray = field(repr=False)  # int8 (H, W): a Place value per free cell, NO_PLACE elsewhere
    features: np.ndarray = field(repr=False)  # (n, 2) world xy of the ambiguous environment features
    place_classes: tuple[Place, ...] = (Place.ROOM, Place.DOORWAY, Place.CORRIDOR, Place.JUNCTION)
    description: str = field(default="", repr=False)
    meta: Mapping[str, Any] = field(default_factory=dict, repr=False)  # stored as a ReadOnlyMeta

    def __post_init__(self) -> None:
        object.__setattr__(self, "meta", ReadOnlyMeta(self.meta))

    def digest(self) -> str:
        """A short hash of everything an episode sees here (floor, place classes, features): it changes
        when the environment's registry table, map file or generator does, its name does not."""
        h = hashlib.sha256()
        for array in (self.map.free, self.places, self.features):
            h.update(str(array.shape).encode())
            h.update(np.ascontiguousarray(array).tobytes())
        grid = (self.map.resolution, tuple(self.map.origin_xy), [int(p) for p in self.place_classes])
        h.update(repr(grid).encode())
        return h.hexdigest()[:12]

    def place_at(self, xy: np.ndarray) -> int:
        """The Place value at world point ``xy`` (NO_PLACE outside free space)."""
        r, c = self.map.to_cell(np.asarray(xy, dtype=float))
        h, w = self.map.shape
        if 0 <= r < h and 0 <= c < w:
            return int(self.places[r, c])
        return NO_PLACE
