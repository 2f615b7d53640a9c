"""Table II (Sec. V-C): five-fold cross-validation. For each of five indoor environments, learn a policy in
the other four and evaluate every approach in the held-out one; E per environment and the average; and,
beyond the paper, the same policies on a second, independent set of seeds (``[replication]``), with a
robust back end (``[robust_backend]``), and a direct search over simple rules chosen like the learned
policies, in the four training environments of each fold (``[rule_search]``, `RuleSearch`).

The real maps (Intel A/B, FR079 A/B, FR101 standing in for the paper's FR106, which has no public map) are
used when the data folder holds them; otherwise five procedural office buildings, and the report says so.

    python -m experiments.crossval [--quick] [--force] [--workers N] [--out DIR]
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np

from experiments.common.environments import check_world, indoor_environments
from experiments.common.evaluation import (
    chosen_rule_summaries,
    chosen_rule_tasks,
    evaluation_tasks,
    make_approach,
    replication_summaries,
    rule_tasks,
    split_variant,
    variant_summaries,
    with_association,
)
from experiments.common.experiment import Experiment, Plan, main
from experiments.common.learning import learn, learn_folder, learning_config, learning_phrase, planned_policy
from experiments.common.runs import METRICS, EpisodeTask, evaluate
from experiments.common.settings import (
    Evaluation,
    Replication,
    RobustVariant,
    RuleSearch,
    Timing,
)
from experiments.common.tables import (
    approach_label,
    association_label,
    cell,
    lookup,
    nothing_learned,
    reference_name,
    robust_intro,
    rule_search_heading,
)
from lmslam.config import Seed
from lmslam.errors import ConfigError
from lmslam.learn.config import LearnConfig
from lmslam.report.common import ALPHA, POWER, format_seeds, paired_reach
from lmslam.results import markdown_table
from lmslam.sim.episode import EpisodeConfig
from lmslam.stats import format_p
from lmslam.world.registry import environment_label, environment_title


@dataclasses.dataclass(frozen=True)
class CrossvalConfig:
    environments_real: tuple[str, ...] = ("intel-a", "intel-b", "fr079-a", "fr079-b", "fr101")
    environments_procedural: tuple[str, ...] = ("office-1", "office-2", "office-3", "office-4", "office-5")
    world_seed: Seed = 0
    n_features: int = 0
    episode: EpisodeConfig = dataclasses.field(default_factory=EpisodeConfig)
    learn: LearnConfig = dataclasses.field(default_factory=LearnConfig)
    evaluation: Evaluation = dataclasses.field(default_factory=Evaluation)
    replication: Replication = dataclasses.field(default_factory=Replication)
    robust_backend: RobustVariant = dataclasses.field(default_factory=RobustVariant)
    rule_search: RuleSearch = dataclasses.field(default_factory=RuleSearch)
    timing: Timing = dataclasses.field(default_factory=Timing)

    def __post_init__(self) -> None:
        for key in ("environments_real", "environments_procedural"):
            names = getattr(self, key)
            if len(names) < 2 or len(set(names)) != len(names):
                raise ConfigError(key, f"name two or more different environments (each fold learns on the "
                                       f"others and is tested on its own), got {list(names)}")  # fmt: skip
        check_world(self, "environments_real", "environments_procedural")
        self.robust_backend.check(self.evaluation)
        # the replication's and the rule search's seeds checked now, not once the run starts (--estimate
        # passed them)
        self.rule_search.seeds(self.evaluation, self.replication)


#: How Table II's rule-search rows name the rule each fold chose (`RuleSearch`).
FOLD_RULE = "Best rule of the fold"
#: What the first table's heading adds where the association is the paper's, NN.
PAPERS_TABLE = " (the paper's Table II)"


def average_row(
    by: Mapping[tuple[Any, ...], Mapping[str, Any]],
    association: str,
    approach: str,
    environments: Sequence[str],
    metric: str = "E",
) -> float:
    """The table's "Average": the mean of the per-environment means (NaN if one is missing)."""
    means = [
        by[(association, e, approach, metric)]["mean"]
        if (association, e, approach, metric) in by
        else math.nan
        for e in environments
    ]
    return float(np.mean(means)) if means else math.nan


