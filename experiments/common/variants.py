"""The skeleton of the drivers beyond the paper that ask what markers gain under variants of the robot or
its back end (`experiments/robust_backend.py`: the kernel on the feature factors;
`experiments/place_recognition.py`: loop closures the robot finds by itself; `experiments/aliasing.py`:
false ones, Gaussian and robust). The naive deployments and the heuristics run over the same seeds under
each variant, with Never under the same variant as the reference, in Manhattan and an indoor map. Nothing
is learned."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from typing import Any, ClassVar

import numpy as np

from experiments.common.environments import check_world, indoor_environments
from experiments.common.evaluation import episode_tasks, make_approach
from experiments.common.experiment import Experiment, Plan
from experiments.common.runs import DIAGNOSTICS, METRICS, OPTIONAL_COLUMNS, EpisodeTask, evaluate
from experiments.common.settings import Evaluation, Timing
from experiments.common.tables import approach_label, association_label, cell, lookup
from lmslam.config import Seed, replace
from lmslam.errors import ConfigError
from lmslam.results import markdown_table, summarize_runs
from lmslam.sim.episode import EpisodeConfig
from lmslam.stats import format_p
from lmslam.world.registry import environment_label, environment_title


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """What every sweep shares; a driver's config adds its variants."""

    #: Always run; then the indoor maps (their procedural stand-ins without the real maps).
    environments: tuple[str, ...] = ("manhattan",)
    environments_real: tuple[str, ...] = ("fr079-a",)
    environments_procedural: tuple[str, ...] = ("office-6",)
    world_seed: Seed = 0
    n_features: int = 0  # 0 = each environment's default
    episode: EpisodeConfig = dataclasses.field(default_factory=EpisodeConfig)
    evaluation: Evaluation = dataclasses.field(default_factory=lambda: Evaluation.of_baselines(100, 2021))
    timing: Timing = dataclasses.field(default_factory=Timing)

    def __post_init__(self) -> None:
        check_world(self, "environments", "environments_real", "environments_procedural")
        self.evaluation.check_baselines_only()

    @staticmethod
    def check_values(key: str, values: Sequence[Any], check: Callable[[Any], object], least: int = 2) -> None:
        """``values`` (of config key ``key``): at least ``least``, all different as the tables print them,
        each passing ``check`` (the ConfigError it raises named as ``key``)."""
        printed = {f"{v:g}" if isinstance(v, float) else str(v) for v in values}
        if len(values) < least or len(printed) != len(values):
            many = "one or more values" if least == 1 else f"at least {least} values"
            raise ConfigError(key, f"name {many}, each once (as printed), got {list(values)}")
        for v in values:
            try:
                check(v)
            except ConfigError as err:
                raise ConfigError(key, err.why) from None

    def check_left_out(self, set_by: Mapping[str, str]) -> None:
        """The episode settings the variants set (dotted key under ``episode`` -> the key that sets them) are
        left at their defaults: given for all variants, they would be overwritten without a word."""
        for dotted, key in set_by.items():
            mine, default = self.episode, EpisodeConfig()
            for part in dotted.split("."):
                mine, default = getattr(mine, part), getattr(default, part)
            if mine != default:
                raise ConfigError(f"episode.{dotted}", f"is set by {key!r}: leave it out")


def variant_table(
    summary: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    column: str,
    variants: Mapping[Any, str],
    environment: str,
) -> str:
    """Approach x variant (``variants``: journal value -> label) in one environment: E (ratio to Never's,
    paired p against Never) and the mean translational error (paired p against Never)."""
    by = lookup(summary, "environment", column)
    rows = []
    for a in approaches:
        cells = []
        for v in variants:
            e, tr = (by.get((environment, v, a, m)) for m in ("E", "trans_err"))
            if e is None or tr is None:
                cells += ["–", "–"]
            elif a == "never":
                cells += [cell(e), f"{tr['mean']:.3f}"]
            else:
                cells += [
                    f"{cell(e)} ({e['ratio_to_reference']:.2f}, p {format_p(e['p_paired'])})",
                    f"{tr['mean']:.3f} (p {format_p(tr['p_paired'])})",
                ]
        rows.append([approach_label(a), *cells])
    head = [h for k in variants.values() for h in (f"E, {k} (÷ Never, p)", f"transl. error [m], {k} (p)")]
    return markdown_table(["Approach", *head], rows)


