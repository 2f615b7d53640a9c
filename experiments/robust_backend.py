"""Beyond the paper: does a robust back end let the markers gain more? The naive deployments and the
heuristics over the same seeds, with the feature observations in iSAM2 Gaussian and under an M-estimator
(`lmslam.slam.config.SlamConfig.robust_kernel`; markers stay Gaussian). In a Gaussian graph a marker's loop
closure is averaged with the features that were associated wrongly; under a robust kernel it can outvote
them. Nothing is learned.

    python -m experiments.robust_backend [--quick] [--force] [--workers N] [--out DIR]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from typing import Any

from experiments.common.environments import indoor_environments
from experiments.common.evaluation import episode_tasks, make_approach
from experiments.common.experiment import Experiment, Plan, main
from experiments.common.runs import DIAGNOSTICS, METRICS, EpisodeTask, evaluate
from experiments.common.settings import Evaluation, Timing, episode_seeds
from experiments.common.tables import approach_label, association_label, cell, lookup
from lmslam.config import Seed, replace
from lmslam.errors import ConfigError
from lmslam.results import markdown_table, summarize_runs
from lmslam.sim.episode import EpisodeConfig
from lmslam.slam.config import SlamConfig
from lmslam.stats import format_p
from lmslam.world.registry import environment_label, environment_title


@dataclasses.dataclass(frozen=True)
class RobustBackendConfig:
    #: Always run; then the indoor maps (their procedural stand-ins without the real maps).
    environments: tuple[str, ...] = ("manhattan",)
    environments_real: tuple[str, ...] = ("fr079-a",)
    environments_procedural: tuple[str, ...] = ("office-6",)
    #: ``slam.robust_kernel`` values, the first the reference ("none": Gaussian), at ``robust_scale``.
    kernels: tuple[str, ...] = ("none", "cauchy")
    robust_scale: float = 1.0
    world_seed: Seed = 0
    n_features: int = 0  # 0 = each environment's default
    episode: EpisodeConfig = dataclasses.field(default_factory=EpisodeConfig)
    evaluation: Evaluation = dataclasses.field(default_factory=lambda: Evaluation.of_baselines(100, 2021))
    timing: Timing = dataclasses.field(default_factory=Timing)

    def __post_init__(self) -> None:
        if len(self.kernels) < 2 or len(set(self.kernels)) != len(self.kernels):
            raise ConfigError("kernels", f"name at least two different kernels, got {list(self.kernels)}")
        for k in self.kernels:
            try:
                SlamConfig(robust_kernel=k, robust_scale=self.robust_scale)
            except ConfigError as err:  # named as here
                raise ConfigError(err.key.replace("robust_kernel", "kernels"), err.why) from None
        self.evaluation.check_baselines_only()


def kernel_table(
    summary: Sequence[Mapping[str, Any]], approaches: Sequence[str], kernels: Sequence[str], environment: str
) -> str:
    """Approach x kernel in one environment: E (ratio to Never's, paired p against Never) and the mean
    translational error (paired p against Never)."""
    by = lookup(summary, "environment", "robust_kernel")
    rows = []
    for a in approaches:
        cells = []
        for k in kernels:
            e, tr = (by.get((environment, k, a, m)) for m in ("E", "trans_err"))
            if e is None or tr is None:
                cells += ["–", "–"]
                continue
            if a == "never":
                cells += [cell(e), f"{tr['mean']:.3f}"]
            else:
                cells += [
                    f"{cell(e)} ({e['ratio_to_reference']:.2f}, p {format_p(e['p_paired'])})",
                    f"{tr['mean']:.3f} (p {format_p(tr['p_paired'])})",
                ]
        rows.append([approach_label(a), *cells])
    head = [h for k in kernels for h in (f"E, {k} (÷ Never, p)", f"transl. error [m], {k} (p)")]
    return markdown_table(["Approach", *head], rows)


class RobustBackend(Experiment):
    name = "robust_backend"
    title = "Beyond the paper: what markers gain with a robust back end"
    config_cls = RobustBackendConfig
    groups = {"robust_kernel": str}

    def __init__(self, args: Any) -> None:
        super().__init__(args)
        c = self.config
        indoor, self.real = indoor_environments(c.environments_real, c.environments_procedural)
        self.environments = [*c.environments, *indoor]

    def _tasks(self) -> list[EpisodeTask]:
        c = self.config
        tasks = []
        for env in self.environments:
            policies = {a: make_approach(a, environment_label(env), None) for a in c.evaluation.approaches}
            for k in c.kernels:
                episode = replace(c.episode, **{"slam.robust_kernel": k, "slam.robust_scale": c.robust_scale})
                tasks += episode_tasks(
                    {"robust_kernel": k}, env, c.world_seed, c.n_features, policies, episode, c.evaluation
                )
        return tasks

    def plan(self) -> Plan:
        plan = self.estimate_tasks(self._tasks(), self.episode_seconds(self.config.timing.episode_s))
        if not self.real and self.config.environments_procedural:
            stand_ins = ", ".join(self.config.environments_procedural)
            plan.notes.append(f"real maps not found: procedural office buildings {stand_ins}")
        return plan

    def run(self, executor: Executor) -> None:
        c, ev = self.config, self.config.evaluation
        self.write_manifest(
            {
                "evaluation_root": ev.seed,
                "world_seed": c.world_seed,
                "evaluation": episode_seeds(ev.seed, ev.runs),
                "environments": self.environments,
            }
        )
        rows = evaluate(self._tasks(), self.journal, executor, f"[{self.name}] evaluate", self.args.quiet)
        group_by = ["environment", "robust_kernel", "association"]
        summary = summarize_runs(rows, group_by, (*METRICS, *DIAGNOSTICS), ours="never")
        labels = [environment_label(e) for e in self.environments]
        text = [
            f"# {self.title}\n",
            f"{ev.runs} runs per approach, environment and kernel ({self.mode} run), association "
            f"{association_label(ev.associations[0])}, the same seeds everywhere. The kernels act on the "
            f"feature observations in iSAM2 (scale {c.robust_scale:g}); markers stay Gaussian. p: two-sided "
            "paired t-test against Never with the same kernel.\n",
        ]
        for env in labels:
            text += [f"## {environment_title(env)}\n", kernel_table(summary, ev.approaches, c.kernels, env)]
            text.append("")
        self.write_outputs(
            rows,
            group_by,
            "\n".join(text),
            {
                "environments": labels,
                "real_maps": self.real,
                "kernels": list(c.kernels),
                "robust_scale": c.robust_scale,
                "runs": ev.runs,
                "approaches": list(ev.approaches),
                "associations": list(ev.associations),
            },
            ours="never",
        )


if __name__ == "__main__":
    raise SystemExit(main(RobustBackend))