def cv_table(
    summary: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    environments: Sequence[str],
    association: str,
    metric: str = "E",
) -> str:
    """Approach x environment: mean ± 95 % CI of ``metric`` in the held-out environment, and the average."""
    by = lookup(summary, "association", "environment")
    rows = []
    for a in approaches:
        cells = [cell(by.get((association, e, a, metric))) for e in environments]
        avg = average_row(by, association, a, environments, metric)
        rows.append([approach_label(a), *cells, f"{avg:.2f}" if math.isfinite(avg) else "–"])
    return markdown_table(["Approach", *(environment_title(e) for e in environments), "Average"], rows)


def versus_table(
    summary: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    environments: Sequence[str],
    association: str,
    cell_of: Callable[[Mapping[str, Any]], str],
    metric: str = "E",
    versus: str = "ours",
) -> str:
    """``versus`` (the approach the summary t-tests every other one against: the evaluation's reference)
    against each approach per held-out environment, each cell ``cell_of`` its summary row."""
    by = lookup(summary, "association", "environment")
    rows = []
    for a in approaches:
        if a == versus:
            continue
        cells = []
        for e in environments:
            r = by.get((association, e, a, metric))
            cells.append("–" if r is None else cell_of(r))
        rows.append([approach_label(a), *cells])
    head = [f"{reference_name(versus, start=True)} vs.", *map(environment_title, environments)]
    return markdown_table(head, rows)


def p_cell(r: Mapping[str, Any]) -> str:
    """Two-sided p-values, Welch / paired by seed."""
    return f"{format_p(r['p_welch'])} / {format_p(r['p_paired'])}"


def power_cell(r: Mapping[str, Any]) -> str:
    """The seeds a true difference as large as the measured one needs (paired test), and in brackets the
    smallest difference these runs find reliably (``lmslam.report.common.paired_reach``)."""
    found, needed = paired_reach(r)
    return "–" if math.isnan(needed) or math.isnan(found) else f"{format_seeds(needed)} ({found:.2f})"


def paired_cell(r: Mapping[str, Any]) -> str:
    """The paired p-value, then `power_cell`."""
    return f"{format_p(r['p_paired'])}; {power_cell(r)}"


def robust_section(
    kernel: Sequence[Mapping[str, Any]],
    gaussian: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    environments: Sequence[str],
    association: str,
    robust: RobustVariant,
    versus: str = "ours",
) -> list[str]:
    """Table II with the robust back end, ``versus`` (the approach every other one is t-tested against: the
    evaluation's reference) against each there, and the table of the Gaussian runs of the same seeds beside
    it."""
    return [
        "",
        *robust_intro(robust, association, " per environment"),
        cv_table(kernel, approaches, environments, association),
        f"\nTwo-sided p-values of {reference_name(versus)} against each approach there (Welch / paired by "
        "seed):\n",
        versus_table(kernel, approaches, environments, association, p_cell, versus=versus),
        "\nThe Gaussian back end's E on the same seeds:\n",
        cv_table(gaussian, approaches, environments, association),
    ]


