"""Fig. 5 and Sec. V-E: learn and evaluate marker deployment on the Victoria Park run.

The data set has no markers: as in the paper, their observations are simulated and added to the recorded
run (``lmslam.sim.replay_deployment``): markers lie on the trajectory estimated with the ground-truth
associations (the data set has no true trajectory; that estimate stands in for it) and are observed with
the data set's own sensor model. There is no place class outdoors, so the policy sees battery, markers
left and the distance to the nearest marker; Density is not applicable (no obstacles to measure), as in
the paper. The policy is learned and evaluated on the same run, as in the paper.

The ground-truth replays (the odometry calibration, the reference run) and the runs Fig. 5 draws are kept in
the results folder (`experiments.common.cache`, ``replays/``), keyed by the configs they depend on: a resume
with nothing to do replays nothing.

    python -m experiments.victoria_park [--quick] [--force] [--workers N] [--out DIR]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from functools import partial
from typing import Any

import numpy as np

from experiments.common.cache import ReplayCache
from experiments.common.evaluation import make_approach, split_variant, variant_summaries
from experiments.common.experiment import Experiment, Plan, main
from experiments.common.learning import learn, learn_folder, learning_config, planned_policy
from experiments.common.runs import METRICS, evaluate
from experiments.common.settings import Evaluation, RobustVariant, Timing, episode_seeds
from experiments.common.tables import approach_label, nothing_learned, reference_name, results_sections
from experiments.manhattan import representative_seed, robust_section
from lmslam.config import identity, replace
from lmslam.learn.config import LearnConfig
from lmslam.policy import policy_identity
from lmslam.results import fingerprint, summarize_runs
from lmslam.sim.episode import EpisodeConfig
from lmslam.sim.interfaces import EpisodeResult, Policy
from lmslam.sim.replay_deployment import Reference, ReplayDeployment, ReplayDeploymentConfig, reference_run
from lmslam.slam.config import SlamConfig


@dataclasses.dataclass(frozen=True)
class VictoriaParkConfig:
    dataset: str = "victoria-park"
    deployment: ReplayDeploymentConfig = dataclasses.field(default_factory=ReplayDeploymentConfig)
    slam: SlamConfig = dataclasses.field(default_factory=SlamConfig)
    #: Scale the data set's odometry heading noise by `lmslam.slam.replay.calibrate_odometry` (a ground-truth
    #: replay) before anything else: Victoria Park understates it about ninefold, and gated association
    #: with an over-confident heading fails wholesale (at numbers revision 1, E ~370 instead of ~110 with NN
    #: and no markers).
    calibrate_odometry: bool = True
    learn: LearnConfig = dataclasses.field(default_factory=LearnConfig)
    evaluation: Evaluation = dataclasses.field(
        default_factory=lambda: Evaluation(
            runs=10,
            approaches=("ours", "equidistant", "always", "random", "never"),
            associations=("nn", "jcbb"),
        )
    )
    #: Approaches whose episode cannot depend on the seed here (Never replays the same run): one run each.
    single_run: tuple[str, ...] = ("never",)
    #: Beyond the paper: the evaluation's seeds again with an M-estimator on the tree observations in iSAM2
    #: (the first association, the same policies), where NN splits trees wholesale (`RobustVariant`).
    robust_backend: RobustVariant = dataclasses.field(default_factory=RobustVariant)
    timing: Timing = dataclasses.field(default_factory=lambda: Timing(episode_s=8.0))

    def __post_init__(self) -> None:
        self.robust_backend.check(self.evaluation)


@dataclasses.dataclass(frozen=True)
class ReplayTask:
    """One evaluation episode on the recorded run."""

    key: dict[str, Any]
    deployment: ReplayDeployment
    policy: Policy
    seed: int

    def __call__(self) -> EpisodeResult:
        return self.deployment.run(self.policy, self.seed)


class VictoriaPark(Experiment):
    name = "victoria_park"
    title = "Fig. 5 and Sec. V-E: the Victoria Park data set with simulated marker observations"
    config_cls = VictoriaParkConfig

    def __init__(self, args: Any) -> None:
        super().__init__(args)
        unusable = {"density", "uncertainty"} & set(self.config.evaluation.approaches)
        if unusable:
            from lmslam.errors import ConfigError

            raise ConfigError(
                "evaluation.approaches",
                f"{sorted(unusable)} need a map or an online estimate, which a replayed run does not have",
            )
        self.deployment: ReplayDeployment | None = None
        self._odometry_scale: dict[tuple[str, float], tuple[float, float, float]] = {}  # per kernel
        self.cache = ReplayCache(self.folder.path, force=self.folder.force, read_only=args.estimate)

    def _tag(self) -> str:
        c = self.config
        slam = self._slam(c.evaluation.associations[0])
        return f"vp-{fingerprint(c.dataset, identity(c.deployment), identity(slam))}"

    def _learn_config(self) -> LearnConfig:
        c = self.config
        return learning_config(
            c.learn, [c.dataset], EpisodeConfig(slam=self._slam(c.evaluation.associations[0])), 0, 0
        )

    def _slam(self, association: str, robust: bool = False) -> SlamConfig:
        """The SLAM config of the runs with ``association``, with the robust back end's kernel if asked. The
        odometry calibration replays the run under that kernel too: a robust kernel down-weights the tree
        observations a heading model too tight disagrees with, so it needs the heading noise its own
        estimate shows (measured on the whole run: x14.6 under cauchy against x9.7; with x9.7 the cauchy
        replay without markers makes E 186, with x14.6 68, the Gaussian one 100 with either)."""
        c = self.config
        slam = replace(c.slam, association=association)
        if robust:
            slam = replace(slam, robust_kernel=c.robust_backend.kernel, robust_scale=c.robust_backend.scale)
        if not c.calibrate_odometry:
            return slam
        kernel = (slam.robust_kernel, slam.robust_scale)
        if kernel not in self._odometry_scale:  # one ground-truth replay per kernel, kept (`ReplayCache`)
            model = replace(c.slam, robust_kernel=kernel[0], robust_scale=kernel[1])

            def calibrate() -> dict[str, Any]:
                from lmslam.sim.replay_deployment import dataset_slice
                from lmslam.slam.replay import calibrate_odometry

                return {"scale": calibrate_odometry(dataset_slice(c.dataset, c.deployment.poses), model)}

            kept = self.cache.get("odometry", (c.dataset, c.deployment.poses, identity(model)), calibrate)
            scale = tuple(float(x) for x in kept["scale"])
            self._odometry_scale[kernel] = (scale[0], scale[1], scale[2])
        return replace(slam, odometry_noise_scale=self._odometry_scale[kernel])

    def _reference_parts(self, slam: SlamConfig) -> tuple[Any, ...]:
        """What the reference run depends on, as its entry in the cache is keyed."""
        c = self.config
        return (c.dataset, identity(c.deployment), identity(slam))

    def _deployment(self, slam: SlamConfig) -> ReplayDeployment:
        """`ReplayDeployment.prepare`, its reference run (a ground-truth replay) kept in the cache."""
        c = self.config

        def compute() -> dict[str, Any]:
            print(f"[{self.name}] reference run with the ground-truth associations ...", flush=True)
            ref = reference_run(c.dataset, c.deployment, slam)
            return {"path": ref.path, "features": ref.features, "detection_rate": ref.detection_rate}

        kept = self.cache.get("reference", self._reference_parts(slam), compute)
        reference = Reference(kept["path"], kept["features"], float(kept["detection_rate"]))
        return ReplayDeployment(c.dataset, c.deployment, slam, reference)

    def _tasks(
        self, deployment: ReplayDeployment | None, learned: Any
    ) -> tuple[list[ReplayTask], list[ReplayTask]]:
        """Every (association, approach, seed) run, the first association the one learned with; and the
        robust back end's runs (if any), told apart by their SLAM config's fingerprint."""
        c, ev = self.config, self.config.evaluation
        tasks = []
        for association in ev.associations:
            tasks += self._runs(deployment, learned, self._slam(association), ev.runs_for(association))
        rb = c.robust_backend
        if not rb.active:
            return tasks, []
        return tasks, self._runs(deployment, learned, self._slam(ev.associations[0], robust=True), rb.runs)

    def _runs(self, deployment: ReplayDeployment | None, learned: Any, slam: SlamConfig,
              runs: int) -> list[ReplayTask]:  # fmt: skip
        """Every approach's first ``runs`` seeds with ``slam``."""
        c, ev = self.config, self.config.evaluation
        variant = dataclasses.replace(deployment, slam=slam) if deployment is not None else None
        tasks = []
        for approach in ev.approaches:
            policy = make_approach(approach, c.dataset, learned)
            fp = fingerprint(policy_identity(policy), c.dataset, identity(c.deployment), identity(slam))
            for seed in episode_seeds(ev.seed, 1 if approach in c.single_run else runs):
                key = {"approach": approach, "environment": c.dataset, "association": slam.association,
                       "seed": seed, "fingerprint": fp}  # fmt: skip
                tasks.append(ReplayTask(key, variant, policy, seed))  # type: ignore[arg-type]
        return tasks

    def plan(self) -> Plan:
        c = self.config
        lc = self._learn_config()
        folder = learn_folder(self.folder.path, self._tag(), lc)
        from lmslam.datasets import load_dataset

        n = load_dataset(c.dataset).n_poses
        share = min(c.deployment.poses, n) / n if c.deployment.poses else 1.0  # cost ~ poses replayed
        ep_s = self.episode_seconds(c.timing, share=share)
        plan = Plan()
        if c.evaluation.learns:
            plan += self.estimate_learning(folder, lc, ep_s, c.timing.twins_per_episode)
        tasks, robust = self._tasks(None, planned_policy(folder, lc))
        plan += self.estimate_tasks(tasks + robust, ep_s)
        # the reference replay and Fig. 5's runs, unless kept (the runs still to do are kept as they run)
        nn = c.evaluation.associations[0]
        replays = 0 if self.cache.has("reference", *self._reference_parts(self._slam(nn))) else 1
        if all(t.key in self.journal for t in tasks):
            keys = {self.journal.key_of(t.key) for t in tasks}
            rows = [r for r in self.journal.rows() if self.journal.key_of(r) in keys]
            replays += sum(not self.cache.has("fig5", *self._run_parts(t)) for t in self._shown(tasks, rows))
        plan.seconds += ep_s * replays
        return plan

    def _run_parts(self, task: ReplayTask) -> tuple[Any, ...]:
        """What a run depends on, as its entry in the cache is keyed: its journal key (the fingerprint in
        it covers the policy, the data set, the deployment and the SLAM config)."""
        return (list(self.journal.key_of(task.key)),)

    def _shown(self, tasks: Sequence[ReplayTask], rows: Sequence[Mapping[str, Any]]) -> list[ReplayTask]:
        """The runs Fig. 5 shows (`figure5`): Never's first run (it runs once) and the reference's at the
        median-gain seed (none without one: no gain to show)."""
        ev = self.config.evaluation
        assoc = ev.associations[0]
        seed = representative_seed(rows, assoc, reference=ev.reference)
        shown = []
        for approach, any_seed in (("never", True), (ev.reference, False)):
            task = next((t for t in tasks if t.key["approach"] == approach and t.key["association"] == assoc
                         and (any_seed or t.key["seed"] == seed)), None)  # fmt: skip
            if task is not None:
                shown.append(task)
        return shown

    def run(self, executor: Executor) -> None:
        c, ev = self.config, self.config.evaluation
        lc = self._learn_config()
        self.write_manifest({"learning_root": lc.seed}, ev)
        nn = ev.associations[0]
        deployment = self._deployment(self._slam(nn))
        learned = None
        if ev.learns:
            learned = learn(
                learn_folder(self.folder.path, self._tag(), lc),
                lc,
                executor,
                self.workers,
                runner=deployment,
                desc=f"[{self.name}] learn",
                quiet=self.args.quiet,
            )
        tasks, robust = self._tasks(deployment, learned.policy if learned else None)
        figure5 = {t.key["fingerprint"] for t in tasks if t.key["association"] == nn}  # its runs, kept
        kept: dict[tuple[Any, ...], EpisodeResult] = {}
        rows, kernel = split_variant(evaluate(
            tasks + robust,
            self.journal,
            executor,
            f"[{self.name}] evaluate",
            self.args.quiet,
            keep=lambda key: key["approach"] in (ev.reference, "never") and key["fingerprint"] in figure5,
            kept=kept,
        ), robust)  # fmt: skip
        ref = ev.reference
        summary = summarize_runs(rows, ["association"], METRICS, versus=ref)
        kernel_summary, gaussian_summary = variant_summaries(rows, kernel, ["association"], ref)
        text = [
            f"# {self.title}\n",
            f"Data set `{deployment.name}` ({deployment.data.n_poses} poses, "
            f"{deployment.data.n_observations} tree observations, {deployment._travelled()[-1]:.0f} m); "
            f"markers simulated on the ground-truth-association trajectory, detected with probability "
            f"{deployment.detection_probability:.3f} per pose in view; {ev.runs} runs per approach "
            f"({', '.join(c.single_run)}: one, it cannot vary), {self.mode} run. Pose errors against the "
            f"ground-truth-association trajectory. Odometry heading variance scaled by "
            f"{self._slam(nn).odometry_noise_scale[2]:g} (calibrated from a ground-truth replay: "
            f"{'yes' if c.calibrate_odometry else 'no, as stated by the data set'}). "
            + (f"Policy learned on the same run in {learned.phrase()}.\n" if learned
               else f"{nothing_learned(ev)}\n"),  # fmt: skip
            *results_sections(summary, ev, rows),
            *robust_section(kernel_summary, gaussian_summary, ev.approaches, nn, c.robust_backend, ref),
            *([f"Their odometry heading variance is calibrated under the {c.robust_backend.kernel} kernel: "
               f"scaled by {self._slam(nn, robust=True).odometry_noise_scale[2]:g}.\n"]
              if kernel_summary and c.calibrate_odometry else []),
        ]
        self.write_outputs(
            rows,
            ["association"],
            "\n".join(text),
            {
                "dataset": deployment.name,
                "runs": ev.runs,
                "approaches": list(ev.approaches),
                "associations": list(ev.associations),
                "learning": learned.summary() if learned else {},
                "detection_probability": deployment.detection_probability,
                "decision_points": int(deployment.decision_poses().size),
                "length_m": float(deployment._travelled()[-1]),
                "robust_backend": c.robust_backend.meta(nn, kernel_summary, gaussian_summary, kernel),
                "figures": ["fig5.png"],
                **ev.unlearned_meta(),
            },
            versus=ref,
        )
        self.figure5(deployment, rows, tasks, kept)

    def figure5(
        self,
        deployment: ReplayDeployment,
        rows: Sequence[Mapping[str, Any]],
        tasks: Sequence[ReplayTask],
        kept: Mapping[tuple[Any, ...], EpisodeResult],
    ) -> None:
        """Fig. 5: estimates without markers, with the markers of ours (the evaluation's reference without
        it; the median-gain seed, named in the title), and with the ground-truth associations. A run this
        session did not keep is taken from the cache, or recomputed (same seed, same numbers: checked
        against the journal) and cached."""
        from experiments.figures import MapPanel, map_panels

        ev = self.config.evaluation
        assoc = ev.associations[0]
        seed = representative_seed(rows, assoc, reference=ev.reference)
        ref = deployment.reference
        panels = []
        for task in self._shown(tasks, rows):
            approach = task.key["approach"]
            result = kept.get(self.journal.key_of(task.key))
            if result is not None:
                arrays = panel_arrays(result)
                self.cache.store("fig5", arrays, *self._run_parts(task))
            else:
                arrays = self.cache.get("fig5", self._run_parts(task), partial(_run_panel, task))
            e = float(arrays["E"])
            recorded = self.journal.get(task.key)
            if recorded is not None and recorded["E"] != e:
                print(
                    f"[{self.name}] warning: {approach} seed {task.seed} gave E = {e:g} now, "
                    f"{recorded['E']:g} in the journal",
                    flush=True,
                )
            label = ("without markers (Never)" if approach == "never"
                     else f"markers deployed by {reference_name(ev.reference)}")  # fmt: skip
            panels.append(MapPanel(f"{label}: E = {e:g}", arrays["est_path"], arrays["features_est"],
                                   arrays["markers_est"]))  # fmt: skip
        panels.append(
            MapPanel("ground-truth associations (reference)", ref.path, ref.features, np.zeros((0, 2)))
        )
        title = figure5_title(deployment.name, seed, ev.reference, rows, assoc)
        map_panels(panels, self.figure("fig5"), title)


def figure5_title(name: str, seed: int | None, reference: str, rows: Sequence[Mapping[str, Any]],
                  association: str) -> str:  # fmt: skip
    """Fig. 5's title: which seed the middle panel shows and why (as Fig. 1's does)."""
    title = f"Fig. 5: estimated landmarks and path, {name}"
    if seed is None:
        return title
    seeds = {r["seed"] for r in rows if r["approach"] == reference and r["association"] == association
             and not r["failed"]}  # fmt: skip
    return (f"{title}, seed {seed} (the run with the median gain of {approach_label(reference)} over Never, "
            f"of {len(seeds)} seeds)")  # fmt: skip


def _run_panel(task: ReplayTask) -> dict[str, Any]:
    return panel_arrays(task())


def panel_arrays(result: EpisodeResult) -> dict[str, Any]:
    """What Fig. 5 draws of a run, as the cache keeps it."""
    return {"E": result.E, "est_path": result.est_path, "features_est": result.features_est,
            "markers_est": result.markers_est}  # fmt: skip


if __name__ == "__main__":
    raise SystemExit(main(VictoriaPark))
