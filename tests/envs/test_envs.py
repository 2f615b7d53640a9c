import textwrap
from functools import partial
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lmslam.envs
from lmslam.envs import ENV_ID, LandmarkDeploymentEnv
from lmslam.learn.synthetic import SyntheticConfig, synthetic_steps
from lmslam.policy.state import StateBins
from lmslam.world.types import Place

BINS = StateBins(battery_edges=(50.0,), markers_edges=(2.0,), distance_edges=(4.0,))


def synthetic_env(reward: str = "terminal", **changes) -> LandmarkDeploymentEnv:
    steps = partial(synthetic_steps, SyntheticConfig(**changes))
    return LandmarkDeploymentEnv(bins=BINS, steps=steps, reward=reward)


def play(env: LandmarkDeploymentEnv, seed: int, act) -> tuple[int, list[int], list[float], dict]:
    """One episode: its episode seed, the actions ``act(n)`` chose at decision n, rewards, last info."""
    _, info = env.reset(seed=seed)
    actions, rewards = [], []
    while True:
        actions.append(int(act(len(actions))))
        _, reward, terminated, truncated, last = env.step(actions[-1])
        rewards.append(reward)
        if terminated or truncated:
            return info["episode_seed"], actions, rewards, last


def replay(steps, actions: list[int]):
    """The EpisodeResult of a generator driven by ``actions``."""
    next(steps)
    try:
        for a in actions:
            steps.send(bool(a))
    except StopIteration as stop:
        return stop.value
    raise AssertionError("the episode outlived its actions")


def dense_rewards_from(result) -> np.ndarray:
    """The dense rewards an episode's E_to_go implies: minus E made between one decision and the next, the
    first step's including what came before the first decision and the last one's what came after the last."""
    made = result.E - np.asarray(result.E_to_go, dtype=float)
    return -np.diff(np.r_[0.0, made[1:], result.E])


@pytest.mark.parametrize("reward", ["terminal", "dense"])
def test_passes_the_gymnasium_checker(reward):
    check_env(synthetic_env(reward), skip_render_check=True)


def test_the_docstrings_steps_example_runs_as_written():
    """The class docstring's ``steps=`` example (the ``::`` block), run as it stands: a synthetic episode."""
    doc = LandmarkDeploymentEnv.__doc__
    block = textwrap.dedent(doc.split("::\n", 1)[1]).strip()
    assert "partial(synthetic_steps" in block
    scope: dict = {"gym": gym}
    exec(block, scope)  # our own docstring
    env = scope["env"]
    env.reset(seed=0)
    done, rewards, info = False, [], {}
    while not done:
        _, reward, terminated, truncated, info = env.step(0)
        rewards.append(reward)
        done = terminated or truncated
    assert len(rewards) == 20 and rewards == [0.0] * 19 + [-info["E"]]  # a decision per step, then -E


def test_registered_id_makes_the_environment():
    assert ENV_ID in gym.registry
    env = gym.make(ENV_ID, bins=BINS, steps=partial(synthetic_steps, SyntheticConfig()))
    assert isinstance(env.unwrapped, LandmarkDeploymentEnv)
    assert env.action_space == gym.spaces.Discrete(2)
    assert env.observation_space == gym.spaces.Discrete(BINS.n_states)
    assert lmslam.envs.LandmarkDeploymentEnv is LandmarkDeploymentEnv


def test_episode_matches_the_generator_and_ends_with_minus_e():
    env = synthetic_env(decisions=25, markers=3)
    rng = np.random.default_rng(0)
    episode_seed, actions, rewards, info = play(env, 5, lambda n: rng.integers(0, 2))
    result = replay(synthetic_steps(SyntheticConfig(decisions=25, markers=3), episode_seed), actions)
    assert rewards[-1] == -result.E == -info["E"] and not info["failed"]
    assert all(r == 0.0 for r in rewards[:-1])
    assert info["markers_dropped"] == result.markers_dropped


def test_dense_rewards_are_the_e_made_between_decisions_and_sum_to_minus_e():
    config = SyntheticConfig(decisions=25, markers=3, noise=0.5)
    env = synthetic_env("dense", decisions=25, markers=3, noise=0.5)
    rng = np.random.default_rng(1)
    grew = 0
    for seed in range(5):
        episode_seed, actions, rewards, info = play(env, seed, lambda n: rng.integers(0, 2))
        result = replay(synthetic_steps(config, episode_seed), actions)
        np.testing.assert_allclose(rewards, dense_rewards_from(result), atol=1e-12)
        assert sum(rewards) == pytest.approx(-result.E) and info["E"] == result.E
        grew += sum(r < 0 for r in rewards[:-1])
    assert grew > 5  # not all of E on the last step


