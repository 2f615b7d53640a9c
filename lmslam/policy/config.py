"""Configuration of the learned tabular policy: the state bins and the softmax temperature."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lmslam.errors import ConfigError
from lmslam.policy.state import StateBins


@dataclass(frozen=True)
class PolicyConfig:
    """How the learned policy sees the state and how greedily it acts.

    ``tau`` is the softmax temperature of Eq. 6 in units of E (wrong correspondences): a Q difference of
    ``tau`` between drop and keep makes the better action e times as likely as ``prior_drop`` makes it.
    ``prior_drop`` weights the softmax (``lmslam.policy.tabular``: Eq. 6 when it is 0.5) and is p(drop | s)
    where the critic has not estimated both actions, so it is also the first actor of a learning run. 0.5
    would be the uninformed choice per decision, but with about 150 decision points per episode it drops
    all markers in the first few metres; the default 0.035 (about 5 markers / 150 decisions of the default
    robot) spreads them over the episode, as the Random baseline does. ``tau`` = 0.5 E, half the learner's
    default tolerance (1 E): a Q difference the convergence test can just resolve moves the odds by e^2 ~ 7,
    while differences within the noise of a converged critic do not become near-certain choices.
    """

    bins: StateBins = field(default_factory=StateBins)
    tau: float = 0.5
    prior_drop: float = 0.035

    def __post_init__(self) -> None:
        # an infinite temperature ignores every Q (the prior alone acts) and writes Infinity, which is
        # not JSON, into policy.json
        if not 0 < self.tau < math.inf:
            raise ConfigError("policy.tau", f"must be a finite number > 0, got {self.tau}")
        if not 0.0 <= self.prior_drop <= 1.0:
            raise ConfigError("policy.prior_drop", f"must lie in [0, 1], got {self.prior_drop}")
