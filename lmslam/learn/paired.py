"""Paired (common random numbers) samples of Q(s, drop) - Q(s, keep), for ``LearnConfig.critic = "paired"``.

Beyond the paper. Its Monte Carlo critic estimates Q(s, drop) and Q(s, keep) from different episodes, so
the difference it acts on carries the whole spread of E between episodes (a standard deviation of about
3.5 E on manhattan) twice. Here every episode of the actor gets twins: for each state ``s`` it visits, the
same seed is run again with the other action forced at the first visit of ``s`` and the actor everywhere
else. Trajectory, odometry, feature measurements and the policy's random numbers are the same in both (the
simulator draws them from separate streams, ``lmslam.sim.episode``), and so is everything before the
visit, so E(twin) - E(episode) measures what that one decision changed. On manhattan (docs/findings.md's
paired-critic run) the samples have a pooled standard deviation of 1.9 E, against 3.6 E for E itself and
so about 5.1 E for the difference of two independent episodes: one twin is worth about seven episodes.

A task of k visited states costs 1 + k episodes (about 14 on manhattan), and its samples are those of a
first-visit Monte Carlo estimate of Q under the actor, so the actor-critic loop around it is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lmslam.policy.state import StateBins
from lmslam.sim.interfaces import DECISION_COLUMNS, DecisionState, EpisodeInfo, Policy

_DROP = DECISION_COLUMNS.index("drop")
_MARKERS = DECISION_COLUMNS.index("markers_left")


@dataclass
class ForcedAt:
    """``policy`` everywhere except at decision ``step``, where the answer is ``drop``. The wrapped policy
    is still asked there, so it draws the same random numbers as in the episode without the force."""

    policy: Policy
    step: int
    drop: bool
    name: str = field(init=False)

    def __post_init__(self) -> None:
        self.name = self.policy.name

    @property
    def needs_scan(self) -> bool:
        return bool(getattr(self.policy, "needs_scan", False))

    @property
    def needs_pose_cov(self) -> bool:
        return bool(getattr(self.policy, "needs_pose_cov", False))

    def reset(self, info: EpisodeInfo, rng: np.random.Generator) -> None:
        self.policy.reset(info, rng)

    def act(self, state: DecisionState, rng: np.random.Generator) -> bool:
        answer = bool(self.policy.act(state, rng))
        return self.drop if state.step == self.step else answer


def first_visits(decisions: np.ndarray, bins: StateBins) -> tuple[np.ndarray, np.ndarray]:
    """(states, rows): each state with a choice (markers left) that ``decisions`` visits, and the row
    (= decision step) of its first visit, in visiting order."""
    rows = np.flatnonzero(decisions[:, _MARKERS] > 0)
    if rows.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    states = bins.index_rows(decisions[rows])
    _, first = np.unique(states, return_index=True)
    first = np.sort(first)
    return states[first].astype(np.int64), rows[first].astype(np.int64)


def difference(e_episode: float, e_twin: float, dropped: bool) -> float:
    """The sample of Q(s, drop) - Q(s, keep) = E(keep) - E(drop) (returns are -E) from an episode that
    took ``dropped`` at the state's first visit and its twin that took the other action."""
    return e_twin - e_episode if dropped else e_episode - e_twin


def twin_actions(decisions: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The action each twin forces: the opposite of the episode's at each row."""
    return decisions[rows, _DROP] == 0