def rule_search_section(
    search: Mapping[str, Any], approaches: Sequence[str], environments: Sequence[str]
) -> list[str]:
    """The rule search's tables: the rule each fold chose and its E in the fold's training environments
    (Equidistant's beside it), then Table II with the chosen rules held out, and the p-values of the
    rule against each approach; no lines without a search."""
    if not search:
        return []
    nn, best, training = search["association"], search["best"], search["training"]
    chose = [[environment_title(e), best[e], f"{training[e]['rule']:.2f}",
              f"{training[e]['equidistant']:.2f}"] for e in environments if e in best]  # fmt: skip
    by = lookup(search["held_out"], "association", "environment")
    p_rows = [
        [approach_label(a), *(format_p(by[(nn, e, a, "E")]["p_welch"]) if (nn, e, a, "E") in by else "–"
                              for e in environments)]
        for a in approaches
    ]  # fmt: skip
    return [
        f"\n{rule_search_heading(search, approaches, ' per environment')}",
        f"{search['rules']} rules on the place class and the distance to the nearest marker (drop at these "
        "place classes unless a marker lies within the gap: `lmslam.policy.place.PlacePolicy`), each on the "
        "same training seeds in every environment as Equidistant. Each fold chooses the rule with the lowest "
        "mean E over its four training environments, as its policy was learned there:\n",
        markdown_table(["Held out", "Rule chosen", "E in training", "Equidistant in training"], chose),
        "\nThe chosen rules in their held-out environments, beside the approaches of Table II:\n",
        cv_table(search["held_out"], [FOLD_RULE, *approaches], environments, nn),
        "\nTwo-sided p-values (Welch) of the fold's rule against each approach:\n",
        markdown_table(["Rule vs.", *(environment_title(e) for e in environments)], p_rows),
        *both_sets_section(search.get("both") or [], approaches, environments, nn),
    ]


def both_sets_section(
    both: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    environments: Sequence[str],
    association: str,
) -> list[str]:
    """The fold's rule over the evaluation's and the replication's seeds: E per environment and the
    two-sided paired p-value of it against each approach; no lines without a replication."""
    if not both:
        return []
    by = lookup(both, "association", "environment")
    rows = [
        [approach_label(a), *(format_p(by[(association, e, a, "E")]["p_paired"])
                              if (association, e, a, "E") in by else "–" for e in environments)]
        for a in approaches
    ]  # fmt: skip
    return [
        "\nOver the evaluation's and the replication's seeds together, mean E:\n",
        cv_table(both, [FOLD_RULE, *approaches], environments, association),
        "\nTwo-sided p-values of the fold's rule against each approach there, paired by seed:\n",
        markdown_table(["Rule vs.", *(environment_title(e) for e in environments)], rows),
    ]