class VariantSweep(Experiment, abstract=True):
    """A driver over variants of the episode config. Subclasses set ``groups`` to the one journal column
    naming the variant and implement `variants` and `describe`; ``columns`` names optional journal columns
    it averages per episode, `extra_meta` adds what else the report needs and `draw` the figures."""

    config_cls: ClassVar[type[SweepConfig]]

    def __init__(self, args: Any) -> None:
        super().__init__(args)
        c = self.config
        indoor, self.real = indoor_environments(c.environments_real, c.environments_procedural)
        self.environments = [*c.environments, *indoor]
        (self.column,) = self.groups

    def variants(self) -> dict[Any, tuple[str, dict[str, Any]]]:
        """Each variant's journal value -> (its label in tables, its overrides of the episode config), the
        reference first."""
        raise NotImplementedError

    def describe(self) -> str:
        """What the variants change, for the table's heading."""
        raise NotImplementedError

    def extra_meta(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        """meta.json's entries beyond those every sweep writes, from the runs' journal ``rows``."""
        return {}

    def per_episode(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, list[float]]]:
        """The mean of each of the driver's optional journal columns (``columns``) per episode, by what it
        counts, environment and variant."""
        def mean(column: str, env: str, value: Any) -> float:
            n = [r[column] for r in rows if r["environment"] == env and r[self.column] == value]
            return round(float(np.mean(n)), 2) if n else float("nan")

        return {
            OPTIONAL_COLUMNS[c][1]: {environment_label(e): [mean(c, e, v) for v in self.variants()]
                                     for e in self.environments}
            for c in self.columns
        }  # fmt: skip

    def note(self, environment: str, meta: Mapping[str, Any]) -> str:
        """The counts per episode under an environment's table."""
        lines = []
        for what, by_env in meta["per_episode"].items():
            counts = zip(meta["variant_labels"], by_env[environment], strict=True)
            per = "; ".join(f"{k}: {n:.1f}" for k, n in counts)
            lines.append(f"{what.capitalize()} per episode: {per}.")
        return "\n".join(lines)

    def draw(self, summary: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> dict[str, str]:
        """The figures, if any, from the summary rows and meta.json's entries: file name -> caption."""
        return {}

    def episode(self, overrides: Mapping[str, Any]) -> EpisodeConfig:
        return replace(self.config.episode, **overrides)

    def _tasks(self) -> list[EpisodeTask]:
        c = self.config
        tasks = []
        for env in self.environments:
            policies = {a: make_approach(a, environment_label(env), None) for a in c.evaluation.approaches}
            for value, (_, overrides) in self.variants().items():
                tasks += episode_tasks({self.column: value}, env, c.world_seed, c.n_features, policies,
                                       self.episode(overrides), c.evaluation)  # fmt: skip
        return tasks

    def plan(self) -> Plan:
        plan = self.estimate_tasks(self._tasks(), self.episode_seconds(self.config.timing))
        if not self.real and self.config.environments_procedural:
            stand_ins = ", ".join(self.config.environments_procedural)
            plan.notes.append(f"real maps not found: procedural office buildings {stand_ins}")
        return plan

    def run(self, executor: Executor) -> None:
        c, ev = self.config, self.config.evaluation
        self.write_manifest({"world_seed": c.world_seed, "environments": self.environments}, ev)
        rows = evaluate(self._tasks(), self.journal, executor, f"[{self.name}] evaluate", self.args.quiet)
        group_by = ["environment", self.column, "association"]
        summary = summarize_runs(rows, group_by, (*METRICS, *DIAGNOSTICS), versus="never")
        labels = {value: label for value, (label, _) in self.variants().items()}
        envs = [environment_label(e) for e in self.environments]
        meta = {
            "environments": envs,
            "real_maps": self.real,
            "variant_column": self.column,
            "variants": list(labels),
            "variant_labels": list(labels.values()),
            "runs": ev.runs,
            "approaches": list(ev.approaches),
            "associations": list(ev.associations),
            "variant_description": self.describe(),
            "per_episode": self.per_episode(rows),
            **self.extra_meta(rows),
        }
        text = [
            f"# {self.title}\n",
            f"{ev.runs} runs per approach, environment and variant ({self.mode} run), association "
            f"{association_label(ev.associations[0])}, the same seeds everywhere. {self.describe()} p: "
            "two-sided paired t-test against Never under the same variant.\n",
        ]
        for env in envs:
            table = variant_table(summary, ev.approaches, self.column, labels, env)
            text += [f"## {environment_title(env)}\n", table]
            if note := self.note(env, meta):
                text.append(note)
            text.append("")
        meta["figures"] = self.draw(summary, meta)
        self.write_outputs(rows, group_by, "\n".join(text), meta, versus="never")
