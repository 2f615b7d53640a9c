"""What every experiment driver shares: the command line, the config (TOML with a ``[quick]`` table), the
time estimate printed at the start, learning through ``lmslam.learn`` (resumable), and the evaluation of
approaches over seeds on an executor with a progress bar, journalled run by run (``lmslam.results``).

An experiment is a subclass of ``Experiment``: ``plan()`` lists its learning runs and evaluation runs
(cheap: nothing is run), ``run(executor)`` does the work and writes ``results/<name>/``. Every evaluation
run is a ``Task``: a picklable callable returning an ``EpisodeResult``, with the journal key that names
it. A run's numbers depend only on its key (environment, seeds, policy and episode config, fingerprinted),
never on the number of workers.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor, as_completed
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from lmslam.association import method
from lmslam.config import (
    Seed,
    from_dict,
    identity,
    parse_override,
    read_toml,
    set_dotted,
    to_dict,
    toml_dumps,
)
from lmslam.errors import ConfigError, LmslamError
from lmslam.plugins import is_spec, load
from lmslam.policy.place import PlaceParams, PlacePolicy
from lmslam.policy.state import PLACE_LABELS, PLACE_VALUES
from lmslam.report.common import LABELS as APPROACH_LABELS
from lmslam.report.common import resolution_note
from lmslam.results import ResultsFolder, RunsJournal, fingerprint, markdown_table, plural, summarize_runs
from lmslam.sim.interfaces import DECISION_COLUMNS, EpisodeResult, Policy
from lmslam.stats import format_p
from lmslam.world.registry import environment_label
from lmslam.world.types import Place

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
RESULTS_DIR = Path("results")
#: Where ``--quick`` runs go by default, so a quick run never mixes its runs into a full run's results.
QUICK_RESULTS_DIR = RESULTS_DIR / "quick"

#: Per-run metrics of the journal that the summaries average.
METRICS = ("E", "trans_err", "rot_err", "ate")
#: Averaged beside them in summary.csv, to say why E is what it is: the part of E from features seen again
#: and taken for new ones, how often a deployed marker came back into view (lmslam.metrics), and how many
#: markers went down (a heuristic such as Doorway may leave some on board).
DIAGNOSTICS = ("E_unrecognised", "marker_returns", "markers_dropped")
METRIC_LABELS = {
    "E": "E",
    "trans_err": "translational error [m]",
    "rot_err": "rotational error [rad]",
    "ate": "ATE [m]",
}
#: Place classes of the per-run drop counts: the learned policy's place bins (none, room, doorway, ...).
PLACE_KEYS = PLACE_LABELS

_PLACE = DECISION_COLUMNS.index("place")
_DROP = DECISION_COLUMNS.index("drop")


# --- command line and config ---------------------------------------------------------------------------
def parse_args(name: str, description: str, argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The options every driver takes (see the Makefile)."""
    p = argparse.ArgumentParser(prog=f"python -m experiments.{name}", description=description)
    p.add_argument("--quick", action="store_true", help="the reduced version (fewer runs, small budgets)")
    p.add_argument("--force", action="store_true", help="recompute everything, learned policies included")
    p.add_argument("--workers", type=int, help="worker processes (default: one per core; 1 = serial)")
    p.add_argument(
        "--out",
        type=Path,
        help=f"results folder (default {RESULTS_DIR / name}, {QUICK_RESULTS_DIR / name} with --quick)",
    )
    p.add_argument("--config", type=Path, help=f"TOML config (default {CONFIG_DIR / (name + '.toml')})")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value, e.g. --set evaluation.runs=20 (repeatable)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--estimate", action="store_true", help="print the estimate, run nothing")
    args = p.parse_args(argv)
    args.name = name
    if args.out is None:
        args.out = (QUICK_RESULTS_DIR if args.quick else RESULTS_DIR) / name
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", f"must be >= 1, got {args.workers}")
    return args


