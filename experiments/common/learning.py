"""Learning a policy for a driver with ``lmslam.learn.ActorCritic``, in a folder named by the config's
fingerprint: a checkpointed run resumes, a finished one is reused, one given a larger budget continues."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

from experiments.common.environments import check_environments
from lmslam.config import identity, to_dict, toml_dumps
from lmslam.report.common import resolution_note
from lmslam.results import fingerprint, plural


@dataclasses.dataclass(frozen=True)
class Learned:
    """A learned policy and how it was found."""

    policy: Any  # SoftmaxPolicy
    folder: Path
    wall_s: float  # learning wall time, summed over sessions (a resumed run adds up)
    episodes: int
    generations: int
    failures: int
    stop_reason: str
    converged: bool
    improvement: str  # LearnConfig.improvement: "replace" (the paper's) or "accumulate"
    decided: int = 0  # states where the policy has Q-hats for both actions
    resolved: int | None = None  # of those, the ones whose choice is significant (None: file without q_se)
    alpha: float = 0.05  # the level of that test (the learning run's)
    twin_episodes: int = 0  # the paired critic's twins (LearnConfig.critic = "paired"), beside ``episodes``
    #: (states compared, dropping significantly better, keeping) by the critic the budget cut off, if any
    open_critic: tuple[int, int, int] | None = None
    promoted: bool = False  # that critic's converged rows made the policy (LearnConfig.at_budget)

    def phrase(self) -> str:
        """`learning_phrase` of this run."""
        return learning_phrase(self.summary())

    def summary(self) -> dict[str, Any]:
        """What meta.json records of the run; its folder relative to the experiment's (``learn/<tag>-...``),
        so it does not depend on where the results were written."""
        resolution = {} if self.resolved is None else {"resolved": self.resolved, "alpha": self.alpha}
        twins = {"twin_episodes": self.twin_episodes} if self.twin_episodes else {}
        cut: dict[str, Any] = {"promoted_at_budget": True} if self.promoted else {}
        if self.open_critic is not None:
            cut["open_critic"] = dict(zip(("compared", "drop", "keep"), self.open_critic, strict=True))
        return resolution | twins | cut | {
            "folder": Path(self.folder.parent.name, self.folder.name).as_posix(),
            "wall_s": round(self.wall_s, 1),
            "episodes": self.episodes,
            "generations": self.generations,
            "failures": self.failures,
            "stop_reason": self.stop_reason,
            "converged": self.converged,
            "improvement": self.improvement,
            "decided": self.decided,
        }


def learning_phrase(summary: Mapping[str, Any]) -> str:
    """"918 episodes (3 critic generations, stop: policy stable), its choice resolved in ...", for the
    drivers' table.md, from a `Learned.summary`."""
    twins = f" and {summary['twin_episodes']} twins" if summary.get("twin_episodes") else ""
    return (f"{summary['episodes']} episodes{twins} ({plural(summary['generations'], 'critic generation')}, "
            f"stop: {summary['stop_reason']}){resolution_note(summary)}")  # fmt: skip


def learn_folder(root: Path, tag: str, config: Any) -> Path:
    """Where the learning run of ``config`` lives: named by a tag and the fingerprint of the config without
    its budget and what a run cut off there returns (``at_budget``), so a changed config learns anew while
    a larger budget continues the run (see `learn`)."""
    named = {key: value for key, value in identity(config).items() if key != "at_budget"}
    return root / "learn" / f"{tag}-{fingerprint({**named, 'episodes': None})}"


def finished_run(policy_file: Path, config: Any) -> bool:
    """Whether ``policy_file`` holds the finished run of ``config``: not when that run used up a smaller
    budget (`learn` continues it, ending where a run given this budget from the start would; the rule is
    `lmslam.learn.actor_critic.extends`)."""
    from lmslam.learn.actor_critic import BUDGET_USED_UP, extends
    from lmslam.policy.tabular import SoftmaxPolicy

    if not policy_file.is_file():
        return False
    meta = SoftmaxPolicy.load(policy_file).metadata
    done, reason = int(meta.get("episodes", 0)), str(meta.get("stop_reason", ""))
    returned = dict(meta.get("config") or {}).get("at_budget", "actor")
    if reason == BUDGET_USED_UP and returned != config.at_budget:
        return False  # `learn` resumes the checkpoint, which returns the other policy at once
    return not extends(done, reason, config.episodes, policy_file.parent, key="learn.episodes")


