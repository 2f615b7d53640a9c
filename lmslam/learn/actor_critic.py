"""Actor-critic first-visit Monte Carlo learning of the deployment policy (Sec. III-D, IV-B, IV-D).

The actor is a fixed ``SoftmaxPolicy``; the critic collects episodes that follow it. The only reward is
-E at the episode's end (Eq. 10), so the return of every state-action pair an episode visits is -E; the
critic folds in each pair's first visit. After every episode the convergence test runs (``Critic.test``);
once it passes, the critic's Q-hat becomes the new actor (Eq. 6; or is added to the actor's, see
``LearnConfig.improvement``) and a fresh critic starts.

Episodes run in batches on an executor. Episode ``i`` always gets ``episode_seed(seed, i)`` and
environment ``environments[i % n]``, and results are folded in index order; when a critic converges in the
middle of a batch, the rest of that batch (run by the old actor) is thrown away and those indices run again
under the new actor. So the learned policy depends only on the config, never on workers, executor or batch
size. Failed episodes (SLAM failures) use up their index and are logged, but never enter the statistics.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from lmslam.config import differences, from_dict, identity, to_dict
from lmslam.errors import ConfigError, DataFormatError, LmslamError
from lmslam.learn import paired
from lmslam.learn.checkpoint import append_rows, load_checkpoint, save_checkpoint, truncate_rows
from lmslam.learn.config import SYNTHETIC, LearnConfig
from lmslam.learn.critic import ActionEstimates, Critic, DifferenceCritic
from lmslam.learn.executors import SerialExecutor, episode_seed
from lmslam.learn.synthetic import SyntheticRunner
from lmslam.policy.state import StateBins
from lmslam.policy.tabular import SoftmaxPolicy
from lmslam.sim.episode import EpisodeConfig
from lmslam.sim.interfaces import DECISION_COLUMNS, EpisodeResult, Policy

_MARKERS = DECISION_COLUMNS.index("markers_left")
_DROP = DECISION_COLUMNS.index("drop")

#: The stop reason of a run that ran out of episodes (the one a larger budget can continue).
BUDGET_USED_UP = "episode budget used up"
#: The stop reason of a run whose critic could compare the two actions of no state: the next actor would be
#: the current one again, and a fresh critic of it would be stuck the same way (typically an actor that has
#: all but stopped exploring: tau small against the differences of Q-hat).
NOTHING_TO_COMPARE = "no state had converged estimates of both actions"


def extends(episodes_run: int, reason: str, budget: int, where: Path, key: str = "episodes") -> bool:
    """Whether a run that stopped after ``episodes_run`` episodes for ``reason`` goes on under ``budget``:
    only one that used up a smaller budget. A budget below the episodes run is an error (config ``key``):
    that run cannot be cut back to what the smaller budget would have learned."""
    if budget < episodes_run:
        raise ConfigError(
            key, f"budget {budget} is below the {episodes_run} episodes run in {where}; learn anew elsewhere"
        )
    return reason == BUDGET_USED_UP and budget > episodes_run


#: Columns of the per-episode learning log (log.csv).
LOG_COLUMNS = (
    "episode", "generation", "environment", "seed", "failed", "E", "trans_err", "rot_err", "markers_dropped",
    "critic_episodes", "tested", "fraction_converged", "actor_mean_E", "failures", "reason", "wall_s",
)  # fmt: skip
_LOG_TYPES = (int, int, str, int, int, float, float, float, int, int, int, float, float, int, str, float)


class Runner(Protocol):
    """Runs one episode of ``policy`` in the named environment with ``seed``; picklable."""

    def __call__(self, environment: str, policy: Policy, seed: int) -> EpisodeResult: ...


@dataclass(frozen=True)
class SimRunner:
    """Runs simulated episodes (``lmslam.sim.episode.run_episode``); environments load once per worker
    process through the world's cache, so tasks carry only names."""

    episode: EpisodeConfig
    world_seed: int = 0
    n_features: int = 0  # 0 = the environment's default

    def __call__(self, environment: str, policy: Policy, seed: int) -> EpisodeResult:
        from lmslam.sim.episode import run_episode
        from lmslam.world import load_environment

        world = load_environment(environment, seed=self.world_seed, n_features=self.n_features or None)
        return run_episode(world, policy, self.episode, seed)