def deep_merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with the tables of ``over`` merged in recursively (``over`` wins)."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def load_config(cls: type[Any], args: argparse.Namespace) -> Any:
    """The experiment's config: the TOML file, its ``[quick]`` table merged in with ``--quick``, then the
    ``--set`` overrides; unknown keys are ConfigErrors naming the key."""
    path = args.config or CONFIG_DIR / f"{args.name}.toml"
    data = read_toml(path)
    quick = data.pop("quick", {})
    if args.quick:
        data = deep_merge(data, quick)
    for text in args.set:
        key, value = parse_override(text)
        set_dotted(data, key, value)
    return from_dict(cls, data)


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Which approaches are evaluated, over how many seeds, with which association front ends. The first
    association is the paper's (NN); the others are the extra columns (beyond the paper), evaluated with
    the same policies over ``variant_runs`` seeds (0 = ``runs``)."""

    runs: int = 100
    seed: Seed = 2013  # root of the evaluation seeds (the learners use other roots)
    approaches: tuple[str, ...] = tuple(APPROACH_LABELS)
    associations: tuple[str, ...] = ("nn", "jcbb")
    variant_runs: int = 0

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ConfigError("evaluation.runs", f"must be >= 1, got {self.runs}")
        if self.variant_runs < 0:
            raise ConfigError("evaluation.variant_runs", f"must be >= 0, got {self.variant_runs}")
        unknown = [a for a in self.approaches if a not in APPROACH_LABELS and not is_spec(a)]
        if unknown:
            known = ", ".join(APPROACH_LABELS)
            raise ConfigError(
                "evaluation.approaches", f"unknown {unknown} (known: {known}, or package.module:attribute)"
            )
        for spec in filter(is_spec, self.approaches):
            load(spec, "evaluation.approaches")  # a spec that does not import fails before any run
        if not self.associations:
            raise ConfigError("evaluation.associations", "name at least one association method")
        for name in self.associations:
            method(name, "evaluation.associations")

    def runs_for(self, association: str) -> int:
        if association == self.associations[0] or not self.variant_runs:
            return self.runs
        return self.variant_runs

    @classmethod
    def of_baselines(cls, runs: int, seed: int) -> Evaluation:
        """What an experiment that learns nothing compares by default: every heuristic and baseline, NN."""
        approaches = ("density", "uncertainty", "always", "equidistant", "random", "never")
        return cls(runs=runs, seed=seed, approaches=approaches, associations=("nn",))

    def check_nothing_learned(self) -> None:
        """For an experiment that learns nothing: no 'ours', and 'never', the reference of every ratio."""
        if "ours" in self.approaches:
            raise ConfigError(
                "evaluation.approaches", "this experiment learns nothing: 'ours' is not available"
            )
        if "never" not in self.approaches:
            raise ConfigError("evaluation.approaches", "needs 'never', the reference of every ratio")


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
        self, association: str, summary: Sequence[Mapping[str, Any]], gaussian: Sequence[Mapping[str, Any]]
    ) -> dict[str, Any]:
        """What meta.json keeps of the robust runs for the report: their summary, and the Gaussian runs' of
        the same seeds."""
        return {
            "kernel": self.kernel,
            "scale": self.scale,
            "runs": self.runs if summary else 0,
            "association": association,
            "summary": summary,
            "gaussian": gaussian,
        }


def robust_intro(robust: RobustVariant, association: str, per: str = "") -> list[str]:
    """The heading and first sentence of a driver's robust-back-end section; ``per``: what the seeds are
    counted per (" per environment")."""
    return [
        f"## With a robust back end: the same policies and seeds, {robust.kernel} feature factors "
        f"(beyond the paper, {association_label(association)})\n",
        f"The evaluation's first {robust.runs} seeds{per} again, the feature observations in iSAM2 under a "
        f"{robust.kernel} kernel (scale {robust.scale:g}), the markers' Gaussian; nothing relearned.\n",
    ]


def split_variant(
    rows: Sequence[dict[str, Any]], variant: Sequence[Task]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(the rows not of the ``variant`` tasks, the rows of them), told apart by fingerprint: a variant such
    as `RobustVariant` repeats the evaluation's seeds and association with another episode config."""
    marks = {t.key["fingerprint"] for t in variant}
    return [r for r in rows if r["fingerprint"] not in marks], [r for r in rows if r["fingerprint"] in marks]


