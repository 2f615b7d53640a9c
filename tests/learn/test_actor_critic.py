import csv
import json

import numpy as np
import pytest

from lmslam.errors import ConfigError, DataFormatError, LmslamError
from lmslam.learn.actor_critic import NOTHING_TO_COMPARE, ActorCritic, run_task
from lmslam.learn.critic import Critic
from lmslam.learn.executors import SerialExecutor, episode_seed
from lmslam.learn.synthetic import SyntheticConfig, SyntheticRunner
from lmslam.policy.config import PolicyConfig
from lmslam.policy.tabular import SoftmaxPolicy
from lmslam.world.types import Place

from .helpers import BINS, small_config, small_runner


def assert_improved_with_strict_metadata(policy) -> None:
    """The learned actor beats the uninformed prior it started from, and policy.json is strict JSON in which
    a new option at its neutral default (inf) leaves the recorded config as it was."""
    history = policy.metadata["history"]
    assert history[-1]["mean_E"] < history[0]["mean_E"] - 0.5
    json.dumps(policy.metadata, allow_nan=False)
    assert "local_map_drift" not in policy.metadata["config"]["episode"]["slam"]


def learn(config=None, runner=None, batch=32):
    ac = ActorCritic(config or small_config(), runner or small_runner())
    policy = ac.run(SerialExecutor(), batch=batch)
    return ac, policy


def test_learns_the_known_best_policy_of_the_synthetic_problem():
    ac, policy = learn()
    assert ac.state.reason == "policy stable" and policy.metadata["converged"]
    assert ac.state.generation >= 2
    f = BINS.unravel(np.arange(BINS.n_states))
    place, dist = f[:, 3] - 1, f[:, 2]
    greedy = policy.greedy()
    decided = greedy >= 0
    corridor = decided & (place == Place.CORRIDOR)
    uncovered_junction = decided & (place == Place.JUNCTION) & (dist >= 1)  # >= 4 m or none deployed
    assert corridor.sum() >= 2 and uncovered_junction.sum() >= 1
    assert np.all(greedy[corridor] == 0)  # dropping in a corridor wastes a marker
    assert np.all(greedy[uncovered_junction] == 1)
    assert_improved_with_strict_metadata(policy)


def test_every_episode_is_accounted_for_and_the_log_is_per_episode():
    ac, policy = learn(runner=small_runner(p_fail=0.2))
    st = ac.state
    successes = sum(h["episodes"] for h in st.history) + st.critic.episodes_
    assert successes + st.failures == st.episode == len(st.rows)
    assert 0.1 < st.failures / st.episode < 0.3
    assert [r[0] for r in st.rows] == list(range(st.episode))
    failed_rows = [r for r in st.rows if r[4]]
    assert all(r[-2] == "synthetic failure" for r in failed_rows)
    assert policy.metadata["failures"] == st.failures


