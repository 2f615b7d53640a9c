"""The paired critic (``LearnConfig.critic = "paired"``): twins, their samples, and learning with them."""

import json
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import t

from lmslam.config import identity
from lmslam.errors import ConfigError
from lmslam.learn.actor_critic import ActorCritic, run_paired_task, run_task
from lmslam.learn.critic import Critic, DifferenceCritic
from lmslam.learn.executors import SerialExecutor, make_executor
from lmslam.learn.paired import ForcedAt, first_visits
from lmslam.learn.synthetic import SyntheticConfig, SyntheticRunner
from lmslam.policy.config import PolicyConfig
from lmslam.policy.tabular import SoftmaxPolicy
from lmslam.world.types import Place

from .helpers import BINS, small_config, small_runner

RANDOM = SoftmaxPolicy.uniform(PolicyConfig(bins=BINS, prior_drop=0.3))


def noisy(noise: float) -> SyntheticRunner:
    return SyntheticRunner(SyntheticConfig(decisions=20, markers=2, noise=noise))


def test_each_twin_takes_the_other_action_at_one_first_visit_and_its_sample_is_the_difference():
    runner = noisy(2.0)
    for seed in range(5):
        out = run_paired_task(runner, "synthetic", RANDOM, seed, BINS)
        states, rows = first_visits(out.decisions, BINS)
        assert len(states) == len(set(states.tolist())) >= 2 and np.array_equal(out.pair_states, states)
        assert np.all(BINS.index_rows(out.decisions[rows]) == states)
        for state, row, sample in zip(states, rows, out.pair_diffs, strict=True):
            assert BINS.index_rows(out.decisions[: row + 1]).tolist().index(state) == row  # its first visit
            dropped = bool(out.decisions[row, 4])
            twin = run_task(runner, "synthetic", ForcedAt(RANDOM, int(row), not dropped), seed)
            assert np.array_equal(twin.decisions[:row], out.decisions[:row])  # the same up to the visit
            assert bool(twin.decisions[row, 4]) is not dropped
            keep_e, drop_e = (twin.E, out.E) if dropped else (out.E, twin.E)
            assert sample == keep_e - drop_e  # Q(drop) - Q(keep), returns being -E


def test_the_noise_twins_share_cancels():
    """E's Gaussian part is drawn from the episode's seed, so it is the same in a twin: the samples are the
    differences of the costs alone, whatever its size."""
    quiet = run_paired_task(noisy(0.0), "synthetic", RANDOM, 3, BINS)
    loud = run_paired_task(noisy(5.0), "synthetic", RANDOM, 3, BINS)
    assert quiet.E != loud.E and np.allclose(quiet.pair_diffs, loud.pair_diffs, atol=1e-12)
    assert np.any(quiet.pair_diffs != 0)


def test_forcing_the_action_the_policy_takes_anyway_changes_nothing():
    out = run_task(small_runner(), "synthetic", RANDOM, 11)
    for row in range(len(out.decisions)):
        same = run_task(small_runner(), "synthetic", ForcedAt(RANDOM, row, bool(out.decisions[row, 4])), 11)
        assert same.E == out.E and np.array_equal(same.decisions, out.decisions)


