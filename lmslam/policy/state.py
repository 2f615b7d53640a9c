"""The paper's state features (Sec. IV-C) binned into a flat table index.

A learned policy sees four features: battery life left (percent), markers left on board, distance to the
nearest deployed marker and the place class at the robot. Each continuous feature is cut at configurable
edges; the distance gets one extra bin, the last, for "no marker deployed yet" (distance ``inf``), because
that situation differs in kind from "the nearest marker is far away". The place class is categorical:
``NO_PLACE`` (-1, places unknown, e.g. Victoria Park) and the four ``Place`` values, so bin = place + 1.

The flat index is row-major over (battery, markers, distance, place); ``StateBins.index`` maps single
``DecisionState`` objects and ``StateBins.index_rows`` whole ``EpisodeResult.decisions`` arrays.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

from lmslam.errors import ConfigError
from lmslam.sim.interfaces import DECISION_COLUMNS, DecisionState
from lmslam.world.types import NO_PLACE, Place

#: Place bins in order: NO_PLACE first, then the Place values.
PLACE_VALUES: tuple[int, ...] = (NO_PLACE, *(int(p) for p in Place))
PLACE_LABELS: tuple[str, ...] = ("none", *(p.name.lower() for p in Place))

_COL = {name: i for i, name in enumerate(DECISION_COLUMNS)}


def place_counts(decisions: np.ndarray) -> dict[str, int]:
    """``drops_<class>`` and ``decisions_<class>`` of one episode's ``EpisodeResult.decisions``, for each
    place label: where a policy put its markers, beside how often it was asked there (the drivers' runs.csv
    and ``lmslam simulate --json`` give both, so that a place-class policy can be checked)."""
    dec = np.asarray(decisions, dtype=float).reshape(-1, len(DECISION_COLUMNS))
    place, drop = dec[:, _COL["place"]].astype(int), dec[:, _COL["drop"]] > 0
    counts: dict[str, int] = {}
    for value, label in zip(PLACE_VALUES, PLACE_LABELS, strict=True):
        counts[f"drops_{label}"] = int(np.sum(drop & (place == value)))
        counts[f"decisions_{label}"] = int(np.sum(place == value))
    return counts


def _check_edges(key: str, edges: tuple[float, ...]) -> None:
    arr = np.asarray(edges, dtype=float)
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ConfigError(key, "bin edges must be finite numbers")
    if arr.size > 1 and not np.all(np.diff(arr) > 0):
        raise ConfigError(key, f"bin edges must increase strictly, got {list(edges)}")


@dataclass(frozen=True)
class StateBins:
    """Bin edges of the state features. ``x`` falls in bin ``i`` when ``edges[i-1] <= x < edges[i]``
    (bin 0 below the first edge, the last finite bin at or above the last edge)."""

    # Defaults are coarse on purpose: every (state, action) pair the actor visits must pass the convergence
    # test, so each bin multiplies the episodes a critic needs (2 x 2 x 4 x 5 = 80 states). Distance bins at
    # the scale of the markers' spacing (~30 m of route per marker) do not help: on manhattan, (2, 8, 16)
    # learned in 1389 episodes gave E 3.18 over the experiment's 100 seeds against (2, 4)'s 3.00
    # (paired p 0.49). What the Uncertainty heuristic sees instead of the distance (the position sigma's
    # growth since the last marker, bins 0.15 and 0.4 m) learned in 1267 episodes and gave E 3.13 over the
    # driver's 200 seeds against the distance bins' 2.93 (paired p 0.28), so it is not a feature here.
    battery_edges: tuple[float, ...] = (50.0,)  # percent: first and second half of the battery
    markers_edges: tuple[float, ...] = (3.0,)  # markers left: 1-2 and >= 3
    distance_edges: tuple[float, ...] = (2.0, 4.0)  # metres (the detector radius is 2 m); plus "none"

    def __post_init__(self) -> None:
        _check_edges("bins.battery_edges", self.battery_edges)
        _check_edges("bins.markers_edges", self.markers_edges)
        _check_edges("bins.distance_edges", self.distance_edges)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """Bins per feature: (battery, markers, distance incl. the none-deployed bin, place)."""
        return (
            len(self.battery_edges) + 1,
            len(self.markers_edges) + 1,
            len(self.distance_edges) + 2,
            len(PLACE_VALUES),
        )

    @property
    def n_states(self) -> int:
        return int(np.prod(self.shape))

    def features(
        self, battery: np.ndarray, markers_left: np.ndarray, distance: np.ndarray, place: np.ndarray
    ) -> np.ndarray:
        """(n, 4) integer bin of each feature for n situations."""
        battery = np.asarray(battery, dtype=float)
        markers = np.asarray(markers_left, dtype=float)
        distance = np.asarray(distance, dtype=float)
        place = np.asarray(place, dtype=float)
        if np.isnan(battery).any() or np.isnan(markers).any() or np.isnan(distance).any():
            raise ValueError("state features must not be NaN")
        b = np.digitize(battery, self.battery_edges)
        m = np.digitize(markers, self.markers_edges)
        none = len(self.distance_edges) + 1  # the "no marker deployed" bin
        d = np.where(np.isinf(distance), none, np.digitize(distance, self.distance_edges))
        p = place.astype(np.int64) + 1
        if p.size and (p.min() < 0 or p.max() >= len(PLACE_VALUES) or np.any(place != np.round(place))):
            raise ValueError(f"place must be one of {PLACE_VALUES}, got {np.unique(place).tolist()}")
        return np.stack([b, m, d, p], axis=-1).astype(np.int64)

    def index_features(
        self, battery: np.ndarray, markers_left: np.ndarray, distance: np.ndarray, place: np.ndarray
    ) -> np.ndarray:
        """Flat state index (n,) of n situations."""
        f = self.features(battery, markers_left, distance, place)
        return np.ravel_multi_index(tuple(f.T), self.shape).astype(np.int64)

    def index(self, state: DecisionState) -> int:
        """Flat state index of one decision point (pure Python: policies call it at every decision)."""
        _, nm, nd, npl = self.shape
        dist = state.nearest_marker_m
        if math.isnan(state.battery) or math.isnan(dist):
            raise ValueError("state features must not be NaN")
        d = nd - 1 if math.isinf(dist) else bisect_right(self.distance_edges, dist)
        p = int(state.place) + 1
        if not 0 <= p < npl:
            raise ValueError(f"place must be one of {PLACE_VALUES}, got {state.place}")
        b = bisect_right(self.battery_edges, state.battery)
        m = bisect_right(self.markers_edges, state.markers_left)
        return ((b * nm + m) * nd + d) * npl + p

    def index_rows(self, decisions: np.ndarray) -> np.ndarray:
        """Flat state index (d,) of each row of an ``EpisodeResult.decisions`` array."""
        rows = np.asarray(decisions, dtype=float).reshape(-1, len(DECISION_COLUMNS))
        return self.index_features(
            rows[:, _COL["battery"]],
            rows[:, _COL["markers_left"]],
            rows[:, _COL["nearest_marker_m"]],
            rows[:, _COL["place"]],
        )

    def unravel(self, index: np.ndarray) -> np.ndarray:
        """(n, 4) feature bins of flat indices, the inverse of ``index_features`` on bins."""
        return np.stack(np.unravel_index(np.asarray(index, dtype=np.int64), self.shape), axis=-1)

    def labels(self) -> dict[str, list[str]]:
        """Human-readable bin labels per feature (for plots and reports)."""

        def intervals(edges: tuple[float, ...], unit: str) -> list[str]:
            if not edges:
                return ["all"]
            inner = [f"{lo:g}-{hi:g}{unit}" for lo, hi in zip(edges[:-1], edges[1:], strict=True)]
            return [f"<{edges[0]:g}{unit}", *inner, f">={edges[-1]:g}{unit}"]

        def counts(edges: tuple[float, ...]) -> list[str]:
            """Markers are whole numbers: [2, 3) is "2", [2, 4) is "2-3"."""
            if not edges:
                return ["all"]
            lo = [math.ceil(e) for e in edges]
            inner = [f"{a}" if b - a == 1 else f"{a}-{b - 1}" for a, b in zip(lo[:-1], lo[1:], strict=True)]
            return [f"<{lo[0]}", *inner, f">={lo[-1]}"]

        return {
            "battery": intervals(self.battery_edges, "%"),
            "markers": counts(self.markers_edges),
            "distance": [*intervals(self.distance_edges, " m"), "none"],
            "place": list(PLACE_LABELS),
        }
