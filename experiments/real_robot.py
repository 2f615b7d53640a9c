"""Table I analog (Sec. V-A), SIMULATED: the paper ran a Pioneer robot with an RFID reader (0.9 m circular
field of view, very noisy range) and 70 RFID tags as features in FR079; we have no robot, so the same
setting is simulated in the FR079 map: detector radius 0.9 m with a large range noise, 70 features, ten runs,
the policy learned in simulation for that sensor (as the paper did), ours against Never.

    python -m experiments.real_robot [--quick] [--force] [--workers N] [--out DIR]
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import Executor
from typing import Any

from experiments.common.environments import check_world, indoor_environments, resolve_environment
from experiments.common.evaluation import evaluation_tasks, make_approach, split_variant, variant_summaries
from experiments.common.experiment import Experiment, Plan, main
from experiments.common.learning import learn, learn_folder, learning_config, planned_policy
from experiments.common.runs import METRICS, EpisodeTask, evaluate
from experiments.common.settings import Evaluation, Replication, RobustVariant, Timing
from experiments.common.tables import association_label, nothing_learned, results_sections
from experiments.manhattan import robust_section
from lmslam.config import Seed
from lmslam.learn.config import LearnConfig
from lmslam.results import summarize_runs
from lmslam.sim.episode import EpisodeConfig
from lmslam.world.registry import environment_label


@dataclasses.dataclass(frozen=True)
class RealRobotConfig:
    #: The whole building (``fr079``; Table II uses its two parts, fr079-a and fr079-b).
    environment_real: str = "fr079"
    environment_procedural: str = "office-8"
    world_seed: Seed = 0
    n_features: int = 70
    episode: EpisodeConfig = dataclasses.field(default_factory=EpisodeConfig)
    learn: LearnConfig = dataclasses.field(default_factory=LearnConfig)
    evaluation: Evaluation = dataclasses.field(
        default_factory=lambda: Evaluation(runs=10, approaches=("ours", "never"), associations=("nn", "jcbb"))
    )
    #: Beyond the paper: the evaluation's seeds again with an M-estimator on the feature observations in
    #: iSAM2 (`RobustVariant`): Table I is about the pose errors, which a marker's loop closure improves
    #: most when wrong associations no longer pull against it.
    robust_backend: RobustVariant = dataclasses.field(default_factory=RobustVariant)
    timing: Timing = dataclasses.field(default_factory=Timing)

    def __post_init__(self) -> None:
        check_world(self, "environment_real", "environment_procedural")
        self.robust_backend.check(self.evaluation)


class RealRobot(Experiment):
    name = "real_robot"
    title = "Table I analog (simulated): an RFID-like detector, ours vs Never (Sec. V-A)"
    config_cls = RealRobotConfig

    def __init__(self, args: Any) -> None:
        super().__init__(args)
        c = self.config
        envs, self.real = indoor_environments([c.environment_real], [c.environment_procedural])
        self.environment = envs[0]
        self.label = environment_label(self.environment)

    def _learn_config(self) -> LearnConfig:
        c = self.config
        env = resolve_environment(self.environment)
        return learning_config(c.learn, [env], c.episode, c.world_seed, c.n_features)

    def _folder(self) -> Any:
        return learn_folder(self.folder.path, self.label, self._learn_config())

    def _tasks(self, learned: Any) -> tuple[list[EpisodeTask], list[EpisodeTask]]:
        """The evaluation's runs; and the robust back end's (if any)."""
        c = self.config
        policies = {a: make_approach(a, self.label, learned) for a in c.evaluation.approaches}
        return evaluation_tasks(self.environment, c.world_seed, c.n_features, policies, c.episode,
                                c.evaluation, Replication(runs=0), c.robust_backend)  # fmt: skip

    def plan(self) -> Plan:
        c = self.config
        lc = self._learn_config()
        ep_s = self.episode_seconds(c.timing)
        plan = Plan()
        if c.evaluation.learns:
            plan += self.estimate_learning(self._folder(), lc, ep_s, c.timing.twins_per_episode)
        if not self.real:
            plan.notes.append(f"real maps not found: procedural office building {self.environment}")
        tasks, robust = self._tasks(planned_policy(self._folder(), lc))
        return plan.__iadd__(
            self.estimate_tasks(tasks + robust, ep_s, c.timing.variant_factor, c.evaluation.associations[0])
        )

    def run(self, executor: Executor) -> None:
        c, ev = self.config, self.config.evaluation
        lc = self._learn_config()
        self.write_manifest(
            {
                "learning_root": lc.seed,
                "world_seed": c.world_seed,
                "environment": self.environment,
            },
            ev,
        )
        learned = None
        if ev.learns:
            learned = learn(
                self._folder(), lc, executor, self.workers, desc=f"[{self.name}] learn", quiet=self.args.quiet
            )
        tasks, robust = self._tasks(learned.policy if learned else None)
        done = evaluate(tasks + robust, self.journal, executor, f"[{self.name}] evaluate", self.args.quiet)
        rows, kernel = split_variant(done, robust)
        ref = ev.reference
        summary = summarize_runs(rows, ["association"], METRICS, versus=ref)
        kernel_summary, gaussian_summary = variant_summaries(rows, kernel, ["association"], ref)
        det = c.episode.sim.detector
        nn = ev.associations[0]
        where = "" if self.real else " (a procedural office building: the real maps were not found)"
        text = [
            f"# {self.title}\n",
            f"**Simulated**, not a real robot. Environment `{self.label}`{where}, {c.n_features} "
            f"features, detector radius {det.radius:g} m, range noise {det.range_sigma:g} m, bearing noise "
            f"{det.bearing_sigma:g} rad; {ev.runs} runs ({self.mode} run)"
            + (f"; policy learned in simulation in {learned.phrase()}.\n" if learned
               else f". {nothing_learned(ev)}\n"),  # fmt: skip
            *results_sections(summary, ev, rows),
            *robust_section(kernel_summary, gaussian_summary, ev.approaches, nn, c.robust_backend, ref),
        ]
        self.write_outputs(
            rows,
            ["association"],
            "\n".join(text),
            {
                "environment": self.label,
                "real_maps": self.real,
                "runs": ev.runs,
                "approaches": list(ev.approaches),
                "associations": list(ev.associations),
                "detector": {
                    "radius": det.radius,
                    "range_sigma": det.range_sigma,
                    "bearing_sigma": det.bearing_sigma,
                },
                "n_features": c.n_features,
                "learning": learned.summary() if learned else {},
                "robust_backend": c.robust_backend.meta(nn, kernel_summary, gaussian_summary, kernel),
                "figures": ["table1.png"],
                **ev.unlearned_meta(),
            },
            versus=ref,
        )
        from experiments.figures import error_bars
        from lmslam.report.paper import PAPER_TABLE1

        error_bars(
            summary,
            ev.approaches,
            METRICS[:3],
            self.figure("table1"),
            f"Table I analog (simulated): mean and 95 % CI over {ev.runs} runs ({association_label(nn)})",
            where={"association": nn},
            paper=PAPER_TABLE1,
        )


if __name__ == "__main__":
    raise SystemExit(main(RealRobot))
