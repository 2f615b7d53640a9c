"""The paper's naive deployment baselines (Sec. V-B): Never, Always, Random and Equidistant.

Random and Equidistant choose their decision points at ``reset`` from ``EpisodeInfo.expected_decisions``
(the decision points the battery allows this episode, see ``lmslam.sim.episode``) and drop exactly there,
so each deploys all ``k`` markers when the episode has at least ``k`` decision points. Decision points
come at a fixed distance travelled, so "equidistant in time" and "at random time steps" are measured in
decision points. All are plain picklable objects; randomness comes only from the ``rng`` the episode gives.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from lmslam.errors import ConfigError
from lmslam.sim.interfaces import DecisionState, EpisodeInfo


class NeverPolicy:
    """Never deploys a marker: plain SLAM with the environment features only."""

    name = "never"
    needs_scan = False
    needs_pose_cov = False

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        pass

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        return False


class AlwaysPolicy:
    """Deploys a marker at every decision point until none is left (all k in the first k points)."""

    name = "always"
    needs_scan = False
    needs_pose_cov = False

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        pass

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        return True


class _ScheduledPolicy(ABC):
    """Drops at the decision points ``_schedule`` picks once per episode (``schedule_`` after reset)."""

    name: str
    needs_scan = False
    needs_pose_cov = False

    def __init__(self) -> None:
        self.schedule_: frozenset[int] = frozenset()

    @abstractmethod
    def _schedule(self, info: EpisodeInfo, rng: np.random.Generator) -> np.ndarray:
        """Indices of the decision points to drop at."""

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        self.schedule_ = frozenset(int(i) for i in self._schedule(info, rng))

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        return state.step in self.schedule_


class RandomPolicy(_ScheduledPolicy):
    """Deploys the k markers at k decision points drawn uniformly without replacement.

    ``draw`` (an integer) picks one of many schedules per episode: the draw-th random schedule of the
    episode's policy stream, so that several random deployments of one seed can be compared (and
    repeated under another sensor-noise draw, which leaves the policy stream alone). None: the stream's
    own schedule, the paper's Random."""

    name = "random"

    def __init__(self, draw: int | None = None) -> None:
        super().__init__()
        if draw is not None and (isinstance(draw, bool) or not isinstance(draw, int) or draw < 0):
            raise ConfigError("draw", f"must be an integer >= 0 or None, got {draw!r}")
        self.params = None if draw is None else {"draw": draw}

    def _schedule(self, info: EpisodeInfo, rng: np.random.Generator) -> np.ndarray:
        if self.params is not None:
            rng = np.random.default_rng([int(rng.integers(2**63)), self.params["draw"]])
        n = info.expected_decisions
        return rng.choice(n, size=min(info.markers, n), replace=False) if n > 0 else np.zeros(0, int)


class EquidistantPolicy(_ScheduledPolicy):
    """Deploys the k markers equidistantly: marker j at the middle of the j-th of k equal stretches of the
    episode's decision points, i.e. at ``floor((j + 1/2) n / k)``."""

    name = "equidistant"

    def _schedule(self, info: EpisodeInfo, rng: np.random.Generator) -> np.ndarray:
        n, k = info.expected_decisions, info.markers
        if k == 0 or n == 0:
            return np.zeros(0, dtype=int)
        return np.unique(np.floor((np.arange(k) + 0.5) * n / k).astype(int))
