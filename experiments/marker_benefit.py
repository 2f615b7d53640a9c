"""Beyond the paper: how much can markers gain at all? E of the naive deployments and the heuristics, and its
ratio to Never, as the odometry noise grows, in one environment (the Manhattan world by default).

The paper's tables imply that markers remove most wrong associations (its Always, five markers dropped at
the start, has 0.35 of Never's E in Table II). Whether a simulator reproduces that decides whether a policy
has much to learn: when the best deployment removes a fifth of E, the differences between policies are a
fraction of that, small against the run-to-run spread of E, and a hundred runs barely separate them. This
experiment measures that ceiling, and whether it is a matter of the noise level: every sigma of
``[episode.sim.motion]`` (not the floors) is multiplied by each of ``noise_scales``, for the simulated
odometry and the SLAM's model of it.
Nothing is learned; the same seeds run at every scale. The headroom section (``[headroom]``, `Headroom`)
asks the complementary question at the configured noise: how much could a choice of places gain that knew
the route, and how much of one deployment's lead over another is only the sensor noise's?

    python -m experiments.marker_benefit [--quick] [--force] [--workers N] [--out DIR]
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from typing import Any

from experiments.common.environments import check_world, indoor_environments, resolve_environment
from experiments.common.evaluation import episode_tasks, make_approach
from experiments.common.experiment import Experiment, Plan, main
from experiments.common.runs import DIAGNOSTICS, METRICS, PLACE_KEYS, EpisodeTask, evaluate
from experiments.common.settings import Evaluation, Timing, episode_seeds
from experiments.common.tables import approach_label, association_label, cell, lookup
from lmslam.config import Seed, replace
from lmslam.errors import ConfigError
from lmslam.report.marker_benefit import OWN_ASSOCIATIONS
from lmslam.report.paper import PAPER_RATIOS
from lmslam.results import markdown_table, summarize_runs
from lmslam.sim.episode import EpisodeConfig
from lmslam.stats import MeanCI, format_p, mean_ci, significance_threshold
from lmslam.world.registry import environment_label, environment_title

#: The motion-noise sigmas a noise scale multiplies (the floors only keep covariances positive definite).
SCALED_SIGMAS = ("along", "across", "along_per_rad", "rot_per_m", "rot_per_rad")
#: Runs with at least this many marker returns share the last bin of `gain_by_returns`.
RETURNS_CAP = 6
#: What the plain-rule runs are summarised by (E, where it comes from, the loop closures offered).
PLAIN_METRICS = ("E", "E_unrecognised", "marker_returns")


@dataclasses.dataclass(frozen=True)
class Headroom:
    """Does it matter *where* the markers go? ``schedules`` random deployments (``RandomPolicy(draw=k)``)
    on each of the evaluation's first ``runs`` seeds at the configured noise, each under ``select_draws``
    draws of the sensor noise (``SimConfig.sensor_draw`` 0, 1, ...; the route and the odometry unchanged),
    then once more under a further draw that only tests. The schedule best on a seed's mean over the
    selection draws is what a clairvoyant choice among them would deploy (it knows the route); its E on the
    test draw says how much of its lead comes with where its markers went, not with luck. Why: every policy
    here ends near 0.8-0.9 of Never's E, and this bounds what a choice of places could add. In the
    experiment's environment and in ``environments_real`` (``environments_procedural`` without the real
    maps), which tell whether the answer is the environment's. `schedule_passes` then asks what tells the
    good schedules apart: the route's past at their drop places, which a policy could learn, or its
    future. 0 runs: none."""

    runs: int = 40
    schedules: int = 24
    select_draws: int = 3
    environments_real: tuple[str, ...] = ()
    environments_procedural: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        check_world(self, "environments_real", "environments_procedural")
        if self.runs < 0:
            raise ConfigError("runs", f"must be >= 0 (0: none), got {self.runs}")
        if self.schedules < 2:
            raise ConfigError("schedules", f"must be >= 2 (a best one and the others), got {self.schedules}")
        if self.select_draws < 1:
            raise ConfigError("select_draws", f"must be >= 1, got {self.select_draws}")

    @property
    def test_draw(self) -> int:
        """The sensor draw that tests the choice (the first after the selection draws)."""
        return self.select_draws


@dataclasses.dataclass(frozen=True)
class MarkerBenefitConfig:
    environment: str = "manhattan"
    world_seed: Seed = 0
    n_features: int = 0  # 0 = the environment's default
    noise_scales: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0)
    #: Episodes per noise scale and front end (`FRONT_ENDS`: true associations, and NN's own) of the
    #: pose-covariance check, without markers.
    consistency_runs: int = 10
    #: Runs per approach and noise scale again under the paper's plain nearest-neighbour rule (`plain_rule`),
    #: on the evaluation's first seeds (`plain_runs`). Why: Never's E here is a fraction of the paper's; this
    #: tells how much of that is the new-feature rule's, and whether markers prevent the errors it adds.
    plain_rule_runs: int = 50
    episode: EpisodeConfig = dataclasses.field(default_factory=EpisodeConfig)
    evaluation: Evaluation = dataclasses.field(default_factory=lambda: Evaluation.of_baselines(50, 2020))
    headroom: Headroom = dataclasses.field(default_factory=Headroom)
    timing: Timing = dataclasses.field(default_factory=Timing)

    def __post_init__(self) -> None:
        check_world(self, "environment")
        if not self.noise_scales or not all(s > 0 and math.isfinite(s) for s in self.noise_scales):
            raise ConfigError("noise_scales", f"must be positive numbers, got {list(self.noise_scales)}")
        self.evaluation.check_baselines_only()
        if self.consistency_runs < 0:
            raise ConfigError("consistency_runs", f"must be >= 0 (0: no check), got {self.consistency_runs}")
        if self.plain_rule_runs < 0:
            raise ConfigError("plain_rule_runs", f"must be >= 0 (0: none), got {self.plain_rule_runs}")

    @property
    def plain_runs(self) -> int:
        """The plain rule's runs per approach and scale: ``plain_rule_runs``, at most the evaluation's."""
        return min(self.plain_rule_runs, self.evaluation.runs)


#: The front ends of the pose-covariance check: with the true associations (only the estimator is judged)
#: the configured one and its local map rebuilt every scan; the latter once more with the associations NN
#: makes itself, which tells whether an honest estimator stays honest under its own association errors.
FRONT_ENDS = {
    "as configured": {"slam.association": "gt"},
    "rebuilt every scan": {"slam.association": "gt", "slam.local_map_scans": 1},
    OWN_ASSOCIATIONS: {"slam.association": "nn", "slam.local_map_scans": 1},
}


@dataclasses.dataclass(frozen=True)
class NeesTask:
    """The NEES of the pose covariance along one episode (`lmslam.sim.consistency`) under the episode's
    association."""

    environment: str
    world_seed: int
    n_features: int
    episode: EpisodeConfig
    seed: int

    def __call__(self) -> Any:
        from lmslam.sim.consistency import episode_pose_nees
        from lmslam.world import load_environment

        world = load_environment(self.environment, seed=self.world_seed, n_features=self.n_features or None)
        return episode_pose_nees(world, self.episode, self.seed)


def pose_consistency(c: MarkerBenefitConfig, env: str, executor: Executor) -> dict[str, dict[str, Any]]:
    """Per front end and noise scale: the share of poses beyond chi2_3(0.999) (0.001 if consistent) and the
    median NEES (2.37), over ``consistency_runs`` episodes."""
    import numpy as np

    from lmslam.metrics import nees_summary

    seeds = episode_seeds(c.evaluation.seed, c.consistency_runs)
    futures = {}  # all submitted before any is awaited, so that every worker has work
    for label, rebuild in FRONT_ENDS.items():
        for s in c.noise_scales:
            episode = replace(scaled_noise(c.episode, s), **rebuild)
            futures[label, s] = [
                executor.submit(NeesTask(env, c.world_seed, c.n_features, episode, seed)) for seed in seeds
            ]
    out: dict[str, dict[str, Any]] = {}
    for (label, s), pending in futures.items():
        out.setdefault(label, {})[f"{s:g}"] = nees_summary(np.concatenate([f.result() for f in pending]))
    return out


def plain_rule(episode: EpisodeConfig) -> EpisodeConfig | None:
    """``episode`` under the paper's nearest-neighbour rule, every observation left unpaired a new feature
    (``slam.new_feature_confidence`` = ``slam.confidence``: no ambiguity gate); None if it already is."""
    slam = episode.slam
    if slam.new_feature_confidence == slam.confidence:
        return None
    return replace(episode, **{"slam.new_feature_confidence": slam.confidence})


def scaled_noise(episode: EpisodeConfig, scale: float) -> EpisodeConfig:
    """``episode`` with every odometry-noise sigma (``SCALED_SIGMAS``) times ``scale``."""
    motion = episode.sim.motion
    return replace(episode, **{f"sim.motion.{k}": getattr(motion, k) * scale for k in SCALED_SIGMAS})


#: The runs per approach a comparison is judged with in the paper's Fig. 3 (the headroom says what E a
#: clairvoyant choice would need there).
FIG3_RUNS = 100


def headroom_tasks(c: MarkerBenefitConfig, env: str) -> tuple[list[EpisodeTask], dict[str, tuple[Any, int]]]:
    """The headroom's runs (`Headroom`) and, per fingerprint, what ran: (schedule k, or "never" /
    "equidistant"; sensor draw). Never and Equidistant run on the first and the test draw."""
    from lmslam.policy.baselines import RandomPolicy

    h, ev = c.headroom, c.evaluation
    if not h.runs:
        return [], {}
    fixed = {a: make_approach(a, c.environment, None) for a in ("never", "equidistant")}
    tasks, what = [], {}
    for draw in range(h.test_draw + 1):
        episode = replace(c.episode, **{"sim.sensor_draw": draw})
        runs = {k: ({"random": RandomPolicy(draw=k)}, "random") for k in range(h.schedules)}
        if draw in (0, h.test_draw):
            runs.update({name: ({name: policy}, name) for name, policy in fixed.items()})
        for label, (policies, approach) in runs.items():
            plan = Evaluation(h.runs, ev.seed, approaches=(approach,), associations=ev.associations[:1])
            batch = episode_tasks({"noise_scale": 1.0}, env, c.world_seed, c.n_features, policies, episode,
                                  plan)  # fmt: skip
            what[batch[0].key["fingerprint"]] = (label, draw)
            tasks += batch
    return tasks, what


def schedule_passes(c: MarkerBenefitConfig, env: str, seeds: Sequence[int]) -> dict[int, Any]:
    """Per seed, (schedules, 2): how often the robot had passed each headroom schedule's drop places before
    it dropped there (what a policy could know) and came back into view of them later (what only the
    route's future knows), summed over the schedule's drops. The route is the seed's on every sensor draw,
    and the detector (range and line of sight) and `passes_around` decide as for real markers."""
    import numpy as np

    from lmslam.metrics import passes_around
    from lmslam.policy.baselines import RandomPolicy
    from lmslam.sim.episode import episode_info, plan_episode, policy_rng
    from lmslam.sim.sensors import visible
    from lmslam.world import load_environment

    world = load_environment(env, seed=c.world_seed, n_features=c.n_features or None)
    det = c.episode.sim.detector
    out = {}
    for seed in seeds:
        plan = plan_episode(world, c.episode.sim, seed)
        poses, at = plan.true_path, plan.decision_poses
        places = poses[at, :2]  # where a marker dropped at each decision point lies
        near = np.hypot(*(poses[:, None, :2] - places[None]).transpose(2, 0, 1)) <= det.radius
        pose, place = np.nonzero(near)
        seen = visible(world.map, det, poses, places, pose, place)
        sightings = [pose[seen & (place == j)] for j in range(len(at))]
        counts = np.array([passes_around(s, plan.travelled, int(t), 2 * det.radius) for s, t in
                           zip(sightings, at, strict=True)]).reshape(-1, 2)  # fmt: skip
        info = episode_info(plan, c.episode)
        rows = []
        for k in range(c.headroom.schedules):
            policy = RandomPolicy(draw=k)
            policy.reset(info, policy_rng(plan))
            rows.append(counts[sorted(policy.schedule_)].sum(axis=0))
        out[seed] = np.array(rows, dtype=float).reshape(-1, 2)
    return out


def headroom_stats(
    rows: Sequence[Mapping[str, Any]],
    what: Mapping[str, tuple[Any, int]],
    h: Headroom,
    passes: Mapping[int, Any] | None = None,
) -> dict[str, Any]:
    """The headroom's numbers from its runs' rows (seeds with a failed run left out).

    On the first and on the test draw: the mean E of the schedule best on the first draw alone
    (``best_first``), of the one best on the mean over the selection draws (``best``), of the first draw's
    worst, of all schedules, of Never and Equidistant. Besides: the mean within-seed correlation of the
    schedules' E between the first and the test draw, and the clairvoyant choice's gain over the mean
    schedule on the test draw (paired by seed) and its tests against Equidistant there. Given
    `schedule_passes`, also how a schedule's mean E over all its draws goes with the passes of its drop
    places before and after the drops (within-seed correlation, and the slope pooled over seeds)."""
    import numpy as np

    from lmslam.stats import paired_ttest, welch_ttest

    E: dict[tuple[Any, int], dict[int, float]] = {}
    drops: dict[tuple[Any, int], Any] = {}  # (schedule, seed) -> drops per place class, first draw
    for r in rows:
        label, draw = what[r["fingerprint"]]
        E.setdefault((label, draw), {})[int(r["seed"])] = math.nan if r["failed"] else float(r["E"])
        if draw == 0:
            drops[label, int(r["seed"])] = np.array([r[f"drops_{p}"] for p in PLACE_KEYS], dtype=float)
    seeds = sorted({seed for runs in E.values() for seed in runs})

    def column(label: Any, draw: int) -> Any:
        runs = E.get((label, draw), {})
        return np.array([runs.get(seed, math.nan) for seed in seeds])

    test = h.test_draw
    sched = np.stack([np.stack([column(k, d) for k in range(h.schedules)], axis=1) for d in range(test + 1)])
    fixed = {(a, d): column(a, d) for a in ("never", "equidistant") for d in (0, test)}
    ok = np.all(np.isfinite(sched), axis=(0, 2))
    for col in fixed.values():
        ok &= np.isfinite(col)
    sched = sched[:, ok]
    n = sched.shape[1]
    if n < 2:
        return {"seeds": n}
    first, last, idx = sched[0], sched[-1], np.arange(n)
    picks = {
        "best_first": first.argmin(axis=1),
        "best": sched[:-1].mean(axis=0).argmin(axis=1),
        "worst": first.argmax(axis=1),
    }
    per_draw = {}
    for name, m, d in (("first", first, 0), ("test", last, test)):
        per_draw[name] = {key: float(m[idx, pick].mean()) for key, pick in picks.items()}
        per_draw[name].update({a: float(fixed[a, d][ok].mean()) for a in ("never", "equidistant")})
        per_draw[name]["mean"] = float(m.mean())
    varied = (first.std(axis=1) > 0) & (last.std(axis=1) > 0)
    r = [float(np.corrcoef(a, b)[0, 1]) for a, b in zip(first[varied], last[varied], strict=True)]
    sd = float(first.std(axis=1, ddof=1).mean())
    chosen, equi = last[idx, picks["best"]], fixed["equidistant", test][ok]
    kept = [seed for seed, good in zip(seeds, ok, strict=True) if good]
    chosen_drops = sum(drops[int(k), seed] for k, seed in zip(picks["best"], kept, strict=True))
    all_drops = sum(drops[k, seed] for k in range(h.schedules) for seed in kept)
    gain = mean_ci(chosen - last.mean(axis=1))
    return {
        "seeds": n,
        "schedules": h.schedules,
        "select_draws": h.select_draws,
        **per_draw,
        "correlation": float(np.mean(r)) if r else math.nan,
        "correlated_seeds": len(r),
        "within_seed_sd": sd,
        # if each draw's E is the schedule's own effect plus independent noise of equal spread, the
        # correlation is the effects' share of the variance
        "place_sd": float(np.sqrt(max(np.mean(r), 0.0)) * sd) if r else math.nan,
        "gain": {"mean": gain.mean, "half": gain.half, "n": gain.n},
        "p_welch_vs_equidistant": welch_ttest(chosen, equi).p_value,
        "p_paired_vs_equidistant": paired_ttest(chosen, equi).p_value,
        "needed_vs_equidistant": significance_threshold(
            float(equi.mean()), float(equi.std(ddof=1)), FIG3_RUNS
        ),
        "needed_runs": FIG3_RUNS,
        # where the clairvoyant choices dropped, against all schedules: a place preference a policy could
        # learn from the place class shows here
        "drop_shares": {
            name: {p: float(x) for p, x in zip(PLACE_KEYS, v / max(v.sum(), 1.0), strict=True)}
            for name, v in (("chosen", chosen_drops), ("all", all_drops))
        },
        **({"passes": passes_stats(sched.mean(axis=0), [passes[seed] for seed in kept])} if passes else {}),
        # for the figure: seed x schedule E on the first and the test draw, and each seed's picks
        "scatter": [first.tolist(), last.tolist(), {k: v.tolist() for k, v in picks.items()},
                    {a: [fixed[a, d][ok].tolist() for d in (0, test)] for a in ("equidistant", "never")}],
    }


def passes_stats(E: Any, passes: Sequence[Any]) -> dict[str, dict[str, float]]:
    """How a schedule's E (seed x schedule) goes with the passes of its drop places (per seed, schedule x
    (before, after)): the mean within-seed correlation with its 95 % CI, over the seeds where both vary,
    and the slope of E per pass with every seed's means removed."""
    import numpy as np

    P = np.asarray(passes, dtype=float).reshape(len(E), -1, 2)
    dE = E - E.mean(axis=1, keepdims=True)
    out = {}
    for j, name in enumerate(("before", "after")):
        x = P[..., j]
        varied = (x.std(axis=1) > 0) & (E.std(axis=1) > 0)
        r = mean_ci([float(np.corrcoef(a, b)[0, 1]) for a, b in zip(x[varied], E[varied], strict=True)])
        dx = x - x.mean(axis=1, keepdims=True)
        slope = float((dx * dE).sum() / (dx * dx).sum()) if (dx * dx).sum() > 0 else math.nan
        out[name] = {"r": r.mean, "half": r.half, "n": r.n, "slope": slope}
    return out


