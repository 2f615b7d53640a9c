"""Slowdown of one episode when N worker processes run at once on N cores (``Timing.parallel_slowdown``).

The drivers' estimate counts ``Timing.episode_s`` (one episode, one worker, idle machine) per episode and
divides by the workers; with every core busy each episode is slower (shared caches, memory bandwidth, lower
boost clocks), which this measures. The same seeds run on a pool of one worker and on a pool of ``--workers``
(default: one per core), alternating, ``--repeats`` times; each episode's process CPU time and wall time are
taken in the worker. CPU time is the measure: on a machine shared with others (whose processes take turns
on the same cores) it leaves out the time another's process held the core, which wall time counts, while
it keeps the slowdown of cores busy at once. The slowdown is the median over seeds of each seed's CPU time
on the busy pool over the lone worker's, per repeat, then the median over repeats. On an idle machine the
wall-time ratio it also prints should say the same; a quick driver run with ``--workers 1`` and with all
cores (the same episodes: the journal's and learning logs' wall_s) is the check at full scale.
Run: .venv/bin/python bench/bench_workers.py [--env manhattan] [--policy equidistant] [--episodes 16]
[--repeats 3] [--workers N] [--seed 2013]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np


def timed_episode(env: str, policy_name: str, seed: int) -> tuple[float, float]:
    """(CPU s, wall s) of episode ``seed`` of registered policy ``policy_name``."""
    from lmslam.policy import make_policy
    from lmslam.sim.episode import EpisodeConfig, run_episode
    from lmslam.world import load_environment

    world = load_environment(env)
    policy = make_policy(policy_name)
    c0, w0 = time.process_time(), time.perf_counter()
    run_episode(world, policy, EpisodeConfig(), seed)
    return time.process_time() - c0, time.perf_counter() - w0


def pool_round(env: str, policy: str, seeds: list[int], workers: int) -> tuple[np.ndarray, np.ndarray, float]:
    """CPU and wall seconds of each seed's episode on a pool of ``workers``, and the round's wall time after
    every worker ran a warm-up episode (imports, the environment and its planner cache)."""
    # one BLAS/OpenMP thread per worker, as lmslam.learn.executors starts them
    os.environ.update(dict.fromkeys(("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"), "1"))
    ctx = multiprocessing.get_context("forkserver")  # as lmslam.learn.executors starts its workers
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        list(pool.map(timed_episode, [env] * workers, [policy] * workers, range(10**6, 10**6 + workers)))
        start = time.perf_counter()
        times = np.array(list(pool.map(timed_episode, [env] * len(seeds), [policy] * len(seeds), seeds)))
        return times[:, 0], times[:, 1], time.perf_counter() - start


def main() -> None:
    from lmslam.learn.executors import default_workers
    from lmslam.sim.episode import run_seeds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="manhattan")
    parser.add_argument("--policy", default="equidistant", help="a registered policy (equidistant: 5 markers "
                        "spread over the episode, a deployment's SLAM load)")
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=2013, help="root of the episode seeds (2013: the Fig. 3 "
                        "evaluation's, whose runs.csv has their wall times)")
    parser.add_argument("--workers", type=int, default=default_workers())
    args = parser.parse_args()
    seeds = run_seeds(args.seed, args.episodes)
    ratios: dict[str, list[float]] = {"cpu": [], "wall": [], "throughput": []}
    for repeat in range(args.repeats):
        cpu1, wall1, round1 = pool_round(args.env, args.policy, seeds, 1)
        cpun, walln, roundn = pool_round(args.env, args.policy, seeds, args.workers)
        ratios["cpu"].append(float(np.median(cpun / cpu1)))
        ratios["wall"].append(float(np.median(walln / wall1)))
        ratios["throughput"].append(round1 / roundn)
        print(f"repeat {repeat + 1}: 1 worker {np.median(cpu1):.3f} CPU s ({np.median(wall1):.3f} wall) per "
              f"episode; {args.workers} workers {np.median(cpun):.3f} CPU s ({np.median(walln):.3f} wall); "
              f"per-seed ratio CPU {ratios['cpu'][-1]:.2f}, wall {ratios['wall'][-1]:.2f}; "
              f"rounds {round1:.1f} s vs {roundn:.1f} s")  # fmt: skip
    print(f"env={args.env} policy={args.policy} episodes={args.episodes} repeats={args.repeats} "
          f"workers={args.workers} cores={default_workers()}")  # fmt: skip
    cpu, wall = statistics.median(ratios["cpu"]), statistics.median(ratios["wall"])
    print(f"  slowdown per episode, {args.workers} workers (median): CPU {cpu:.2f}, wall {wall:.2f}")
    print(f"  speed-up of a round: {statistics.median(ratios['throughput']):.2f}x")


if __name__ == "__main__":
    main()