def runner_for(config: LearnConfig) -> Runner:
    """The runner a config asks for: the simulator, or the synthetic toy problem."""
    if config.environments == (SYNTHETIC,):
        return SyntheticRunner(config.synthetic)
    return SimRunner(config.episode, config.world_seed, config.n_features)


@dataclass(frozen=True)
class Outcome:
    """The part of an EpisodeResult the learner needs (small, so it travels back from workers cheaply)."""

    failed: bool
    reason: str
    E: float
    trans_err: float
    rot_err: float
    markers_dropped: int
    wall_s: float
    decisions: np.ndarray
    E_to_go: np.ndarray | None = None  # EpisodeResult.E_to_go, for returns = "to_go"
    # critic = "paired": the states whose twins ran and their samples of Q(s, drop) - Q(s, keep)
    pair_states: np.ndarray | None = None
    pair_diffs: np.ndarray | None = None
    twins_failed: int = 0
    #: Why it failed where the config was at fault (a route the map refuses, say): raised as itself when every
    #: episode fails so, naming its key, rather than as a failure's reason
    config_error: ConfigError | None = None


def run_task(runner: Runner, environment: str, policy: Policy, seed: int) -> Outcome:
    """Worker entry point. Any exception inside an episode becomes a failed outcome: one bad episode
    must not end a learning run of thousands."""
    start = time.perf_counter()
    try:
        r = runner(environment, policy, seed)
    except Exception as err:  # noqa: BLE001 - logged as the failure's reason
        return Outcome(True, f"{type(err).__name__}: {err}", float("nan"), float("nan"), float("nan"), 0,
                       time.perf_counter() - start, np.zeros((0, len(DECISION_COLUMNS))),
                       config_error=err if isinstance(err, ConfigError) else None)  # fmt: skip
    failed = bool(r.failed) or not np.isfinite(r.E)
    reason = r.reason or ("E is not finite" if failed else "")
    return Outcome(failed, reason, float(r.E), float(r.trans_err), float(r.rot_err), int(r.markers_dropped),
                   float(r.wall_s), np.asarray(r.decisions, dtype=float), r.E_to_go)  # fmt: skip


def run_paired_task(runner: Runner, environment: str, policy: Policy, seed: int, bins: StateBins) -> Outcome:
    """Worker entry point of the paired critic: episode ``seed`` of ``policy``, then one twin per state it
    visits (``lmslam.learn.paired``). A twin that fails gives no sample and is counted."""
    out = run_task(runner, environment, policy, seed)
    if out.failed:
        return out
    states, rows = paired.first_visits(out.decisions, bins)
    keep = np.ones(len(states), dtype=bool)
    diffs = np.zeros(len(states))
    wall = out.wall_s
    for i, (row, drop) in enumerate(zip(rows, paired.twin_actions(out.decisions, rows), strict=True)):
        twin = run_task(runner, environment, paired.ForcedAt(policy, int(row), bool(drop)), seed)
        keep[i] = not twin.failed
        diffs[i] = paired.difference(out.E, twin.E, not drop) if keep[i] else np.nan
        wall += twin.wall_s
    return dataclasses.replace(out, wall_s=wall, pair_states=states[keep], pair_diffs=diffs[keep],
                               twins_failed=int((~keep).sum()))  # fmt: skip


def _is_count(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int) and value >= 0


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float)


