"""The config tables the drivers share: what is evaluated (`Evaluation`), on which second seed set
(`Replication`), under which robust back end (`RobustVariant`), which rules the search tries (`RuleSearch`),
and the per-episode cost the estimate assumes (`Timing`). Each checks itself, naming the key it rejects."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from lmslam.association import method
from lmslam.config import Seed, check_number
from lmslam.errors import ConfigError
from lmslam.plugins import is_spec, load
from lmslam.policy.place import PlaceParams, PlacePolicy
from lmslam.report.common import LABELS as APPROACH_LABELS
from lmslam.report.common import approach_label, association_label
from lmslam.world.types import Place

#: The paired critic's policy: a column of the tables (`lmslam.report.common.LABELS`) that the Fig. 3 driver
#: learns and evaluates by itself, not an approach a config can name.
PAIRED = "paired"
#: The approaches an evaluation may name by label: every column of the tables but the paired critic's.
APPROACHES = tuple(a for a in APPROACH_LABELS if a != PAIRED)
#: Why a learning driver learned nothing (its table.md and meta.json say it).
NOT_LEARNED = "'ours' is not among evaluation.approaches"


def _each_once(names: Sequence[str], label: Callable[[str], str], key: str) -> None:
    """Each name once, and no two under one label: the runs are told apart by name and the tables by label,
    so a repeat would run its seeds twice, and a shared label (two plug-ins' `short_name`) would show two
    approaches as one."""
    seen: dict[str, str] = {}
    for name in names:
        if name in seen.values():
            raise ConfigError(key, f"names {name!r} twice")
        other = seen.setdefault(label(name), name)
        if other != name:
            raise ConfigError(
                key, f"{other!r} and {name!r} would both be {label(name)!r} in the tables: rename one of them"
            )


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Which approaches are evaluated, over how many seeds, with which association front ends. The first
    association is the paper's (NN); the others are the extra columns (beyond the paper), evaluated with
    the same policies over ``variant_runs`` seeds (0 = ``runs``)."""

    runs: int = 100
    seed: Seed = 2013  # root of the evaluation seeds (the learners use other roots)
    approaches: tuple[str, ...] = APPROACHES
    associations: tuple[str, ...] = ("nn", "jcbb")
    variant_runs: int = 0

    def __post_init__(self) -> None:
        from lmslam.sim.episode import MAX_RUNS

        if not 1 <= self.runs <= MAX_RUNS:  # other tables' runs meet run_seeds' own limit, without their key
            raise ConfigError("evaluation.runs", f"must be in 1..{MAX_RUNS}, got {self.runs}")
        if self.variant_runs < 0:
            raise ConfigError("evaluation.variant_runs", f"must be >= 0, got {self.variant_runs}")
        if not self.approaches:
            raise ConfigError("evaluation.approaches", "name at least one approach")
        if PAIRED in self.approaches:
            raise ConfigError(
                "evaluation.approaches", f"'{PAIRED}' is not evaluated as an approach: the Fig. 3 driver"
                " learns and evaluates the paired critic's policy by itself ([paired_critic])",
            )
        unknown = [a for a in self.approaches if a not in APPROACH_LABELS and not is_spec(a)]
        if unknown:
            known = ", ".join(APPROACHES)
            raise ConfigError(
                "evaluation.approaches", f"unknown {unknown} (known: {known}, or package.module:attribute)"
            )
        for spec in filter(is_spec, self.approaches):
            load(spec, "evaluation.approaches")  # a spec that does not import fails before any run
        if not self.associations:
            raise ConfigError("evaluation.associations", "name at least one association method")
        for name in self.associations:
            method(name, "evaluation.associations")
        _each_once(self.approaches, approach_label, "evaluation.approaches")
        _each_once(self.associations, association_label, "evaluation.associations")

    @property
    def learns(self) -> bool:
        """Whether a learning driver learns: its learner serves 'ours' alone, so a config without it (a
        user's own policies, say) gets the driver's tables without waiting for one."""
        return "ours" in self.approaches

    @property
    def reference(self) -> str:
        """The approach every comparison is of (p-values, verdicts, Fig. 1's panel): ours, the paper's
        subject, where it is evaluated; else the first approach listed, so that the others are still
        compared with one the config chose."""
        return "ours" if self.learns else self.approaches[0]

    def unlearned_meta(self) -> dict[str, str]:
        """What a learning driver's meta.json adds where it learned nothing, for the report: why, and the
        reference; nothing where it learned."""
        return {} if self.learns else {"not_learned": NOT_LEARNED, "reference": self.reference}

    def runs_for(self, association: str) -> int:
        if association == self.associations[0] or not self.variant_runs:
            return self.runs
        return self.variant_runs

    @classmethod
    def of_baselines(cls, runs: int, seed: int) -> Evaluation:
        """What an experiment that learns nothing compares by default: every heuristic and baseline, NN."""
        approaches = ("density", "uncertainty", "always", "equidistant", "random", "never")
        return cls(runs=runs, seed=seed, approaches=approaches, associations=("nn",))

    def check_baselines_only(self) -> None:
        """For an experiment that learns nothing and compares one front end (its tables pair runs by seed
        alone): no 'ours', 'never' (the reference of every ratio), one association method."""
        if "ours" in self.approaches:
            raise ConfigError(
                "evaluation.approaches", "this experiment learns nothing: 'ours' is not available"
            )
        if "never" not in self.approaches:
            raise ConfigError("evaluation.approaches", "needs 'never', the reference of every ratio")
        if len(self.associations) != 1:
            why = f"this experiment compares one front end, got {list(self.associations)}"
            raise ConfigError("evaluation.associations", why)


@dataclasses.dataclass(frozen=True)
class Replication:
    """A second set of evaluation seeds (another root) for the paper's association method, run with the
    same policies: whether the differences found on the first set hold on fresh episodes. Why: E varies
    between the seeds with a standard deviation of about 3.4 against differences between the approaches of
    a few tenths, so one set of 100 seeds can rank approaches by chance (on manhattan the best baseline of
    the first set, Uncertainty at 2.48, had 3.22 on this one). 0 runs: none."""

    runs: int = 0
    seed: Seed = 2014  # its root; its seeds must not overlap the evaluation's

    def __post_init__(self) -> None:
        if self.runs < 0:
            raise ConfigError("replication.runs", f"must be >= 0, got {self.runs}")

    def evaluation(self, first: Evaluation) -> Evaluation | None:
        """The replication's runs of ``first`` as an evaluation: the first association only; None without
        runs."""
        if not self.runs:
            return None
        return dataclasses.replace(first, runs=self.runs, seed=self.seed, associations=first.associations[:1])

    def seeds(self, first: Evaluation) -> list[int]:
        """The replication's seeds, checked to share none with ``first``'s."""
        return fresh_seeds("replication.seed", self.seed, self.runs, episode_seeds(first.seed, first.runs))

    def held_out(self, first: Evaluation) -> list[int]:
        """The seeds no choice may be made on: ``first``'s, then the replication's."""
        return [*episode_seeds(first.seed, first.runs), *self.seeds(first)]

    def meta(
        self, association: str, summary: Sequence[Mapping[str, Any]], pooled: Sequence[Mapping[str, Any]]
    ) -> dict[str, Any]:
        """What meta.json keeps of the replication for the report: its summary, and both seed sets' E."""
        return {
            "runs": self.runs if summary else 0,
            "seed": self.seed,
            "association": association,
            "summary": summary,
            "pooled": pooled,
        }


@dataclasses.dataclass(frozen=True)
class RobustVariant:
    """The evaluation's first seeds again, first association, with an M-estimator on the feature factors in
    iSAM2 (`lmslam.slam.config.SlamConfig.robust_kernel`; markers stay Gaussian), the same policies. Why:
    in a Gaussian graph a marker's loop closure is averaged with the wrongly associated features, so the
    markers barely move the pose errors; experiments/robust_backend.py measures this for the heuristics,
    this puts the learned policies beside them. 0 runs or kernel "none": none."""

    kernel: str = "cauchy"
    scale: float = 1.0
    runs: int = 0

    def __post_init__(self) -> None:
        from lmslam.slam.config import SlamConfig

        if self.runs < 0:
            raise ConfigError("runs", f"must be >= 0, got {self.runs}")
        try:
            SlamConfig(robust_kernel=self.kernel, robust_scale=self.scale)
        except ConfigError as err:  # named as here
            raise ConfigError(err.key.replace("robust_", ""), err.why) from None

    def check(self, first: Evaluation) -> None:
        """The robust runs repeat ``first``'s seeds, so there are at most as many."""
        if self.runs > first.runs:
            raise ConfigError(
                "robust_backend.runs",
                f"at most evaluation.runs ({first.runs}): the robust runs repeat the evaluation's seeds, "
                f"got {self.runs}",
            )

    @property
    def active(self) -> bool:
        """Whether there are robust runs at all."""
        return bool(self.runs) and self.kernel != "none"

    def evaluation(self, first: Evaluation, episode: Any) -> tuple[Evaluation, Any] | None:
        """The robust runs of ``first`` as an evaluation, and ``episode`` (an EpisodeConfig) with the kernel;
        None without runs."""
        from lmslam.config import replace

        if not self.active:
            return None
        robust = replace(episode, **{"slam.robust_kernel": self.kernel, "slam.robust_scale": self.scale})
        return dataclasses.replace(first, runs=self.runs, associations=first.associations[:1]), robust

    def meta(
        self,
        association: str,
        summary: Sequence[Mapping[str, Any]],
        gaussian: Sequence[Mapping[str, Any]],
        rows: Sequence[Mapping[str, Any]],
    ) -> dict[str, Any]:
        """What meta.json keeps of the robust runs (``rows``) for the report: their summary, the Gaussian
        runs' of the same seeds, and their fingerprints, which alone tell their rows of runs.csv from the
        evaluation's (the same approaches, association and seeds)."""
        return {
            "kernel": self.kernel,
            "scale": self.scale,
            "runs": self.runs if summary else 0,
            "association": association,
            "summary": summary,
            "gaussian": gaussian,
            "fingerprints": sorted({str(r["fingerprint"]) for r in rows}),
        }


#: `Timing.parallel_slowdown`, measured on the 2-core machine the configs' episode times come from (2026-12),
#: 2 workers over 1 on the same episodes (quick runs do the same with any worker count): the quick Fig. 3
#: run's mean wall_s (its runs.csv and learning logs) x1.11, its workers' CPU time x1.14; Fig. 4's x1.08,
#: CPU time x0.99; the robust back end's x0.91; bench/bench_workers.py, CPU time, x1.04 (median of 18
#: repeats). The machine was shared with others' work, which spreads these; their median is shipped. On
#: another machine run bench/bench_workers.py there and set timing.parallel_slowdown.
PARALLEL_SLOWDOWN = 1.06


@dataclasses.dataclass(frozen=True)
class Timing:
    """Seconds of one episode of one worker on an otherwise idle machine, for the estimate printed before
    any run of this experiment finished (afterwards the journal's measured mean is used, which holds the
    pool's slowdown already), and what scales it: the pool's slowdown and the paired critic's twins."""

    episode_s: float = 1.0
    variant_factor: float = 1.0  # the extra association methods cost this much more (JCBB: about the same)
    #: One episode's time with every core running a worker over its time alone (shared caches, memory
    #: bandwidth, boost clocks; `experiment.pool_slowdown` scales it to fewer busy cores): PARALLEL_SLOWDOWN.
    parallel_slowdown: float = PARALLEL_SLOWDOWN
    #: The paired critic's twins (learn.critic = "paired") per episode of its budget, until its first
    #: checkpoint tells its own rate; 0: not known (the estimate says it leaves them out).
    twins_per_episode: float = 0.0

    def __post_init__(self) -> None:  # a negative time estimated "0 s", NaN "nan s"
        for key in ("episode_s", "variant_factor", "parallel_slowdown"):
            check_number(key, getattr(self, key), above=0.0)
        check_number("twins_per_episode", self.twins_per_episode, at_least=0.0)


def fresh_seeds(
    key: str, root: int, runs: int, taken: Iterable[int], whose: str = "evaluation.seed's"
) -> list[int]:
    """``runs`` episode seeds of ``root``, checked to share none with ``taken`` (``whose``: a shared seed
    would be one run counted in two samples); a ConfigError naming ``key`` if they do."""
    seeds = episode_seeds(root, runs)
    shared = set(seeds) & set(taken)
    if shared:
        raise ConfigError(key, f"its seeds share {len(shared)} with {whose}; choose another root")
    return seeds


def episode_seeds(root: int, n: int) -> list[int]:
    """Evaluation seeds (``lmslam.sim.episode.run_seeds``); the first m are the same for any n >= m. Imported
    when called, so that importing the settings does not import gtsam."""
    from lmslam.sim.episode import run_seeds

    return run_seeds(root, n)


@dataclasses.dataclass(frozen=True)
class RuleSearch:
    """Beyond the paper: does the learner hold ours back, or what the state shows? A direct search over
    simple rules on two of the features the learned policy sees, the place class and the distance to the
    nearest marker (`lmslam.policy.place.PlacePolicy`: drop at these place classes unless a marker lies
    within the gap): each place class the robot discerns and all of them, times each of ``gaps``. Every
    rule and Equidistant run on ``runs`` training seeds (root ``seed``, none of the evaluation's or the
    replication's); the rule best there (in Table II: each fold's, over its four training environments)
    runs again on the evaluation's and the replication's seeds, beside ours and the baselines. Picking the
    best of many rules on a few seeds flatters it; the fresh seeds say by how much. 0 runs: none."""

    runs: int = 0
    seed: Seed = 777
    gaps: tuple[float, ...] = (0.0, 3.0, 6.0, 10.0)  # metres

    def __post_init__(self) -> None:
        if self.runs < 0:
            raise ConfigError("runs", f"must be >= 0 (0: none), got {self.runs}")
        if not self.gaps or not all(g >= 0 and math.isfinite(g) for g in self.gaps):
            raise ConfigError("gaps", f"must be finite numbers >= 0, got {list(self.gaps)}")

    def seeds(self, evaluation: Evaluation, replication: Replication) -> list[int]:
        """The training seeds, checked to share none with the held-out ones (`Replication.held_out`)."""
        return fresh_seeds("rule_search.seed", self.seed, self.runs, replication.held_out(evaluation),
                           "evaluation.seed's and replication.seed's")

    def rules(self, place_classes: Sequence[Place]) -> dict[str, PlacePolicy]:
        """The searched rules by label: each of ``place_classes``, and all of them if there are several,
        times each gap."""
        names = tuple(p.name.lower() for p in place_classes)
        sets: dict[str, tuple[str, ...]] = {n: (n,) for n in names}
        if len(names) > 1:
            sets["any place"] = names
        return {
            f"{where}, gap {g:g} m": PlacePolicy(PlaceParams(places, g))
            for where, places in sets.items()
            for g in self.gaps
        }


@dataclasses.dataclass(frozen=True)
class PairedCritic:
    """Beyond the paper: is it the critic's noise? The ``[learn]`` run again with the paired critic
    (``LearnConfig.critic = "paired"``, ``lmslam.learn.paired``: each episode with a twin per state it
    visits, the same seed and the other action there), ``tolerance`` bounding the half-width of each
    Q(drop) - Q(keep) and ``generations`` critics at most; its policy then runs on the evaluation's and
    the replication's seeds beside the approaches. Its table shows how large single decisions' effects are
    once the spread of E between episodes is gone. 0 episodes: none."""

    episodes: int = 0  # budget, in episodes with their twins (1 + k simulated episodes each)
    tolerance: float = 0.5
    generations: int = 1

    def __post_init__(self) -> None:
        if self.episodes < 0:
            raise ConfigError("episodes", f"must be >= 0 (0: none), got {self.episodes}")
        if not self.tolerance > 0:
            raise ConfigError("tolerance", f"must be > 0, got {self.tolerance}")
        if self.generations < 1:
            raise ConfigError("generations", f"must be >= 1, got {self.generations}")

    def learn_config(self, learn: Any) -> Any:
        """``learn`` (the driver's learning config) with the paired critic; None without a budget."""
        from lmslam.config import replace

        if not self.episodes:
            return None
        return replace(learn, critic="paired", tolerance=self.tolerance, max_generations=self.generations,
                       episodes=self.episodes)  # fmt: skip
