"""The marker deployment problem as a Gymnasium environment (needs the ``gym`` extra).

``import lmslam.envs`` registers ``lmslam/LandmarkDeployment-v0``::

    import gymnasium as gym
    import lmslam.envs  # noqa: F401
    env = gym.make("lmslam/LandmarkDeployment-v0", environment="manhattan")

* Actions: ``Discrete(2)``, 0 = keep, 1 = drop a marker here.
* Observations: ``Discrete(StateBins.n_states)``, the flat index of the binned state of Sec. IV-C (battery,
  markers left, distance to the nearest deployed marker, place class; see ``lmslam.policy.state``;
  ``env.unwrapped.bins.unravel(obs)`` gives the four bins).
* Reward (``reward=``): ``"terminal"`` (the paper's) is 0 at every decision and -E (Eq. 10) on the step that
  ends the episode. ``"dense"`` (beyond the paper) is minus the E made since the previous step, counted as the
  SLAM goes (``lmslam.metrics.ErrorTally``), so that a step's reward is what was made after its action and
  before the next decision; the first step's also carries what was made before the first decision, which no
  action changes. Both sum to -E over an episode.
* ``terminated`` when the episode ends: the battery is empty, or the last marker is dropped (nothing is
  left to decide; the rest of the episode runs inside that final ``step``). ``truncated`` when the SLAM
  back end failed: the episode has no E, the reward is 0 (dense rewards already paid stand) and
  ``info["failed"]`` is True.

* ``reset(seed=S)`` seeds the env's generator, which draws each episode's seed (``info["episode_seed"]``);
  ``reset(options={"episode_seed": N})`` runs episode N itself, the one ``lmslam.sim.episode.run_episode``
  and ``lmslam simulate`` run for that seed, so a learner's episodes can be paired with the toolkit's.
* ``render_mode="rgb_array"``: ``render()`` draws the last episode that ended (map, true and estimated
  paths, features, markers; the map alone before one has), as an (H, W, 3) array.
* ``info`` at every step: the state's four features (at the end, the last decision's), and at the end also
  the episode seed, E, E_unrecognised, the pose errors, markers_dropped, failed and reason.
* ``copy.deepcopy(env)`` mid-episode continues the episode from the same decision point, for planners that
  branch (tree search, counterfactual rollouts): the copy replays the episode's seed and actions so far.

Each ``step`` runs the simulator up to the next decision point (``lmslam.sim.episode.episode_steps``).
"""

from __future__ import annotations

import copy
import functools
import inspect
from collections.abc import Callable, Generator, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lmslam.policy.state import StateBins
from lmslam.sim.interfaces import DecisionState, EpisodeResult

ENV_ID = "lmslam/LandmarkDeployment-v0"

Steps = Callable[..., Generator[DecisionState, bool, EpisodeResult]]
REWARDS = ("terminal", "dense")


def plain_config(cls: type, value: Any, prefix: str = "") -> Any:
    """``value`` as a ``cls`` config: one already, None (the defaults), or a mapping of its keys, nested
    tables or dotted as ``--set`` takes them (``{"sim.battery.capacity_m": 40.0}``), the plain data that
    ``gym.make``'s keyword arguments carry from a config file; a bad key is a ConfigError naming it (under
    ``prefix``)."""
    from lmslam.config import from_dict, set_dotted

    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        what = prefix or "config"
        raise ValueError(f"{what} must be a {cls.__name__} object or a mapping of its keys, got {value!r}")
    data: dict[str, Any] = {}
    for key, item in value.items():
        set_dotted(data, str(key), item)
    return from_dict(cls, data, prefix)


