"""Fig. 1 and Fig. 3 (Sec. V-B): learn in the Manhattan world, then evaluate every approach over held-out
seeds: E, translational and rotational error with 95 % CIs, two-sided t-tests of ours against each; and,
beyond the paper, the same comparison on a second, independent set of seeds (``[replication]``) and with a
robust back end (``[robust_backend]``), a direct search over simple rules on the learned policy's
features (``[rule_search]``, `RuleSearch`), and the learner again with the paired critic
(``[paired_critic]``, `PairedCritic`).

    python -m experiments.manhattan [--quick] [--force] [--workers N] [--out DIR]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from typing import Any, NamedTuple

from experiments.common.environments import check_world
from experiments.common.evaluation import (
    association_summary,
    chosen_rule_summaries,
    chosen_rule_tasks,
    evaluation_tasks,
    make_approach,
    replication_summaries,
    rule_tasks,
    seed_tasks,
    split_variant,
    variant_summaries,
    with_association,
)
from experiments.common.experiment import Experiment, Plan, main
from experiments.common.learning import Learned, learn, learn_folder, learning_config, planned_policy
from experiments.common.runs import DIAGNOSTICS, METRICS, PLACE_KEYS, EpisodeTask, evaluate, place_shares
from experiments.common.settings import (
    PAIRED,
    Evaluation,
    PairedCritic,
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
    results_sections,
    robust_intro,
    rule_search_heading,
    significance_table,
)
from lmslam.config import Seed
from lmslam.learn.config import LearnConfig
from lmslam.policy.place import PlacePolicy
from lmslam.report.common import ascending, error_moves, power_sentence
from lmslam.report.manhattan import paired_effects
from lmslam.results import markdown_table
from lmslam.sim.episode import EpisodeConfig
from lmslam.stats import format_p
from lmslam.world.registry import environment_title


class RuleRuns(NamedTuple):
    """What a rule search runs: the rules by label, the training seeds, the association."""

    rules: dict[str, PlacePolicy]
    seeds: list[int]
    association: str


def best_rule_label(rule: str) -> str:
    """How tables name the rule search's best rule on the evaluation's seeds."""
    return f"Best rule ({rule})"


@dataclasses.dataclass(frozen=True)
class ManhattanConfig:
    environment: str = "manhattan"
    world_seed: Seed = 0
    n_features: int = 0  # 0 = the environment's default (96, as in the paper)
    episode: EpisodeConfig = dataclasses.field(default_factory=EpisodeConfig)
    learn: LearnConfig = dataclasses.field(default_factory=LearnConfig)
    evaluation: Evaluation = dataclasses.field(default_factory=Evaluation)
    replication: Replication = dataclasses.field(default_factory=Replication)
    robust_backend: RobustVariant = dataclasses.field(default_factory=RobustVariant)
    rule_search: RuleSearch = dataclasses.field(default_factory=RuleSearch)
    paired_critic: PairedCritic = dataclasses.field(default_factory=PairedCritic)
    timing: Timing = dataclasses.field(default_factory=Timing)

    def __post_init__(self) -> None:
        check_world(self, "environment")
        self.robust_backend.check(self.evaluation)
        # the replication's and the rule search's seeds checked now, not once the run starts (--estimate
        # passed them)
        self.rule_search.seeds(self.evaluation, self.replication)


def place_table(
    shares: Mapping[str, tuple[dict[str, float], dict[str, float], int]],
    summary: Sequence[Mapping[str, Any]],
    association: str,
) -> str:
    """Approach x place class: share of the drops (share of the decision points), and the mean marker
    returns per run from ``summary``; only the place classes with decision points."""
    present = [p for p in PLACE_KEYS if any(s[1].get(p, 0) > 0 for s in shares.values())]
    returns = lookup(summary, "association")
    out = []
    for a, (drops, decisions, _) in shares.items():
        back = returns.get((association, a, "marker_returns"), {}).get("mean", float("nan"))
        out.append(
            [approach_label(a), *(f"{drops[p]:.2f} ({decisions[p]:.2f})" for p in present), f"{back:.1f}"]
        )
    return markdown_table(["Approach", *present, "marker returns per run"], out)


class Manhattan(Experiment):
    name = "manhattan"
    title = "Fig. 1 and Fig. 3: data association in the Manhattan world (Sec. V-B)"
    config_cls = ManhattanConfig

    def _learn_config(self) -> LearnConfig:
        c = self.config
        return learning_config(c.learn, [c.environment], c.episode, c.world_seed, c.n_features)

    def _tasks(self, learned: Any) -> tuple[list[EpisodeTask], list[EpisodeTask]]:
        """The evaluation's runs, then the replication's (if any); and the robust back end's (if any)."""
        c = self.config
        policies = {a: make_approach(a, c.environment, learned) for a in c.evaluation.approaches}
        return evaluation_tasks(
            c.environment, c.world_seed, c.n_features, policies, c.episode, c.evaluation, c.replication,
            c.robust_backend,
        )  # fmt: skip

    def _search(self) -> RuleRuns:
        """The rule search's rules for the place classes the robot discerns here, its training seeds and
        the evaluation's first association (`RuleSearch`); no rules without a search."""
        from lmslam.world import load_environment

        c = self.config
        if not c.rule_search.runs:
            return RuleRuns({}, [], c.evaluation.associations[0])
        seeds = c.rule_search.seeds(c.evaluation, c.replication)
        world = load_environment(c.environment, seed=c.world_seed, n_features=c.n_features or None)
        return RuleRuns(c.rule_search.rules(world.place_classes), seeds, c.evaluation.associations[0])

    def _training_tasks(self, search: RuleRuns) -> tuple[list[EpisodeTask], dict[str, str]]:
        """Every rule and Equidistant on the search's training seeds, and the label of each fingerprint."""
        if not search.rules:
            return [], {}
        c = self.config
        equidistant = make_approach("equidistant", c.environment, None)
        episode = with_association(c.episode, search.association)
        return rule_tasks(c.environment, c.world_seed, c.n_features, episode,
                          {**search.rules, "equidistant": equidistant}, search.seeds)  # fmt: skip

    def _held_out_tasks(self, search: RuleRuns, label: str) -> list[EpisodeTask]:
        """Rule ``label`` on the evaluation's seeds and the replication's."""
        c, ev = self.config, self.config.evaluation
        episode = with_association(c.episode, search.association)
        seeds = c.replication.held_out(ev)
        return rule_tasks(c.environment, c.world_seed, c.n_features, episode, {label: search.rules[label]},
                          seeds)[0]  # fmt: skip

    def _paired(self) -> tuple[LearnConfig, Any] | None:
        """The paired critic's learning config and folder (`PairedCritic`); None without a budget, or
        without ours (it examines the learner)."""
        lc = self.config.paired_critic.learn_config(self._learn_config())
        if lc is None or not self.config.evaluation.learns:
            return None
        return lc, learn_folder(self.folder.path, f"{self.config.environment}-paired", lc)

    def _paired_tasks(self, policy: Any) -> list[EpisodeTask]:
        """The paired critic's policy on the evaluation's seeds and the replication's (first association)."""
        c, ev = self.config, self.config.evaluation
        seeds = c.replication.held_out(ev)
        episode = with_association(c.episode, ev.associations[0])
        return seed_tasks({}, c.environment, c.world_seed, c.n_features, PAIRED, policy, episode, seeds)

    def plan(self) -> Plan:
        c = self.config
        lc = self._learn_config()
        folder = learn_folder(self.folder.path, c.environment, lc)
        ep_s, twins = self.episode_seconds(c.timing), c.timing.twins_per_episode
        plan = self.estimate_learning(folder, lc, ep_s, twins) if c.evaluation.learns else Plan()
        paired: list[EpisodeTask] = []
        if (pair := self._paired()) is not None:
            plan += self.estimate_learning(pair[1], pair[0], ep_s, twins)
            paired = self._paired_tasks(planned_policy(pair[1], pair[0]))
        tasks, robust = self._tasks(planned_policy(folder, lc))
        search = self._search()
        # the best rule is known after its training runs only: until then any rule's held-out runs stand in
        candidates = [self._held_out_tasks(search, label) for label in search.rules]
        held = chosen_rule_tasks(candidates, self.journal)
        plan += self.estimate_tasks(
            tasks + robust + self._training_tasks(search)[0] + held + paired, ep_s, c.timing.variant_factor,
            c.evaluation.associations[0],
        )
        return plan

    def run(self, executor: Executor) -> None:
        c = self.config
        lc = self._learn_config()
        ev = c.evaluation
        replication = c.replication.seeds(ev)
        self.write_manifest(
            {
                "learning_root": lc.seed,
                "world_seed": c.world_seed,
                "replication_root": c.replication.seed,
                "replication": replication,
            },
            ev,
        )
        learned = None
        if ev.learns:
            learned = learn(
                learn_folder(self.folder.path, c.environment, lc),
                lc,
                executor,
                self.workers,
                desc=f"[{self.name}] learn",
                quiet=self.args.quiet,
            )
        tasks, robust = self._tasks(learned.policy if learned else None)
        kept: dict[tuple[Any, ...], Any] = {}
        nn = self.config.evaluation.associations[0]
        rows = evaluate(
            tasks + robust,
            self.journal,
            executor,
            f"[{self.name}] evaluate",
            self.args.quiet,
            keep=lambda k: k["approach"] in (ev.reference, "never") and k["association"] == nn,
            kept=kept,
        )
        gaussian, kernel = split_variant(rows, robust)
        again = set(replication)
        first = [r for r in gaussian if r["seed"] not in again]
        repeated = [r for r in gaussian if r["seed"] in again]
        search = self.rule_search(executor, first, repeated)
        paired = self.paired_critic(executor, first, repeated)
        summary = self.summarize(first, learned, repeated, kernel, search, paired)
        self.figures(summary, first, tasks, kept)

    def rule_search(
        self, executor: Executor, first: Sequence[Mapping[str, Any]], again: Sequence[Mapping[str, Any]]
    ) -> dict[str, Any]:
        """Run the rule search (`RuleSearch`) and summarise it for meta.json: the rules on the training
        seeds (E, paired against Equidistant there), the best, the best on the evaluation's seeds against
        every approach (``first``: their rows), and its E over both seed sets, paired against each
        (``again``: the replication's rows); empty without a search."""
        from lmslam.results import summarize_runs

        c, search = self.config, self._search()
        tasks, label = self._training_tasks(search)
        if not tasks:
            return {}
        rows = evaluate(tasks, self.journal, executor, f"[{self.name}] rule search", self.args.quiet)
        training = summarize_runs(
            [{**r, "approach": label[r["fingerprint"]]} for r in rows], [], ("E",), versus="equidistant"
        )
        # fewest failed runs first: a rule whose bad episodes fail outright must not win on the rest's mean
        ranks = {r["approach"]: (r["failed"], r["mean"]) for r in training if r["approach"] in search.rules}
        best = min(ranks, key=ranks.__getitem__)
        held = evaluate(self._held_out_tasks(search, best), self.journal, executor,
                        f"[{self.name}] best rule", self.args.quiet)  # fmt: skip
        name = best_rule_label(best)
        evaluated = [r for r in first if r["association"] == search.association]
        held_out, both = chosen_rule_summaries(held, name, evaluated, again, ["association"])
        return {"runs": c.rule_search.runs, "seed": c.rule_search.seed, "rules": len(search.rules),
                "best": best, "best_name": name, "association": search.association, "training": training,
                "held_out": held_out, "both": both}  # fmt: skip

    def paired_critic(
        self, executor: Executor, first: Sequence[Mapping[str, Any]], again: Sequence[Mapping[str, Any]]
    ) -> dict[str, Any]:
        """Learn with the paired critic (`PairedCritic`) and summarise it for meta.json: the learning, the
        range of its Q differences, their standard errors and p(drop), and its policy against every
        approach as the best rule's (``first``, ``again``: see `rule_search`); empty without a budget."""
        import numpy as np

        if (pair := self._paired()) is None:
            return {}
        lc, folder = pair
        learned = learn(folder, lc, executor, self.workers, desc=f"[{self.name}] learn, paired critic",
                        quiet=self.args.quiet)  # fmt: skip
        held = evaluate(self._paired_tasks(learned.policy), self.journal, executor,
                        f"[{self.name}] paired critic", self.args.quiet)  # fmt: skip
        nn = self.config.evaluation.associations[0]
        evaluated = [r for r in first if r["association"] == nn]
        held_out, both = chosen_rule_summaries(held, PAIRED, evaluated, again, ["association"])
        policy = learned.policy
        known = np.all(np.isfinite(policy.q), axis=1)
        diff = (policy.q[:, 1] - policy.q[:, 0])[known]
        q_se = policy.q_se if policy.q_se is not None else np.full_like(policy.q, np.nan)
        se = np.hypot(q_se[known, 0], q_se[known, 1])
        p_drop = policy.p_drop_[known]
        ranges = {"diff": diff, "se": se, "p_drop": p_drop}
        spans = {k: [float(v.min()), float(v.max())] if v.size else [] for k, v in ranges.items()}
        return {"learning": learned.summary(), "phrase": learned.phrase(), "tolerance": lc.tolerance,
                "states": int(known.sum()), **spans, "association": nn, "held_out": held_out,
                "both": both}  # fmt: skip

    def summarize(
        self,
        rows: list[dict[str, Any]],
        learned: Learned | None,
        replication: Sequence[Mapping[str, Any]],
        robust: Sequence[Mapping[str, Any]],
        search: Mapping[str, Any],
        paired: Mapping[str, Any],
    ) -> list[dict[str, Any]]:
        """table.md, summary.csv and meta.json from the evaluation's ``rows``, the ``replication``'s, the
        ``robust`` back end's, the rule ``search`` (`rule_search`) and the ``paired`` critic's
        (`paired_critic`; their summaries go to meta.json, so that summary.csv holds one row per approach
        and metric); ``learned``: None where nothing was learned."""
        from lmslam.results import summarize_runs

        c, ev = self.config, self.config.evaluation
        nn, ref = ev.associations[0], ev.reference
        summary = summarize_runs(rows, ["association"], (*METRICS, *DIAGNOSTICS), versus=ref)
        repeated, pooled = replication_summaries(rows, replication, ["association"], nn, ref)
        kernel, gaussian_summary = variant_summaries(rows, robust, ["association"], ref)
        shares = {
            a: place_shares([r for r in rows if r["approach"] == a and r["association"] == nn])
            for a in ev.approaches
            if a != "never"
        }
        elsewhere = "" if c.environment == "manhattan" else f", run in {environment_title(c.environment)}"
        text = [
            f"# {self.title}{elsewhere}\n",
            f"Environment `{c.environment}`, {ev.runs} runs per approach ({self.mode} run)"
            + (f", policy learned in {learned.phrase()}.\n" if learned else f". {nothing_learned(ev)}\n"),
            *results_sections(summary, ev, rows),
            f"## Where the markers go ({association_label(nn)})\n",
            "Share of the drops per place class (in brackets: share of the decision points there, what "
            "dropping without regard to place would give), and how often per run a marker came back into "
            "view after the robot had left it:\n",
            place_table(shares, summary, nn),
            "",
            *replication_section(repeated, pooled, summary, ev.approaches, nn, c.replication, ref),
            *robust_section(kernel, gaussian_summary, ev.approaches, nn, c.robust_backend, ref),
            *rule_search_section(search, ev.approaches),
            *paired_critic_section(paired, ev.approaches),
        ]
        self.write_outputs(
            rows,
            ["association"],
            "\n".join(text),
            {
                "environment": c.environment,
                "runs": ev.runs,
                "associations": list(ev.associations),
                "by_association": association_summary(rows, ev.associations, ref),
                "approaches": list(ev.approaches),
                "learning": learned.summary() if learned else {},
                "place_shares": {a: {"drops": d, "decisions": n, "n": k} for a, (d, n, k) in shares.items()},
                "replication": c.replication.meta(nn, repeated, pooled),
                "robust_backend": c.robust_backend.meta(nn, kernel, gaussian_summary, robust),
                "rule_search": dict(search),
                "paired_critic": dict(paired),
                "figures": ["fig1.png", "fig3.png", "learning_curve"],
                **ev.unlearned_meta(),
            },
            versus=ref,
        )
        return summary

    def figures(
        self,
        summary: list[dict[str, Any]],
        rows: list[dict[str, Any]],
        tasks: list[EpisodeTask],
        kept: Mapping[tuple[Any, ...], Any],
    ) -> None:
        from experiments.figures import MapPanel, error_bars, map_panels
        from lmslam.world import load_environment

        c, ev = self.config, self.config.evaluation
        nn = ev.associations[0]
        error_bars(
            summary,
            ev.approaches,
            METRICS[:3],
            self.figure("fig3"),
            f"Fig. 3: errors in {environment_title(c.environment)}, mean and 95 % CI over {ev.runs} runs "
            f"({association_label(nn)})",
            where={"association": nn},
        )
        # the paper's Fig. 1 illustrates what markers do; the median run of a weak effect shows nothing, so
        # take the run at the 90th percentile of the gain, and say so in the title
        seed = representative_seed(rows, nn, quantile=0.9, reference=ev.reference)
        if seed is None:
            return
        pick = {t.key["approach"]: t for t in tasks if t.key["seed"] == seed and t.key["association"] == nn}
        world = load_environment(c.environment, seed=c.world_seed, n_features=c.n_features or None)
        panels = []
        name = reference_name(ev.reference)
        for approach, label in (
            ("never", "without markers (Never)"),
            (ev.reference, f"with markers deployed by {name}"),
        ):
            task = pick[approach]
            r = kept.get(self.journal.key_of(task.key)) or task()
            panels.append(
                MapPanel(
                    f"{label}: E = {r.E:g}",
                    r.est_path,
                    r.features_est,
                    r.markers_est,
                    features_true=r.features_true,
                    path_true=r.true_path,
                )
            )
        map_panels(
            panels,
            self.figure("fig1"),
            f"Fig. 1: estimated features and path, {c.environment}, seed {seed} "
            f"(the run at the 90th percentile of the gain of {name} over Never)",
            occupancy=world.map,
        )


