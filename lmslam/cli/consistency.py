"""``lmslam consistency``: is the SLAM's pose covariance honest in an environment, with these settings?

Runs episodes without markers (`lmslam.sim.consistency`) and prints the share of poses whose NEES lies beyond
chi2_3(0.999) (0.1 % for a consistent estimator) and the median NEES (chi2_3's is 2.37). The true
associations by default, so that only the estimator is judged; ``--association nn`` adds its errors.
"""

from __future__ import annotations

import argparse
from typing import Any

from lmslam.cli.simulate import ENV_HELP, add_config_arguments, add_workers_argument


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "consistency",
        help="check the SLAM's pose covariance against the true pose error (NEES)",
        description="Run episodes without markers and compare the SLAM's newest pose and its covariance with "
        "the truth after every step: the normalised estimation error squared (NEES) of a consistent "
        "estimator follows chi2_3.",
    )
    p.add_argument("env", metavar="ENV", help=ENV_HELP)
    add_config_arguments(p, runs=10, association_default="gt", policy=False)
    add_workers_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    import numpy as np

    from lmslam.cli.simulate import check_runs, config_located, resolve_config
    from lmslam.errors import LmslamError
    from lmslam.learn.executors import as_finished, make_executor
    from lmslam.metrics import nees_summary
    from lmslam.progress import progress
    from lmslam.sim.episode import run_seeds
    from lmslam.world import load_environment

    check_runs(args)
    config = resolve_config(args)
    with config_located(args):  # the episode settings the world or a route refuses: their file and line
        environment = load_environment(args.env)
        seeds = run_seeds(args.seed, args.runs)
        done: dict[int, Any] = {}
        with make_executor(args.workers, key="--workers") as executor, progress(
            total=len(seeds), desc=environment.name, unit="ep", quiet=args.quiet
        ) as bar:  # fmt: skip
            for i, future in as_finished(executor, [(pose_nees, (args.env, config, seed)) for seed in seeds]):
                done[i] = future.result()
                bar.update(1)
    nees = [done[i] for i in range(len(seeds)) if not isinstance(done[i], str)]  # in seed order
    failed = [f"seed {seed}: {done[i]}" for i, seed in enumerate(seeds) if isinstance(done[i], str)]
    print(f"{environment.name}  association={config.slam.association}  runs={args.runs}  seed={args.seed}")
    if nees:
        summary = nees_summary(np.concatenate(nees))
        print(f"  poses                    {summary['poses']}")
        print(f"  beyond chi2_3(0.999)     {summary['beyond_999']:.1%}   (0.1 % if consistent)")
        print(f"  median NEES              {summary['median']:.2f}   (chi2_3: 2.37)")
    for line in failed:
        print(f"  failed {line}")
    if not nees:  # as simulate says it (this exited 1 without a word, the code of a bug in the drivers)
        raise LmslamError(f"all {len(seeds)} runs failed (the first: {failed[0]})")
    return 0


def pose_nees(env: str, config: Any, seed: int) -> Any:
    """The NEES of every pose of the episode of ``seed`` in environment ``env`` (loaded by name, once per
    worker), or why its SLAM failed."""
    from lmslam.sim.consistency import episode_pose_nees
    from lmslam.slam import SlamFailure
    from lmslam.world import load_environment

    try:
        return episode_pose_nees(load_environment(env), config, seed)
    except SlamFailure as err:
        return str(err)