class LandmarkDeploymentEnv(gym.Env[np.int64, np.int64]):
    """One simulated episode per Gymnasium episode; the agent decides at every decision point.

    ``environment`` is a name or ROS map YAML for ``lmslam.world.load_environment`` (``world_seed`` and
    ``n_features`` pick its feature layout; 0 features = the environment's default), ``config`` an
    ``EpisodeConfig`` or a mapping of its keys (`plain_config`), ``bins`` a ``StateBins`` or its keys.
    ``steps`` replaces the simulator with any episode generator of the same protocol (seed -> generator). For
    quick experiments, the synthetic toy problem of ``lmslam.learn.synthetic`` (its ``synthetic_steps`` takes
    its config first, so it needs ``functools.partial``)::

        from functools import partial
        from lmslam.learn.synthetic import SyntheticConfig, synthetic_steps
        steps = partial(synthetic_steps, SyntheticConfig(decisions=20))
        env = gym.make("lmslam/LandmarkDeployment-v0", steps=steps)
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 4}  # a frame per episode, say

    def __init__(
        self,
        environment: str = "manhattan",
        config: Any = None,
        bins: StateBins | Mapping[str, Any] | None = None,
        world_seed: int = 0,
        n_features: int = 0,
        steps: Steps | None = None,
        reward: str = "terminal",
        render_mode: str | None = None,
    ) -> None:
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got "
                             f"{render_mode!r}")  # fmt: skip
        self.render_mode = render_mode
        reports_errors = steps is None or "on_decision" in inspect.signature(steps).parameters
        if reward == "dense" and not reports_errors:
            raise ValueError("reward='dense' needs steps that take on_decision= (see episode_steps)")
        self.reward = reward
        self.bins: StateBins = plain_config(StateBins, bins, "bins")
        self.observation_space = spaces.Discrete(self.bins.n_states)
        self.action_space = spaces.Discrete(2)
        self.world = None
        if steps is None:
            from lmslam.sim.episode import EpisodeConfig, episode_steps
            from lmslam.world import load_environment

            episode = plain_config(EpisodeConfig, config)  # a bad key fails before the world is built
            self.world = load_environment(environment, seed=world_seed, n_features=n_features or None)
            steps = functools.partial(episode_steps, self.world, episode)  # picklable
        self._steps = steps
        self._result: EpisodeResult | None = None  # the last episode that ended, for render()
        self._episode: Generator[DecisionState, bool, EpisodeResult] | None = None
        self._ended: EpisodeResult | None = None  # an episode that ended before its first decision
        self._last = np.int64(0)  # the last observation, repeated as the terminal one
        self._info: dict[str, Any] = {}  # and its features
        self._episode_seed = 0
        self._actions: list[bool] = []  # taken in this episode so far (a deep copy replays them)
        self._made = 0.0  # E made up to the latest decision point (dense rewards)
        self._rewarded = 0.0  # E already paid out as rewards

    def _observe(self, state: DecisionState) -> tuple[np.int64, dict[str, Any]]:
        info = {"battery": state.battery, "markers_left": state.markers_left,
                "nearest_marker_m": state.nearest_marker_m, "place": state.place}  # fmt: skip
        self._last = np.int64(self.bins.index(state))
        self._info = info
        return self._last, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.int64, dict[str, Any]]:
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(0, 2**63 - 1))
        chosen = (options or {}).get("episode_seed")
        if chosen is not None:
            integer = isinstance(chosen, int | np.integer) and not isinstance(chosen, bool)
            if not integer or not 0 <= chosen < 2**63:
                raise ValueError(f"options['episode_seed'] must be an integer in [0, 2**63), got {chosen!r}")
            episode_seed = int(chosen)
        self._episode_seed = episode_seed
        self._made = self._rewarded = 0.0
        self._actions = []
        self._episode = self._start(episode_seed)
        self._ended = None
        self._last, self._info = np.int64(0), {}  # not the previous episode's, should this one end at once
        try:
            obs, info = self._observe(next(self._episode))
        except StopIteration as stop:
            self._ended = stop.value
            obs, info = self._last, {}
        info["episode_seed"] = episode_seed
        return obs, info

    def _start(self, episode_seed: int) -> Generator[DecisionState, bool, EpisodeResult]:
        if self.reward == "dense":
            return self._steps(episode_seed, on_decision=self._record)
        return self._steps(episode_seed)

    def __deepcopy__(self, memo: dict[int, Any]) -> LandmarkDeploymentEnv:
        """A copy at the same point of the same episode. A generator cannot be copied, so the copy runs the
        episode's seed and actions again (the simulator is deterministic in them); the world, bins and
        steps, which nothing changes, are shared."""
        clone = copy.copy(self)
        memo[id(self)] = clone
        clone._np_random = copy.deepcopy(self._np_random, memo)
        clone._info, clone._actions = dict(self._info), list(self._actions)
        if self._episode is not None and self._ended is None:
            clone._episode = clone._start(self._episode_seed)
            next(clone._episode)
            for action in self._actions:
                clone._episode.send(action)
        return clone

    def _record(self, made: float) -> None:
        self._made = made

    def _pay(self, made: float) -> float:
        """The dense reward for E ``made`` so far: minus what was made since the last one paid."""
        reward, self._rewarded = self._rewarded - made, made
        return reward

    def step(self, action: Any) -> tuple[np.int64, float, bool, bool, dict[str, Any]]:
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0 (keep) or 1 (drop), got {action!r}")
        result = self._ended
        if result is None:
            self._actions.append(bool(int(action)))
            try:
                obs, info = self._observe(self._episode.send(self._actions[-1]))
                return obs, self._pay(self._made) if self.reward == "dense" else 0.0, False, False, info
            except StopIteration as stop:
                result = stop.value
        self._episode = None
        self._result = result
        info = {**self._info, "episode_seed": self._episode_seed, "E": result.E,
                "E_unrecognised": result.E_unrecognised,
                "trans_err": result.trans_err, "rot_err": result.rot_err,
                "markers_dropped": result.markers_dropped, "failed": result.failed,
                "reason": result.reason}  # fmt: skip
        if result.failed or not np.isfinite(result.E):
            info["failed"] = True
            return self._last, 0.0, False, True, info
        if self.reward == "dense":
            return self._last, self._pay(float(result.E)), True, False, info
        return self._last, -float(result.E), True, False, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """The last episode that ended, drawn (``render_mode="rgb_array"``); None without a render mode."""
        if self.render_mode is None:
            return None
        if self.world is None:
            raise RuntimeError("render() draws the simulator's episodes; these steps come from elsewhere")
        from lmslam.plots.episode import episode_figure, figure_pixels

        return figure_pixels(episode_figure(self.world, self._result))


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="lmslam.envs:LandmarkDeploymentEnv")