def replication_section(
    repeated: Sequence[Mapping[str, Any]],
    pooled: Sequence[Mapping[str, Any]],
    summary: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    association: str,
    replication: Replication,
    versus: str = "ours",
) -> list[str]:
    """The replication's significance table, the order of the approaches by E on each seed set, and the
    paired tests of ``versus`` (the approach every other one is t-tested against: the evaluation's
    reference) against each over both sets together (``pooled``) and how far they can see; no lines without
    a replication."""
    if not repeated:
        return []

    def order(rows: Sequence[Mapping[str, Any]]) -> str:
        by = lookup(rows, "association")
        means = {approach_label(a): by[(association, a, "E")]["mean"] for a in approaches
                 if (association, a, "E") in by}  # fmt: skip
        return ascending(means)

    by = lookup(pooled, "association")
    pooled_e = [r for r in pooled if (r["association"], r["metric"]) == (association, "E")]
    paired = ", ".join(
        f"{approach_label(a)} {format_p(by[(association, a, 'E')]['p_paired'])}"
        for a in approaches
        if a != versus and (association, a, "E") in by
    )
    return [
        f"## Replication: the same policies on {replication.runs} further seeds (root {replication.seed}, "
        f"{association_label(association)})\n",
        "Beyond the paper: whether the differences above hold on fresh episodes.\n",
        significance_table(repeated, approaches, association, versus=versus),
        "",
        f"Order by mean E, first seeds: {order(summary)}.\n",
        f"Order by mean E, replication: {order(repeated)}.\n",
        f"Both sets together, paired by seed: {order(pooled)}; p (paired) of {reference_name(versus)} "
        f"against each: {paired}.\n",
        *filter(None, [power_sentence(pooled_e, reference_name(versus))]),
    ]