def greedy_e(env: LandmarkDeploymentEnv, act, runs: int = 200) -> float:
    """Mean E of the policy ``act(obs) -> action`` over the episodes of seeds 0 .. runs - 1."""
    total = 0.0
    for seed in range(runs):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(act(obs))
            done = terminated or truncated
        total += info["E"]
    return total / runs


def test_q_learning_through_the_api_finds_the_known_best_rule_with_dense_rewards():
    """One-step Q-learning, as any RL library would run it, on the synthetic problem: with each step's E as
    its reward it learns the rule that is best there (drop at a junction with no marker within cover_m) in
    1000 episodes. (With the terminal reward the same learner stays at E 7.9-11.3 on these settings.)"""
    env, rng = synthetic_env("dense"), np.random.default_rng(0)
    q = np.zeros((BINS.n_states, 2))
    for _ in range(1000):
        s, _ = env.reset(seed=int(rng.integers(2**31)))
        done = False
        while not done:
            a = int(rng.integers(2)) if rng.random() < 0.1 else int(np.argmax(q[s]))
            s2, r, terminated, truncated, _ = env.step(a)
            done = terminated or truncated
            q[s, a] += 0.1 * (r + (0.0 if done else q[s2].max()) - q[s, a])
            s = s2
    bins = BINS.unravel(np.arange(BINS.n_states))
    uncovered_junction = (bins[:, 3] == int(Place.JUNCTION) + 1) & (bins[:, 2] >= 1)  # >= 4 m, or none
    rule = greedy_e(synthetic_env(), lambda s: int(uncovered_junction[s]))
    learned = greedy_e(synthetic_env(), lambda s: int(np.argmax(q[s])))
    assert learned <= rule + 0.3, (learned, rule)
    assert greedy_e(synthetic_env(), lambda s: 0) > rule + 3  # keeping every marker is far worse


def test_a_dense_reward_needs_steps_that_report_e_so_far():
    with pytest.raises(ValueError, match="reward must be one of"):
        synthetic_env("sparse")
    with pytest.raises(ValueError, match="on_decision"):
        steps = lambda seed: synthetic_steps(SyntheticConfig(), seed)  # noqa: E731
        LandmarkDeploymentEnv(bins=BINS, steps=steps, reward="dense")


def test_same_seed_same_episode_and_failures_truncate():
    env = synthetic_env()
    a = env.reset(seed=3)
    b = env.reset(seed=3)
    assert a[0] == b[0] and a[1]["episode_seed"] == b[1]["episode_seed"]
    env = synthetic_env(p_fail=1.0)
    env.reset(seed=0)
    while True:
        _, reward, terminated, truncated, info = env.step(0)
        if terminated or truncated:
            break
    assert truncated and not terminated and reward == 0.0 and info["failed"]


def test_step_before_reset_is_an_error():
    with pytest.raises(RuntimeError, match="reset"):
        synthetic_env().step(0)


def test_the_simulator_environment_passes_the_checker():
    from lmslam.config import replace
    from lmslam.sim.episode import EpisodeConfig

    short = replace(EpisodeConfig(), **{"sim.battery.capacity_m": 12.0})
    env = gym.make(ENV_ID, environment="manhattan", config=short)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    steps, total = 0, 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(1)  # drop at every decision: 5 decisions
        steps += 1
        total += reward
    assert steps == 5 and info["markers_dropped"] == 5
    assert total == -info["E"] or truncated


def test_the_simulator_pays_dense_rewards_as_the_slam_makes_errors():
    from lmslam.config import replace
    from lmslam.sim.episode import EpisodeConfig, episode_steps
    from lmslam.world import load_environment

    config = replace(EpisodeConfig(), **{"sim.battery.capacity_m": 60.0})
    env = LandmarkDeploymentEnv(environment="manhattan", config=config, reward="dense")
    episode_seed, actions, rewards, info = play(env, 2, lambda n: (n + 1) % 20 == 0)
    result = replay(episode_steps(load_environment("manhattan"), config, episode_seed), actions)
    assert result.E == info["E"] == 3  # seed 2 makes its errors at three different decisions
    np.testing.assert_array_equal(rewards, dense_rewards_from(result))
    assert sum(r < 0 for r in rewards) == 3


def test_actions_other_than_keep_and_drop_are_refused():
    env = synthetic_env()
    env.reset(seed=0)
    for bad in (2, -1, 0.7, "drop", np.array([1])):
        with pytest.raises(ValueError, match=r"action must be 0 \(keep\) or 1 \(drop\)"):
            env.step(bad)
    env.step(np.int64(1))  # numpy integers are actions too


