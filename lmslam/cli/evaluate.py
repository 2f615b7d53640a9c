"""``lmslam evaluate``: run a baseline, a heuristic or a learned ``policy.json`` in one environment.

``lmslam simulate`` with the environment given as ``--env`` and the policy required, and the same output
(table, ``--json`` document, ``--plot``): it hands its arguments over to the simulate command's code.
"""

from __future__ import annotations

import argparse
from typing import Any

from lmslam.cli.outputs import FIGURE_KINDS, figure_file, output_file
from lmslam.cli.simulate import ENV_HELP, add_config_arguments, add_workers_argument


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="evaluate a deployment policy (a name or a learned policy.json) over simulated runs",
        description="Run N simulated episodes with a policy and report E and the pose errors, as "
        "'lmslam simulate' does. POLICY is never, always, random, equidistant, density (tuned for the "
        "environment, see data/density_tuned.toml), uncertainty, another registered name, your own "
        "policy's factory as package.module:attribute, or PATH/policy.json written by 'lmslam learn'.",
    )
    p.add_argument("--env", required=True, help=ENV_HELP)
    p.add_argument(
        "--policy", required=True, metavar="POLICY", help="name, package.module:attribute or PATH/policy.json"
    )
    p.add_argument("--json", metavar="FILE", type=output_file, help="write runs and summary as JSON")
    add_config_arguments(p, runs=100)
    add_workers_argument(p)
    p.add_argument("--plot", metavar="FILE", type=figure_file,
                   help=f"draw the first successful episode ({FIGURE_KINDS})")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    from lmslam.cli import simulate

    return int(simulate.handler(args))