def robust_section(
    kernel: Sequence[Mapping[str, Any]],
    gaussian: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    association: str,
    robust: RobustVariant,
    versus: str = "ours",
) -> list[str]:
    """The significance table of the robust back end's runs (``versus``: the approach every other one is
    t-tested against, the evaluation's reference) and how the errors of it and Never moved from the Gaussian
    back end's on the same seeds (``gaussian``: their summary); no lines without such runs."""
    if not kernel:
        return []
    moves = error_moves(gaussian, kernel, [a for a in dict.fromkeys((versus, "never")) if a in approaches])
    return [
        "",
        *robust_intro(robust, association),
        significance_table(kernel, approaches, association, versus=versus),
        "",
        f"Gaussian -> {robust.kernel}, the same seeds: {moves}.\n",
    ]


def rule_search_section(search: Mapping[str, Any], approaches: Sequence[str]) -> list[str]:
    """The rule search's tables: every rule's E on the training seeds, paired against Equidistant there,
    and the best rule's significance table on the evaluation's seeds; no lines without a search."""
    if not search:
        return []
    training = lookup(search["training"])
    rules = [r for r in search["training"] if r["metric"] == "E" and r["approach"] != "equidistant"]
    rows = [[r["approach"], cell(r), format_p(r["p_paired"])] for r in sorted(rules, key=lambda r: r["mean"])]
    rows.append(["Equidistant", cell(training[("equidistant", "E")]), ""])
    name = search["best_name"]
    return [
        "",
        rule_search_heading(search, approaches),
        f"{search['rules']} rules on the place class and the distance to the nearest marker (drop at these "
        "place classes unless a marker lies within the gap: `lmslam.policy.place.PlacePolicy`), each on the "
        "same training seeds as Equidistant; p: paired against Equidistant there.\n",
        markdown_table(["Rule", "E", "p (paired)"], rows),
        "",
        f"The best there, {search['best']}, on the evaluation's seeds (p: of it against each):\n",
        significance_table(search["held_out"], [name, *approaches], search["association"], versus=name),
        "",
        *both_sets_line(search.get("both") or [], name, approaches),
    ]


