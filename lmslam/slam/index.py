"""A spatial index over the map's feature estimates, so candidate selection never loops over the whole map."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]

#: Features added since the last build are searched brute force until there are this many.
_UNBUILT_LIMIT = 32


class FeatureIndex:
    """Feature positions in a k-d tree that is rebuilt lazily.

    Positions change as the back end re-estimates; ``move`` records how far any indexed position has moved
    since the tree was built, and queries widen their radius by that drift, so a query never misses a feature
    it would find in a freshly built tree. The tree is rebuilt when the drift grows beyond a tenth of the
    query radius or when too many features were added since the last build.
    """

    def __init__(self) -> None:
        self.xy: FloatArray = np.empty((0, 2))
        self._tree: cKDTree | None = None
        self._built = 0  # features 0.._built-1 are in the tree, at self._tree_xy
        self._tree_xy: FloatArray = np.empty((0, 2))
        self._drift = 0.0

    def __len__(self) -> int:
        return len(self.xy)

    def add(self, xy: FloatArray) -> IntArray:
        """Append features at ``xy`` (k, 2); returns their ids."""
        start = len(self.xy)
        self.xy = np.concatenate([self.xy, xy]) if start else np.array(xy, dtype=float)
        return np.arange(start, len(self.xy))

    def move(self, ids: IntArray, xy: FloatArray) -> None:
        """Set new positions of features ``ids``."""
        self.xy[ids] = xy
        built = ids < self._built
        if np.any(built):
            d = xy[built] - self._tree_xy[ids[built]]
            self._drift = max(self._drift, float(np.sqrt((d * d).sum(axis=1).max())))

    def reset(self, xy: FloatArray) -> None:
        """Replace all positions (a bulk refresh from the back end) and rebuild."""
        self.xy = np.array(xy, dtype=float).reshape(-1, 2)
        self._build()

    def query(self, points: FloatArray, radii: FloatArray) -> IntArray:
        """Sorted ids of every feature within ``radii[i]`` of some ``points[i]`` (m, 2), and perhaps of some
        up to the drift farther (the tree's positions are stale by at most that): a superset, to be gated."""
        if len(self.xy) == 0 or len(points) == 0:
            return np.empty(0, dtype=int)
        if len(self.xy) - self._built > _UNBUILT_LIMIT or self._drift > 0.1 * float(radii.min()):
            self._build()
        found: list[IntArray] = []
        if self._tree is not None:
            for hits in self._tree.query_ball_point(points, radii + self._drift):
                found.append(np.asarray(hits, dtype=int))
        if self._built < len(self.xy):
            d = self.xy[None, self._built :] - points[:, None]
            near = (d * d).sum(axis=2) <= (radii * radii)[:, None]
            found.append(self._built + np.flatnonzero(near.any(axis=0)))
        return np.unique(np.concatenate(found)) if found else np.empty(0, dtype=int)

    def _build(self) -> None:
        self._tree_xy = self.xy.copy()
        self._built = len(self.xy)
        self._tree = cKDTree(self._tree_xy) if self._built else None
        self._drift = 0.0
