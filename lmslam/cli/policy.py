"""``lmslam policy``: look at learned policies (``plot``: the paper's Fig. 4)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from lmslam.cli.outputs import FIGURE_KINDS, figure_file, output_file


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("policy", help="inspect learned policies (plot: the paper's Fig. 4)")
    sub = p.add_subparsers(dest="policy_command", required=True, metavar="ACTION")
    plot = sub.add_parser(
        "plot",
        help="p(drop | s) over place class x distance to the nearest marker",
        description="Draw p(drop | s) over place class x distance bin, averaged over battery and markers "
        "left weighted by the critic's visit counts, each cell's value printed in it; white = 0, red = the "
        "colour bar's top: the smallest of 0.01, 0.02, 0.05, 0.1, 0.2, 0.5 and 1 (the paper's) at or above "
        "every cell, shared by the panels; hatched cells did not converge "
        "(they show the prior); a dot marks a cell where some state's choice rests on a significant Q "
        "difference (files with standard errors). Several policies give panels side by side. The columns "
        "are the place classes where any of the policies has a converged state; all five (none, room, "
        "doorway, corridor, junction; 'none': places unknown, as in Victoria Park) when none has one.",
    )
    plot.add_argument("policies", nargs="+", type=Path, metavar="PATH/policy.json")
    plot.add_argument("--out", type=figure_file, required=True, help=f"picture to write ({FIGURE_KINDS})")
    plot.add_argument("--title", action="append", dest="titles",
                      help="a panel title, once per policy (default: the folder names)")  # fmt: skip
    plot.set_defaults(func=plot_handler)
    show = sub.add_parser(
        "show",
        help="the learned table, state by state, and which choices rest on evidence",
        description="Print, per state the critics estimated, the visits, Q-hat +- its standard error per "
        "action, p(drop) and whether the sign of Q(drop) - Q(keep) is significant (two-sided, at --alpha: "
        "'resolved'), then the learning history. A choice that is not resolved is the critic's noise.",
    )
    show.add_argument("policy", type=Path, metavar="PATH/policy.json")
    show.add_argument("--alpha", type=float, default=None,
                      help="significance level (default: the learning run's alpha, else 0.05)")  # fmt: skip
    show.add_argument("--json", type=output_file, default=None, metavar="FILE",
                      help="also write the rows and history as JSON")  # fmt: skip
    show.set_defaults(func=show_handler)


def plot_handler(args: argparse.Namespace) -> int:
    from lmslam.errors import ConfigError
    from lmslam.plots.policy import plot_policies
    from lmslam.policy.tabular import SoftmaxPolicy

    policies = [SoftmaxPolicy.load(p) for p in args.policies]
    titles = args.titles or [p.resolve().parent.name for p in args.policies]
    if len(titles) != len(policies):
        raise ConfigError("--title", f"{len(titles)} titles for {len(policies)} policies")
    print(plot_policies(policies, args.out, titles))
    return 0


def show_handler(args: argparse.Namespace) -> int:

    from lmslam.errors import ConfigError
    from lmslam.files import atomic_write_text
    from lmslam.policy.tabular import SoftmaxPolicy
    from lmslam.results import markdown_table

    policy = SoftmaxPolicy.load(args.policy)  # its metadata's config and history are tables
    config, history = policy.metadata.get("config", {}), policy.metadata.get("history", [])
    alpha = args.alpha if args.alpha is not None else config.get("alpha", 0.05)
    if isinstance(alpha, bool) or not isinstance(alpha, int | float) or not 0.0 < alpha < 1.0:
        raise ConfigError("--alpha", f"must lie in (0, 1), got {alpha!r}")
    rows = policy.rows(alpha)

    def q(r: dict[str, Any], action: str) -> str:
        value, se = r[f"q_{action}"], r[f"se_{action}"]
        return "" if value is None else f"{value:.2f}" + ("" if se is None else f" ± {se:.2f}")

    print(markdown_table(
        ["battery", "markers left", "nearest marker", "place", "visits keep / drop", "Q keep", "Q drop",
         "p(drop)", "converged", "resolved"],
        [[r["battery"], r["markers"], r["distance"], r["place"], f"{r['n_keep']} / {r['n_drop']}",
          q(r, "keep"), q(r, "drop"), f"{r['p_drop']:.3f}", _yes(r["converged"]), _yes(r["resolved"])]
         for r in rows],
        align="llll" + "r" * 6,
    ))  # fmt: skip
    if config.get("improvement") == "accumulate":
        print("Q is the sum of the critics' Q-hats (improvement = accumulate): only a row's difference "
              "matters.")
    if config.get("critic") == "paired":
        print("Paired critic: the visits are samples of Q(drop) - Q(keep) (an episode and its twin), so "
              "Q keep is 0 and Q drop is that difference.")
    resolved, decided = policy.evidence(alpha)
    if resolved is None:
        print("No standard errors in this file (written before they were recorded): 'resolved' is "
              "unknown.")
    else:
        print(f"The choice is resolved (sign of Q(drop) - Q(keep) significant, two-sided, alpha {alpha:g}) "
              f"in {resolved} of the {decided} states it decides.")  # fmt: skip
    if history:
        keys = ("generation", "episodes", "mean_E", "tested", "updated", "changed", "resolved")
        print()
        print(markdown_table(keys, [[_cell(h.get(k)) for k in keys] for h in history]))
    ended, total = history[-1].get("ended_at") if history else 0, policy.metadata.get("episodes")
    if isinstance(ended, int) and isinstance(total, int) and total > ended:
        why = policy.metadata.get("stop_reason", "unknown")
        if policy.metadata.get("promoted_at_budget"):
            made = "what that critic's converged rows make (at_budget = promote)"
        else:
            made = "the actor before it" if history else "the prior (no critic converged)"
        print(f"Episodes {ended + 1} to {total} went to a critic that had not converged when learning "
              f"stopped ({why}); the policy is {made}.")  # fmt: skip
    if args.json is not None:
        from lmslam.results import strict_dumps

        doc = {"alpha": alpha, "states": rows, "history": history}
        atomic_write_text(args.json, strict_dumps(doc, indent=2) + "\n")
    return 0


def _yes(flag: bool | None) -> str:
    return "" if flag is None else "yes" if flag else "no"


def _cell(value: Any) -> str:
    """A history cell: floats to two decimals, a missing key (older files) blank."""
    if value is None:
        return ""
    return f"{value:.2f}" if isinstance(value, float) else str(value)
