"""The tasks of an evaluation (every approach x association x seed in one environment, and the
replication's, the robust back end's and the rule search's), and the summaries of the rows they give back:
the variants' apart, each beside the first runs of the same seeds."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from experiments.common.environments import resolve_environment
from experiments.common.runs import METRICS, EpisodeTask, Task
from experiments.common.settings import Evaluation, Replication, RobustVariant, episode_seeds
from lmslam.config import identity
from lmslam.errors import ConfigError
from lmslam.policy import policy_identity
from lmslam.results import RunsJournal, fingerprint, summarize_runs
from lmslam.sim.interfaces import Policy
from lmslam.world.registry import environment_label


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
    versus: str = "ours",
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The summary of the ``replication``'s rows, and that of both seed sets of ``association`` as one
    sample of paired runs (the best estimate of each difference), with the tests of ``versus`` (the
    approach every other one is t-tested against: the evaluation's reference) against each; both empty
    without a replication."""
    if not replication:
        return [], []
    both = [*(r for r in first if r["association"] == association), *replication]
    return (summarize_runs(replication, group_by, METRICS, versus=versus),
            summarize_runs(both, group_by, METRICS, versus=versus))  # fmt: skip


def variant_summaries(
    first: Sequence[Mapping[str, Any]],
    variant: Sequence[Mapping[str, Any]],
    group_by: Sequence[str],
    versus: str = "ours",
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The summary of the ``variant``'s rows and that of the ``first`` rows of the same seeds and
    association (the comparison on equal terms), with the tests of ``versus`` (the approach every other one
    is t-tested against: the evaluation's reference) against each; both empty without variant rows."""
    if not variant:
        return [], []
    same = {(r["association"], r["seed"]) for r in variant}
    before = [r for r in first if (r["association"], r["seed"]) in same]
    return (summarize_runs(variant, group_by, METRICS, versus=versus),
            summarize_runs(before, group_by, METRICS, versus=versus))  # fmt: skip


def association_summary(
    rows: Sequence[Mapping[str, Any]], associations: Sequence[str], versus: str = "ours"
) -> dict[str, Any]:
    """E per association method on the seeds every method ran (the other methods run only the first
    ``variant_runs`` seeds), so that the columns compare like with like, tests of ``versus`` (the approach
    every other one is t-tested against: the evaluation's reference) against each: {"runs": per approach,
    "summary"}."""
    seeds = [{r["seed"] for r in rows if r["association"] == a} for a in associations]
    same = set.intersection(*seeds) if seeds else set()
    kept = [r for r in rows if r["seed"] in same and r["association"] in associations]
    return {"runs": len(same), "summary": summarize_runs(kept, ["association"], ("E",), versus=versus)}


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
                              versus=name)  # fmt: skip
    both = summarize_runs([*rows, *first, *again], group_by, ("E",), versus=name) if again else []
    return on_first, both