def test_an_episode_that_ends_before_its_first_decision_does_not_show_the_last_ones_state():
    played = []

    def steps(seed, **kwargs):
        played.append(seed)
        if len(played) == 1:
            return synthetic_steps(SyntheticConfig(), seed, **kwargs)
        return iter(())  # ends at once

    env = LandmarkDeploymentEnv(bins=BINS, steps=steps)
    env.reset(seed=1)
    obs = None
    for _ in range(1000):
        obs, _, terminated, truncated, _ = env.step(1)
        if terminated or truncated:
            break
    assert obs != 0  # the first episode ended in another state
    assert env.reset(seed=2)[0] == 0


def test_an_episode_seed_in_the_options_runs_the_toolkits_episode_of_that_seed():
    import pickle

    from lmslam.config import replace
    from lmslam.policy import make_policy
    from lmslam.sim.episode import EpisodeConfig, run_episode
    from lmslam.world import load_environment

    short = replace(EpisodeConfig(), **{"sim.battery.capacity_m": 12.0})
    env = pickle.loads(pickle.dumps(LandmarkDeploymentEnv(environment="manhattan", config=short)))
    for seed in (3, 2**40):
        _, info = env.reset(seed=0, options={"episode_seed": seed})
        assert info["episode_seed"] == seed
        keys = set(info) - {"episode_seed"}
        terminated = truncated = False
        while not (terminated or truncated):
            _, _, terminated, truncated, last = env.step(1)
        expected = run_episode(load_environment("manhattan"), make_policy("always"), short, seed)
        assert last["E"] == expected.E and last["E_unrecognised"] == expected.E_unrecognised
        assert keys <= set(last) and last["episode_seed"] == seed  # the last decision's features, the results
    with pytest.raises(ValueError, match="episode_seed"):
        env.reset(options={"episode_seed": -1})


def test_rgb_array_renders_the_map_and_then_the_last_episode():
    from lmslam.config import replace
    from lmslam.sim.episode import EpisodeConfig

    short = replace(EpisodeConfig(), **{"sim.battery.capacity_m": 12.0})
    env = gym.make(ENV_ID, environment="manhattan", config=short, render_mode="rgb_array")
    check_env(env.unwrapped)
    env.reset(seed=1)
    before = env.render()
    assert before.dtype == np.uint8 and before.ndim == 3 and before.shape[2] == 3
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(1)
    after = env.render()
    assert after.shape == before.shape and not np.array_equal(after, before)  # the paths, features, markers
    import matplotlib.pyplot as plt

    from lmslam.plots.episode import episode_figure

    fig = episode_figure(env.unwrapped.world, env.unwrapped._result)  # what render() drew
    result = env.unwrapped._result
    assert fig.axes[0].get_title() == f"Manhattan: E = {result.E:g}, seed {result.seed}"  # no agent's name
    plt.close(fig)
    assert LandmarkDeploymentEnv(environment="manhattan", config=short).render() is None
    with pytest.raises(ValueError, match="render_mode"):
        LandmarkDeploymentEnv(environment="manhattan", config=short, render_mode="human")


def _finish(env: LandmarkDeploymentEnv, act) -> tuple[list[int], list[float], dict]:
    """Play the episode under way to its end; the observations, rewards and the last info."""
    observations, rewards = [], []
    while True:
        obs, reward, terminated, truncated, info = env.step(int(act(len(rewards))))
        observations.append(int(obs))
        rewards.append(reward)
        if terminated or truncated:
            return observations, rewards, info


def test_a_deep_copy_continues_the_episode_from_the_same_decision():
    """Planners that branch copy the env mid-episode: the copy, driven like the original, gives what the
    original gives; driven otherwise, it leaves the original as it was."""
    import copy

    from lmslam.config import replace
    from lmslam.sim.episode import EpisodeConfig

    config = replace(EpisodeConfig(), **{"sim.battery.capacity_m": 40.0})
    for reward in ("terminal", "dense"):
        env = LandmarkDeploymentEnv(environment="manhattan", config=config, reward=reward)
        env.reset(seed=0, options={"episode_seed": 11})
        for _ in range(6):
            env.step(0)
        twin, other = copy.deepcopy(env), copy.deepcopy(env)
        assert twin.world is env.world  # shared, not copied
        _finish(other, lambda n: 1)  # another future for the second copy
        drop_third = lambda n: n == 2  # noqa: E731
        ours, theirs = _finish(env, drop_third), _finish(twin, drop_third)
        assert ours[:2] == theirs[:2] and ours[2]["E"] == theirs[2]["E"]
        fresh = LandmarkDeploymentEnv(environment="manhattan", config=config, reward=reward)
        fresh.reset(seed=0, options={"episode_seed": 11})
        for _ in range(6):
            fresh.step(0)
        assert _finish(fresh, drop_third)[:2] == ours[:2]
    unstarted = copy.deepcopy(synthetic_env())
    with pytest.raises(RuntimeError, match="reset"):  # a copy before reset is as unstarted as the original
        unstarted.step(0)


