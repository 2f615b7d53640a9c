"""The critic: first-visit Monte Carlo statistics per state-action pair and the convergence test (Sec. IV-D).

For every (s, a) the critic keeps the number of first visits n, their mean return (Q-hat, Eq. 5) and the
sum of squared deviations M2 (Welford's update, so S^2 = M2 / (n - 1) is Eq. 11 without a second pass and
without the cancellation of the textbook sum-of-squares formula). With confidence 1 - alpha, Q lies within
Q-hat +- sqrt(S^2 / n) t_{n-1, alpha/2}; a pair has converged when n >= min_count and that half-width is at
most ``tolerance`` (in units of the return, i.e. of E).

``DifferenceCritic`` (beyond the paper) keeps the same statistics of paired samples of the difference
Q(s, drop) - Q(s, keep) instead (``lmslam.learn.paired``), and its test asks the half-width of that
difference, the only thing the softmax acts on, to be within ``tolerance``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from lmslam.policy.tabular import choice_sign


@dataclass(frozen=True)
class ConvergenceReport:
    """The outcome of one convergence test."""

    converged: bool  # every tested pair has converged (and at least one pair was tested)
    tested: int  # pairs the test required (visited, and not excluded as rare)
    passed: int  # tested pairs that have converged
    visited: int  # pairs with n >= 1

    @property
    def fraction(self) -> float:
        """Share of tested pairs that have converged (0 before anything was tested)."""
        return self.passed / self.tested if self.tested else 0.0


@dataclass(frozen=True)
class ActionEstimates:
    """What a critic says about both actions of every state, in the actor's layout (n_states, 2)."""

    q: np.ndarray  # Q-hat per action, NaN where not estimated (only the row's difference matters)
    se: np.ndarray  # standard error of q
    counts: np.ndarray  # first visits behind each estimate
    converged: np.ndarray  # bool
    difference_half_width: np.ndarray  # (n_states,) of Q(drop) - Q(keep), inf where unknown


@lru_cache(maxsize=4096)
def _t_quantile(alpha: float, df: int) -> float:
    from scipy.stats import t

    return float(t.ppf(1.0 - alpha / 2.0, df)) if df > 0 else np.inf


def t_quantile(alpha: float, df: np.ndarray) -> np.ndarray:
    """(1 - alpha/2)-quantile of Student's t with ``df`` degrees of freedom (elementwise, cached)."""
    uniq, inverse = np.unique(np.asarray(df, dtype=np.int64), return_inverse=True)
    values = np.array([_t_quantile(float(alpha), int(d)) for d in uniq], dtype=float)
    return values[inverse].reshape(np.shape(df))


