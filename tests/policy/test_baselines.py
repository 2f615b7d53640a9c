import pickle

import numpy as np
import pytest

from lmslam.errors import ConfigError
from lmslam.policy import POLICIES, make_policy, policy_names, register_policy
from lmslam.policy.baselines import AlwaysPolicy, EquidistantPolicy, NeverPolicy, RandomPolicy
from lmslam.sim.interfaces import DecisionState, EpisodeInfo, Policy


def _drive(policy: Policy, info: EpisodeInfo, seed: int = 0) -> list[int]:
    """Decision indices where the policy drops, asking only while markers are left (as an episode does)."""
    rng = np.random.default_rng(seed)
    policy.reset(info, rng)
    left, drops = info.markers, []
    for step in range(info.expected_decisions):
        if left == 0:
            break
        state = DecisionState(battery=100.0 * (1 - step / info.expected_decisions), markers_left=left,
                              nearest_marker_m=np.inf, place=-1, step=step)  # fmt: skip
        if policy.act(state, rng):
            drops.append(step)
            left -= 1
    return drops


def test_never_and_always() -> None:
    info = EpisodeInfo(markers=5, expected_decisions=100)
    assert _drive(NeverPolicy(), info) == []
    assert _drive(AlwaysPolicy(), info) == [0, 1, 2, 3, 4]
    assert _drive(AlwaysPolicy(), EpisodeInfo(markers=5, expected_decisions=3)) == [0, 1, 2]


def test_equidistant_spreads_markers_evenly() -> None:
    assert _drive(EquidistantPolicy(), EpisodeInfo(markers=5, expected_decisions=100)) == [10, 30, 50, 70, 90]
    assert _drive(EquidistantPolicy(), EpisodeInfo(markers=2, expected_decisions=7)) == [1, 5]
    assert _drive(EquidistantPolicy(), EpisodeInfo(markers=5, expected_decisions=3)) == [0, 1, 2]
    assert _drive(EquidistantPolicy(), EpisodeInfo(markers=0, expected_decisions=30)) == []


def test_random_draws_k_distinct_points_uniformly() -> None:
    info = EpisodeInfo(markers=5, expected_decisions=40)
    counts = np.zeros(40)
    for seed in range(2000):
        drops = _drive(RandomPolicy(), info, seed)
        assert len(drops) == 5 and len(set(drops)) == 5
        counts[drops] += 1
    expected = 2000 * 5 / 40
    assert np.abs(counts - expected).max() < 5 * np.sqrt(expected)  # uniform over the decision points
    assert _drive(RandomPolicy(), info, 3) == _drive(RandomPolicy(), info, 3)  # seeded
    assert _drive(RandomPolicy(), EpisodeInfo(markers=5, expected_decisions=2), 0) == [0, 1]


def test_random_draws_give_many_schedules_per_episode_each_repeatable() -> None:
    info = EpisodeInfo(markers=5, expected_decisions=40)
    schedules = [tuple(_drive(RandomPolicy(draw=k), info, 3)) for k in range(8)]
    assert all(len(set(s)) == 5 for s in schedules)
    assert len(set(schedules)) == 8  # the draws differ on one episode ...
    assert schedules == [tuple(_drive(RandomPolicy(draw=k), info, 3)) for k in range(8)]  # ... and repeat
    assert tuple(_drive(RandomPolicy(draw=0), info, 4)) != schedules[0]  # another episode, another schedule
    assert RandomPolicy().params is None and RandomPolicy(draw=2).params == {"draw": 2}  # in fingerprints
    for bad in (-1, 1.5, True):
        with pytest.raises(ConfigError, match="draw"):
            RandomPolicy(draw=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("cls", [NeverPolicy, AlwaysPolicy, RandomPolicy, EquidistantPolicy])
def test_policies_are_picklable_and_implement_the_protocol(cls: type) -> None:
    policy = cls()
    assert isinstance(policy, Policy)
    policy.reset(EpisodeInfo(markers=3, expected_decisions=20), np.random.default_rng(0))
    clone = pickle.loads(pickle.dumps(policy))
    assert _drive(clone, EpisodeInfo(markers=3, expected_decisions=20), 1) == _drive(
        policy, EpisodeInfo(markers=3, expected_decisions=20), 1
    )
    assert not policy.needs_scan and not policy.needs_pose_cov


def test_registry() -> None:
    assert {"never", "always", "random", "equidistant"} <= set(policy_names())
    assert isinstance(make_policy("always"), AlwaysPolicy)
    with pytest.raises(ConfigError, match="unknown policy 'sometimes'"):
        make_policy("sometimes")
    with pytest.raises(ConfigError, match="policy"):
        make_policy("never", colour="red")
    register_policy("test-never", NeverPolicy)
    try:
        assert make_policy("test-never").name == "never"
        with pytest.raises(ValueError, match="already registered"):
            register_policy("test-never", AlwaysPolicy)
        register_policy("test-never", AlwaysPolicy, replace=True)
        assert make_policy("test-never").name == "always"
    finally:
        del POLICIES["test-never"]
    with pytest.raises(ValueError, match="already registered"):  # a built-in is not silently shadowed
        register_policy("always", NeverPolicy)
    assert isinstance(make_policy("always"), AlwaysPolicy)
    for name in ("", "pkg.mod:Pol", "mine.json"):
        with pytest.raises(ValueError, match="name must be"):
            register_policy(name, NeverPolicy)
    with pytest.raises(ValueError, match="factory must be callable"):
        register_policy("test-three", 3)  # type: ignore[arg-type]
    assert "test-three" not in POLICIES


@pytest.mark.parametrize("cls", [RandomPolicy, EquidistantPolicy])
def test_one_decision_point_gets_a_marker_and_none_gets_no_schedule(cls: type) -> None:
    assert _drive(cls(), EpisodeInfo(markers=3, expected_decisions=1)) == [0]
    assert _drive(cls(), EpisodeInfo(markers=1, expected_decisions=1)) == [0]
    policy = cls()
    policy.reset(EpisodeInfo(markers=3, expected_decisions=0), np.random.default_rng(0))
    assert policy.schedule_ == frozenset()
