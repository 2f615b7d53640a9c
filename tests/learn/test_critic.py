import numpy as np
import pytest
from scipy import stats

from lmslam.learn.critic import Critic, DifferenceCritic, t_quantile


def brute_force(episodes, n_states):
    """Eq. 5 and Eq. 11 by definition: first visits only, two-pass variance."""
    returns = {}
    for pairs, ret in episodes:
        for sa in dict.fromkeys(map(tuple, pairs)):  # first occurrence of each pair
            returns.setdefault(sa, []).append(ret)
    return returns


def test_welford_statistics_equal_eq5_and_eq11():
    rng = np.random.default_rng(0)
    n_states = 6
    critic = Critic(n_states)
    episodes = []
    for _ in range(300):
        length = rng.integers(1, 12)
        states = rng.integers(0, n_states, length)
        actions = rng.integers(0, 2, length)
        ret = float(rng.normal(-7.0, 3.0)) + 1e6  # a large offset: the textbook formula would cancel
        critic.update(states, actions, ret)
        episodes.append((np.stack([states, actions], 1), ret))
    truth = brute_force(episodes, n_states)
    q, s2 = critic.q_hat(), critic.variance()
    for (s, a), rets in truth.items():
        assert critic.count_[s, a] == len(rets)
        assert q[s, a] == pytest.approx(np.mean(rets), rel=1e-14)
        if len(rets) > 1:
            assert s2[s, a] == pytest.approx(np.var(rets, ddof=1), rel=1e-9)
    unvisited = critic.count_ == 0
    assert np.isnan(q[unvisited]).all()
    assert critic.episodes_ == 300


def test_half_width_is_the_student_t_interval():
    critic = Critic(1)
    rets = [-3.0, -5.0, -4.0, -8.0, -2.0]
    for r in rets:
        critic.update(np.array([0]), np.array([1]), r)
    n = len(rets)
    expected = np.sqrt(np.var(rets, ddof=1) / n) * stats.t.ppf(0.975, n - 1)
    assert critic.half_width(0.05)[0, 1] == pytest.approx(expected)
    assert np.isinf(critic.half_width(0.05)[0, 0])
    lo, hi = stats.t.interval(0.95, n - 1, loc=np.mean(rets), scale=stats.sem(rets))
    assert expected == pytest.approx((hi - lo) / 2)
    assert t_quantile(0.1, np.array([[3, 3], [7, 1]])) == pytest.approx(stats.t.ppf(0.95, [[3, 3], [7, 1]]))


def test_convergence_needs_min_count_and_tolerance_on_every_tested_pair():
    critic = Critic(3)
    rng = np.random.default_rng(1)
    for _ in range(40):
        critic.update(np.array([0, 1]), np.array([0, 0]), float(rng.normal(-5, 0.5)))
    report = critic.test(alpha=0.05, tolerance=0.5, min_count=30)
    assert report.converged and report.tested == report.passed == 2
    assert not critic.test(alpha=0.05, tolerance=0.5, min_count=41).converged
    assert not critic.test(alpha=0.05, tolerance=0.01, min_count=30).converged
    # one rare pair (1 visit in 41 episodes) blocks the literal rule, not a 5 % rarity threshold
    critic.update(np.array([2]), np.array([1]), -5.0)
    assert not critic.test(0.05, 0.5, 30, min_fraction=0.0).converged
    report = critic.test(0.05, 0.5, 30, min_fraction=0.05)
    assert report.converged and report.visited == 3 and report.tested == 2
    assert Critic(2).test(0.05, 1.0, 2).converged is False  # nothing visited, nothing learned


def test_json_round_trip_is_bit_exact():
    critic = Critic(4)
    rng = np.random.default_rng(2)
    for _ in range(50):
        critic.update(rng.integers(0, 4, 3), rng.integers(0, 2, 3), float(rng.normal()))
    import json

    back = Critic.from_json(json.loads(json.dumps(critic.to_json())))
    for name in ("count_", "mean_", "m2_"):
        assert np.array_equal(getattr(back, name), getattr(critic, name))
    assert back.episodes_ == critic.episodes_


def test_per_visit_returns_credit_each_pair_with_its_first_visit() -> None:
    critic = Critic(4, 2)
    # pair (1, 0) visited at rows 0 and 2: the first visit's return (-5) counts, not the later one's (-1)
    critic.update(np.array([1, 2, 1, 3]), np.array([0, 1, 0, 1]), np.array([-5.0, -4.0, -1.0, -0.5]))
    assert critic.q_hat()[1, 0] == -5.0 and critic.q_hat()[2, 1] == -4.0 and critic.q_hat()[3, 1] == -0.5
    assert critic.count_.sum() == 3



