"""Episode throughput of learning on a Dask LocalCluster with 1 and 2 workers (issue 4: 2 workers >= 1.8x).

The same learning run (the first ``--episodes`` episodes of a fresh learner on ``--env``; the convergence
test is set never to pass, so every configuration runs exactly the same episodes) on a LocalCluster of one
and of two single-threaded worker processes, and of one worker with two threads (what ``dask worker``
starts by default, and what ``dask_executor`` warns of). Workers load the environment before the clock
starts (the world's per-process cache), as they do once per learning run, and run without Dask's
statistical profiler (docs/usage.md: an idle worker took 3.5 % of a core with it, 2.2 % without;
``--profiler`` turns it on). Also checks that all give the same critic.
Run: .venv/bin/python bench/bench_learn.py [--env manhattan] [--episodes 32] [--repeats 3] [--profiler]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def warm(name: str) -> str:
    """Load the environment and its planner in a worker (what its first episode would pay)."""
    from lmslam.world import load_environment

    load_environment(name)
    return name


def timed_run(env: str, episodes: int, workers: int, threads: int, batch: int, profiler: bool
              ) -> tuple[float, np.ndarray]:  # fmt: skip
    import warnings

    import dask
    from dask.distributed import Client, LocalCluster

    from lmslam.errors import LmslamWarning
    from lmslam.learn import ActorCritic, LearnConfig, dask_executor, runner_for

    warnings.simplefilter("ignore", LmslamWarning)  # the threaded worker is measured on purpose
    config = LearnConfig(environments=(env,), episodes=episodes, min_count=10**9)
    with dask.config.set({"distributed.worker.profile.enabled": profiler}), LocalCluster(
        n_workers=workers, threads_per_worker=threads, processes=True, dashboard_address=":0"
    ) as cl:
        with Client(cl) as client:
            client.run(warm, env)
        with dask_executor(cl) as ex:
            learner = ActorCritic(config, runner_for(config))
            learner.learn_batch(ex, 2 * workers * threads)  # first episodes: imports, planner caches
            start = time.perf_counter()
            while not learner.state.done:
                learner.learn_batch(ex, batch)
            wall = time.perf_counter() - start
    return (learner.state.episode - 2 * workers * threads) / wall, learner.state.critic.mean_


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="manhattan")
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--profiler", action="store_true", help="keep Dask's statistical profiler on")
    args = parser.parse_args()
    setups = {"1 worker": (1, 1), "2 workers": (2, 1), "1 worker, 2 threads": (1, 2)}
    rates: dict[str, list[float]] = {name: [] for name in setups}
    critics = []
    for _ in range(args.repeats):
        for name, (workers, threads) in setups.items():
            rate, critic = timed_run(args.env, args.episodes, workers, threads, args.batch, args.profiler)
            rates[name].append(rate)
            critics.append(critic)
    median = {name: statistics.median(r) for name, r in rates.items()}
    print(f"env={args.env} episodes={args.episodes} batch={args.batch} repeats={args.repeats} "
          f"profiler={'on' if args.profiler else 'off'}")  # fmt: skip
    for name, r in rates.items():
        runs = ", ".join(f"{x:.3f}" for x in r)
        print(f"  {name:19s}: {median[name]:.3f} episodes/s (median; runs {runs})")
    print(f"  speed-up, 2 workers: {median['2 workers'] / median['1 worker']:.2f}x (target >= 1.8x)")
    print(f"  speed-up, 2 threads: {median['1 worker, 2 threads'] / median['1 worker']:.2f}x")
    same = all(np.array_equal(critics[0], c) for c in critics)
    print(f"  same critic statistics in every run: {same}")


if __name__ == "__main__":
    main()