def paired_critic_section(paired: Mapping[str, Any], approaches: Sequence[str]) -> list[str]:
    """The paired critic's learning, the size of the single decisions' effects it measured, and its
    policy's significance table on the evaluation's seeds; no lines without it."""
    if not paired:
        return []
    measured = paired_effects(paired)
    measured = measured[0].upper() + measured[1:]
    return [
        "",
        "## Is it the critic's noise? The paired critic (beyond the paper, tolerance "
        f"{paired['tolerance']:g} E on each difference)\n",
        "The learner again, each episode with a twin per state it visits: the same seed, the other action "
        "at that state's first visit (`lmslam.learn.paired`), so that Q(drop) - Q(keep) is measured without "
        f"the spread of E between episodes. Learned in {paired['phrase']}. {measured}. "
        "On the evaluation's seeds (p: of it against each):\n",
        significance_table(paired["held_out"], [PAIRED, *approaches], paired["association"], versus=PAIRED),
        "",
        *both_sets_line(paired.get("both") or [], PAIRED, approaches),
    ]


def both_sets_line(both: Sequence[Mapping[str, Any]], name: str, approaches: Sequence[str]) -> list[str]:
    """The best rule's E over the evaluation's and the replication's seeds, paired by seed against each
    approach; no line without a replication."""
    by = {r["approach"]: r for r in both if r["metric"] == "E"}
    if name not in by:
        return []
    others = "; ".join(
        f"{approach_label(a)} {by[a]['mean']:.2f} (p {format_p(by[a]['p_paired'])})"
        for a in approaches
        if a in by
    )
    return [
        f"Over the evaluation's and the replication's seeds ({by[name]['n']} runs, paired by seed) it has E "
        f"{by[name]['mean']:.2f}: {others}.\n"
    ]