def _ends_at_once(E: float, failed: bool = False):  # noqa: ANN202, N803
    """Steps whose episodes end before their first decision with E ``E``."""
    result = SimpleNamespace(E=E, E_unrecognised=0.0, trans_err=0.1, rot_err=0.01, markers_dropped=0,
                             failed=failed, reason="")  # fmt: skip

    def steps(seed, **kwargs):  # noqa: ANN001, ANN003, ANN202
        return result
        yield  # a generator that returns at once

    return steps


def test_an_episode_without_an_e_is_truncated_and_failed():
    env = LandmarkDeploymentEnv(bins=BINS, steps=_ends_at_once(float("nan")))
    env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(0)
    assert truncated and not terminated and reward == 0.0 and info["failed"] is True
    env = LandmarkDeploymentEnv(bins=BINS, steps=_ends_at_once(2.0))
    env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(0)
    assert terminated and not truncated and reward == -2.0 and info["failed"] is False


def test_a_step_after_the_end_needs_a_reset():
    env = LandmarkDeploymentEnv(bins=BINS, steps=_ends_at_once(2.0))
    env.reset(seed=0)
    assert env.step(0)[2]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env = synthetic_env()
    play(env, 0, lambda n: 1)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)


def test_episode_seeds_outside_int64_or_bools_are_refused():
    env = synthetic_env()
    for bad in (2**63, True, 1.0):
        with pytest.raises(ValueError, match=r"'episode_seed'\] must be an integer in \[0, 2\*\*63\)"):
            env.reset(options={"episode_seed": bad})
    assert env.reset(options={"episode_seed": 2**63 - 1})[1]["episode_seed"] == 2**63 - 1


def test_a_copy_of_a_copy_is_at_the_copys_decision():
    import copy

    env = synthetic_env(decisions=25, markers=3)
    env.reset(seed=4)
    for _ in range(3):
        env.step(0)
    twin = copy.deepcopy(env)
    env.step(1)
    env.step(0)  # the original moves on; the twin stays three decisions in
    again = copy.deepcopy(twin)
    drop_second = lambda n: n == 1  # noqa: E731
    ours, theirs = _finish(again, drop_second), _finish(twin, drop_second)
    assert ours[:2] == theirs[:2] and ours[2]["E"] == theirs[2]["E"]


def test_a_copy_of_an_episode_that_ended_before_its_first_decision_ends_it_too():
    import copy

    env = LandmarkDeploymentEnv(bins=BINS, steps=_ends_at_once(3.0))
    env.reset(seed=0)
    twin = copy.deepcopy(env)
    assert twin.step(1)[1:3] == (-3.0, True) and env.step(1)[1:3] == (-3.0, True)


def test_config_and_bins_may_be_the_plain_keys_gym_make_carries_and_a_bad_one_is_named() -> None:
    """gym.make's keyword arguments come from config files as plain data: nested tables or dotted keys both
    give the EpisodeConfig (and the StateBins), and anything else is one clear error before the world is
    built."""
    from lmslam.config import replace
    from lmslam.envs import plain_config
    from lmslam.errors import ConfigError
    from lmslam.sim.episode import EpisodeConfig

    short = replace(EpisodeConfig(), **{"sim.battery.capacity_m": 20.0})
    assert plain_config(EpisodeConfig, {"sim.battery.capacity_m": 20.0}) == short
    assert plain_config(EpisodeConfig, {"sim": {"battery": {"capacity_m": 20.0}}}) == short
    assert plain_config(EpisodeConfig, None) == EpisodeConfig()
    assert plain_config(EpisodeConfig, short) is short
    with pytest.raises(ConfigError, match=r"config key 'sim\.batery': unknown key"):
        gym.make(ENV_ID, config={"sim.batery.capacity_m": 20.0})
    with pytest.raises(ValueError, match=r"config must be a EpisodeConfig object or a mapping of its keys"):
        gym.make(ENV_ID, config=20)
    with pytest.raises(ConfigError, match=r"config key 'bins\.distance': unknown key"):
        gym.make(ENV_ID, bins={"distance": [1.0]})
    env = gym.make(ENV_ID, environment="manhattan-2", config={"sim.battery.capacity_m": 20.0},
                   bins={"distance_edges": [1.0, 3.0, 6.0]})  # fmt: skip
    assert env.unwrapped.bins == StateBins(distance_edges=(1.0, 3.0, 6.0)) and env.observation_space.n == 100
    _, info = env.reset(seed=0)
    while True:
        _, _, terminated, truncated, info = env.step(0)
        if terminated or truncated:
            break
    assert info["markers_dropped"] == 0 and not info["failed"]
    assert env.unwrapped._steps.args[1] == short