def test_the_policy_does_not_depend_on_the_batch_size(tmp_path):
    _, a = learn(batch=5)
    _, b = learn(batch=97)
    a.save(tmp_path / "a.json")
    b.save(tmp_path / "b.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()


def test_budget_stops_the_run_with_the_current_actor():
    ac, policy = learn(config=small_config(episodes=37), batch=10)
    assert ac.state.episode == 37 and ac.state.reason == "episode budget used up"
    assert not policy.metadata["converged"]


def test_max_generations_stops_the_run():
    ac, _ = learn(config=small_config(max_generations=1))
    assert ac.state.generation == 1 and ac.state.reason == "max generations"


class Exploding:
    """A runner whose episodes raise: every third one, or all of them."""

    def __init__(self, every: int) -> None:
        self.every = every
        self.inner = small_runner()

    def __call__(self, environment, policy, seed):
        if seed % self.every == 0:
            raise RuntimeError("boom")
        return self.inner(environment, policy, seed)


def test_an_exception_in_an_episode_is_a_failure_not_a_crash():
    ac, _ = learn(config=small_config(episodes=60), runner=Exploding(3))
    assert 0 < ac.state.failures < 60
    assert any(r[-2] == "RuntimeError: boom" for r in ac.state.rows)


def test_a_run_where_nothing_succeeds_stops_with_the_reason():
    with pytest.raises(LmslamError, match="boom"):
        learn(config=small_config(episodes=60), runner=Exploding(1), batch=8)


def test_resume_continues_bit_identically(tmp_path):
    config, runner = small_config(), small_runner()
    _, whole = learn(config, runner, batch=16)
    part = ActorCritic(config, runner)
    ckpt = tmp_path / "checkpoint"
    for _ in range(9):  # stop somewhere inside the first critic's episodes
        part.learn_batch(SerialExecutor(), 16)
        part.save(ckpt)
    resumed = ActorCritic.resume(ckpt, config, runner)
    assert resumed.state.episode == part.state.episode
    rest = resumed.run(SerialExecutor(), batch=16)
    whole.save(tmp_path / "a.json")
    rest.save(tmp_path / "b.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    with pytest.raises(ConfigError, match="tolerance"):
        ActorCritic.resume(ckpt, small_config(tolerance=2.0), runner)


def test_a_larger_budget_continues_a_run_that_used_up_its_own(tmp_path):
    """Extending a budget-stopped run ends exactly where a run given the larger budget from the start ends."""
    config, runner = small_config(), small_runner()
    _, whole = learn(config, runner, batch=16)
    short = ActorCritic(small_config(episodes=40), runner)
    short.run(SerialExecutor(), batch=16, checkpoint=tmp_path / "checkpoint")
    assert short.state.reason == "episode budget used up"
    extended = ActorCritic.resume(tmp_path / "checkpoint", config, runner)
    assert not extended.state.done
    rest = extended.run(SerialExecutor(), batch=16)
    whole.save(tmp_path / "a.json")
    rest.save(tmp_path / "b.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    with pytest.raises(ConfigError, match="budget 39 is below the 40 episodes run"):
        ActorCritic.resume(tmp_path / "checkpoint", small_config(episodes=39), runner)


def test_runner_sees_names_round_robin_and_episode_i_runs_with_its_own_seed():
    seen = []

    class Recording(SyntheticRunner):
        def __call__(self, environment, policy, seed):
            seen.append((environment, seed))
            return super().__call__(environment, policy, seed)

    config = small_config(environments=("a", "b", "c"), episodes=7, seed=5)
    ac, _ = learn(config, Recording(SyntheticConfig()), batch=3)
    assert [name for name, _ in seen] == ["a", "b", "c", "a", "b", "c", "a"]
    assert [s for _, s in seen] == [episode_seed(5, i) for i in range(7)] == [r[3] for r in ac.state.rows]


def test_a_critic_that_can_compare_no_state_ends_the_run_instead_of_repeating_the_actor():
    # tau far below the Q differences: the first learned actor all but stops exploring, so its critic
    # converges on one action per state and can change nothing; another generation would be the same again
    ac, policy = learn(config=small_config(policy=PolicyConfig(bins=BINS, tau=0.01, prior_drop=0.5)))
    history = ac.state.history
    assert ac.state.reason == NOTHING_TO_COMPARE and not policy.metadata["converged"]
    assert history[0]["updated"] > 0 and history[-1]["updated"] == 0
    assert len(history) == ac.state.generation < small_config().max_generations
    p = policy.p_drop_
    assert np.all((p < 0.01) | (p > 0.99) | (p == 0.5))  # deterministic where learned, the prior elsewhere


def _converged_critic(returns: dict[tuple[int, int], float], n: int = 12) -> Critic:
    """A critic whose pairs (state, action) saw ``n`` first visits with returns around ``returns[pair]``."""
    critic = Critic(BINS.n_states, 2)
    for k in range(n):
        for (s, a), ret in returns.items():
            critic.update(np.array([s]), np.array([a]), ret + (0.1 if k % 2 else -0.1))
    return critic


@pytest.mark.parametrize("improvement", ["replace", "accumulate"])
def test_a_converged_critic_replaces_or_adds_to_the_actors_q(improvement):
    config = small_config(improvement=improvement)
    ac = ActorCritic(config, small_runner())
    q0 = np.full((BINS.n_states, 2), np.nan)
    q0[0] = (-5.0, -3.0)  # the actor prefers drop in state 0 ...
    q0[1] = (-4.0, -6.0)  # ... and keep in state 1, which the critic below does not update
    ac.state.actor = SoftmaxPolicy(BINS, q0, 0.5, 0.5, np.full(q0.shape, 20), np.isfinite(q0))
    # state 0: drop is now worth only a little more; state 2 is new; state 1 only one action: not updated
    returns = {(0, 0): -4.0, (0, 1): -3.5, (2, 0): -1.0, (2, 1): -2.0, (1, 0): -9.0}
    ac.state.critic = _converged_critic(returns)
    ac._promote(tested=5)
    q = ac.state.actor.q
    if improvement == "replace":
        np.testing.assert_allclose(q[0], [-4.0, -3.5])
    else:
        np.testing.assert_allclose(q[0], [-9.0, -6.5])  # the differences add: 2 + 0.5
    np.testing.assert_allclose(q[1], [-4.0, -6.0])  # kept: the critic cannot compare its actions
    np.testing.assert_allclose(q[2], [-1.0, -2.0])  # the old actor had no Q there: the critic's
    assert np.isnan(q[3:]).all()


def test_accumulating_critics_learns_the_known_best_policy_too():
    ac, policy = learn(config=small_config(improvement="accumulate"))
    assert policy.metadata["config"]["improvement"] == "accumulate"
    f = BINS.unravel(np.arange(BINS.n_states))
    corridor = (policy.greedy() >= 0) & (f[:, 3] - 1 == Place.CORRIDOR)
    assert corridor.sum() >= 2 and np.all(policy.greedy()[corridor] == 0)
    assert_improved_with_strict_metadata(policy)


def test_a_checkpoint_from_before_a_config_key_existed_resumes_with_its_default(tmp_path):
    config, runner = small_config(), small_runner()
    part = ActorCritic(config, runner)
    part.learn_batch(SerialExecutor(), 16)
    ckpt = part.save(tmp_path / "checkpoint")
    data = json.loads(ckpt.read_text())
    del data["config"]["improvement"]  # as written before `improvement` was added
    ckpt.write_text(json.dumps(data))
    assert ActorCritic.resume(ckpt, config, runner).state.episode == 16
    with pytest.raises(ConfigError, match="improvement"):
        ActorCritic.resume(ckpt, small_config(improvement="accumulate"), runner)


@pytest.mark.parametrize(
    ("key", "value", "why"),
    [("episode", -5, "'episode' must be an integer >= 0, got -5"),  # was numpy's seeding traceback
     ("episode", "x", "'episode' must be an integer >= 0, got 'x'"),  # was a TypeError from a comparison
     ("done", 1, "'done' must be true or false, got 1"),
     ("history", "x", "'history' must be a list of objects, got 'x'"),  # was an AttributeError from append
     ("actor", None, "damaged checkpoint: no key 'actor'")],  # fmt: skip
)
def test_a_hand_damaged_checkpoint_state_is_one_error_naming_the_file_and_key(tmp_path, key, value, why):
    config, runner = small_config(), small_runner()
    part = ActorCritic(config, runner)
    part.learn_batch(SerialExecutor(), 16)
    ckpt = part.save(tmp_path / "checkpoint")
    data = json.loads(ckpt.read_text())
    if value is None:
        del data["state"][key]
    else:
        data["state"][key] = value
    ckpt.write_text(json.dumps(data))
    with pytest.raises(DataFormatError) as info:
        ActorCritic.resume(ckpt, config, runner)
    assert str(info.value).startswith(f"{ckpt}: damaged checkpoint: ") and str(info.value).endswith(why)


@pytest.mark.parametrize("improvement", ["replace", "accumulate"])
def test_the_actor_records_the_standard_error_of_its_q_and_which_choices_it_resolves(improvement):
    ac = ActorCritic(small_config(improvement=improvement), small_runner())
    q0 = np.full((BINS.n_states, 2), np.nan)
    q0[0] = (-5.0, -3.0)
    se0 = np.where(np.isfinite(q0), 0.04, np.nan)
    ac.state.actor = SoftmaxPolicy(BINS, q0, 0.5, 0.5, np.full(q0.shape, 20), np.isfinite(q0), q_se=se0)
    # returns +-0.1 around their means over 12 visits: S^2 = 12 * 0.01 / 11, so the error is sqrt(0.01 / 11)
    ac.state.critic = _converged_critic({(0, 0): -4.0, (0, 1): -3.5, (2, 0): -2.0, (2, 1): -2.05})
    ac._promote(tested=4)
    se = np.sqrt(0.01 / 11)
    q_se = ac.state.actor.q_se
    expected0 = np.hypot(0.04, se) if improvement == "accumulate" else se
    np.testing.assert_allclose(q_se[0], [expected0, expected0])
    np.testing.assert_allclose(q_se[2], [se, se])  # no earlier estimate there: the critic's alone
    assert np.isnan(q_se[1]).all()
    # state 0's difference (0.5, or 2.5 accumulated) is many errors wide; state 2's 0.05 is under 1.96 of them
    resolved = ac.state.actor.resolved(0.05)
    assert resolved[0] and not resolved[2] and resolved.sum() == 1
    assert ac.state.history[-1]["resolved"] == 1 and ac.state.history[-1]["decided"] == 2


def test_an_actor_from_before_the_standard_errors_keeps_none():
    ac = ActorCritic(small_config(improvement="accumulate"), small_runner())
    q0 = np.full((BINS.n_states, 2), np.nan)
    q0[0] = (-5.0, -3.0)
    ac.state.actor = SoftmaxPolicy(BINS, q0, 0.5, 0.5, np.full(q0.shape, 20), np.isfinite(q0))  # no q_se
    ac.state.critic = _converged_critic({(0, 0): -4.0, (0, 1): -3.5})
    ac._promote(tested=2)
    assert ac.state.actor.q_se is None and not ac.state.actor.resolved().any()
    assert "resolved" not in ac.state.history[-1]  # unknown, not zero


def test_returns_to_go_learn_the_known_best_policy_and_need_a_runner_that_reports_them():
    ac, policy = learn(config=small_config(returns="to_go"))
    assert ac.state.reason == "policy stable" and policy.metadata["config"]["returns"] == "to_go"
    f = BINS.unravel(np.arange(BINS.n_states))
    corridor = (policy.greedy() >= 0) & (f[:, 3] - 1 == Place.CORRIDOR)
    assert corridor.sum() >= 2 and np.all(policy.greedy()[corridor] == 0)
    assert_improved_with_strict_metadata(policy)
    # the paper's returns leave "returns" out of the recorded config (fingerprints of earlier runs hold)
    assert "returns" not in learn()[1].metadata["config"]

    def blind(environment, policy, seed):  # noqa: ANN001 - a runner whose episodes do not tell E_to_go
        result = small_runner()(environment, policy, seed)
        result.E_to_go = None
        return result

    with pytest.raises(ConfigError, match="returns"):
        learn(config=small_config(returns="to_go"), runner=blind)


def test_a_run_cut_off_by_its_budget_can_return_what_its_open_critic_makes(tmp_path) -> None:
    """at_budget = "promote": the converged rows of the open critic make the returned policy, as a promotion
    would; the run itself (log, checkpoint, the actor kept in it) is the paper's, so a checkpoint of either
    returns the other's policy without an episode more, and a larger budget continues the same run."""
    plain = ActorCritic(small_config(episodes=100), small_runner())
    actor = plain.run(SerialExecutor(), 4, tmp_path / "ckpt", log=tmp_path / "log.csv")
    promote = ActorCritic(small_config(episodes=100, at_budget="promote"), small_runner())
    promoted = promote.run(SerialExecutor(), 4)
    assert plain.state.reason == promote.state.reason == "episode budget used up"
    assert plain.state.to_json() == promote.state.to_json()  # the same run
    rows = promote._improved()[1][:, 0]
    assert rows.any() and not rows.all()
    assert np.array_equal(promoted.q[~rows], actor.q[~rows], equal_nan=True)
    assert not np.allclose(promoted.p_drop_[rows], actor.p_drop_[rows])
    assert promoted.metadata["promoted_at_budget"] and "promoted_at_budget" not in actor.metadata

    class NoEpisodes:
        def __call__(self, *args):
            raise AssertionError("no episode may run")

    again = ActorCritic.resume(tmp_path / "ckpt", promote.config, NoEpisodes())
    assert np.array_equal(again.run(SerialExecutor(), 4).q, promoted.q, equal_nan=True)
    with pytest.raises(ConfigError, match="at_budget"):
        small_config(at_budget="best")


def test_an_episode_whose_e_is_not_finite_is_a_failure():
    def nan_e(environment, policy, seed):  # noqa: ANN001 - an episode that "succeeds" without a finite E
        result = small_runner()(environment, policy, seed)
        result.E = float("nan")
        return result

    out = run_task(nan_e, "synthetic", SoftmaxPolicy.uniform(small_config().policy), 3)
    assert out.failed and out.reason == "E is not finite"


def test_a_run_whose_every_episode_fails_raises_even_when_its_budget_is_one_batch():
    with pytest.raises(LmslamError, match="all of the first 8 episodes failed"):
        learn(config=small_config(episodes=8), runner=Exploding(1), batch=8)


def test_decisions_without_a_marker_left_are_not_learned():
    def spent(environment, policy, seed):  # noqa: ANN001 - as if no marker were left at any decision
        result = small_runner()(environment, policy, seed)
        result.decisions[:, 1] = 0.0
        return result

    ac = ActorCritic(small_config(episodes=5), spent)
    ac.learn_batch(SerialExecutor(), 5)
    assert ac.state.episode == 5 and ac.state.failures == 0 and ac.state.critic.count_.sum() == 0


def test_the_first_actor_has_nothing_to_compare_with_the_prior():
    """The prior has no converged Q anywhere, so the first promotion can never count as stable."""
    ac, _ = learn(config=small_config(max_generations=1))
    assert ac.state.history[0]["updated"] > 0 and ac.state.history[0]["comparable"] == 0
    assert ac.state.stable == 0


def _actor_preferring(q_row0: tuple[float, float]) -> SoftmaxPolicy:
    q0 = np.full((BINS.n_states, 2), np.nan)
    q0[0] = q_row0
    return SoftmaxPolicy(BINS, q0, 0.5, 0.5, np.full(q0.shape, 20), np.isfinite(q0))


def test_patience_counts_consecutive_stable_generations_and_a_change_starts_it_again():
    ac = ActorCritic(small_config(patience=2), small_runner())
    ac.state.actor = _actor_preferring((-5.0, -3.0))  # drop in state 0
    ac.state.stable = 1
    keep_better = {(0, 0): -3.0, (0, 1): -5.0}  # far beyond the half-width of the difference
    ac.state.critic = _converged_critic(keep_better)
    ac._promote(tested=2)  # the greedy action of state 0 changes significantly: the count starts again
    assert ac.state.history[-1]["changed"] == 1 and ac.state.stable == 0 and not ac.state.done
    ac.state.critic = _converged_critic(keep_better)
    ac._promote(tested=2)
    assert ac.state.history[-1]["changed"] == 0 and ac.state.stable == 1 and not ac.state.done
    ac.state.critic = _converged_critic(keep_better)
    ac._promote(tested=2)
    assert ac.state.stable == 2 and ac.state.done and ac.state.reason == "policy stable"


def test_rows_the_critic_cannot_compare_keep_the_old_actors_counts_and_convergence():
    ac = ActorCritic(small_config(), small_runner())
    q0 = np.full((BINS.n_states, 2), np.nan)
    q0[0], q0[1] = (-5.0, -3.0), (-4.0, -6.0)
    ac.state.actor = SoftmaxPolicy(BINS, q0, 0.5, 0.5, np.full(q0.shape, 20), np.isfinite(q0))
    ac.state.critic = _converged_critic({(0, 0): -4.0, (0, 1): -3.5, (1, 0): -9.0})  # state 1: one action
    ac._promote(tested=3)
    new = ac.state.actor
    assert new.counts[0].tolist() == [12, 12] and new.converged[0].all()
    assert new.counts[1].tolist() == [20, 20] and new.converged[1].all()  # the old actor's, as its q is


def _log_without_times(path) -> list[list[str]]:
    with path.open(newline="") as fh:
        return [row[:-1] for row in csv.reader(fh)]  # wall_s differs from run to run


def test_resume_with_a_log_cuts_it_back_to_the_checkpoint_and_continues_it(tmp_path):
    config, runner = small_config(episodes=40), small_runner()
    whole = ActorCritic(config, runner)
    whole.run(SerialExecutor(), 16, tmp_path / "whole.ckpt", log=tmp_path / "whole.csv")
    ckpt, log = tmp_path / "ckpt", tmp_path / "log.csv"
    part = ActorCritic(config, runner)
    part.learn_batch(SerialExecutor(), 16)
    part.save(ckpt, log)
    part.learn_batch(SerialExecutor(), 16)
    part.save(tmp_path / "elsewhere", log)  # 16 rows more in the log, then killed before ckpt was rewritten
    resumed = ActorCritic.resume(ckpt, config, runner, log)
    assert len(resumed.state.rows) == resumed.state.episode == 16
    assert [repr(r[:-1]) for r in resumed.state.rows] == [repr(r[:-1]) for r in whole.state.rows[:16]]
    resumed.run(SerialExecutor(), 16, ckpt, log=log)
    rows = _log_without_times(log)
    assert [r[0] for r in rows[1:]] == [str(i) for i in range(40)]
    assert rows == _log_without_times(tmp_path / "whole.csv")


@pytest.mark.parametrize(("column", "value", "why"), [("episode", "xx", "episode 'xx' is not an integer"),
                                                      ("E", "", "E '' is not a number")])
def test_a_hand_edited_log_value_is_one_error_naming_its_line_and_column(tmp_path, column, value, why):
    config, runner = small_config(), small_runner()
    ckpt, log = tmp_path / "ckpt", tmp_path / "log.csv"
    part = ActorCritic(config, runner)
    part.learn_batch(SerialExecutor(), 16)
    part.save(ckpt, log)
    with log.open(newline="") as fh:
        rows = list(csv.reader(fh))
    rows[3][rows[0].index(column)] = value  # the third episode, line 4
    with log.open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    with pytest.raises(DataFormatError) as info:  # was ValueError: invalid literal for int()
        ActorCritic.resume(ckpt, config, runner, log)
    assert str(info.value) == f"{log}:4: damaged learning log: {why}"


def test_one_worker_runs_no_batch_ahead():
    """A SerialExecutor runs a task at submission, so a new actor throws away only the rest of the batch in
    which its critic converged, never a next batch put in flight ahead of it."""
    ac, _ = learn(batch=32)
    assert ac.state.generation >= 2 and 0 < ac.state.wasted <= 31 * ac.state.generation


def test_a_run_not_at_its_budget_returns_its_actor_even_when_at_budget_promotes():
    ac = ActorCritic(small_config(at_budget="promote"), small_runner())
    for _ in range(3):
        ac.learn_batch(SerialExecutor(), 16)
    assert not ac.state.done and ac.state.critic.episodes_ > 0
    policy = ac.final_policy()
    assert "promoted_at_budget" not in policy.metadata
    assert np.array_equal(policy.q, ac.state.actor.q, equal_nan=True)
