"""Configuration of a learning run: what to learn on, the critic's convergence test and the stop rules."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lmslam.association import method
from lmslam.config import NEUTRAL_DEFAULT, Seed
from lmslam.errors import ConfigError
from lmslam.learn.synthetic import SyntheticConfig
from lmslam.policy.config import PolicyConfig
from lmslam.sim.episode import EpisodeConfig

#: The environment name that selects the synthetic toy problem instead of the simulator.
SYNTHETIC = "synthetic"
#: How a converged critic changes the actor (see `LearnConfig`).
IMPROVEMENTS = ("replace", "accumulate")
#: What a visited state-action pair is credited with (see `LearnConfig`).
RETURNS = ("episode", "to_go")
#: How the critic estimates the actions' values (see `LearnConfig`).
CRITICS = ("monte_carlo", "paired")
#: What a run whose budget runs out returns (see `LearnConfig`).
AT_BUDGET = ("actor", "promote")


@dataclass(frozen=True)
class LearnConfig:
    """Everything that decides the learned policy (and nothing that only decides how fast it is found:
    workers, scheduler and batch size are arguments of the run, and the result does not depend on them).

    Convergence (Sec. IV-D): a critic has converged when every state-action pair it tests has at least
    ``min_count`` first visits and a Student-t confidence interval (confidence ``1 - alpha``) whose
    half-width is at most ``tolerance`` wrong correspondences. Pairs visited in fewer than
    ``min_fraction`` of the critic's episodes are not tested (0 tests every visited pair, the paper's
    literal rule; situations that rare barely change the expected E but would hold learning up for ever).
    Learning stops when the greedy action of no state changes significantly between two actors for
    ``patience`` generations in a row, when a critic could compare the actions of no state (the next actor
    would repeat this one), at ``max_generations`` actors, or after ``episodes`` episodes.

    Defaults (confidence 95 %, tolerance 1 E, at least 15 visits, pairs seen in >= 10 % of the episodes):
    E varies between manhattan episodes with a standard deviation of about 3.5 (mean about 3), so a pair
    needs n ~ (t sigma / tol)^2 first visits: ~12 at 2 E, ~50 at 1 E. The approaches differ by about one E
    (Fig. 3 here), so 2 E cannot tell them apart: it stopped a manhattan run as "stable" after 454
    episodes with the first actor barely changed. 1 E is the coarsest tolerance that resolves them, and a
    finer one did not pay: 0.5 E (tau 0.25) on manhattan converged in 4698 episodes (12.7 min, 2 workers)
    instead of 918, and its policy's E over the Fig. 3 driver's 200 seeds was 3.15 against 2.93 (paired
    p 0.15): the differences between deployments are smaller than a critic can resolve at any budget here.

    Improvement: ``"replace"`` (the paper's) makes the critic's Q-hat the new actor's. ``"accumulate"``
    adds it to the actor's: pi_k+1 ~ pi_k exp(Q-hat_k / tau), mirror-descent policy iteration, so the
    prior-weighted softmax becomes pi0 exp(sum of the critics' Q-hats / tau). Why: the weighted softmax
    leaves the prior in a state only while that state's Q difference lasts; once an actor takes the better
    action there, the next critic measures a smaller difference and ``"replace"`` hands the state back to
    the prior, undoing the step (measured on Victoria Park: see its config).

    Returns: ``"episode"`` (the paper's: the only reward is -E at the end, so every pair's return is -E)
    or ``"to_go"``: the pair is credited with the part of E made after its first visit
    (``EpisodeResult.E_to_go``), i.e. -E split into rewards at the observations that made it. Both have
    the same total return and, since an action cannot change what came before it, the same differences
    Q(s, drop) - Q(s, keep) in expectation (what the softmax acts on); "to_go" leaves out the noise of the
    errors made before the decision. Measured with the Fig. 3 driver's learning config on manhattan: it
    converged in 1002 episodes (3 generations; "episode": 918), its choice resolved in 2 of 16 states
    (1 of 15), and over the Fig. 3 and replication seeds (200) its policy has E 2.90, against 2.93 for
    the paper's returns (paired p 0.84): the critic's noise is mostly that of the errors still to come.
    A learner can also lose by it: on the synthetic problem, where markers spent early leave later
    junctions uncovered, what is left of E varies more than E and learning took 598 episodes, not 399.

    At the budget (beyond the paper): ``"actor"`` returns the last actor, whatever its critic has found
    (the paper stops only on convergence). ``"promote"`` returns the actor that critic would make if it
    converged now: only the rows whose two actions passed the test change, as at any promotion. It
    changes the returned policy only, not the run, so a larger budget still continues it. Why: on
    Victoria Park (revision 3) 1,000 episodes converged no critic, so "actor" returned the prior (E 182),
    while the rows that had converged made an actor with E 39 (its config says more).

    Critic (beyond the paper): ``"monte_carlo"`` (the paper's) estimates each Q(s, a) from the episodes
    that took ``a`` at the first visit of ``s``. ``"paired"`` runs, beside every episode, a twin per
    visited state with the same seed and the other action there (``lmslam.learn.paired``), and tests the
    paired differences Q(s, drop) - Q(s, keep): ``tolerance`` then bounds the half-width of the
    difference, and an index of the budget ``episodes`` is an episode with its twins (1 + k episodes).
    """

    environments: tuple[str, ...] = ("manhattan",)  # round robin: episode i runs in environments[i % n]
    world_seed: Seed = 0  # seed of each environment's feature layout
    n_features: int = 0  # ambiguous features per environment; 0 = the environment's default
    seed: Seed = 0  # root of the SeedSequence all episode seeds derive from
    episodes: int = 4000  # budget (about 12 minutes of manhattan episodes on two idle cores: 1,409 in 4.1)
    alpha: float = 0.05
    tolerance: float = 1.0
    min_count: int = 15
    min_fraction: float = 0.1
    max_generations: int = 10
    patience: int = 2
    improvement: str = "replace"  # "replace" (the paper's) | "accumulate" (see above)
    returns: str = field(default="episode", metadata=NEUTRAL_DEFAULT)  # "episode" (the paper's) | "to_go"
    critic: str = field(default="monte_carlo", metadata=NEUTRAL_DEFAULT)  # the paper's | "paired" (see above)
    at_budget: str = field(default="actor", metadata=NEUTRAL_DEFAULT)  # the paper's | "promote" (see above)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    synthetic: SyntheticConfig = field(default_factory=SyntheticConfig)  # for environments = ["synthetic"]

    def __post_init__(self) -> None:
        if not self.environments:
            raise ConfigError("environments", "name at least one environment")
        if SYNTHETIC in self.environments and set(self.environments) != {SYNTHETIC}:
            raise ConfigError("environments", f"'{SYNTHETIC}' cannot be mixed with simulated environments")
        checks = {
            "episodes": self.episodes >= 1,
            "alpha": 0.0 < self.alpha < 1.0,
            "tolerance": 0.0 < self.tolerance < math.inf,
            "min_count": self.min_count >= 2,
            "min_fraction": 0.0 <= self.min_fraction < 1.0,
            "max_generations": self.max_generations >= 1,
            "patience": self.patience >= 1,
            "n_features": self.n_features >= 0,
        }
        rules = {
            "episodes": ">= 1", "alpha": "in (0, 1)", "tolerance": "finite and > 0", "min_count": ">= 2",
            "min_fraction": "in [0, 1)", "max_generations": ">= 1", "patience": ">= 1", "n_features": ">= 0",
        }  # fmt: skip
        for key, ok in checks.items():
            if not ok:
                raise ConfigError(key, f"must be {rules[key]}, got {getattr(self, key)!r}")
        if self.improvement not in IMPROVEMENTS:
            raise ConfigError("improvement", f"must be one of {list(IMPROVEMENTS)}, got {self.improvement!r}")
        if self.returns not in RETURNS:
            raise ConfigError("returns", f"must be one of {list(RETURNS)}, got {self.returns!r}")
        if self.critic not in CRITICS:
            raise ConfigError("critic", f"must be one of {list(CRITICS)}, got {self.critic!r}")
        if self.at_budget not in AT_BUDGET:
            raise ConfigError("at_budget", f"must be one of {list(AT_BUDGET)}, got {self.at_budget!r}")
        if self.critic == "paired" and self.returns != "episode":
            raise ConfigError("returns", "the paired critic compares whole episodes: leave it at 'episode'")
        method(self.episode.slam.association, "episode.slam.association")  # here, not in every episode
        # no marker on board is no decision point: the whole budget would run without a state to learn
        markers_key, markers = (
            ("synthetic.markers", self.synthetic.markers)
            if SYNTHETIC in self.environments
            else ("episode.sim.markers", self.episode.sim.markers)
        )
        if markers == 0:
            raise ConfigError(markers_key, "must be >= 1 to learn where to drop them, got 0")
