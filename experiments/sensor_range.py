"""Fig. 4 (Sec. V-D): policies learned in one indoor environment (FR101, standing in for the paper's FR106)
with detector ranges of 2 m, 1 m and 0.5 m: their p(drop | s) over place class x distance to the nearest
marker, and where the markers actually go: the share of drops per place class, against the share of
decision points per class (what a place-blind policy would give).

    python -m experiments.sensor_range [--quick] [--force] [--workers N] [--out DIR]
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from typing import Any, ClassVar

import numpy as np

from experiments.common.environments import check_world, indoor_environments
from experiments.common.evaluation import episode_tasks, make_approach
from experiments.common.experiment import Experiment, Plan, main
from experiments.common.learning import learn, learn_folder, learning_config, planned_policy
from experiments.common.runs import DIAGNOSTICS, METRICS, PLACE_KEYS, EpisodeTask, evaluate, place_shares
from experiments.common.settings import Evaluation, Timing
from experiments.common.tables import approach_label, association_label, cell, lookup
from lmslam.config import Seed, replace
from lmslam.errors import ConfigError
from lmslam.learn.config import LearnConfig
from lmslam.results import markdown_table
from lmslam.sim.episode import EpisodeConfig
from lmslam.stats import format_p


@dataclasses.dataclass(frozen=True)
class SensorRangeConfig:
    environment_real: str = "fr101"
    environment_procedural: str = "office-6"
    ranges: tuple[float, ...] = (2.0, 1.0, 0.5)  # detector radii, metres
    world_seed: Seed = 0
    n_features: int = 0
    episode: EpisodeConfig = dataclasses.field(default_factory=EpisodeConfig)
    learn: LearnConfig = dataclasses.field(default_factory=LearnConfig)
    evaluation: Evaluation = dataclasses.field(
        default_factory=lambda: Evaluation(runs=30, approaches=("ours", "never"), associations=("nn",))
    )
    timing: Timing = dataclasses.field(default_factory=Timing)

    def __post_init__(self) -> None:
        check_world(self, "environment_real", "environment_procedural")
        if not self.ranges or not all(math.isfinite(r) and r > 0 for r in self.ranges):
            raise ConfigError("ranges", f"must be detector radii > 0 in metres, got {list(self.ranges)}")
        if len(set(self.ranges)) != len(self.ranges):
            raise ConfigError("ranges", f"each radius once, got {list(self.ranges)}")
        if not self.evaluation.learns:
            raise ConfigError(
                "evaluation.approaches", "must name 'ours': Fig. 4 is about the policies learned per "
                "detector range (their p(drop | s), where they drop): without them it has nothing to show",
            )


def policy_spread(policy: Any) -> dict[str, float]:
    """How much the policy's p(drop | s) of Fig. 4 varies along each axis over its learned cells: the mean,
    over place classes, of its range across distance bins ("distance"), and the mean, over distance bins,
    of its range across place classes ("place"). The paper: with a larger sensor range, distance matters
    more and place less."""
    from lmslam.plots.policy import policy_grid

    cell, learned = policy_grid(policy)
    grid = np.where(learned, cell, np.nan)

    def mean_range(a: np.ndarray) -> float:  # rows: the axis the range is taken along
        spans = [np.nanmax(col) - np.nanmin(col) for col in a.T if np.sum(np.isfinite(col)) >= 2]
        return float(np.mean(spans)) if spans else float("nan")

    return {"distance": mean_range(grid), "place": mean_range(grid.T)}


def range_label(r: float) -> str:
    return f"{r:g} m"


def figure4_title(radius: float, learned: Any) -> str:
    """A panel's title in Fig. 4: the range and, when its learning did not converge, why, and whether any
    cell is learned at all (the figure is titled "learned"; a panel of the prior alone should say so)."""
    from lmslam.plots.policy import policy_grid

    title = f"sensor range {range_label(radius)}"
    if learned.converged:
        return title
    prior = "" if policy_grid(learned.policy)[1].any() else "; every cell the prior"
    return f"{title}\nnot converged ({learned.stop_reason}){prior}"


class SensorRange(Experiment):
    name = "sensor_range"
    title = "Fig. 4: adaptation of the learned policy to the detector range (Sec. V-D)"
    config_cls = SensorRangeConfig
    groups: ClassVar[dict[str, type]] = {"sensor_range": float}

    def __init__(self, args: Any) -> None:
        super().__init__(args)
        c = self.config
        envs, self.real = indoor_environments([c.environment_real], [c.environment_procedural])
        self.environment = envs[0]

    def _episode(self, radius: float) -> EpisodeConfig:
        return replace(self.config.episode, **{"sim.detector.radius": radius})

    def _learn_config(self, radius: float) -> LearnConfig:
        c = self.config
        return learning_config(c.learn, [self.environment], self._episode(radius), c.world_seed, c.n_features)

    def _folder(self, radius: float) -> Any:
        return learn_folder(self.folder.path, f"{self.environment}-r{radius:g}", self._learn_config(radius))

    def _tasks(self, radius: float, learned: Any) -> list[EpisodeTask]:
        c = self.config
        policies = {a: make_approach(a, self.environment, learned) for a in c.evaluation.approaches}
        return episode_tasks(
            {"sensor_range": radius},
            self.environment,
            c.world_seed,
            c.n_features,
            policies,
            self._episode(radius),
            c.evaluation,
        )

    def plan(self) -> Plan:
        c = self.config
        plan = Plan()
        if not self.real:
            plan.notes.append(f"real maps not found: procedural office building {self.environment}")
        for radius in c.ranges:
            lc = self._learn_config(radius)
            ep_s = self.episode_seconds(c.timing, self.environment)
            plan += self.estimate_learning(self._folder(radius), lc, ep_s, c.timing.twins_per_episode)
            tasks = self._tasks(radius, planned_policy(self._folder(radius), lc))
            plan += self.estimate_tasks(tasks, ep_s, c.timing.variant_factor, c.evaluation.associations[0])
        return plan

    def run(self, executor: Executor) -> None:
        c, ev = self.config, self.config.evaluation
        self.write_manifest(
            {
                "learning_root": c.learn.seed,
                "world_seed": c.world_seed,
                "environment": self.environment,
            },
            ev,
        )
        rows: list[dict[str, Any]] = []
        learned = {}
        for radius in c.ranges:
            lc = self._learn_config(radius)
            learned[radius] = learn(
                self._folder(radius),
                lc,
                executor,
                self.workers,
                desc=f"[{self.name}] learn r={radius:g} m",
                quiet=self.args.quiet,
            )
            tasks = self._tasks(radius, learned[radius].policy)
            rows += evaluate(
                tasks, self.journal, executor, f"[{self.name}] evaluate r={radius:g} m", self.args.quiet
            )
        self.summarize(rows, learned)

    def summarize(self, rows: list[dict[str, Any]], learned: Mapping[float, Any]) -> None:
        from lmslam.plots.policy import plot_policies
        from lmslam.results import summarize_runs

        c, ev = self.config, self.config.evaluation
        nn = ev.associations[0]
        summary = summarize_runs(rows, ["association", "sensor_range"], (*METRICS, *DIAGNOSTICS))
        by = lookup(summary, "association", "sensor_range")

        def mean(r: float, a: str, metric: str) -> str:
            row = by.get((nn, r, a, metric))
            return f"{row['mean']:.1f}" if row is not None else "–"

        ours = {
            r: [
                x
                for x in rows
                if x["sensor_range"] == r and x["approach"] == "ours" and x["association"] == nn
            ]
            for r in c.ranges
        }
        shares = {r: place_shares(ours[r]) for r in c.ranges}
        present = [p for p in PLACE_KEYS if any(shares[r][1].get(p, 0) > 0 for r in c.ranges)]
        e_rows = []
        for r in c.ranges:
            e_rows += [
                [
                    range_label(r),
                    approach_label(a),
                    cell(by.get((nn, r, a, "E"))),
                    format_p(by[(nn, r, a, "E")]["p_welch"]) if a != "ours" and (nn, r, a, "E") in by else "",
                    mean(r, a, "markers_dropped"),
                    mean(r, a, "marker_returns"),
                ]
                for a in ev.approaches
            ]
        share_rows = [
            [
                range_label(r),
                str(shares[r][2]),
                *(f"{shares[r][0][p]:.0%} ({shares[r][1][p]:.0%})" for p in present),
            ]
            for r in c.ranges
        ]
        where = "" if self.real else " (a procedural office building: the real maps were not found)"
        text = [
            f"# {self.title}\n",
            f"Environment `{self.environment}`{where}; one policy learned per detector range; "
            f"{ev.runs} evaluation runs each ({self.mode} run).\n",
            "## Share of drops per place class (share of decision points in brackets)\n",
            markdown_table(["Range", f"drops (all {ev.runs} runs)", *present], share_rows),
            f"\n## E of the learned policy ({association_label(nn)})\n",
            markdown_table(
                ["Range", "Approach", "E", "p (Welch) vs ours", "markers dropped", "marker returns per run"],
                e_rows,
            ),
        ]
        self.write_outputs(
            rows,
            ["association", "sensor_range"],
            "\n".join(text),
            {
                "environment": self.environment,
                "real_maps": self.real,
                "ranges": list(c.ranges),
                "runs": ev.runs,
                "learning": {f"{r:g}": learned[r].summary() for r in c.ranges},
                "policy_spread": {f"{r:g}": policy_spread(learned[r].policy) for r in c.ranges},
                "place_shares": {
                    f"{r:g}": {"drops": shares[r][0], "decisions": shares[r][1], "n": shares[r][2]}
                    for r in c.ranges
                },
                "figures": ["fig4.png", "fig4_places.png"],
            },
        )
        policies = [learned[r].policy for r in c.ranges]
        titles = [figure4_title(r, learned[r]) for r in c.ranges]
        for ext in ("png", "pdf"):  # every class a decision point had: the doorway column is the claim's
            plot_policies(policies, self.folder.path / f"fig4.{ext}", titles,
                          f"Fig. 4: p(drop | s) of the policy learned per sensor range, {self.environment}",
                          places=present)  # fmt: skip
        self.place_figure(shares, present)

    def place_figure(self, shares: Mapping[float, Any], present: Sequence[str]) -> None:
        from lmslam.plots import style

        ranges = list(shares)
        fig, (ax,) = style.new_figure(width=1.2 + 1.3 * len(present), height=3.6)
        ax.set_aspect("auto")
        x = np.arange(len(present))
        w = 0.8 / len(ranges)
        reds = ["#67000d", "#cb181d", "#fc9272", "#fcbba1"]
        for k, r in enumerate(ranges):
            drops, decisions, n = shares[r]
            ax.bar(
                x + (k - (len(ranges) - 1) / 2) * w,
                [drops[p] for p in present],
                w,
                zorder=2,
                color=reds[k % len(reds)],
                label=f"{range_label(r)} ({n} drops)",
            )
            ax.scatter(
                x + (k - (len(ranges) - 1) / 2) * w,
                [decisions[p] for p in present],
                marker="_",
                s=120,
                color="black",
                zorder=3,
                label="share of decision points" if k == 0 else None,
            )
        ax.set_xticks(x, present)
        ax.set_xlabel("place class at the drop")
        ax.set_ylabel("share of the markers dropped")
        ax.set_ylim(0, 1)
        ax.grid(axis="y", color="0.9", zorder=0)
        ax.legend(fontsize=7, frameon=False)
        ax.set_title(f"Fig. 4 (b): where the learned policies drop, {self.environment}", fontsize=9)
        style.save(fig, self.figure("fig4_places"), pdf=True)


if __name__ == "__main__":
    raise SystemExit(main(SensorRange))
