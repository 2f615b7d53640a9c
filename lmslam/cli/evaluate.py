"""``lmslam evaluate``: run a baseline, a heuristic or a learned ``policy.json`` in one environment.

The output (table, ``--json`` document, ``--plot``) is that of ``lmslam simulate``: this command only
resolves the policy (a registered name, or a path to a learned ``policy.json``; ``density`` gets the
parameters tuned for the environment) and hands over to the simulate command's code.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from lmslam.cli.outputs import figure_file, output_file
from lmslam.cli.simulate import add_config_arguments, add_workers_argument


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="evaluate a deployment policy (a name or a learned policy.json) over simulated runs",
        description="Run N simulated episodes with a policy and report E and the pose errors, as "
        "'lmslam simulate' does. POLICY is never, always, random, equidistant, density (tuned for the "
        "environment, see data/density_tuned.toml), uncertainty, another registered name, your own "
        "policy's factory as package.module:attribute, or PATH/policy.json written by 'lmslam learn'.",
    )
    p.add_argument("--env", required=True, help="environment name or ROS map YAML")
    p.add_argument(
        "--policy", required=True, metavar="POLICY", help="name, package.module:attribute or PATH/policy.json"
    )
    p.add_argument("--json", metavar="FILE", type=output_file, help="write runs and summary as JSON")
    add_config_arguments(p, runs=100)
    add_workers_argument(p)
    p.add_argument("--plot", metavar="FILE", type=figure_file, help="draw the first successful episode (PNG)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    from functools import partial

    from lmslam.cli import simulate
    from lmslam.policy import register_policy
    from lmslam.policy.density import TUNED_FILE, density_policy, is_tuned
    from lmslam.world import load_environment

    if args.policy == "density":  # a policy file, like every other name, is make_policy's (simulate's)
        scenario = Path(args.env).stem
        load_environment(args.env)  # an unknown one fails first (and is cached for the runs)
        if not is_tuned(scenario):
            print(f"lmslam: note: density has no parameters tuned for {scenario} in data/{TUNED_FILE}, so it "
                  "runs with the [default] ones (python -m experiments.tune_density --scenarios NAME tunes "
                  "them)", file=sys.stderr)  # fmt: skip
        register_policy("density", partial(density_policy, scenario=scenario), replace=True)
    forwarded = argparse.Namespace(**{k: v for k, v in vars(args).items() if k not in ("env", "func")})
    forwarded.env = args.env
    return int(simulate.handler(forwarded))