def representative_seed(
    rows: Sequence[Mapping[str, Any]], association: str, quantile: float = 0.5, reference: str = "ours"
) -> int | None:
    """The seed whose improvement of ``reference`` (ours, or the evaluation's reference without it) over
    Never is at ``quantile`` of all improvements (0.5: the median one, neither a lucky nor an unlucky run),
    among seeds where both succeeded; None where there is none, or the reference is Never itself (nothing
    to contrast). A Never that ran once (its episode cannot depend on the seed, as on a recorded run)
    stands for every seed."""
    import numpy as np

    if reference == "never":
        return None
    ok = [r for r in rows if r["association"] == association and not r["failed"]]
    reference_e = {r["seed"]: r["E"] for r in ok if r["approach"] == reference}
    never = {r["seed"]: r["E"] for r in ok if r["approach"] == "never"}
    if len(never) == 1:
        never = dict.fromkeys(reference_e, next(iter(never.values())))
    seeds = sorted(set(reference_e) & set(never))
    if not seeds:
        return None
    gain = np.array([never[s] - reference_e[s] for s in seeds])
    return seeds[int(np.argmin(np.abs(gain - np.quantile(gain, quantile, method="nearest"))))]


if __name__ == "__main__":
    raise SystemExit(main(Manhattan))