class Critic:
    """First-visit Monte Carlo estimate of Q under one fixed policy, over ``n_states`` x ``n_actions``."""

    kind = "monte_carlo"  # what checkpoints call it (`to_json`)

    def __init__(self, n_states: int, n_actions: int = 2) -> None:
        self.count_: np.ndarray = np.zeros((n_states, n_actions), dtype=np.int64)
        self.mean_: np.ndarray = np.zeros((n_states, n_actions), dtype=float)
        self.m2_: np.ndarray = np.zeros((n_states, n_actions), dtype=float)
        self.episodes_ = 0  # successful episodes folded in

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.count_.shape[0]), int(self.count_.shape[1]))

    def update(self, states: np.ndarray, actions: np.ndarray, ret: float | np.ndarray) -> None:
        """Fold in one episode: ``(states[i], actions[i])`` in visiting order, with return ``ret`` (Eq. 10:
        the only reward is -E at the end, so every visited pair's return is -E), or ``ret[i]`` per visit.
        Only each pair's first occurrence counts."""
        both = np.stack([np.asarray(states), np.asarray(actions)], axis=-1).reshape(-1, 2)
        pairs, first = np.unique(both, axis=0, return_index=True)
        s, a = pairs[:, 0], pairs[:, 1]
        ret = np.asarray(ret, dtype=float)
        if ret.ndim:
            ret = ret[first]
        n = self.count_[s, a] + 1
        delta = ret - self.mean_[s, a]
        mean = self.mean_[s, a] + delta / n
        self.m2_[s, a] += delta * (ret - mean)
        self.mean_[s, a] = mean
        self.count_[s, a] = n
        self.episodes_ += 1

    def q_hat(self) -> np.ndarray:
        """Eq. 5 for every pair; NaN where never visited."""
        return np.where(self.count_ > 0, self.mean_, np.nan)

    def variance(self) -> np.ndarray:
        """S^2 of Eq. 11; NaN where n < 2."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.count_ > 1, self.m2_ / (self.count_ - 1), np.nan)

    def half_width(self, alpha: float) -> np.ndarray:
        """Half-width sqrt(S^2 / n) t_{n-1, alpha/2} of the confidence interval; inf where n < 2."""
        hw = np.full(self.count_.shape, np.inf)
        ok = self.count_ > 1
        if ok.any():
            n = self.count_[ok]
            s2 = np.maximum(self.m2_[ok], 0.0) / (n - 1)
            hw[ok] = np.sqrt(s2 / n) * t_quantile(alpha, n - 1)
        return hw

    def converged(self, alpha: float, tolerance: float, min_count: int) -> np.ndarray:
        """Boolean per pair: n >= min_count and half-width <= tolerance."""
        return (self.count_ >= max(min_count, 2)) & (self.half_width(alpha) <= tolerance)

    def test(
        self, alpha: float, tolerance: float, min_count: int, min_fraction: float = 0.0
    ) -> ConvergenceReport:
        """The convergence test after an episode. Every visited pair must have converged, except pairs
        visited in fewer than ``min_fraction`` of this critic's episodes (rare situations that would
        otherwise hold learning up for ever; 0 tests every visited pair, the paper's literal rule)."""
        visited = self.count_ > 0
        tested = visited & (self.count_ >= min_fraction * self.episodes_)
        passed = tested & self.converged(alpha, tolerance, min_count)
        n_tested = int(tested.sum())
        n_passed = int(passed.sum())
        return ConvergenceReport(
            converged=n_tested > 0 and n_passed == n_tested,
            tested=n_tested,
            passed=n_passed,
            visited=int(visited.sum()),
        )

    def estimates(self, alpha: float, tolerance: float, min_count: int) -> ActionEstimates:
        """Q-hat of each action and how sure it is; the difference's half-width is bounded by the sum of
        the actions' (the estimates come from different episodes, so no covariance is known)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            se = np.sqrt(self.variance() / np.maximum(self.count_, 1))
        converged = self.converged(alpha, tolerance, min_count)
        return ActionEstimates(self.q_hat(), se, self.count_.copy(), converged,
                               self.half_width(alpha).sum(axis=1))  # fmt: skip

    def preferences(self, alpha: float) -> tuple[int, int, int]:
        """(states with both actions estimated, those where Q(drop) - Q(keep) is significantly positive,
        significantly negative): what a critic that has not converged already shows, with the test the
        learned policy's choices get (`lmslam.policy.tabular.choice_sign`) at level ``alpha``."""
        est = self.estimates(alpha, math.inf, 2)
        compared = np.all(np.isfinite(est.q) & np.isfinite(est.se), axis=1)
        sign = choice_sign(est.q, est.se, alpha)
        return int(compared.sum()), int((sign > 0).sum()), int((sign < 0).sum())

    # -- checkpoints ---------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "episodes": self.episodes_,
            "count": self.count_.tolist(),
            "mean": self.mean_.tolist(),
            "m2": self.m2_.tolist(),
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Critic:
        """The critic ``to_json`` wrote, of its kind (files from before the kinds hold a Monte Carlo one)."""
        kinds = {c.kind: c for c in (Critic, DifferenceCritic)}
        kind = data.get("kind", Critic.kind)
        if kind not in kinds:
            raise ValueError(f"unknown critic kind {kind!r}")
        count = np.array(data["count"], dtype=np.int64)
        critic = kinds[kind](*count.shape)
        critic.count_ = count
        critic.mean_ = np.array(data["mean"], dtype=float).reshape(count.shape)
        critic.m2_ = np.array(data["m2"], dtype=float).reshape(count.shape)
        critic.episodes_ = int(data["episodes"])
        return critic


class DifferenceCritic(Critic):
    """Statistics of paired samples d = Q(s, drop) - Q(s, keep) (one column per state): each sample is the
    difference of an episode and its twin with the same seed and the other action at the state's first
    visit (``lmslam.learn.paired``), so the noise the two share cancels. ``update(states, zeros, d)``."""

    kind = "paired"

    def __init__(self, n_states: int, n_actions: int = 1) -> None:
        if n_actions != 1:
            raise ValueError("a DifferenceCritic holds one column, the difference drop - keep")
        super().__init__(n_states, 1)

    def estimates(self, alpha: float, tolerance: float, min_count: int) -> ActionEstimates:
        """Q-hat as (0, d-hat): only the difference is known, and only it matters to the softmax."""
        d = super().estimates(alpha, tolerance, min_count)  # one column: the difference's own statistics
        zero = np.where(np.isfinite(d.q), 0.0, np.nan)
        q, se = np.hstack([zero, d.q]), np.hstack([zero, d.se])
        both = np.repeat(d.counts, 2, axis=1), np.repeat(d.converged, 2, axis=1)
        return ActionEstimates(q, se, *both, d.difference_half_width)