#: LearnState's scalar and list fields in a checkpoint: what each must be, and that said in words.
_STATE_FIELDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    **dict.fromkeys(("episode", "generation", "stable", "failures", "wasted", "twins"),
                    (_is_count, "an integer >= 0")),
    "e_sum": (_is_number, "a number"),
    "last_fraction": (_is_number, "a number"),
    "done": (lambda v: isinstance(v, bool), "true or false"),
    "reason": (lambda v: isinstance(v, str), "a string"),
    "history": (lambda v: isinstance(v, list) and all(isinstance(h, dict) for h in v), "a list of objects"),
}  # fmt: skip


@dataclass
class LearnState:
    """Everything a learning run has found so far; what a checkpoint holds."""

    actor: SoftmaxPolicy
    critic: Critic
    episode: int = 0  # next episode index (= episodes used so far, failed ones included)
    generation: int = 0  # index of the current actor; 0 is the prior
    stable: int = 0  # consecutive generation changes without a significant change of the greedy policy
    failures: int = 0
    wasted: int = 0  # episodes put in flight, then thrown away (their actor was replaced meanwhile)
    twins: int = 0  # critic = "paired": twin episodes run beside the folded ones (failed ones included)
    e_sum: float = 0.0  # sum of E over the current critic's episodes
    done: bool = False
    reason: str = ""
    last_fraction: float = 0.0
    rows: list[list[Any]] = field(default_factory=list)  # the log (kept in log.csv, not in checkpoints)
    history: list[dict[str, Any]] = field(default_factory=list)  # one summary per finished critic

    @property
    def actor_mean_e(self) -> float:
        """Mean E of the current actor so far (the previous critic's when this one has no episode yet)."""
        if self.critic.episodes_:
            return self.e_sum / self.critic.episodes_
        return float(self.history[-1]["mean_E"]) if self.history else float("nan")

    def to_json(self) -> dict[str, Any]:
        return {
            "actor": self.actor.to_json(),
            "critic": self.critic.to_json(),
            **{k: getattr(self, k) for k in ("episode", "generation", "stable", "failures", "wasted", "twins",
                                              "e_sum", "done", "reason", "last_fraction", "history")},
        }  # fmt: skip

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> LearnState:
        """The state ``to_json`` wrote; a value of the wrong kind is a ValueError naming its key (from a
        hand-edited checkpoint it failed later, in numpy's seeding or the loop, with a traceback)."""
        fields = {k: data[k] for k in _STATE_FIELDS if k != "twins"}
        fields["twins"] = data.get("twins", 0)  # absent from checkpoints of before the paired critic
        for key, (valid, what) in _STATE_FIELDS.items():
            if not valid(fields[key]):
                raise ValueError(f"'{key}' must be {what}, got {fields[key]!r}")
        return cls(
            actor=SoftmaxPolicy.from_json(data["actor"], "checkpoint actor"),
            critic=Critic.from_json(data["critic"]),
            **fields,
        )


def _log_row(log: Path, line: int, row: list[str]) -> list[Any]:
    """A row of the learning log in the types the loop wrote; a value that does not parse (a hand-edited
    log) is one error naming the file, line and column."""
    values = []
    for column, kind, text in zip(LOG_COLUMNS, _LOG_TYPES, row, strict=True):
        try:
            values.append(kind(text))
        except ValueError:
            what = "an integer" if kind is int else "a number"
            why = f"damaged learning log: {column} {text!r} is not {what}"
            raise DataFormatError(log, line, why) from None
    return values


def checkpointed_config(path: Path, data: dict[str, Any]) -> dict[str, Any]:
    """The config of the checkpoint ``data`` read from ``path``, through today's LearnConfig (a key added
    since the checkpoint takes its default); a bad value in it is the checkpoint's error, not the
    command line's, so it names the file."""
    try:
        return to_dict(from_dict(LearnConfig, dict(data["config"])))
    except ConfigError as err:
        raise DataFormatError(path, None, f"the checkpointed config: {err}") from None


