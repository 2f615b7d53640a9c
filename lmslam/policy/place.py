"""The *Doorway* heuristic (beyond the paper): drop a marker at every doorway the robot passes, the
paper's explanation of Fig. 4 made into a rule. With a small detector range, "landmarks deployed in narrow
passages are more likely to be observed later on" (Sec. V-D), so this is what a learned policy would
converge to if that were all that mattered; comparing it with the learned one says whether the place
preference pays in a given environment.

``PlacePolicy`` drops at any of the given place classes; a marker already within ``min_gap_m`` (one
dropped on an earlier pass through the same doorway) holds the next one back. Markers it does not need
stay on board: an environment with few doorways gets few markers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lmslam.config import check_number
from lmslam.errors import ConfigError
from lmslam.sim.interfaces import DecisionState, EpisodeInfo
from lmslam.world.types import Place


@dataclass(frozen=True)
class PlaceParams:
    places: tuple[str, ...] = ("doorway",)  # lmslam.world.types.Place names
    min_gap_m: float = 1.0  # no drop while the nearest deployed marker is closer than this

    def __post_init__(self) -> None:
        known = [p.name.lower() for p in Place]
        unknown = [p for p in self.places if p not in known]
        if unknown or not self.places:
            raise ConfigError("place.places", f"must name place classes of {known}, got {list(self.places)}")
        check_number("place.min_gap_m", self.min_gap_m, at_least=0.0)


class PlacePolicy:
    """Drop at the given place classes, one marker per spot. Picklable."""

    needs_scan = False
    needs_pose_cov = False

    def __init__(self, params: PlaceParams | None = None) -> None:
        self.params = params or PlaceParams()
        self.name = "+".join(self.params.places)  # "doorway" by default
        self._places = frozenset(int(Place[p.upper()]) for p in self.params.places)

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        pass

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        return state.place in self._places and state.nearest_marker_m >= self.params.min_gap_m
