"""A small stochastic deployment problem whose best policy is known: the fast stand-in for the simulator.

The robot walks a line in ``decisions`` steps of ``step_m`` metres; at each step it stands in a junction with
probability ``p_junction``, else in a corridor, and decides whether to drop one of ``markers`` markers.
E (the episode's only cost) is Gaussian noise plus

* ``junction_cost`` for every junction passed with no marker within ``cover_m`` behind it (and none dropped
  there), and
* ``waste_cost`` for every marker dropped in a corridor.

So the best policy keeps in corridors and drops at junctions that are not yet covered (while markers last).
It speaks the simulator's protocols: ``synthetic_steps`` has the signature and inverted control of
``lmslam.sim.episode.episode_steps`` and returns an ``EpisodeResult``; ``SyntheticRunner`` is a learning
runner like ``lmslam.learn.actor_critic.SimRunner``. Learning tests run on it in milliseconds.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Generator
from dataclasses import dataclass

import numpy as np

from lmslam.config import check_number
from lmslam.errors import ConfigError
from lmslam.sim.interfaces import DecisionState, EpisodeInfo, EpisodeResult, Policy
from lmslam.world.types import Place


@dataclass(frozen=True)
class SyntheticConfig:
    decisions: int = 30
    markers: int = 3
    step_m: float = 1.0
    p_junction: float = 0.2
    cover_m: float = 4.0
    junction_cost: float = 2.0
    waste_cost: float = 1.0
    noise: float = 1.0  # standard deviation of the Gaussian part of E
    p_fail: float = 0.0  # probability that an episode "fails" (as a SLAM failure would)
    delay_s: float = 0.0  # sleep per episode, to stand in for real work in process tests

    def __post_init__(self) -> None:
        """Named as `LearnConfig` nests it, so that a bad ``--set synthetic.noise=-1`` is one line, not
        numpy's traceback."""
        for key, least in (("decisions", 1), ("markers", 0)):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ConfigError(f"synthetic.{key}", f"must be an integer >= {least}, got {value!r}")
        check_number("synthetic.step_m", self.step_m, above=0.0)
        for key in ("p_junction", "p_fail"):
            check_number(f"synthetic.{key}", getattr(self, key), at_least=0.0, at_most=1.0)
        for key in ("cover_m", "junction_cost", "waste_cost", "noise", "delay_s"):
            check_number(f"synthetic.{key}", getattr(self, key), at_least=0.0)


def _result(
    seed: int, name: str, failed: bool, reason: str, e: float, dropped: int, rows: list,
    to_go: np.ndarray | None = None,
) -> EpisodeResult:
    empty = np.zeros((0, 2))
    path = np.zeros((0, 3))
    return EpisodeResult(
        seed=seed, environment=name, policy="", failed=failed, reason=reason,
        E=e, E_unrecognised=float("nan"), trans_err=float("nan"), rot_err=float("nan"), ate=float("nan"),
        markers_dropped=dropped, marker_returns=0, steps=len(rows), distance_m=0.0, observations=0,
        observations_used=0, wall_s=0.0,
        decisions=np.asarray(rows, dtype=float).reshape(-1, 5),
        true_path=path, odom_path=path, est_path=path, features_true=empty, features_est=empty,
        markers_true=empty, markers_est=empty, timings={}, E_to_go=to_go,
    )  # fmt: skip


def synthetic_steps(
    config: SyntheticConfig,
    seed: int,
    name: str = "synthetic",
    on_decision: Callable[[float], None] | None = None,
) -> Generator[DecisionState, bool, EpisodeResult]:
    """The episode as a generator: yields a DecisionState while markers are left, receives drop/keep.
    ``on_decision`` gets E made so far at each decision, as in ``episode_steps`` (the costs of the steps
    before it and the noise spread evenly over the steps, so that E minus it is ``E_to_go``)."""
    rng = np.random.default_rng(seed)
    places = np.where(rng.random(config.decisions) < config.p_junction, Place.JUNCTION, Place.CORRIDOR)
    noise = float(rng.normal(0.0, config.noise))
    failed = bool(rng.random() < config.p_fail)
    if config.delay_s > 0:
        time.sleep(config.delay_s)
    markers_left = config.markers
    last_drop = -np.inf
    costs = np.zeros(config.decisions)  # E's deterministic part, step by step
    decided_at: list[int] = []
    rows: list[list[float]] = []
    for t in range(config.decisions):
        x = t * config.step_m
        nearest = x - last_drop
        drop = False
        if markers_left > 0:
            state = DecisionState(
                battery=100.0 * (1.0 - t / config.decisions),
                markers_left=markers_left,
                nearest_marker_m=float(nearest),
                place=int(places[t]),
                step=t,
            )
            if on_decision is not None:
                on_decision(float(costs[:t].sum()) + noise * t / config.decisions)
            drop = bool((yield state))
            rows.append([state.battery, markers_left, state.nearest_marker_m, state.place, float(drop)])
            decided_at.append(t)
        junction = places[t] == Place.JUNCTION
        if drop:
            markers_left -= 1
            last_drop = x
            if not junction:
                costs[t] = config.waste_cost
        elif junction and nearest >= config.cover_m:
            costs[t] = config.junction_cost
    dropped = config.markers - markers_left
    if failed:
        return _result(seed, name, True, "synthetic failure", float("nan"), dropped, rows)
    # what is left of E at each decision: the costs from its step on, and the noise spread evenly over steps
    at = np.asarray(decided_at, dtype=np.int64)
    left = np.cumsum(costs[::-1])[::-1]
    to_go = left[at] + noise * (config.decisions - at) / config.decisions
    return _result(seed, name, False, "", float(costs.sum()) + noise, dropped, rows, to_go)


def drive(
    steps: Generator[DecisionState, bool, EpisodeResult], policy: Policy, info: EpisodeInfo,
    rng: np.random.Generator,
) -> EpisodeResult:
    """Run an inverted-control episode with ``policy`` to its end."""
    policy.reset(info, rng)
    try:
        state = next(steps)
        while True:
            state = steps.send(policy.act(state, rng))
    except StopIteration as stop:
        return stop.value


@dataclass(frozen=True)
class SyntheticRunner:
    """Runs synthetic episodes for the learner; environment names are only recorded."""

    config: SyntheticConfig = SyntheticConfig()

    def __call__(self, environment: str, policy: Policy, seed: int) -> EpisodeResult:
        start = time.perf_counter()
        episode_ss, policy_ss = np.random.SeedSequence(seed).spawn(2)
        steps = synthetic_steps(self.config, int(episode_ss.generate_state(1)[0]), environment)
        info = EpisodeInfo(markers=self.config.markers, expected_decisions=self.config.decisions)
        result = drive(steps, policy, info, np.random.default_rng(policy_ss))
        result.policy = policy.name
        result.wall_s = time.perf_counter() - start
        return result