class ActorCritic:
    """The learning loop. ``run`` drives it to the end; ``learn_batch`` advances it by one batch."""

    def __init__(self, config: LearnConfig, runner: Runner, state: LearnState | None = None) -> None:
        self.config = config
        self.runner = runner
        self.state = state or LearnState(SoftmaxPolicy.uniform(config.policy), self._new_critic())
        self._logged = len(self.state.rows)  # rows already in the log file
        self._pending: dict[int, Future[Outcome]] = {}  # episodes in flight by index (`learn_batch`)
        self._first: Outcome | None = None  # episode 0's, this session: why, when every one fails

    # -- checkpoints ---------------------------------------------------------------------------------
    def save(self, path: Path, log: Path | None = None) -> Path:
        """Checkpoint the run at ``path``, after appending the new log rows to ``log``."""
        if log is not None:
            append_rows(log, LOG_COLUMNS, self.state.rows[self._logged :])
            self._logged = len(self.state.rows)
        return save_checkpoint(path, {"config": to_dict(self.config), "state": self.state.to_json()})

    @classmethod
    def resume(cls, path: Path, config: LearnConfig, runner: Runner, log: Path | None = None) -> ActorCritic:
        """Continue the run checkpointed at ``path``; its ``log`` is cut back to the checkpointed episodes.

        ``config`` must equal the checkpointed one except for the budget ``episodes``, which may grow: a
        run that used up its budget then goes on, and ends exactly as a run given the larger budget from
        the start would (episode seeds depend on the index only); and ``at_budget``, which decides only
        what a run cut off there returns."""
        data = load_checkpoint(path)
        stored = checkpointed_config(path, data)
        wanted = to_dict(config)
        stored["episodes"], stored["at_budget"] = wanted["episodes"], wanted["at_budget"]
        if stored != wanted:  # the first key that differs is named as the key, every one in the message
            diff = differences(stored, wanted)
            changes = "; ".join(f"{key} {was!r} -> {now!r}" for key, was, now in diff)
            why = f"differs from the checkpointed run in {path}: {changes} (learn anew in another --out)"
            raise ConfigError(diff[0][0] if diff else "config", why)
        try:
            state = LearnState.from_json(data["state"])
        except KeyError as err:
            raise DataFormatError(path, None, f"damaged checkpoint: no key {err}") from None
        except (TypeError, ValueError) as err:
            raise DataFormatError(path, None, f"damaged checkpoint: {err}") from None
        if extends(state.episode, state.reason, config.episodes, path):
            state.done, state.reason = False, ""
        if log is not None:
            rows = truncate_rows(log, LOG_COLUMNS, state.episode)
            state.rows = [_log_row(log, line, row) for line, row in enumerate(rows, start=2)]
        return cls(config, runner, state)

    # -- the loop ------------------------------------------------------------------------------------
    def run(
        self,
        executor: Executor,
        batch: int,
        checkpoint: Path | None = None,
        on_batch: Callable[[LearnState], None] | None = None,
        log: Path | None = None,
    ) -> SoftmaxPolicy:
        """Learn until a stop rule fires; checkpoint (and extend ``log``) after every batch. Returns the
        final actor."""
        while not self.state.done:
            self.learn_batch(executor, batch)
            if checkpoint is not None:
                self.save(checkpoint, log)
            if on_batch is not None:
                on_batch(self.state)
        return self.final_policy()

    def learn_batch(self, executor: Executor, batch: int) -> None:
        """Fold the next ``batch`` episodes of the current actor in, in index order.

        Up to ``batch`` further episodes stay in flight meanwhile, so that the workers do not wait for the
        fold, the convergence test or the checkpoint. A critic that becomes the actor throws away those of
        its predecessor (``LearnState.wasted``): every episode still runs with the actor that the episodes
        before it left, so the policy does not depend on the batch or the workers."""
        st, cfg = self.state, self.config
        size = max(batch, 1)
        ahead = 0 if isinstance(executor, SerialExecutor) else size  # it runs a task at submission
        end = min(st.episode + size, cfg.episodes)
        self._submit(executor, end + ahead)
        while st.episode < end:
            out = self._pending.pop(st.episode).result()
            if st.episode == 0:
                self._first = out
            if self._fold(st.episode, out):
                self._discard()
                break
        if st.failures == st.episode and st.episode >= size:
            self._discard()
            all_failed = f"all of the first {st.episode} episodes failed"
            if self._first is not None and self._first.config_error is not None:
                err = self._first.config_error  # as itself, for the command line to say where it was set
                raise ConfigError(err.key, f"{all_failed}: {err.why}")
            first_reason = st.rows[0][LOG_COLUMNS.index("reason")]
            raise LmslamError(f"{all_failed}; the first: {first_reason}")
        if st.episode >= cfg.episodes and not st.done:
            st.done, st.reason = True, BUDGET_USED_UP
        if st.done:
            self._discard()
        else:
            self._submit(executor, st.episode + ahead)

    def _submit(self, executor: Executor, stop: int) -> None:
        """Put the episodes from the next one to ``stop`` (at most the budget) in flight with the current
        actor, where they are not already."""
        st, cfg = self.state, self.config
        envs = cfg.environments
        for i in range(st.episode, min(stop, cfg.episodes)):
            if i not in self._pending:
                task = (self.runner, envs[i % len(envs)], st.actor, episode_seed(cfg.seed, i))
                if cfg.critic == "paired":
                    self._pending[i] = executor.submit(run_paired_task, *task, cfg.policy.bins)
                else:
                    self._pending[i] = executor.submit(run_task, *task)

    def _discard(self) -> None:
        """Cancel the episodes in flight (run with an actor that is no longer current, or not needed)."""
        for future in self._pending.values():
            future.cancel()
        self.state.wasted += len(self._pending)
        self._pending.clear()

    def _fold(self, index: int, out: Outcome) -> bool:
        """Fold episode ``index`` into the critic; True when the critic converged and became the actor."""
        st, cfg = self.state, self.config
        st.episode = index + 1
        promoted = False
        if out.failed:
            st.failures += 1
        elif out.pair_states is not None and out.pair_diffs is not None:
            st.critic.update(out.pair_states, np.zeros(len(out.pair_states), dtype=np.int64), out.pair_diffs)
            st.twins += len(out.pair_states) + out.twins_failed
            st.e_sum += out.E
        else:
            choice = out.decisions[:, _MARKERS] > 0  # no choice without markers: not learned
            rows = out.decisions[choice]
            states = cfg.policy.bins.index_rows(rows)
            st.critic.update(states, rows[:, _DROP].astype(np.int64), -self._returns(out)[choice])
            st.e_sum += out.E
        report = st.critic.test(cfg.alpha, cfg.tolerance, cfg.min_count, cfg.min_fraction)
        st.last_fraction = report.fraction
        envs = cfg.environments
        st.rows.append([
            index, st.generation, envs[index % len(envs)], episode_seed(cfg.seed, index), int(out.failed),
            out.E, out.trans_err, out.rot_err, out.markers_dropped, st.critic.episodes_, report.tested,
            report.fraction, st.actor_mean_e, st.failures, out.reason, out.wall_s,
        ])  # fmt: skip
        if report.converged and not out.failed:
            self._promote(report.tested)
            promoted = True
        return promoted

    def _returns(self, out: Outcome) -> np.ndarray:
        """E, or what was left of it (``returns = "to_go"``), at each decision row of ``out``."""
        if self.config.returns == "episode":
            return np.full(len(out.decisions), out.E)
        if out.E_to_go is None:
            raise ConfigError("returns", "'to_go' needs episodes that report E_to_go (this runner's do not)")
        return np.asarray(out.E_to_go, dtype=float)

    def _promote(self, tested: int) -> None:
        """The critic becomes the actor; a new critic starts; the stop rules are checked."""
        st, cfg = self.state, self.config
        critic, old = st.critic, st.actor
        new, updated, est = self._improved()
        significant = np.abs(est.q[:, 1] - est.q[:, 0]) > est.difference_half_width
        comparable = updated[:, 0] & np.all(old.converged, axis=1)
        changed = comparable & significant & (new.greedy() != old.greedy())
        stable = bool(comparable.any()) and not changed.any()
        st.stable = st.stable + 1 if stable else 0
        resolved, decided = new.evidence(cfg.alpha)
        st.history.append({
            "generation": st.generation, "episodes": critic.episodes_, "ended_at": st.episode,
            "mean_E": st.e_sum / critic.episodes_, "tested": tested, "updated": int(updated.sum()),
            "comparable": int(comparable.sum()), "changed": int(changed.sum()), "decided": decided,
            **({} if resolved is None else {"resolved": resolved}),  # unknown for a run from before q_se
        })  # fmt: skip
        st.generation += 1
        st.actor = new
        st.critic = self._new_critic()
        st.e_sum = 0.0
        if st.stable >= cfg.patience:
            st.done, st.reason = True, "policy stable"
        elif not updated.any():
            st.done, st.reason = True, NOTHING_TO_COMPARE
        elif st.generation >= cfg.max_generations:
            st.done, st.reason = True, "max generations"

    def _improved(self) -> tuple[SoftmaxPolicy, np.ndarray, ActionEstimates]:
        """The actor the current critic makes, the (n_states, 1) rows it changes, and the critic's estimates.
        A state changes its choice only on converged evidence for both actions; elsewhere (rare
        situations, or an action the actor has all but stopped taking) the old actor's row stays."""
        st, cfg = self.state, self.config
        old = st.actor
        est = st.critic.estimates(cfg.alpha, cfg.tolerance, cfg.min_count)
        updated = np.all(est.converged, axis=1)[:, None]
        # "accumulate": added to the actor's Q (rows the actor has no Q for start from this critic's), so
        # the standard errors add in quadrature
        accumulate = cfg.improvement == "accumulate"
        q_new = np.nan_to_num(old.q) + est.q if accumulate else est.q
        q = np.where(updated, q_new, old.q)
        q_se = None  # unknown for an actor resumed from before standard errors were recorded
        if old.q_se is not None:
            se_new = np.sqrt(np.nan_to_num(old.q_se) ** 2 + est.se**2) if accumulate else est.se
            q_se = np.where(updated, se_new, old.q_se)
        counts = np.where(updated, est.counts, old.counts)
        new = SoftmaxPolicy(cfg.policy.bins, q, cfg.policy.tau, cfg.policy.prior_drop, counts,
                            np.where(updated, est.converged, old.converged), q_se=q_se)  # fmt: skip
        return new, updated, est

    def _new_critic(self) -> Critic:
        n = self.config.policy.bins.n_states
        return DifferenceCritic(n) if self.config.critic == "paired" else Critic(n, 2)

    def final_policy(self) -> SoftmaxPolicy:
        """The current actor with the run's metadata (all of it reproducible: no times, no hosts); at the
        budget with ``at_budget = "promote"``, the actor its open critic makes (the state stays as it is)."""
        st, cfg = self.state, self.config
        promoted = cfg.at_budget == "promote" and st.reason == BUDGET_USED_UP and st.critic.episodes_ > 0
        meta = {
            "environments": list(cfg.environments),
            "episodes": st.episode,
            "failures": st.failures,
            **({"twin_episodes": st.twins} if cfg.critic == "paired" else {}),
            "generations": st.generation,
            "stop_reason": st.reason,
            "converged": st.reason == "policy stable",
            "history": st.history,
            "config": identity(cfg),  # without new options at their neutral defaults, as fingerprints
            **({"promoted_at_budget": True} if promoted else {}),
        }
        a = self._improved()[0] if promoted else st.actor
        return SoftmaxPolicy(a.bins, a.q, a.tau, a.prior_drop, a.counts, a.converged, meta, a.q_se)