def learn(
    folder: Path,
    config: Any,
    executor: Executor,
    workers: int,
    runner: Any = None,
    desc: str = "learn",
    quiet: bool = False,
) -> Learned:
    """Learn a policy with ``lmslam.learn.ActorCritic`` into ``folder`` (policy.json, checkpoint, log.csv,
    learning_curve.png, config.toml), resuming a checkpointed run, continuing one whose budget was smaller and
    reusing a finished one."""
    from lmslam.cli import learn as cli
    from lmslam.files import atomic_write_text
    from lmslam.learn import ActorCritic, runner_for
    from lmslam.learn.actor_critic import BUDGET_USED_UP
    from lmslam.plots.learning import plot_learning_curve, read_log
    from lmslam.policy.tabular import SoftmaxPolicy
    from lmslam.progress import progress
    from lmslam.results import ENVIRONMENTS_FILE, TIMING_FILE, WallClock

    clock = WallClock(folder / TIMING_FILE)
    policy_file = folder / cli.POLICY_FILE
    if runner is None and config.environments != ("synthetic",):  # a data set's runner replays no map
        check_environments(folder / ENVIRONMENTS_FILE, [(e, config.world_seed, config.n_features)
                                                        for e in config.environments])  # fmt: skip
    if not finished_run(policy_file, config):
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_text(folder / cli.CONFIG_FILE, toml_dumps(to_dict(config)))
        runner = runner or runner_for(config)
        ckpt, log = folder / cli.CHECKPOINT_FILE, folder / cli.LOG_FILE
        if ckpt.is_file():
            learner = ActorCritic.resume(ckpt, config, runner, log)
        else:
            log.unlink(missing_ok=True)  # killed before its first checkpoint: start afresh
            learner = ActorCritic(config, runner)
        resumed_at = learner.state.episode
        bar = progress(total=config.episodes, initial=resumed_at, desc=desc, unit="ep", quiet=quiet)

        def on_batch(state: Any) -> None:
            bar.update(state.episode - bar.n)
            bar.set_postfix(
                gen=state.generation,
                conv=f"{state.last_fraction:.0%}",
                E=f"{state.actor_mean_e:.2f}",
                refresh=False,
            )

        try:
            with clock:
                policy = learner.run(executor, max(4 * workers, 1), ckpt, on_batch, log)
        finally:
            bar.close()
        policy.save(policy_file)
    policy = SoftmaxPolicy.load(policy_file)
    meta = policy.metadata
    if (folder / cli.LOG_FILE).is_file():  # drawn on every call: a resume redraws it as the code draws it now
        plot_learning_curve(read_log(folder / cli.LOG_FILE), folder / cli.CURVE_FILE, folder.name,
                            str(meta.get("stop_reason", "")) or None)  # fmt: skip
    resolved, decided = policy.evidence(config.alpha)
    return Learned(
        policy,
        folder,
        clock.seconds,
        int(meta.get("episodes", 0)),
        int(meta.get("generations", 0)),
        int(meta.get("failures", 0)),
        str(meta.get("stop_reason", "")),
        bool(meta.get("converged", False)),
        config.improvement,
        decided,
        resolved,
        config.alpha,
        int(meta.get("twin_episodes", 0)),
        _open_critic(folder / cli.CHECKPOINT_FILE, config.alpha) if meta.get("stop_reason") == BUDGET_USED_UP
        else None,
        bool(meta.get("promoted_at_budget", False)),
    )


def _open_critic(checkpoint: Path, alpha: float) -> tuple[int, int, int] | None:
    """`Critic.preferences` of the critic a run's budget cut off (kept in its last checkpoint)."""
    from lmslam.learn.checkpoint import load_checkpoint
    from lmslam.learn.critic import Critic

    if not checkpoint.is_file():
        return None
    critic = Critic.from_json(load_checkpoint(checkpoint)["state"]["critic"])
    return critic.preferences(alpha) if critic.episodes_ else None


def planned_policy(folder: Path, config: Any) -> Any:
    """The policy learned in ``folder``, or, before it is, the uniform policy of ``config`` as a stand-in
    (for estimates, which only count runs)."""
    from lmslam.cli.learn import POLICY_FILE
    from lmslam.policy.tabular import SoftmaxPolicy

    path = folder / POLICY_FILE
    return SoftmaxPolicy.load(path) if path.is_file() else SoftmaxPolicy.uniform(config.policy)


def learning_config(
    learn: Any, environments: Sequence[str], episode: Any, world_seed: int, n_features: int
) -> Any:
    """The experiment's ``[learn]`` table completed with what the experiment decides: the environments, the
    episode config shared with the evaluation, and the feature layout."""
    from lmslam.config import replace

    return replace(
        learn, environments=tuple(environments), episode=episode, world_seed=world_seed, n_features=n_features
    )