def replication_summaries(
    first: Sequence[Mapping[str, Any]],
    replication: Sequence[Mapping[str, Any]],
    group_by: Sequence[str],
    association: str,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The summary of the ``replication``'s rows, and E over both seed sets of ``association`` as one
    sample of paired runs (the best estimate of each difference); both empty without a replication."""
    from lmslam.results import summarize_runs

    if not replication:
        return [], []
    both = [*(r for r in first if r["association"] == association), *replication]
    return summarize_runs(replication, group_by, METRICS), summarize_runs(both, group_by, ("E",))


def variant_summaries(
    first: Sequence[Mapping[str, Any]], variant: Sequence[Mapping[str, Any]], group_by: Sequence[str]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The summary of the ``variant``'s rows and that of the ``first`` rows of the same seeds and
    association (the comparison on equal terms); both empty without variant rows."""
    from lmslam.results import summarize_runs

    if not variant:
        return [], []
    same = {(r["association"], r["seed"]) for r in variant}
    before = [r for r in first if (r["association"], r["seed"]) in same]
    return summarize_runs(variant, group_by, METRICS), summarize_runs(before, group_by, METRICS)


@dataclasses.dataclass(frozen=True)
class Timing:
    """Seconds of one episode on one core, for the estimate printed before any run of this experiment
    finished (afterwards the journal's measured mean is used)."""

    episode_s: float = 1.0
    variant_factor: float = 1.0  # the extra association methods cost this much more (JCBB: about the same)


# --- evaluation runs ---------------------------------------------------------------------------------------
class Task(Protocol):
    """One evaluation run: its journal key and a picklable call that runs it."""

    @property
    def key(self) -> dict[str, Any]: ...

    def __call__(self) -> EpisodeResult: ...


@dataclasses.dataclass(frozen=True)
class EpisodeTask:
    """A simulated episode (``lmslam.sim.episode.run_episode``); the environment loads once per worker
    through the world's cache, so the task carries its name only."""

    key: dict[str, Any]
    environment: str
    world_seed: int
    n_features: int  # 0 = the environment's default
    policy: Policy
    episode: Any  # EpisodeConfig
    seed: int

    def __call__(self) -> EpisodeResult:
        from lmslam.sim.episode import run_episode
        from lmslam.world import load_environment

        world = load_environment(self.environment, seed=self.world_seed, n_features=self.n_features or None)
        return run_episode(world, self.policy, self.episode, self.seed)


def journal_columns(groups: Mapping[str, type]) -> dict[str, Any]:
    """Columns of an experiment's ``runs.csv``: its group columns, the common key, the metrics, counts and
    the drops and decision points per place class."""
    cols: dict[str, Any] = {
        **groups,
        "approach": str,
        "environment": str,
        "association": str,
        "seed": int,
        "fingerprint": str,
    }
    cols.update({m: float for m in METRICS})
    cols.update(
        {
            "E_unrecognised": float,
            "markers_dropped": int,
            "marker_returns": int,
            "steps": int,
            "distance_m": float,
            "observations": int,
            "failed": bool,
            "reason": str,
            "wall_s": float,
        }
    )
    cols.update({f"drops_{p}": int for p in PLACE_KEYS})
    cols.update({f"decisions_{p}": int for p in PLACE_KEYS})
    return cols


def journal_key(groups: Mapping[str, type]) -> tuple[str, ...]:
    return (*groups, "approach", "environment", "association", "seed", "fingerprint")


def policy_identity(policy: Policy) -> Any:
    """What decides a policy's behaviour, as plain data: its table (learned), its parameters (heuristics)
    or just its name (baselines)."""
    if hasattr(policy, "to_json"):
        return policy.to_json()
    params = getattr(policy, "params", None)
    return {"name": policy.name, "params": to_dict(params) if dataclasses.is_dataclass(params) else params}


def result_row(key: Mapping[str, Any], r: EpisodeResult) -> dict[str, Any]:
    """The journal row of one finished run."""
    dec = np.asarray(r.decisions, dtype=float).reshape(-1, len(DECISION_COLUMNS))
    place, drop = dec[:, _PLACE].astype(int), dec[:, _DROP] > 0
    row: dict[str, Any] = {**key}
    row.update({m: float(getattr(r, m)) for m in METRICS})
    row.update(
        {
            "E_unrecognised": float(r.E_unrecognised),
            "markers_dropped": int(r.markers_dropped),
            "marker_returns": int(r.marker_returns),
            "steps": int(r.steps),
            "distance_m": float(r.distance_m),
            "observations": int(r.observations),
            "failed": bool(r.failed),
            "reason": r.reason,
            "wall_s": float(r.wall_s),
        }
    )
    for value, label in zip(PLACE_VALUES, PLACE_KEYS, strict=True):
        row[f"drops_{label}"] = int(np.sum(drop & (place == value)))
        row[f"decisions_{label}"] = int(np.sum(place == value))
    return row


def place_shares(rows: Sequence[Mapping[str, Any]]) -> tuple[dict[str, float], dict[str, float], int]:
    """(share of drops per place class, share of decision points per place class, drops) over ``rows``."""
    drops = {p: sum(r[f"drops_{p}"] for r in rows if not r["failed"]) for p in PLACE_KEYS}
    decisions = {p: sum(r[f"decisions_{p}"] for r in rows if not r["failed"]) for p in PLACE_KEYS}
    nd, nc = sum(drops.values()), sum(decisions.values())
    return (
        {p: drops[p] / nd if nd else float("nan") for p in PLACE_KEYS},
        {p: decisions[p] / nc if nc else float("nan") for p in PLACE_KEYS},
        nd,
    )


def execute(task: Task, keep: bool = False) -> tuple[dict[str, Any], EpisodeResult | None]:
    """Worker entry point: run one task; its journal row, and the whole result when ``keep``."""
    result = task()
    return result_row(task.key, result), (result if keep else None)


def evaluate(
    tasks: Sequence[Task],
    journal: RunsJournal,
    executor: Executor,
    desc: str,
    quiet: bool = False,
    keep: Callable[[Mapping[str, Any]], bool] | None = None,
    kept: dict[tuple[Any, ...], EpisodeResult] | None = None,
) -> list[dict[str, Any]]:
    """Run the tasks the journal does not hold yet (journalling each as it finishes) and return the rows of
    all ``tasks``, in their order. Results whose key ``keep`` accepts go whole into ``kept`` (by journal
    key), for figures that need the paths."""
    from lmslam.progress import progress

    pending = [t for t in tasks if t.key not in journal]
    done = len(tasks) - len(pending)
    with progress(total=len(tasks), initial=done, desc=desc, unit="run", quiet=quiet) as bar:
        futures = [executor.submit(execute, t, keep is not None and keep(t.key)) for t in pending]
        try:
            for future in as_completed(futures):
                row, result = future.result()
                journal.append(row)
                if result is not None and kept is not None:
                    kept[journal.key_of(row)] = result
                bar.update(1)
                if not math.isnan(row["E"]):
                    bar.set_postfix(E=f"{row['E']:g}", refresh=False)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    rows = [journal.get(t.key) for t in tasks]
    return [r for r in rows if r is not None]


def fresh_seeds(key: str, root: int, runs: int, taken: Iterable[int]) -> list[int]:
    """``runs`` episode seeds of ``root``, checked to share none with ``taken`` (the evaluation's: a shared
    seed would be one run counted in two samples); a ConfigError naming ``key`` if they do."""
    seeds = episode_seeds(root, runs)
    shared = set(seeds) & set(taken)
    if shared:
        raise ConfigError(key, f"its seeds share {len(shared)} with evaluation.seed's; choose another root")
    return seeds


def episode_seeds(root: int, n: int) -> list[int]:
    """Evaluation seeds (``lmslam.sim.episode.run_seeds``); the first m are the same for any n >= m."""
    from lmslam.sim.episode import run_seeds

    return run_seeds(root, n)


def make_approach(name: str, scenario: str, learned: Policy | None) -> Policy:
    """The policy of approach ``name``: the learned one (``ours``), the density heuristic tuned for
    ``scenario`` (the paper hand-tuned it per scenario), or a registered policy."""
    if name == "ours":
        if learned is None:
            raise ConfigError("evaluation.approaches", "'ours' needs a learned policy")
        return learned
    if name == "density":
        from lmslam.policy.density import DensityPolicy

        return DensityPolicy.for_environment(scenario)
    from lmslam.policy import make_policy

    return make_policy(name)


def with_association(episode: Any, association: str) -> Any:
    """The episode config with another association front end."""
    from lmslam.config import replace

    return replace(episode, **{"slam.association": association})


def episode_tasks(
    groups: Mapping[str, Any],
    environment: str,
    world_seed: int,
    n_features: int,
    policies: Mapping[str, Policy],
    episode: Any,
    evaluation: Evaluation,
) -> list[EpisodeTask]:
    """Every (association, approach, seed) run of ``evaluation`` in one environment; ``policies`` maps the
    approach names to their policies."""
    tasks = []
    for association in evaluation.associations:
        config = with_association(episode, association)
        seeds = episode_seeds(evaluation.seed, evaluation.runs_for(association))
        for approach in evaluation.approaches:
            tasks += seed_tasks(groups, environment, world_seed, n_features, approach, policies[approach],
                                config, seeds)  # fmt: skip
    return tasks


def seed_tasks(
    groups: Mapping[str, Any],
    environment: str,
    world_seed: int,
    n_features: int,
    approach: str,
    policy: Policy,
    episode: Any,
    seeds: Sequence[int],
) -> list[EpisodeTask]:
    """The runs of one ``policy``, journalled as ``approach``, with the ``episode`` config (its association
    included) on each of ``seeds``; runs of one approach name with other policies differ by fingerprint."""
    fp = fingerprint(policy_identity(policy), identity(episode), world_seed, n_features)
    load = resolve_environment(environment)
    common = {"approach": approach, "environment": environment_label(environment)}
    return [
        EpisodeTask(
            {**groups, **common, "association": episode.slam.association, "seed": seed, "fingerprint": fp},
            load, world_seed, n_features, policy, episode, seed,
        )  # fmt: skip
        for seed in seeds
    ]


def evaluation_tasks(
    environment: str,
    world_seed: int,
    n_features: int,
    policies: Mapping[str, Policy],
    episode: Any,
    evaluation: Evaluation,
    replication: Replication,
    robust: RobustVariant,
) -> tuple[list[EpisodeTask], list[EpisodeTask]]:
    """A learning driver's runs in one environment: the evaluation's, then the replication's (if any); and
    apart, the robust back end's (if any), which repeat the evaluation's seeds (`split_variant`)."""
    tasks = []
    for ev in (evaluation, replication.evaluation(evaluation)):
        if ev is not None:
            tasks += episode_tasks({}, environment, world_seed, n_features, policies, episode, ev)
    variant = robust.evaluation(evaluation, episode)
    if variant is None:
        return tasks, []
    ev, robust_episode = variant
    return tasks, episode_tasks({}, environment, world_seed, n_features, policies, robust_episode, ev)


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


#: The approach name the rule search's runs are journalled under (each rule has its own fingerprint).
RULE = "rule"


def rule_tasks(
    environment: str,
    world_seed: int,
    n_features: int,
    episode: Any,
    policies: Mapping[str, Policy],
    seeds: Sequence[int],
) -> tuple[list[EpisodeTask], dict[str, str]]:
    """The runs of each of ``policies`` (label -> rule, or Equidistant as "equidistant") on ``seeds`` with
    ``episode`` (its association included), and the label of each fingerprint: every rule is journalled as
    approach `RULE`, its fingerprint tells which."""
    tasks, labels = [], {}
    for label, policy in policies.items():
        approach = label if label == "equidistant" else RULE
        batch = seed_tasks({}, environment, world_seed, n_features, approach, policy, episode, seeds)
        labels.update({t.key["fingerprint"]: label for t in batch[:1]})
        tasks += batch
    return tasks, labels


def chosen_rule_tasks(candidates: Sequence[Sequence[Task]], journal: RunsJournal) -> list[Task]:
    """For an estimate, the held-out runs of the rule a search will choose: those of the rule whose runs
    are all journalled (it was chosen in an earlier session), else any rule's (it is not chosen yet)."""
    done = [c for c in candidates if all(t.key in journal for t in c)]
    return list((done or candidates or [[]])[0])


def chosen_rule_summaries(
    held: Sequence[Mapping[str, Any]],
    name: str,
    first: Sequence[Mapping[str, Any]],
    again: Sequence[Mapping[str, Any]],
    group_by: Sequence[str],
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The chosen rule's ``held`` rows (the evaluation's and the replication's seeds) summarised as
    approach ``name`` against every approach: on the evaluation's seeds (``first``: their rows), and E over
    both seed sets paired by seed (``again``: the replication's rows; empty without them)."""
    rows = [{**r, "approach": name} for r in held]
    fresh = {r["seed"] for r in again}
    on_first = summarize_runs([*(r for r in rows if r["seed"] not in fresh), *first], group_by, METRICS,
                              ours=name)  # fmt: skip
    both = summarize_runs([*rows, *first, *again], group_by, ("E",), ours=name) if again else []
    return on_first, both


# --- learning --------------------------------------------------------------------------------------------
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

    def phrase(self) -> str:
        """"918 episodes (3 critic generations, stop: policy stable), its choice resolved in ...", for the
        drivers' table.md."""
        return (f"{self.episodes} episodes ({plural(self.generations, 'critic generation')}, stop: "
                f"{self.stop_reason}){resolution_note(self.summary())}")  # fmt: skip

    def summary(self) -> dict[str, Any]:
        resolution = {} if self.resolved is None else {"resolved": self.resolved, "alpha": self.alpha}
        return resolution | {
            "folder": str(self.folder),
            "wall_s": round(self.wall_s, 1),
            "episodes": self.episodes,
            "generations": self.generations,
            "failures": self.failures,
            "stop_reason": self.stop_reason,
            "converged": self.converged,
            "improvement": self.improvement,
            "decided": self.decided,
        }


def learn_folder(root: Path, tag: str, config: Any) -> Path:
    """Where the learning run of ``config`` lives: named by a tag and the fingerprint of the config without
    its budget, so a changed config learns anew while a larger budget continues the run (see `learn`)."""
    return root / "learn" / f"{tag}-{fingerprint({**identity(config), 'episodes': None})}"


def finished_run(policy_file: Path, config: Any) -> bool:
    """Whether ``policy_file`` holds the finished run of ``config``: not when that run used up a smaller
    budget (`learn` continues it, ending where a run given this budget from the start would; the rule is
    `lmslam.learn.actor_critic.extends`)."""
    from lmslam.learn.actor_critic import extends
    from lmslam.policy.tabular import SoftmaxPolicy

    if not policy_file.is_file():
        return False
    meta = SoftmaxPolicy.load(policy_file).metadata
    done, reason = int(meta.get("episodes", 0)), str(meta.get("stop_reason", ""))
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
    from lmslam.learn import ActorCritic, runner_for
    from lmslam.learn.checkpoint import atomic_write_text
    from lmslam.plots.learning import plot_learning_curve, read_log
    from lmslam.policy.tabular import SoftmaxPolicy
    from lmslam.progress import progress
    from lmslam.results import TIMING_FILE, WallClock

    clock = WallClock(folder / TIMING_FILE)
    policy_file = folder / cli.POLICY_FILE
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
        plot_learning_curve(read_log(log), folder / cli.CURVE_FILE)
        policy.save(policy_file)
    policy = SoftmaxPolicy.load(policy_file)
    meta = policy.metadata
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
    )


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


# --- environments ------------------------------------------------------------------------------------------
def real_maps_available() -> bool:
    """Whether the real indoor maps (Intel, FR079, FR101) are where the world loader looks."""
    from lmslam.paths import data_dir

    root = data_dir()
    return root is not None and (root / "maps").is_dir()


def resolve_environment(name: str) -> str:
    """What ``load_environment`` is given: a registry name as it is; a map YAML named relative to the data
    folder (e.g. ``maps/fr079/fr079_full.yaml``) made absolute there."""
    from lmslam.paths import data_dir

    root = data_dir()
    if name.lower().endswith((".yaml", ".yml")) and not Path(name).is_absolute() and root is not None:
        return str(root / name)
    return name


def indoor_environments(real: Sequence[str], procedural: Sequence[str]) -> tuple[list[str], bool]:
    """The real maps when they are available, else the procedural office buildings; and which it is."""
    if real_maps_available():
        return list(real), True
    return list(procedural), False


# --- the experiment skeleton --------------------------------------------------------------------------------
@dataclasses.dataclass
class Plan:
    """What an experiment will do, for the estimate printed at its start."""

    learn_episodes: int = 0  # budget of the learning runs still to do (they usually stop earlier)
    runs: int = 0  # evaluation runs planned
    done: int = 0  # ... of which the journal already holds
    seconds: float = 0.0  # estimated wall time with the budgets used up
    notes: list[str] = dataclasses.field(default_factory=list)

    def __iadd__(self, other: Plan) -> Plan:
        self.learn_episodes += other.learn_episodes
        self.runs += other.runs
        self.done += other.done
        self.seconds += other.seconds
        self.notes += other.notes
        return self

    def text(self) -> str:
        return (
            f"at most {format_duration(self.seconds)} (learning budget {self.learn_episodes} episodes, "
            f"{self.runs - self.done} of {self.runs} evaluation runs to do)"
        )


def format_duration(seconds: float) -> str:
    seconds = max(float(seconds), 0.0)
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.2f} h"


class Experiment:
    """Base of the drivers: config, results folder, journal, estimate, main loop.

    Subclasses set ``name``, ``title``, ``config_cls`` and ``groups`` (the journal's group columns), and
    implement ``plan`` and ``run``."""

    name: ClassVar[str]
    title: ClassVar[str]
    config_cls: ClassVar[type]
    groups: ClassVar[dict[str, type]] = {}

    def __init__(self, args: argparse.Namespace) -> None:
        from lmslam.learn.executors import default_workers

        self.args = args
        self.config = load_config(self.config_cls, args)
        self.workers = args.workers or default_workers()
        self.folder = ResultsFolder(args.out, force=args.force)
        self.journal = self.folder.journal(journal_columns(self.groups), journal_key(self.groups))
        self.mode = "quick" if args.quick else "full"

    # -- estimates ----------------------------------------------------------------------------------------
    def episode_seconds(self, default: float, environment: str | None = None) -> float:
        """Mean wall time of this experiment's finished runs (in ``environment``), else ``default``. The mean,
        not the median: the estimate is a sum, and episode times are skewed to the right (the means of the
        journals here are 0-16 % above their medians)."""
        rows = self.journal.rows()
        walls = [r["wall_s"] for r in rows if environment is None or r["environment"] == environment]
        return float(np.mean(walls)) if len(walls) >= 3 else default

    def estimate_tasks(
        self,
        tasks: Sequence[Task],
        episode_s: float,
        variant_factor: float = 1.0,
        first_association: str = "nn",
    ) -> Plan:
        """Plan of evaluation ``tasks`` at ``episode_s`` each (``variant_factor`` times more for the other
        association methods), spread over the workers."""
        done = sum(t.key in self.journal for t in tasks)
        cost = sum(
            episode_s * (1.0 if t.key["association"] == first_association else variant_factor)
            for t in tasks
            if t.key not in self.journal
        )
        return Plan(runs=len(tasks), done=done, seconds=cost / self.workers)

    def estimate_learning(self, folder: Path, config: Any, episode_s: float) -> Plan:
        """Plan of the learning run of ``config`` in ``folder``: the episodes its budget has left."""
        from lmslam.learn.checkpoint import load_checkpoint

        if finished_run(folder / "policy.json", config):
            return Plan()
        ckpt = folder / "checkpoint"
        done = int(load_checkpoint(ckpt)["state"]["episode"]) if ckpt.is_file() else 0
        left = max(config.episodes - done, 0)
        return Plan(learn_episodes=left, seconds=left * episode_s / self.workers)

    def plan(self) -> Plan:
        raise NotImplementedError

    def run(self, executor: Executor) -> None:
        raise NotImplementedError

    # -- shared outputs -----------------------------------------------------------------------------------
    def write_outputs(
        self,
        rows: Sequence[Mapping[str, Any]],
        group_by: Sequence[str],
        table: str,
        meta: Mapping[str, Any],
        ours: str = "ours",
    ) -> list[dict[str, Any]]:
        """summary.csv (from the rows of this run's tasks; t-tests of ``ours`` against each approach),
        table.md and meta.json."""
        summary = summarize_runs(rows, group_by, (*METRICS, *DIAGNOSTICS), ours=ours)
        self.folder.write_summary(summary)
        self.folder.write_table(table)
        self.folder.write_meta(
            {"experiment": self.name, "title": self.title, "mode": self.mode, "workers": self.workers, **meta}
        )
        return summary

    def write_manifest(self, seeds: Mapping[str, Any]) -> None:
        """config.toml, seeds.json (the roots, the evaluation seeds, and how every other seed derives from
        them) and versions.json."""
        config = {"experiment": self.name, "mode": self.mode, **to_dict(self.config)}
        derivation = {
            "evaluation": "lmslam.sim.episode.run_seeds(evaluation_root, runs), the same first m for any n",
            "learning": "episode i of a learning run: lmslam.learn.episode_seed(learning_root, i)",
            "episode": "each episode seed spawns its own streams (lmslam.sim.episode.STREAMS)",
        }
        self.folder.write_manifest(config, {**seeds, "derivation": derivation})

    def figure(self, name: str) -> str:
        return str(self.folder.figure(name))


def main(cls: type[Experiment], argv: Sequence[str] | None = None) -> int:
    """Entry point of one driver. Errors the toolkit raises on purpose (bad config, missing map) end it
    with one line and exit code 2."""
    try:
        args = parse_args(cls.name, cls.title, argv)
        experiment = cls(args)
    except LmslamError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return run_experiments([experiment], args.workers, estimate_only=args.estimate)


def run_experiments(
    experiments: Sequence[Experiment],
    workers: int | None,
    on_done: Callable[[Experiment, float], None] | None = None,
    estimate_only: bool = False,
) -> int:
    """Run experiments one after the other on one process pool, printing the estimate at the start and the
    wall time of each and of all at the end (``estimate_only``: the estimate alone). A failing experiment
    is reported and the others still run; the exit code is 1 if any failed with a bug, 2 if any failed on
    bad input or missing data, else 0."""
    import traceback

    from lmslam.learn.executors import make_executor

    total = Plan()
    codes, planned = [0], []
    for exp in experiments:
        try:
            plan = exp.plan()
        except LmslamError as err:  # bad input found while planning: this one is not run, the others are
            codes.append(2)
            print(f"[{exp.name}] failed: {err}", file=sys.stderr, flush=True)
            continue
        planned.append(exp)
        total += plan
        pool = f"{exp.workers} worker{'s' if exp.workers != 1 else ''}"
        print(f"[{exp.name}] {exp.mode} run, {pool}: estimate {plan.text()}", flush=True)
        for note in plan.notes:
            print(f"[{exp.name}]   {note}", flush=True)
    if len(experiments) > 1:
        print(f"[all] estimate {total.text()}", flush=True)
    if estimate_only:
        return max(codes)
    start = time.perf_counter()
    with make_executor(workers) as executor:
        for exp in planned:
            t0 = time.perf_counter()
            clock = None
            failures = len(codes)
            try:
                clock = exp.folder.clock()
                with clock:
                    exp.run(executor)
            except LmslamError as err:
                codes.append(2)
                print(f"[{exp.name}] failed: {err}", file=sys.stderr, flush=True)
            except Exception:  # noqa: BLE001 - one broken experiment must not lose the others' hours
                codes.append(1)
                print(f"[{exp.name}] failed:\n{traceback.format_exc()}", file=sys.stderr, flush=True)
            wall = time.perf_counter() - t0
            meta = exp.folder.read_meta()
            if meta and clock is not None:  # the report gives the wall time of every session, killed ones too
                exp.folder.write_meta({**meta, "wall_s": round(clock.seconds, 1)})
            ended = "done" if len(codes) == failures else "stopped"
            print(f"[{exp.name}] {ended} in {format_duration(wall)} -> {exp.folder.path}", flush=True)
            if on_done is not None:
                on_done(exp, wall)
    if len(experiments) > 1:
        print(f"[all] total wall time {format_duration(time.perf_counter() - start)}", flush=True)
    return 1 if 1 in codes else max(codes)


# --- tables -------------------------------------------------------------------------------------------
def lookup(summary: Iterable[Mapping[str, Any]], *group_cols: str) -> dict[tuple[Any, ...], Any]:
    """Summary rows by (group values..., approach, metric)."""
    return {(*(r[g] for g in group_cols), r["approach"], r["metric"]): r for r in summary}


def cell(row: Mapping[str, Any] | None, digits: int = 2) -> str:
    """``mean ± half`` of a summary row (``–`` when missing)."""
    from lmslam.stats import MeanCI, format_ci

    if row is None:
        return "–"
    return format_ci(MeanCI(row["mean"], row["half"], int(row["n"]), row["std"]), digits)


def approach_label(name: str) -> str:
    return APPROACH_LABELS.get(name, name)


def association_label(name: str) -> str:
    """How tables name an association method: NN, JCBB; a user's import spec as written."""
    return name if is_spec(name) else name.upper()


def significance_table(
    summary: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    association: str,
    group: Sequence[Any] = (),
    ours: str = "ours",
) -> str:
    """Approach x (E, translational, rotational error): mean ± 95 % CI, ratio of E to Never, and the
    two-sided Welch and paired t-tests of ``ours`` (the summary's reference) against the approach."""
    by = lookup(summary, *(["association"] if not group else [*group]))
    head = [
        "Approach",
        "E",
        "E / Never",
        "transl. error [m]",
        "rot. error [rad]",
        "p (Welch) E / tr / rot",
        "p (paired) E / tr / rot",
        "runs (failed)",
    ]
    rows = []
    gkey = (association,) if not group else tuple(group)
    for a in approaches:
        if (*gkey, a, "E") not in by:
            continue
        e = by[(*gkey, a, "E")]
        tr, rot = by.get((*gkey, a, "trans_err")), by.get((*gkey, a, "rot_err"))
        ratio = e["ratio_to_reference"]
        pw = " / ".join(format_p(by[(*gkey, a, m)]["p_welch"]) for m in METRICS[:3])
        pp = " / ".join(format_p(by[(*gkey, a, m)]["p_paired"]) for m in METRICS[:3])
        rows.append(
            [
                approach_label(a),
                cell(e),
                f"{ratio:.2f}" if math.isfinite(ratio) else "–",
                cell(tr, 3),
                cell(rot, 3),
                pw if a != ours else "",
                pp if a != ours else "",
                f"{e['n'] + e['failed']} ({e['failed']})",
            ]
        )
    return markdown_table(head, rows)


def association_table(
    summary: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    associations: Sequence[str],
    metric: str = "E",
) -> str:
    """Approach x association method: mean ± CI of ``metric`` (the association variants beyond the paper)."""
    by = lookup(summary, "association")
    rows = [[approach_label(a), *(cell(by.get((m, a, metric))) for m in associations)] for a in approaches]
    return markdown_table(["Approach", *(f"{metric} ({association_label(m)})" for m in associations)], rows)


def results_sections(summary: Sequence[Mapping[str, Any]], evaluation: Evaluation) -> list[str]:
    """The Markdown sections every driver's table.md shares: the significance table of the first (the
    paper's) association method and, when more were run, E per association method."""
    nn = evaluation.associations[0]
    text = [
        f"## Association {association_label(nn)} (the paper's setting)\n",
        significance_table(summary, evaluation.approaches, nn),
    ]
    if len(evaluation.associations) > 1:
        runs = evaluation.runs_for(evaluation.associations[-1])
        text += [
            f"## E with other association front ends "
            f"(beyond the paper; {runs} runs each, the same policies)\n",
            association_table(summary, evaluation.approaches, evaluation.associations),
        ]
    return text
