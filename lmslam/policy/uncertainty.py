"""The *Uncertainty* heuristic (beyond the paper): drop a marker when the pose estimate has become much less
certain than it was after the last marker.

The measure is the standard deviation of the position along its worst axis, ``sqrt(lambda_max)`` of the
x-y block of the current pose's marginal covariance (rotation invariant, so the body-frame convention of
the SLAM back end does not matter). The reference is the smallest value seen since the last drop (since
the start before the first): loop closures that shrink the uncertainty lower the bar, so the rule reacts
to growth, not to the level reached. A marker is dropped once the measure exceeds the reference by
``growth_m`` metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lmslam.config import check_number
from lmslam.errors import ConfigError
from lmslam.sim.interfaces import DecisionState, EpisodeInfo


@dataclass(frozen=True)
class UncertaintyParams:
    growth_m: float = 0.15  # metres of position standard deviation gained since the last marker

    def __post_init__(self) -> None:
        check_number("uncertainty.growth_m", self.growth_m, above=0.0)


def position_sigma(pose_cov: np.ndarray) -> float:
    """Standard deviation of the position along its worst axis, metres."""
    xy = np.asarray(pose_cov, dtype=float)[:2, :2]
    return float(math.sqrt(max(np.linalg.eigvalsh(0.5 * (xy + xy.T))[-1], 0.0)))


class UncertaintyPolicy:
    """Drop when the position uncertainty has grown by ``growth_m`` since the last marker. Picklable."""

    name = "uncertainty"
    needs_scan = False
    needs_pose_cov = True

    def __init__(self, params: UncertaintyParams | None = None) -> None:
        self.params = params or UncertaintyParams()
        self.reference_ = math.inf

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        self.reference_ = math.inf

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        if state.pose_cov is None:
            raise ConfigError("policy", "the uncertainty policy needs the pose covariance (none given)")
        sigma = position_sigma(state.pose_cov)
        self.reference_ = min(self.reference_, sigma)
        if sigma - self.reference_ >= self.params.growth_m:
            self.reference_ = sigma  # the new marker anchors the estimate here
            return True
        return False