def headroom_text(by_env: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The headroom section of table.md: one table and paragraph per environment."""
    some = next(iter(by_env.values()))
    m = some["select_draws"]
    over = "the first draw" if m == 1 else f"the mean of the {m} selection draws"
    text = [
        "## Does it matter where the markers go? (headroom)\n",
        f"Per environment, {some['schedules']} random deployment schedules on each seed at noise x1 (all "
        f"markers, at random decision points), each under {m} draw{'s' if m > 1 else ''} of the sensor noise "
        f"(`sim.sensor_draw` 0{f' to {m - 1}' if m > 1 else ''}) and once more under a test draw "
        f"(`sim.sensor_draw = {m}`), the route and the odometry unchanged; Equidistant and Never on the "
        f"first and the test draw. The schedule best on {over} is a clairvoyant choice: it knows the route. "
        "Read as the share of the variance that comes with the schedule (each draw's E its own effect plus "
        "noise of equal spread), the correlation of a seed's schedules between the first and the test draw "
        "gives the spread of the schedules' own effects.\n",
    ]
    for env, stats in by_env.items():
        f, t = stats["first"], stats["test"]
        rows = [
            [label, f"{f[key]:.2f}", f"{t[key]:.2f}"]
            for label, key in (
                (f"best on {over} (clairvoyant)", "best"),
                ("best on the first draw alone", "best_first"),
                ("all schedules (mean)", "mean"),
                ("worst on the first draw", "worst"),
                ("Equidistant", "equidistant"),
                ("Never", "never"),
            )
            if key != "best_first" or m > 1
        ]
        g, r = stats["gain"], stats["correlation"]
        verdict = (
            "most of that spread comes with where the markers went"
            if r >= 0.5
            else "most of that spread is luck (the sensor noise), not where the markers went"
        )
        text += [
            f"### {environment_title(env)}: {stats['seeds']} seeds, mean E\n",
            markdown_table(["Deployment", "first draw", "test draw"], rows),
            "",
            f"Within a seed the schedules' E spreads with a standard deviation of "
            f"{stats['within_seed_sd']:.2f} on the first draw; the correlation of a seed's schedules between "
            f"the first and the test draw is {r:.2f} on average ({stats['correlated_seeds']} seeds): "
            f"{verdict}; the schedules' own effects spread with a standard deviation of about "
            f"{stats['place_sd']:.2f} E. On the test draw the clairvoyant choice is {g['mean']:+.2f} ± "
            f"{g['half']:.2f} E from the mean schedule (paired by seed) and has p "
            f"{format_p(stats['p_welch_vs_equidistant'])} (Welch; paired "
            f"{format_p(stats['p_paired_vs_equidistant'])}) against Equidistant. With {FIG3_RUNS} runs at "
            f"Equidistant's spread, a mean E of at most {stats['needed_vs_equidistant']:.2f} is "
            f"significantly below it. Where the clairvoyant choices dropped their markers (all schedules' "
            f"shares in brackets): {drop_shares(stats['drop_shares'])}.{passes_text(stats, m + 1)}\n",
        ]
    return text


def passes_text(stats: Mapping[str, Any], draws: int) -> str:
    """The sentence on what goes with a schedule's E: the returns its drop places will get (the future) and
    the passes they had before the drops (the past, which a policy could learn from)."""
    if "passes" not in stats or not stats["passes"]["after"]["n"]:
        return ""
    before, after = stats["passes"]["before"], stats["passes"]["after"]
    return (
        f" Within a seed, a schedule's E (the mean of its {draws} draws) correlates at r = "
        f"{after['r']:+.2f} ± {after['half']:.2f} ({after['n']} seeds; {after['slope']:+.2f} E per return) "
        "with how often the route comes back into view of its drop places later, which only the route's "
        f"future knows, and at r = {before['r']:+.2f} ± {before['half']:.2f} ({before['slope']:+.2f} E per "
        "pass) with how often the robot had passed them before it dropped there, which a policy could know."
    )


def drop_shares(shares: Mapping[str, Mapping[str, float]]) -> str:
    """'corridor 76 % (77 %), junction 24 % (23 %)': the chosen schedules' share of the drops per place
    class and, in brackets, all schedules', for the classes that have drops."""
    chosen, every = shares["chosen"], shares["all"]
    listed = [f"{p} {chosen[p]:.0%} ({every[p]:.0%})" for p in PLACE_KEYS if chosen[p] > 0 or every[p] > 0]
    return ", ".join(listed) or "nowhere (no schedule dropped a marker)"


def ratio_table(
    summary: Sequence[Mapping[str, Any]], approaches: Sequence[str], scales: Sequence[float]
) -> str:
    """Approach x noise scale: mean E ± 95 % CI and, in brackets, its ratio to Never's E at that scale and
    the two-sided paired t-test against Never (same seeds)."""
    by = lookup(summary, "noise_scale")
    rows = []
    for a in approaches:
        cells = []
        for s in scales:
            r = by.get((s, a, "E"))
            if r is None:
                cells.append("–")
                continue
            ratio = r["ratio_to_reference"]
            tail = (
                f" ({ratio:.2f}, p {format_p(r['p_paired'])})"
                if a != "never" and math.isfinite(ratio)
                else ""
            )
            cells.append(cell(r) + tail)
        rows.append([approach_label(a), *cells])
    return markdown_table(["Approach", *(f"noise x{s:g}" for s in scales)], rows)


def cause_table(
    summary: Sequence[Mapping[str, Any]], approaches: Sequence[str], scales: Sequence[float]
) -> str:
    """Approach x noise scale: the share of E from features seen again and taken for new ones (outside
    their pairing gate, after drift or in the gate's tail) and the mean number of marker returns per run
    (the loop closures a deployment offered)."""
    by = lookup(summary, "noise_scale")
    rows = []
    for a in approaches:
        cells = []
        for s in scales:
            e, new, back = (by.get((s, a, m)) for m in ("E", "E_unrecognised", "marker_returns"))
            if e is None or new is None or back is None:
                cells.append("–")
                continue
            share = new["mean"] / e["mean"] if e["mean"] > 0 else math.nan
            cells.append(f"{share:.2f}; {back['mean']:.1f}" if a != "never" else f"{share:.2f}")
        rows.append([approach_label(a), *cells])
    return markdown_table(["Approach", *(f"noise x{s:g}" for s in scales)], rows)


def gain_by_returns(
    rows: Sequence[Mapping[str, Any]], scales: Sequence[float], cap: int = RETURNS_CAP
) -> dict[float, dict[int, MeanCI]]:
    """Per noise scale and number of marker returns in a run (``cap`` and more share one bin): the mean
    and 95 % CI of the run's E minus Never's E on the same seed, pooled over the deploying approaches.
    Pairing by seed takes out how hard the run's path was for the association; a run with more returns
    also revisits more, so this is what the returns went with, not a controlled effect."""
    never = {
        (r["noise_scale"], r["seed"]): float(r["E"])
        for r in rows
        if r["approach"] == "never" and not r["failed"]
    }
    gains: dict[float, dict[int, list[float]]] = {float(s): {} for s in scales}
    for r in rows:
        ref = never.get((r["noise_scale"], r["seed"]))
        if r["approach"] == "never" or r["failed"] or ref is None or float(r["noise_scale"]) not in gains:
            continue
        bins = gains[float(r["noise_scale"])]
        bins.setdefault(min(int(r["marker_returns"]), cap), []).append(float(r["E"]) - ref)
    return {s: {k: mean_ci(v) for k, v in sorted(b.items())} for s, b in gains.items()}


def gain_table(gains: Mapping[float, Mapping[int, MeanCI]], cap: int = RETURNS_CAP) -> str:
    """Marker returns x noise scale: E minus Never's E (mean ± 95 % CI, runs)."""
    counts = sorted({k for b in gains.values() for k in b})
    rows = []
    for k in counts:
        cells = []
        for b in gains.values():
            ci = b.get(k)
            spread = f" ± {ci.half:.2f}" if ci is not None and math.isfinite(ci.half) else ""
            cells.append("–" if ci is None else f"{ci.mean:+.2f}{spread} ({ci.n})")
        rows.append([f">= {k}" if k == cap else str(k), *cells])
    return markdown_table(["Marker returns", *(f"noise x{s:g}" for s in gains)], rows)


def consistency_table(consistency: Mapping[str, Mapping[str, Any]], scales: Sequence[float]) -> str:
    """Front end x noise scale: the NEES tail share (median NEES)."""
    rows = []
    for label, by_scale in consistency.items():
        cells = [by_scale.get(f"{s:g}") for s in scales]
        rows.append([
            f"local map {label}",
            *("–" if x is None else f"{x['beyond_999']:.1%} ({x['median']:.2f})" for x in cells),
        ])  # fmt: skip
    return markdown_table(["Front end", *(f"noise x{s:g}" for s in scales)], rows)


class MarkerBenefit(Experiment):
    name = "marker_benefit"
    title = "Beyond the paper: how much markers can gain, as the odometry noise grows"
    config_cls = MarkerBenefitConfig
    groups = {"noise_scale": float}

    def _tasks(self, episode: EpisodeConfig, evaluation: Evaluation) -> list[EpisodeTask]:
        """``evaluation``'s runs of ``episode`` at every noise scale."""
        c = self.config
        policies = {a: make_approach(a, c.environment, None) for a in evaluation.approaches}
        env = resolve_environment(c.environment)
        return [
            t
            for s in c.noise_scales
            for t in episode_tasks(
                {"noise_scale": s}, env, c.world_seed, c.n_features, policies, scaled_noise(episode, s),
                evaluation,
            )
        ]  # fmt: skip

    def _plain_tasks(self) -> list[EpisodeTask]:
        """The runs under the paper's plain new-feature rule (`plain_rule`): the evaluation's first seeds,
        its first association; none if the configured rule is the plain one."""
        c = self.config
        plain = plain_rule(c.episode)
        if plain is None or not c.plain_runs:
            return []
        ev = c.evaluation
        return self._tasks(
            plain, dataclasses.replace(ev, runs=c.plain_runs, associations=ev.associations[:1])
        )

    def _consistency(self, executor: Executor) -> tuple[str, dict[str, Any]]:
        """The pose-covariance check and the fingerprint of its inputs; reused from meta.json while they are
        unchanged (its episodes are not journalled)."""
        from lmslam.config import identity
        from lmslam.results import fingerprint

        c = self.config
        if not c.consistency_runs:
            return "", {}
        key = fingerprint(identity(c.episode), list(c.noise_scales), c.consistency_runs, c.evaluation.seed,
                          c.environment, c.world_seed, c.n_features, FRONT_ENDS)  # fmt: skip
        meta = self.folder.read_meta() or {}
        if meta.get("pose_consistency_key") == key and not self.folder.force:
            return key, dict(meta.get("pose_consistency") or {})
        return key, pose_consistency(c, resolve_environment(c.environment), executor)

    def _headroom_environments(self) -> dict[str, str]:
        """The headroom's environments: the experiment's and the indoor ones, label -> what loads it."""
        h = self.config.headroom
        indoor, _ = indoor_environments(h.environments_real, h.environments_procedural)
        loads = [resolve_environment(env) for env in dict.fromkeys([self.config.environment, *indoor])]
        return {environment_label(env): env for env in loads}

    def _headroom_tasks(self) -> tuple[list[EpisodeTask], dict[str, tuple[Any, int]]]:
        """The headroom's runs in each of its environments; what each fingerprint ran (the same in all)."""
        tasks, what = [], {}
        for env in self._headroom_environments().values():
            more, labels = headroom_tasks(self.config, env)
            tasks += more
            what.update(labels)
        return tasks, what

    def plan(self) -> Plan:
        c = self.config
        main, (headroom, _) = self._tasks(c.episode, c.evaluation), self._headroom_tasks()
        keys = {tuple(t.key.values()) for t in main}  # the first draw's Never and Equidistant may be main's
        extra = [t for t in headroom if tuple(t.key.values()) not in keys]
        tasks = [*main, *extra, *self._plain_tasks()]
        return self.estimate_tasks(tasks, self.episode_seconds(c.timing))

    def run(self, executor: Executor) -> None:
        c, ev = self.config, self.config.evaluation
        self.write_manifest(
            {
                "world_seed": c.world_seed,
                "environment": c.environment,
            },
            ev,
        )
        main, (headroom, what) = self._tasks(c.episode, ev), self._headroom_tasks()
        rows = evaluate(main, self.journal, executor, f"[{self.name}] evaluate", self.args.quiet)
        plain_rows = evaluate(self._plain_tasks(), self.journal, executor, f"[{self.name}] plain rule",
                              self.args.quiet)  # fmt: skip
        plain = summarize_runs(plain_rows, ["noise_scale", "association"], PLAIN_METRICS, versus="never")
        # after the evaluation, which may hold the first draw's Never and Equidistant runs already
        room = evaluate(headroom, self.journal, executor, f"[{self.name}] headroom", self.args.quiet)
        by_env: dict[str, list[dict[str, Any]]] = {}
        for r in room:
            by_env.setdefault(r["environment"], []).append(r)
        loads, seeds = self._headroom_environments(), episode_seeds(ev.seed, c.headroom.runs)
        room_stats = {
            env: headroom_stats(env_rows, what, c.headroom, schedule_passes(c, loads[env], seeds))
            for env, env_rows in by_env.items()
        }
        room_stats = {env: stats for env, stats in room_stats.items() if "scatter" in stats}
        summary = summarize_runs(
            rows, ["noise_scale", "association"], (*METRICS, *DIAGNOSTICS), versus="never"
        )
        scales = list(c.noise_scales)
        by = lookup(summary, "noise_scale")
        nevers = ", ".join(
            f"x{s:g}: {by[(s, 'never', 'E')]['mean']:.2f}" for s in scales if (s, "never", "E") in by
        )
        paper = ", ".join(f"{approach_label(a)} {r:.2f}" for a, r in PAPER_RATIOS.items())
        gains = gain_by_returns(rows, scales)
        consistency_key, consistency = self._consistency(executor)
        text = [
            f"# {self.title}\n",
            f"Environment `{c.environment}`, {ev.runs} runs per approach and noise scale ({self.mode} run), "
            f"association {association_label(ev.associations[0])}, the same seeds at every scale. Each scale "
            f"multiplies every odometry-noise sigma ({', '.join(SCALED_SIGMAS)}) of the simulation and of "
            "the SLAM's model of it. Nothing is learned. p: two-sided paired t-test against Never.\n",
            "## E (ratio to Never at the same noise)\n",
            ratio_table(summary, ev.approaches, scales),
            "",
            f"Never's E per scale: {nevers}. For comparison, the paper's Table II averages of E / Never: "
            f"{paper}.\n",
            "## Where E comes from, and how often the markers were seen again\n",
            "Per cell: the share of E from features seen again and taken for new ones (the observation "
            "fell outside its feature's pairing gate, after drift or in the gate's tail of consistent "
            "innovations; the rest are pairings with another feature), then the mean number of times per run "
            "a marker came back into view after "
            "the robot had driven a detector diameter without it (each one loop closure).\n",
            cause_table(summary, ev.approaches, scales),
            "",
            "## What a marker seen again is worth\n",
            "E minus Never's E on the same seed (mean ± 95 % CI, runs in brackets), by how many times the "
            "run's markers came back into view, pooled over the deploying approaches:\n",
            gain_table(gains),
            "",
        ]
        if plain:
            slam = c.episode.slam
            by_plain = lookup(plain, "noise_scale")
            plain_nevers = ", ".join(
                f"x{s:g}: {by_plain[(s, 'never', 'E')]['mean']:.2f}"
                for s in scales
                if (s, "never", "E") in by_plain
            )
            text += [
                "## Under the paper's plain nearest-neighbour rule\n",
                f"The evaluation's first {c.plain_runs} seeds again, every observation the association "
                f"leaves unpaired a new feature (`slam.new_feature_confidence` = `slam.confidence` = "
                f"{slam.confidence:g}; configured: {slam.new_feature_confidence:g}, whose ambiguity gate "
                "drops an observation that is plausibly an existing feature instead of splitting it). E "
                "(ratio to Never, paired p):\n",
                ratio_table(plain, ev.approaches, scales),
                "",
                f"Never's E per scale under this rule: {plain_nevers}. Where E comes from, as above:\n",
                cause_table(plain, ev.approaches, scales),
                "",
            ]
        if consistency:
            text += [
                "## Is the SLAM's pose covariance honest?\n",
                f"With the true associations (the last row: with NN's own) and no markers "
                f"({c.consistency_runs} runs per cell): the share of poses whose NEES lies beyond "
                "chi2_3(0.999), 0.1 % for a consistent estimator, and the median NEES (chi2_3's: 2.37). "
                "An over-confident covariance shrinks the association gates, so features seen again fall "
                "outside them whatever the deployment; `lmslam consistency` checks any setting.\n",
                consistency_table(consistency, scales),
                "",
            ]
        if room_stats:
            text += headroom_text(room_stats)
        self.write_outputs(
            rows,
            ["noise_scale", "association"],
            "\n".join(text),
            {
                "environment": c.environment,
                "runs": ev.runs,
                "noise_scales": scales,
                "approaches": list(ev.approaches),
                "associations": list(ev.associations),
                "figures": ["benefit.png", "returns.png", *(f"headroom-{env}.png" for env in room_stats)],
                "headroom": {  # environment -> its numbers
                    env: {k: v for k, v in stats.items() if k != "scatter"}
                    for env, stats in room_stats.items()
                },
                "plain_rule": {  # the runs under the paper's plain rule (`plain_rule`)
                    "runs": c.plain_runs if plain else 0,
                    "new_feature_confidence": c.episode.slam.confidence,
                    "summary": plain,
                },
                "pose_consistency": consistency,  # front end -> noise scale -> NEES tail share, median
                "pose_consistency_key": consistency_key,
                "gain_by_returns": {  # noise scale -> marker returns -> E minus Never's (same seed)
                    f"{s:g}": {str(k): {"mean": ci.mean, "half": ci.half, "n": ci.n} for k, ci in b.items()}
                    for s, b in gains.items()
                },
            },
            versus="never",
        )
        from experiments.figures import RATIO_BARS, gain_curves, headroom_scatter, sweep_curves

        sweep_curves(
            summary,
            ev.approaches,
            "noise_scale",
            scales,
            self.figure("benefit"),
            f"What markers can gain in {environment_title(c.environment)} as the odometry noise grows "
            f"({ev.runs} runs per point, 95 % CI)",
            "odometry noise (sigma scale)",
            [f"x{s:g}" for s in scales],
            f"{RATIO_BARS}; dashed: the paper's Table II averages, over its own environments",
            paper_ratio=PAPER_RATIOS,
        )
        gain_curves(
            gains,
            self.figure("returns"),
            f"What a marker seen again is worth ({environment_title(c.environment)})",
            cap=RETURNS_CAP,
        )
        for env, stats in room_stats.items():
            headroom_scatter(
                *stats["scatter"],
                c.headroom.select_draws,
                self.figure(f"headroom-{env}"),
                f"Does it matter where the markers go? ({environment_title(env)}, {stats['seeds']} seeds x "
                f"{stats['schedules']} random schedules)",
            )


if __name__ == "__main__":
    raise SystemExit(main(MarkerBenefit))