def test_the_difference_critic_reports_the_paired_mean_its_error_and_half_width():
    critic = DifferenceCritic(3)
    for d in (1.0, 2.0, 6.0):
        critic.update(np.array([0, 2]), np.zeros(2, dtype=np.int64), np.array([d, -d]))
    est = critic.estimates(alpha=0.05, tolerance=7.0, min_count=3)
    se = np.std([1.0, 2.0, 6.0], ddof=1) / np.sqrt(3)
    assert np.allclose(est.q[[0, 2]], [[0.0, 3.0], [0.0, -3.0]]) and np.all(np.isnan(est.q[1]))
    assert np.allclose(est.se[0], [0.0, se])
    assert np.allclose(est.difference_half_width[0], t.ppf(0.975, 2) * se)
    assert est.counts[0].tolist() == [3, 3] and est.converged[0].all() and not est.converged[1].any()
    assert not critic.estimates(0.05, 6.0, 3).converged[0].any()  # the half-width is 6.2
    back = Critic.from_json(json.loads(json.dumps(critic.to_json())))
    assert isinstance(back, DifferenceCritic) and np.array_equal(back.m2_, critic.m2_)
    old = Critic(3, 2).to_json()
    del old["kind"]  # a checkpoint from before the paired critic
    assert type(Critic.from_json(old)) is Critic
    with pytest.raises(ValueError, match="kind"):
        Critic.from_json({**old, "kind": "td"})


def best_policy_learned(policy: SoftmaxPolicy) -> bool:
    f = BINS.unravel(np.arange(BINS.n_states))
    place, dist, greedy = f[:, 3] - 1, f[:, 2], policy.greedy()
    corridor = (greedy >= 0) & (place == Place.CORRIDOR)
    uncovered_junction = (greedy >= 0) & (place == Place.JUNCTION) & (dist >= 1)
    return bool(np.all(greedy[corridor] == 0) and np.all(greedy[uncovered_junction] == 1)
                and corridor.sum() >= 2 and uncovered_junction.sum() >= 1)  # fmt: skip


def test_the_paired_critic_learns_the_best_policy_with_fewer_episodes_when_e_is_noisy():
    runs = {}
    for critic in ("monte_carlo", "paired"):
        for noise in (0.5, 3.0):
            ac = ActorCritic(small_config(critic=critic), noisy(noise))
            policy = ac.run(SerialExecutor(), batch=32)
            assert ac.state.reason == "policy stable" and best_policy_learned(policy)
            runs[critic, noise] = (ac.state.episode + ac.state.twins, policy)
    (quiet, a), (loud, b) = runs["paired", 0.5], runs["paired", 3.0]
    assert quiet == loud and np.array_equal(a.greedy(), b.greedy()) and np.allclose(a.q, b.q, equal_nan=True)
    assert b.metadata["twin_episodes"] > 0 and "twin_episodes" not in runs["monte_carlo", 3.0][1].metadata
    assert loud < runs["monte_carlo", 3.0][0]  # measured: 603 episodes against 1,160


class FailingTwins:
    """A runner whose twins forced at an even decision fail."""

    def __call__(self, environment, policy, seed):
        if isinstance(policy, ForcedAt) and policy.step % 2 == 0:
            raise RuntimeError("twin boom")
        return small_runner()(environment, policy, seed)


def test_a_failed_twin_gives_no_sample_and_is_counted():
    out = run_paired_task(FailingTwins(), "synthetic", RANDOM, 4, BINS)
    _, rows = first_visits(out.decisions, BINS)
    assert out.twins_failed == int(np.sum(rows % 2 == 0)) > 0 and not out.failed
    assert len(out.pair_states) == len(rows) - out.twins_failed and np.all(np.isfinite(out.pair_diffs))
    ac = ActorCritic(small_config(critic="paired", episodes=30), FailingTwins())
    ac.run(SerialExecutor(), batch=8)
    assert ac.state.twins > ac.state.critic.count_.sum() > 0


def test_paired_learning_is_the_same_on_two_workers_and_after_a_resume(tmp_path):
    config, runner = small_config(critic="paired"), small_runner()
    serial = ActorCritic(config, runner).run(SerialExecutor(), batch=16).save(tmp_path / "serial.json")
    with make_executor(2) as ex:
        ActorCritic(config, runner).run(ex, batch=16).save(tmp_path / "pool.json")
    part = ActorCritic(config, runner)
    for _ in range(3):
        part.learn_batch(SerialExecutor(), 16)
    part.save(tmp_path / "checkpoint")
    resumed = ActorCritic.resume(tmp_path / "checkpoint", config, runner)
    assert isinstance(resumed.state.critic, DifferenceCritic) and resumed.state.twins == part.state.twins
    resumed.run(SerialExecutor(), batch=16).save(tmp_path / "resumed.json")
    pool, again = (tmp_path / "pool.json").read_bytes(), (tmp_path / "resumed.json").read_bytes()
    assert serial.read_bytes() == pool == again


