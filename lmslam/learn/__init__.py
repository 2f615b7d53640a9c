"""Learning where to drop markers: actor-critic first-visit Monte Carlo with the Student-t convergence test
(paper Sec. III-D, IV-B..D), on any ``concurrent.futures`` executor, with checkpoints; or, beyond the paper,
with a critic of paired differences (``LearnConfig.critic = "paired"``, ``lmslam.learn.paired``).

    from pathlib import Path
    from lmslam.learn import ActorCritic, LearnConfig, make_executor, runner_for
    config = LearnConfig(environments=("manhattan",))
    with make_executor(workers=2) as ex:  # the checkpoint is one file, rewritten after every batch
        policy = ActorCritic(config, runner_for(config)).run(ex, batch=8, checkpoint=Path("run.ckpt"))
    policy.save("policy.json")
"""

from lmslam.learn.actor_critic import LOG_COLUMNS, ActorCritic, LearnState, SimRunner, runner_for
from lmslam.learn.config import LearnConfig
from lmslam.learn.critic import ConvergenceReport, Critic, DifferenceCritic
from lmslam.learn.executors import dask_executor, episode_seed, make_executor, slots
from lmslam.learn.synthetic import SyntheticConfig, SyntheticRunner

__all__ = [
    "LOG_COLUMNS", "ActorCritic", "ConvergenceReport", "Critic", "DifferenceCritic", "LearnConfig",
    "LearnState", "SimRunner", "SyntheticConfig", "SyntheticRunner", "dask_executor", "episode_seed",
    "make_executor", "runner_for", "slots",
]  # fmt: skip
