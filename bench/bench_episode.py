"""Speed and sanity of the simulated episode (issue 3, "Numbers to reach").

1. Median cost of a default episode on ONE core (the process is pinned to one CPU, so gtsam's threads
   share it), as process CPU time (wall time too, which a busy machine inflates), with its steps,
   metres and observations, and episodes per core-minute: on ``manhattan`` and ``fr079-a`` (the latter
   only when the real maps are in the data folder).
2. Growth: median CPU cost per motion step on ``manhattan-24`` (24 x 24 blocks, 16 times the features) over
   ``manhattan`` (6 x 6); the planner, ray caster and detector must not scale with the map.
3. Sanity of the whole loop: mean E of ``always`` vs ``never`` over 30 runs on ``manhattan`` and a
   two-sided Welch t-test (``scipy.stats.ttest_ind(equal_var=False)``), plus a paired t-test (same seeds,
   same trajectories) and the same comparison with 60 markers instead of 5.
4. Consistency of the pose covariance (`lmslam.sim.consistency`), with the true associations so that only
   the estimator is judged: the share of poses whose NEES lies beyond chi2_3(0.999) (0.1 % if consistent)
   and the median NEES (2.37), for the default local map, one rebuilt every scan and one rebuilt once its
   updates moved the pose 0.3 (``local_map_drift``), with the CPU time per episode of each.

Timed episodes run the ``equidistant`` baseline (5 markers spread over the episode: the SLAM load of a
deployment policy). One warm-up episode per environment builds the cached planner first; its one-time
cost is printed apart.

Run: .venv/bin/python bench/bench_episode.py [--runs N] [--sanity-runs N] [--skip-sanity] [--profile]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from lmslam.errors import MissingDataError
from lmslam.policy import make_policy
from lmslam.sim.episode import EpisodeConfig, run_episode, run_seeds
from lmslam.world import load_environment


def pin_one_core() -> int:
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


def time_episodes(name: str, runs: int, config: EpisodeConfig) -> dict[str, float] | None:
    try:
        environment = load_environment(name)
    except MissingDataError as err:
        print(f"{name}: skipped ({err})")
        return None
    policy = make_policy("equidistant")
    t0 = time.perf_counter()
    run_episode(environment, policy, config, 10**6)  # builds and caches the planner
    warm = time.perf_counter() - t0
    results, cpu = [], []
    for seed in run_seeds(1, runs):
        c0 = time.process_time()
        results.append(run_episode(environment, policy, config, seed))
        cpu.append(time.process_time() - c0)
    ok = [i for i, r in enumerate(results) if not r.failed]
    good = [results[i] for i in ok]
    cpu_s = np.array(cpu)[ok]
    phase = {
        k: np.median([r.timings.get(k, 0.0) / r.wall_s for r in good])
        for k in ("plan", "slam.step", "decide")
    }
    row = {
        "cpu_s": float(np.median(cpu_s)),
        "wall_s": float(np.median([r.wall_s for r in good])),
        "per_step_ms": float(np.median(cpu_s / np.array([max(r.steps, 1) for r in good])) * 1e3),
        # The simulator's own share (all but the SLAM calls), wall clock: what must not grow with the map.
        "sim_step_ms": float(
            np.median([(r.wall_s - r.timings["slam.step"] - r.timings["finish"]) / r.steps for r in good])
            * 1e3
        ),
        "obs_per_step": float(np.median([r.observations / r.steps for r in good])),
        "steps": float(np.median([r.steps for r in good])),
        "distance_m": float(np.median([r.distance_m for r in good])),
        "observations": float(np.median([r.observations for r in good])),
        "failed": float(len(results) - len(good)),
    }
    print(
        f"{name:14s} {row['cpu_s']:.3f} CPU s/episode (median of {len(good)}; wall {row['wall_s']:.3f} s; "
        f"{60 / row['cpu_s']:.0f} episodes per core-minute), {row['per_step_ms']:.2f} CPU ms/step; "
        f"{row['steps']:.0f} steps, {row['distance_m']:.0f} m, {row['observations']:.0f} observations; "
        f"failed {row['failed']:.0f}; first episode incl. planner build {warm:.2f} s"
    )
    print(f"{'':14s} share of wall time: " + ", ".join(f"{k} {v:.0%}" for k, v in phase.items()))
    return row


def sanity(runs: int, config: EpisodeConfig) -> None:
    """always vs never with the paper's k = 5 (Welch, as asked; and paired, since the same seed gives both
    policies the same trajectory, odometry and feature measurements), then with k = 60 markers, which shows
    whether the loop responds to markers at all."""
    from scipy import stats

    from lmslam.config import replace

    environment = load_environment("manhattan")
    for k, n in ((config.sim.markers, runs), (60, max(runs // 2, 2))):
        cfg = replace(config, **{"sim.markers": k})
        e = {}
        for name in ("never", "always"):
            results = [run_episode(environment, make_policy(name), cfg, s) for s in run_seeds(0, n)]
            e[name] = np.array([np.nan if r.failed else r.E for r in results])
            failed = int(np.isnan(e[name]).sum())
            mean, sd = np.nanmean(e[name]), np.nanstd(e[name], ddof=1)
            print(f"  k={k:<3d} {name:7s} mean E {mean:6.2f} (sd {sd:.2f}, runs {n}, failed {failed})")
        welch = stats.ttest_ind(e["always"], e["never"], equal_var=False, nan_policy="omit")
        paired = stats.ttest_rel(e["always"], e["never"], nan_policy="omit")
        verdict = "lower" if np.nanmean(e["always"]) < np.nanmean(e["never"]) else "NOT lower"
        print(f"  k={k}: always {verdict} than never: Welch t = {welch.statistic:.2f}, two-sided p = "
              f"{welch.pvalue:.4f}; paired t = {paired.statistic:.2f}, p = {paired.pvalue:.4f}")  # fmt: skip


def consistency(runs: int, config: EpisodeConfig) -> None:
    from lmslam.config import replace
    from lmslam.metrics import nees_summary
    from lmslam.sim.consistency import episode_pose_nees

    environment = load_environment("manhattan")
    slam = config.slam
    for label, rebuild in (
        (f"every {slam.local_map_scans} scans, drift {slam.local_map_drift} (default)", {}),
        ("every scan", {"slam.local_map_scans": 1}),
        ("at drift 0.3", {"slam.local_map_drift": 0.3}),
    ):
        cfg = replace(config, **{"slam.association": "gt", **rebuild})
        c0 = time.process_time()
        v = nees_summary(np.concatenate([episode_pose_nees(environment, cfg, s) for s in range(runs)]))
        cpu = (time.process_time() - c0) / runs
        share = f"{v['beyond_999']:.1%} of {v['poses']} poses beyond chi2_3(0.999)"
        print(f"  local map rebuilt {label}: {share}, median NEES {v['median']:.2f}; "
              f"{cpu:.2f} CPU s/episode")  # fmt: skip


def profile(config: EpisodeConfig) -> None:
    from pyinstrument import Profiler

    environment = load_environment("manhattan")
    policy = make_policy("equidistant")
    run_episode(environment, policy, config, 0)
    profiler = Profiler(interval=0.0005)
    profiler.start()
    for seed in run_seeds(2, 5):
        run_episode(environment, policy, config, seed)
    profiler.stop()
    print(profiler.output_text(unicode=False, color=False))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15, help="timed episodes per environment")
    parser.add_argument("--sanity-runs", type=int, default=30)
    parser.add_argument("--skip-sanity", action="store_true")
    parser.add_argument("--consistency-runs", type=int, default=10, help="0 skips the consistency check")
    parser.add_argument("--profile", action="store_true", help="pyinstrument profile of 5 manhattan episodes")
    args = parser.parse_args()
    cpu = pin_one_core()
    config = EpisodeConfig()
    print(f"pinned to CPU {cpu}; default EpisodeConfig; policy equidistant")
    if args.profile:
        profile(config)
        return
    small = time_episodes("manhattan", args.runs, config)
    time_episodes("fr079-a", args.runs, config)
    large = time_episodes("manhattan-24", args.runs, config)
    if small and large:
        ratio = large["per_step_ms"] / small["per_step_ms"]
        print(f"growth manhattan-24/manhattan: CPU per step {ratio:.2f} (target <= 1.5); simulator share per "
              f"step {large['sim_step_ms'] / small['sim_step_ms']:.2f} ({small['sim_step_ms']:.3f} -> "
              f"{large['sim_step_ms']:.3f} ms); feature observations per step "
              f"{small['obs_per_step']:.2f} -> {large['obs_per_step']:.2f}")  # fmt: skip
    if not args.skip_sanity:
        print(f"sanity: {args.sanity_runs} runs on manhattan")
        sanity(args.sanity_runs, config)
    if args.consistency_runs:
        print(f"consistency: {args.consistency_runs} runs on manhattan, true associations")
        consistency(args.consistency_runs, config)


if __name__ == "__main__":
    main()