class Crossval(Experiment):
    name = "crossval"
    title = "Table II: five-fold cross-validation of E (Sec. V-C)"
    config_cls = CrossvalConfig

    def __init__(self, args: Any) -> None:
        super().__init__(args)
        c = self.config
        self.environments, self.real = indoor_environments(c.environments_real, c.environments_procedural)

    def _fold(self, held_out: str) -> LearnConfig:
        c = self.config
        train = [e for e in self.environments if e != held_out]
        return learning_config(c.learn, train, c.episode, c.world_seed, c.n_features)

    def _tasks(self, held_out: str, learned: Any) -> tuple[list[EpisodeTask], list[EpisodeTask]]:
        """The evaluation's runs in ``held_out``, then the replication's (if any); and the robust back
        end's (if any)."""
        c = self.config
        policies = {a: make_approach(a, held_out, learned) for a in c.evaluation.approaches}
        return evaluation_tasks(
            held_out, c.world_seed, c.n_features, policies, c.episode, c.evaluation, c.replication,
            c.robust_backend,
        )  # fmt: skip

    def _rules(self) -> tuple[dict[str, Any], list[int]]:
        """The rule search's rules (every place class any environment discerns, `RuleSearch`) and its
        training seeds; none without a search."""
        from lmslam.world import load_environment

        c = self.config
        if not c.rule_search.runs:
            return {}, []
        seeds = c.rule_search.seeds(c.evaluation, c.replication)
        worlds = [
            load_environment(e, seed=c.world_seed, n_features=c.n_features or None) for e in self.environments
        ]
        classes = sorted({p for w in worlds for p in w.place_classes})
        return c.rule_search.rules(classes), seeds

    def _rule_tasks(
        self, env: str, policies: Mapping[str, Any], seeds: Sequence[int]
    ) -> tuple[list[EpisodeTask], dict[str, str]]:
        """`rule_tasks` in ``env`` with the evaluation's first association."""
        c = self.config
        episode = with_association(c.episode, c.evaluation.associations[0])
        return rule_tasks(env, c.world_seed, c.n_features, episode, policies, seeds)

    def _training_tasks(
        self, rules: Mapping[str, Any], seeds: Sequence[int]
    ) -> tuple[list[EpisodeTask], dict[str, str]]:
        """Every rule and Equidistant on the training seeds in every environment, and each fingerprint's
        label (the same in all)."""
        tasks: list[EpisodeTask] = []
        labels: dict[str, str] = {}
        for env in self.environments if rules else []:
            equidistant = make_approach("equidistant", env, None)
            more, labels = self._rule_tasks(env, {**rules, "equidistant": equidistant}, seeds)
            tasks += more
        return tasks, labels

    def plan(self) -> Plan:
        c = self.config
        plan = Plan()
        if not self.real:
            plan.notes.append(
                "real maps not found: procedural office buildings " + ", ".join(self.environments)
            )
        for env in self.environments:
            lc = self._fold(env)
            folder = learn_folder(self.folder.path, f"fold-{env}", lc)
            ep_s = self.episode_seconds(c.timing, env)
            if c.evaluation.learns:
                plan += self.estimate_learning(folder, lc, ep_s, c.timing.twins_per_episode)
            tasks, robust = self._tasks(env, planned_policy(folder, lc))
            nn = c.evaluation.associations[0]
            plan += self.estimate_tasks(tasks + robust, ep_s, c.timing.variant_factor, nn)
        rules, seeds = self._rules()
        ev = c.evaluation
        train, _ = self._training_tasks(rules, seeds)
        for env in self.environments if rules else []:
            mine = [t for t in train if t.key["environment"] == environment_label(env)]
            # the fold's rule is chosen after the training runs: until then any rule's runs stand in for it
            held_seeds = c.replication.held_out(ev)
            held = [self._rule_tasks(env, {k: r}, held_seeds)[0] for k, r in rules.items()]
            chosen = chosen_rule_tasks(held, self.journal)
            plan += self.estimate_tasks(mine + chosen, self.episode_seconds(c.timing, env))
        return plan

    def run(self, executor: Executor) -> None:
        c, ev = self.config, self.config.evaluation
        replication = c.replication.seeds(ev)
        self.write_manifest(
            {
                "learning_root": c.learn.seed,
                "world_seed": c.world_seed,
                "environments": self.environments,
                "replication_root": c.replication.seed,
                "replication": replication,
            },
            ev,
        )
        rows: list[dict[str, Any]] = []
        robust_rows: list[dict[str, Any]] = []
        folds = {}
        for env in self.environments:
            policy = None
            if ev.learns:
                lc = self._fold(env)
                learned = learn(
                    learn_folder(self.folder.path, f"fold-{env}", lc),
                    lc,
                    executor,
                    self.workers,
                    desc=f"[{self.name}] learn without {env}",
                    quiet=self.args.quiet,
                )
                folds[env] = learned.summary() | {"train": list(lc.environments)}
                policy = learned.policy
            tasks, robust = self._tasks(env, policy)
            done = evaluate(
                tasks + robust, self.journal, executor, f"[{self.name}] evaluate {env}", self.args.quiet
            )
            gaussian, kernel = split_variant(done, robust)
            rows += gaussian
            robust_rows += kernel
        again = set(replication)
        first = [r for r in rows if r["seed"] not in again]
        repeated = [r for r in rows if r["seed"] in again]
        search = self.rule_search(executor, first, repeated)
        self.summarize(first, folds, repeated, robust_rows, search)

    def rule_search(
        self, executor: Executor, first: Sequence[Mapping[str, Any]], again: Sequence[Mapping[str, Any]]
    ) -> dict[str, Any]:
        """Run the rule search (`RuleSearch`): every rule and Equidistant on the training seeds in every
        environment; per fold the rule with the lowest mean E over its four training environments, then
        run in the held-out one on the evaluation's and the replication's seeds. Summarised for meta.json
        against every approach there (``first``: their rows on the evaluation's seeds; ``again``: on the
        replication's, for E over both sets paired by seed); empty without a search."""
        c, ev = self.config, self.config.evaluation
        rules, seeds = self._rules()
        tasks, label = self._training_tasks(rules, seeds)
        if not tasks:
            return {}
        rows = evaluate(tasks, self.journal, executor, f"[{self.name}] rule search", self.args.quiet)
        means: dict[tuple[str, str], list[float]] = {}
        failed: dict[tuple[str, str], int] = {}
        for r in rows:
            key = (r["environment"], label[r["fingerprint"]])
            if r["failed"]:
                failed[key] = failed.get(key, 0) + 1
            else:
                means.setdefault(key, []).append(float(r["E"]))
        envs = {env: environment_label(env) for env in self.environments}

        def mean_e(rule: str, held_out: str) -> float:  # over the fold's training environments (inf: no run)
            runs = [means.get((e, rule), [math.inf]) for env, e in envs.items() if env != held_out]
            return float(np.mean([np.mean(r) for r in runs]))

        def rank(rule: str, held_out: str) -> tuple[int, float]:
            """Fewest failed training runs first: a rule whose bad episodes fail outright must not win on
            the mean of the rest."""
            fails = sum(failed.get((e, rule), 0) for env, e in envs.items() if env != held_out)
            return fails, mean_e(rule, held_out)

        best = {env: min(rules, key=lambda k: rank(k, env)) for env in self.environments}
        training = {env: {"rule": mean_e(best[env], env), "equidistant": mean_e("equidistant", env)}
                    for env in self.environments}  # fmt: skip
        held: list[EpisodeTask] = []
        seeds = c.replication.held_out(ev)
        for env in self.environments:
            held += self._rule_tasks(env, {best[env]: rules[best[env]]}, seeds)[0]
        done = evaluate(held, self.journal, executor, f"[{self.name}] chosen rules", self.args.quiet)
        nn = ev.associations[0]
        evaluated = [r for r in first if r["association"] == nn]
        group = ["association", "environment"]
        held_out, both = chosen_rule_summaries(done, FOLD_RULE, evaluated, again, group)
        return {"runs": c.rule_search.runs, "seed": c.rule_search.seed, "rules": len(rules), "best": best,
                "name": FOLD_RULE, "association": nn, "training": training, "held_out": held_out,
                "both": both}  # fmt: skip

    def summarize(
        self,
        rows: list[dict[str, Any]],
        folds: Mapping[str, Any],
        replication: Sequence[Mapping[str, Any]],
        robust: Sequence[Mapping[str, Any]],
        search: Mapping[str, Any],
    ) -> None:
        """table.md, summary.csv, meta.json and the figure from the evaluation's ``rows``, the
        ``replication``'s, the ``robust`` back end's and the rule ``search``'s (their summaries go to
        meta.json)."""
        from experiments.figures import grouped_bars
        from lmslam.report.paper import PAPER_TABLE2, TABLE2_REAL
        from lmslam.results import summarize_runs

        c, ev = self.config, self.config.evaluation
        envs = self.environments
        group_by = ["association", "environment"]
        ref, name = ev.reference, reference_name(ev.reference)
        summary = summarize_runs(rows, group_by, METRICS, versus=ref)
        nn = ev.associations[0]
        repeated, pooled = replication_summaries(rows, replication, group_by, nn, ref)
        kernel, gaussian = variant_summaries(rows, robust, group_by, ref)
        where = "the real maps" if self.real else "procedural office buildings (the real maps were not found)"
        columns = (
            "Each column: the policy learned in the other four environments:\n\n"
            + "".join(f"- {environment_title(e)} held out: {learning_phrase(folds[e])}\n" for e in envs)
            if ev.learns
            else f"{nothing_learned(ev)}\n"
        )
        text = [
            f"# {self.title}\n",
            f"Environments: {', '.join(envs)} ({where}); {ev.runs} runs per approach and environment "
            f"({self.mode} run). {columns}",
            f"## E, association {association_label(nn)}{PAPERS_TABLE if nn == 'nn' else ''}\n",
            cv_table(summary, ev.approaches, envs, nn),
            f"\nTwo-sided p-values of {name} against each approach (Welch / paired by seed):\n",
            versus_table(summary, ev.approaches, envs, nn, p_cell, versus=ref),
            "\nHow far these runs can see: the seeds a true difference as large as the measured one would "
            f"need for the paired test ({ALPHA:g}, {100 * POWER:g} % power), and in brackets the smallest "
            f"difference in E {ev.runs} paired seeds find that reliably:\n",
            versus_table(summary, ev.approaches, envs, nn, power_cell, versus=ref),
        ]
        for assoc in ev.associations[1:]:
            text += [
                f"\n## E, association {association_label(assoc)} (beyond the paper; {ev.runs_for(assoc)} "
                "runs, the same policies)\n",
                cv_table(summary, ev.approaches, envs, assoc),
            ]
        if replication:
            rep = c.replication
            text += [
                f"\n## Replication: the same policies on {rep.runs} further seeds per environment (root "
                f"{rep.seed}, {association_label(nn)})\n",
                "Beyond the paper: whether the differences above hold on fresh episodes.\n",
                cv_table(repeated, ev.approaches, envs, nn),
                f"\nTwo-sided p-values of {name} against each approach there (Welch / paired by seed):\n",
                versus_table(repeated, ev.approaches, envs, nn, p_cell, versus=ref),
                f"\nBoth sets together ({ev.runs + rep.runs} seeds per approach and environment), mean E:\n",
                cv_table(pooled, ev.approaches, envs, nn),
                f"\n{reference_name(ref, start=True)} against each, paired by seed over both sets: the "
                "two-sided p-value; the seeds a true difference as large as the measured one would need, and "
                "in brackets the smallest difference these pairs find reliably:\n",
                versus_table(pooled, ev.approaches, envs, nn, paired_cell, versus=ref),
            ]
        if robust:
            text += robust_section(kernel, gaussian, ev.approaches, envs, nn, c.robust_backend, ref)
        text += rule_search_section(search, ev.approaches, envs)
        self.write_outputs(
            rows,
            group_by,
            "\n".join(text),
            {
                "environments": envs,
                "real_maps": self.real,
                "runs": ev.runs,
                "associations": list(ev.associations),
                "approaches": list(ev.approaches),
                "folds": folds,
                "replication": c.replication.meta(nn, repeated, pooled),
                "robust_backend": c.robust_backend.meta(nn, kernel, gaussian, robust),
                "rule_search": dict(search),
                "figures": ["table2.png"],
                **ev.unlearned_meta(),
            },
            versus=ref,
        )
        by = lookup(summary, "association", "environment")
        cells = {(environment_title(e), a): (by[(nn, e, a, "E")]["mean"], by[(nn, e, a, "E")]["half"])
                 for e in envs for a in ev.approaches if (nn, e, a, "E") in by}  # fmt: skip
        cells |= {("Average", a): (average_row(by, nn, a, envs), math.nan) for a in ev.approaches}
        paper = None
        labels = [*(environment_title(e) for e in envs), "Average"]
        if self.real and tuple(envs) == TABLE2_REAL:
            paper = {(g, a): v for a, row in PAPER_TABLE2.items() for g, v in zip(labels, row, strict=True)}
        grouped_bars(cells, labels, ev.approaches, self.figure("table2"),
                     f"Table II: E in the held-out environment, mean and 95 % CI over {ev.runs} runs "
                     f"({association_label(nn)})",
                     paper=paper)  # fmt: skip


if __name__ == "__main__":
    raise SystemExit(main(Crossval))