def test_preferences_count_the_states_whose_q_difference_is_significant() -> None:
    """Four states by hand: dropping (action 1) 5 E better, keeping 5 E better, 0.1 E apart (within the
    noise), and one whose drop was tried once (no variance: not compared). Noise sd 1, 20 visits each."""
    critic = Critic(4)
    noise = np.random.default_rng(3).normal(0.0, 1.0, 20)
    for s, gain in ((0, 5.0), (1, -5.0), (2, 0.1)):
        for e in noise:
            critic.update([s], [0], -10.0 + e)
            critic.update([s], [1], -10.0 + gain + e)
    critic.update([3], [0], -10.0)
    critic.update([3], [0], -11.0)
    critic.update([3], [1], 50.0)
    assert critic.preferences(0.05) == (3, 1, 1)
    # a level loose enough to call 0.1 E over a standard error of 0.32 significant moves the third state
    z = 0.1 / np.sqrt(2 * np.var(noise, ddof=1) / 20)
    assert critic.preferences(2 * stats.norm.sf(z) * 1.01) == (3, 2, 1)


def test_a_pair_with_exactly_min_count_visits_can_converge() -> None:
    critic = Critic(1)
    for r in (-4.0, -5.0, -6.0):  # S^2 = 1: half-width sqrt(1 / 3) t_{2, 0.975} = 2.48
        critic.update(np.array([0]), np.array([0]), r)
    assert critic.half_width(0.05)[0, 0] == pytest.approx(np.sqrt(1 / 3) * stats.t.ppf(0.975, 2))
    assert critic.converged(0.05, 3.0, 3)[0, 0]
    assert not critic.converged(0.05, 3.0, 4)[0, 0]


def test_a_pair_visited_in_exactly_min_fraction_of_the_episodes_is_tested() -> None:
    critic = Critic(2)
    for r in (-4.0, -5.0, -6.0, -5.0):
        critic.update(np.array([0]), np.array([0]), r)
    critic.update(np.array([1]), np.array([1]), -5.0)  # 1 of 5 episodes: 0.2 of them
    assert critic.test(0.05, 10.0, 2, min_fraction=0.2).tested == 2
    assert critic.test(0.05, 10.0, 2, min_fraction=0.21).tested == 1


def test_fraction_is_zero_when_nothing_was_tested() -> None:
    assert Critic(2).test(0.05, 1.0, 2).fraction == 0.0


def test_estimates_bound_the_difference_half_width_by_the_sum_of_the_actions() -> None:
    critic = Critic(1)
    for r in (-4.0, -6.0):  # action 0: S^2 = 2, n = 2: half-width t_{1, 0.975} = 12.71
        critic.update(np.array([0]), np.array([0]), r)
    for r in (-4.0, -5.0, -6.0):  # action 1: S^2 = 1, n = 3: half-width sqrt(1 / 3) t_{2, 0.975} = 2.48
        critic.update(np.array([0]), np.array([1]), r)
    expected = stats.t.ppf(0.975, 1) + np.sqrt(1 / 3) * stats.t.ppf(0.975, 2)
    assert critic.estimates(0.05, 1.0, 2).difference_half_width[0] == pytest.approx(expected)


def test_difference_critic_puts_the_difference_on_the_drop_action() -> None:
    critic = DifferenceCritic(2)
    for d in (2.0, 4.0):  # d-hat = 3, S^2 = 2, n = 2: standard error 1
        critic.update(np.array([0]), np.array([0]), d)
    est = critic.estimates(0.05, 1.0, 2)
    np.testing.assert_allclose(est.q[0], [0.0, 3.0])
    np.testing.assert_allclose(est.se[0], [0.0, 1.0])
    assert np.isnan(est.q[1]).all() and est.counts.tolist() == [[2, 2], [0, 0]]


def test_difference_critic_holds_one_column_only() -> None:
    with pytest.raises(ValueError, match="one column"):
        DifferenceCritic(3, 2)


def test_checkpoint_without_a_kind_is_a_monte_carlo_critic() -> None:
    data = {"episodes": 1, "count": [[1, 0]], "mean": [[-2.0, 0.0]], "m2": [[0.0, 0.0]]}
    critic = Critic.from_json(data)
    assert type(critic) is Critic and critic.shape == (1, 2) and critic.q_hat()[0, 0] == -2.0