def test_the_critic_key_is_checked_and_left_out_of_fingerprints_at_its_default():
    with pytest.raises(ConfigError, match="critic"):
        small_config(critic="td")
    with pytest.raises(ConfigError, match="returns"):
        small_config(critic="paired", returns="to_go")
    assert "critic" not in identity(small_config()) and identity(small_config(critic="paired"))["critic"]


def test_paired_differences_agree_with_the_monte_carlo_critics_on_the_same_policy():
    """Both critics estimate Q(s, drop) - Q(s, keep) of one fixed policy: the paired one from 300 episodes
    with their twins, the paper's from 3,000 others; they agree within their errors in every state both
    estimate well, and per episode simulated the paired estimate is the tighter."""
    runner = noisy(2.0)
    paired, mc = DifferenceCritic(BINS.n_states), Critic(BINS.n_states, 2)
    simulated = 0
    for seed in range(300):
        out = run_paired_task(runner, "synthetic", RANDOM, seed, BINS)
        simulated += 1 + len(out.pair_states)
        paired.update(out.pair_states, np.zeros(len(out.pair_states), dtype=np.int64), out.pair_diffs)
    for seed in range(10_000, 13_000):
        out = run_task(runner, "synthetic", RANDOM, seed)
        mc.update(BINS.index_rows(out.decisions), out.decisions[:, 4].astype(np.int64), -out.E)
    a, b = paired.estimates(0.05, 1.0, 2), mc.estimates(0.05, 1.0, 2)
    well = (a.counts[:, 0] >= 100) & (b.counts.min(axis=1) >= 100)
    assert well.sum() >= 4
    d_a, d_b = a.q[well, 1], b.q[well, 1] - b.q[well, 0]
    se_a, se_b = a.se[well, 1], np.hypot(b.se[well, 0], b.se[well, 1])
    assert np.all(np.abs(d_a - d_b) < 3.5 * np.hypot(se_a, se_b)), (d_a, d_b)
    assert np.any(np.abs(d_a) > 4 * se_a)  # some states do differ, so the agreement is not two zeros
    assert np.all(se_a**2 * simulated < 0.5 * se_b**2 * 3000), (simulated, se_a, se_b)


def test_first_visits_are_in_visiting_order_and_skip_decisions_without_a_marker_left():
    junction, corridor = float(Place.JUNCTION), float(Place.CORRIDOR)
    decisions = np.array([
        [100.0, 2.0, 10.0, junction, 0.0],
        [90.0, 2.0, 1.0, corridor, 1.0],
        [80.0, 2.0, 11.0, junction, 0.0],  # state 0's again
        [70.0, 0.0, 1.0, junction, 0.0],  # no marker left: no choice
    ])  # fmt: skip
    s = BINS.index_rows(decisions)
    assert s[1] < s[0] == s[2] and s[3] not in s[:3]  # visiting order is not the order of the indices
    states, rows = first_visits(decisions, BINS)
    assert states.tolist() == [s[0], s[1]] and rows.tolist() == [0, 1]


def test_a_forced_policy_asks_for_what_the_policy_it_wraps_needs():
    wanting = SimpleNamespace(name="scanner", needs_scan=True, needs_pose_cov=True)
    forced = ForcedAt(wanting, 3, True)
    assert forced.needs_scan and forced.needs_pose_cov and forced.name == "scanner"
    plain = ForcedAt(RANDOM, 3, True)
    assert not plain.needs_scan and not plain.needs_pose_cov
