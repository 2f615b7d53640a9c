"""The report's Fig. 1 and Fig. 3 section (Sec. V-B): the Manhattan world, with the driver's
replication, robust back end and rule search."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from lmslam.report.common import (
    ALPHA,
    METRIC_NAMES,
    PAPER_BASELINES,
    Results,
    approach_label,
    as_float,
    association_label,
    best_baseline,
    failures_note,
    figure,
    fixed,
    learning_line,
    learning_runs,
    mean_diagnostics,
    mode_line,
    mostly_unresolved,
    power_sentence,
    robust_variant,
    runs_cell,
    setup_line,
    significance,
    spreads,
    why_not,
    with_ci,
)
from lmslam.report.paper import PAPER_RATIOS
from lmslam.results import markdown_table
from lmslam.stats import format_p
from lmslam.world.registry import environment_title

#: The section's heading in REPORT.md.
TITLE = "Fig. 1 and Fig. 3: the Manhattan world (Sec. V-B)"


def _place_preference(shares: Mapping[str, Any], learning: Mapping[str, Any]) -> str:
    """Where ours drops most above the share of the decision points a place class holds (one sentence;
    empty when ours drops nowhere above that share or the summary is missing), called a learned preference
    only where most of the policy's choices are resolved (``learning``: its summary)."""
    drops, decisions = shares.get("drops", {}), shares.get("decisions", {})
    lift = {p: as_float(drops.get(p)) / d for p, d in decisions.items() if p != "none" and as_float(d) > 0}
    lift = {p: v for p, v in lift.items() if math.isfinite(v)}
    if not lift or max(lift.values()) <= 1.0:
        return ""
    p = max(lift, key=lambda k: lift[k])
    resolved, decided = learning.get("resolved"), learning.get("decided")
    what = (
        f"with its choice resolved in only {resolved} of the {decided} states it decides, as likely the "
        "critic's noise as a learned preference"
        if resolved is not None and decided and mostly_unresolved(resolved, decided)
        else "a place preference it learned"
    )
    return (
        f"Where ours puts its markers: {as_float(drops[p]):.2f} of its drops are at {p}s, which hold "
        f"{as_float(decisions[p]):.2f} of the decision points ({what}; manhattan/table.md has every "
        "approach's).\n"
    )


def _place_name(meta: Mapping[str, Any]) -> str:
    """The driver's environment as titles name it: the driver runs Fig. 3's protocol wherever
    ``environment`` points (`--set environment=fr079-a`)."""
    return environment_title(str(meta.get("environment", "manhattan")))


def section(res: Results) -> tuple[str, list[str]]:
    m = res.meta
    assoc = m.get("associations", ["nn"])
    nn = assoc[0]
    approaches = m.get("approaches", [])
    place = _place_name(m)
    heading = TITLE if m.get("environment", "manhattan") == "manhattan" else f"{TITLE}, run in {place}"
    lines = [f"## {heading}\n", mode_line(res), setup_line(res)]
    lines.append(
        f"Policy learned in `{m.get('environment')}`: {learning_line(m.get('learning', {}))}. "
        f"Each approach evaluated over {m.get('runs')} held-out seeds (the same seeds for every "
        "approach: common random numbers).\n"
    )
    rows = []
    for a in approaches:
        r = [res.row(a, k, association=nn) for k in ("E", "trans_err", "rot_err")]
        if r[0] is None:
            continue
        rows.append(
            [
                approach_label(a),
                with_ci(r[0]),
                fixed(r[0]["ratio_to_reference"]),
                with_ci(r[1], 3),
                with_ci(r[2], 3),
                "" if a == "ours" else " / ".join(format_p(x["p_welch"]) if x else "–" for x in r),
                runs_cell(r[0]),
            ]
        )
    lines.append(
        markdown_table(
            [
                "Approach",
                "E",
                "E / Never",
                "transl. error [m]",
                "rot. error [rad]",
                "p (Welch) ours vs. it: E / tr / rot",
                "runs (failed)",
            ],
            rows,
        )
    )
    welch = significance(res, approaches, ("E", "trans_err", "rot_err"), association=nn)
    notes = []
    claim = (
        "**Paper:** ours significantly outperforms all other approaches in all three errors at the 95 % "
        "level (Fig. 3 gives bars, no numbers)."
    )
    if welch.misses:
        verdict = (
            f"**Here:** it does not hold everywhere: ours is significantly {welch.counts()}; not lower than "
            f"{'; '.join(welch.misses)}."
        )
        errors = ("E", "trans_err", "rot_err")
        paired = significance(res, approaches, errors, "p_paired", association=nn)
        own = [a for a in approaches if a in PAPER_BASELINES or a == "ours"]
        baselines = significance(res, own, errors, association=nn)
        notes.append(
            f"{place}: ours is significantly {welch.counts()} by Welch's test ({paired.lower} lower and "
            f"{paired.higher} higher paired by seed); against the paper's own baselines, lower in "
            f"{baselines.lower} of {baselines.tested}."
        )
        means = {a: res.mean(a, "E", association=nn) for a in approaches}
        verdict += "\n\n" + why_not(
            means,
            learning_runs(m),
            PAPER_RATIOS["ours"],
            "Table II average",
            spreads(res, approaches, nn),
            mean_diagnostics(res, approaches, {"association": nn}),
        )
    else:
        verdict = f"**Here:** holds: ours is significantly lower in all {welch.tested} approach/error pairs."
    preference = _place_preference(m.get("place_shares", {}).get("ours", {}), m.get("learning", {}))
    lines += [f"\n{claim} {verdict}\n", preference]
    replication, note = _replication(res, approaches, nn)
    lines += replication
    notes += note
    lines += robust_variant(res, approaches, nn)
    lines += _rule_search(res, approaches)
    lines += _paired_critic(res, approaches)
    same = res.kept("by_association")
    if len(assoc) > 1 and same.summary:
        rows = [
            [approach_label(a), *(with_ci(same.row(a, "E", association=x)) for x in assoc)]
            for a in approaches
        ]
        lines += [
            "\nBeyond the paper, E with other association front ends (the NN-learned policies, on the "
            f"{m['by_association']['runs']} seeds every front end ran):\n",
            markdown_table(["Approach", *(f"E ({association_label(x)})" for x in assoc)], rows),
        ]
    lines += [
        failures_note(res, association=nn),
        "\n",
        figure(res, "fig3.png", "Fig. 3"),
        figure(res, "fig1.png", "Fig. 1"),
        "*Fig. 1 shows the run at the 90th percentile of the gain of ours over Never (its title names the "
        "seed), not a typical one.*\n",
    ]
    return "\n".join(lines), notes


def _rule_search(res: Results, approaches: Sequence[str]) -> list[str]:
    """The Manhattan driver's direct search over rules: its best on the training seeds, then on the
    evaluation's seeds against ours and the baselines, and whether the learner misses a better policy over
    these features; no lines without a search."""
    rs = res.meta.get("rule_search") or {}
    if not rs.get("training") or not rs.get("held_out"):
        return []
    nn = rs.get("association", "nn")
    train, held = res.kept("rule_search", "training"), res.kept("rule_search", "held_out")
    fit, fit_eq = train.row(rs["best"]), train.row("equidistant")
    mine = held.row(rs["best_name"], association=nn)
    if fit is None or fit_eq is None or mine is None:
        return []
    others = {a: r for a in approaches if (r := held.row(a, association=nn)) is not None}
    below = [a for a, r in others.items() if mine["mean"] < r["mean"] and r["p_welch"] < ALPHA]
    vs = "; ".join(
        f"{approach_label(a)} {others[a]['mean']:.2f}, p {format_p(others[a]['p_welch'])}"
        for a in ("ours", "equidistant")
        if a in others
    )
    text = (
        f"\n**Is it the learner?** (beyond the paper) A direct search over {rs['rules']} rules on the place "
        "class and the distance to the nearest marker (drop at a place class unless a marker lies within a "
        f"gap), each on {rs['runs']} training seeds: the best there, {rs['best']}, has E {fit['mean']:.2f} "
        f"against Equidistant's {fit_eq['mean']:.2f} on the same seeds (paired p "
        f"{format_p(fit['p_paired'])}). On the evaluation's seeds it has E {mine['mean']:.2f} ({vs}; "
        f"Welch) and is significantly below {len(below)} of the {len(others)} approaches in E"
    )
    both = res.kept("rule_search", "both")
    rule2, ours2, eq2 = (both.row(a, association=nn) for a in (rs["best_name"], "ours", "equidistant"))
    rule_below: list[str] = []  # paired over both seed sets
    if rule2 is not None and ours2 is not None and eq2 is not None:
        text += (
            f"; over the evaluation's and the replication's seeds ({rule2['n']} runs) it has "
            f"{rule2['mean']:.2f} against ours {ours2['mean']:.2f} and Equidistant {eq2['mean']:.2f} "
            f"(paired p {format_p(ours2['p_paired'])} and {format_p(eq2['p_paired'])})"
        )
        rule_below = _paired_above(both, rule2["mean"], approaches, nn)
        if "ours" in rule_below:
            below.append("ours")
    if "ours" in below:
        return [text + ": a rule over these features beats the learned policy, so the learner misses it.\n"]
    flattered = fit["p_paired"] < ALPHA and fit["mean"] < fit_eq["mean"] and "equidistant" not in below
    if flattered and "equidistant" in others:
        text += (
            ". Its lead over Equidistant on the training seeds does not hold on fresh ones (the best of many "
            "rules on a few seeds is flattered)"
        )
    pooled = res.kept("replication", "pooled")
    ours_below = _paired_above(pooled, pooled.mean("ours", "E", association=nn), approaches, nn)
    only_rule = [approach_label(a) for a in rule_below if a not in ours_below]
    if only_rule:
        text += (
            f"; paired over both seed sets it is significantly below {', '.join(only_rule)}, where ours is "
            "not: over these features the search finds a rule at least as good as the learned policy, but "
            "none significantly better"
        )
    else:
        text += "; over these features the search finds no rule significantly better than the learned policy"
    return [text + ".\n"]


def paired_effects(pc: Mapping[str, Any]) -> str:
    """What the Manhattan driver's paired critic (its meta.json entry ``pc``) measured: the range of its Q
    differences, their standard errors and the policy's p(drop); the table and the report both say it."""
    if not pc.get("states"):
        return "it measured no difference yet (none passed its convergence test), so its policy is the prior"
    (lo, hi), (se_lo, se_hi), (p_lo, p_hi) = pc["diff"], pc["se"], pc["p_drop"]
    return (f"its {pc['states']} differences Q(drop) - Q(keep) lie between {lo:+.2f} and {hi:+.2f} E "
            f"(standard errors {se_lo:.2f} to {se_hi:.2f}), and p(drop) between {p_lo:.3f} and {p_hi:.3f}")


def _paired_critic(res: Results, approaches: Sequence[str]) -> list[str]:
    """The Manhattan driver's learner with the paired critic: how large the single decisions' effects are
    that it measured, and where its policy stands over both seed sets; no lines without it."""
    pc = res.meta.get("paired_critic") or {}
    nn = pc.get("association", "nn")
    both = res.kept("paired_critic", "both")
    mine, ours = both.row("paired", association=nn), both.row("ours", association=nn)
    if mine is None or ours is None:
        return []
    above = [approach_label(a) for a in _paired_above(both, mine["mean"], approaches, nn)]
    below = [approach_label(a) for a in _paired_above(both, mine["mean"], approaches, nn, below=True)]
    return [
        f"\n**Is it the critic's noise?** (beyond the paper) The learner again with the paired critic (each "
        "episode with a twin per visited state, the same seed and the other action there), in "
        f"{pc['phrase']}: {paired_effects(pc)}. Over the evaluation's and the replication's seeds "
        f"({mine['n']} runs) "
        f"its policy has E {mine['mean']:.2f} against ours {ours['mean']:.2f} (paired p "
        f"{format_p(ours['p_paired'])}); significantly below it, paired: {', '.join(below) or 'none'}; "
        f"significantly above it: {', '.join(above) or 'none'}.\n"
    ]


def _paired_above(
    summary: Results, mean: float, approaches: Sequence[str], nn: str, below: bool = False
) -> list[str]:
    """The approaches whose E lies significantly above ``mean`` (``below``: below it), paired by seed
    against the summary's reference (whose own row has no p-value, so it is never listed)."""
    rows = {a: summary.row(a, "E", association=nn) for a in approaches}
    return [a for a, r in rows.items()
            if r is not None and (r["mean"] < mean if below else mean < r["mean"]) and r["p_paired"] < ALPHA]


def _replication(res: Results, approaches: Sequence[str], nn: str) -> tuple[list[str], list[str]]:
    """The Manhattan comparison on the replication's seeds beside the first seeds' E (lines of the
    section), and a note when ours and the first seeds' best baseline swap places there."""
    rep = res.meta.get("replication") or {}
    again = res.kept("replication")
    if not again.summary:
        return [], []
    both = res.kept("replication", "pooled")
    errors = ("E", "trans_err", "rot_err")
    rows = []
    for a in approaches:
        ps = [again.row(a, k, association=nn) for k in errors]
        if ps[0] is None:
            continue
        welch = "" if a == "ours" else " / ".join(format_p(x["p_welch"]) if x else "–" for x in ps)
        pooled = both.row(a, "E", association=nn)
        paired = "" if a == "ours" or pooled is None else format_p(pooled["p_paired"])
        rows.append(
            [
                approach_label(a),
                with_ci(res.row(a, "E", association=nn)),
                with_ci(ps[0]),
                welch,
                with_ci(pooled),
                paired,
            ]
        )
    by_welch = significance(again, approaches, errors, association=nn)
    by_seed = significance(again, approaches, errors, "p_paired", association=nn)
    higher = []  # over both sets, paired: the errors where ours is significantly worse
    for a in approaches:
        worse = [METRIC_NAMES[k] for k in errors if a != "ours" and (r := both.row(a, k, association=nn))
                 and r["p_paired"] < ALPHA and both.mean("ours", k, association=nn) > r["mean"]]  # fmt: skip
        higher += [f"{approach_label(a)} ({', '.join(worse)})"] if worse else []
    ours_both = both.mean("ours", "E", association=nn)
    below = [approach_label(a) for a in _paired_above(both, ours_both, approaches, nn)]
    head = [
        "Approach", "E, first seeds", "E, replication", "p (Welch) ours vs. it, replication: E / tr / rot",
        "E, both sets", "p (paired) ours vs. it, both sets",
    ]  # fmt: skip
    lines = [
        f"\n**Replication** (beyond the paper): the same policies on {rep.get('runs')} further seeds "
        f"(root {rep.get('seed')}). Ours is significantly {by_welch.counts()} there by Welch's test, "
        f"{by_seed.lower} lower and {by_seed.higher} higher paired by seed. Over both seed sets, paired by "
        f"seed, ours has a significantly lower E than {', '.join(below) if below else 'no other approach'}"
        + (f", and significantly higher errors than {'; '.join(higher)}" if higher else "")
        + ".\n",
        markdown_table(head, rows),
    ]
    if sentence := power_sentence(both.rows("E", association=nn)):
        lines.append(f"\n{sentence}\n")
    best = best_baseline({a: res.mean(a, "E", association=nn) for a in approaches})
    if best is None:
        return lines, []
    name = approach_label(best)
    ours = (res.mean("ours", "E", association=nn), again.mean("ours", "E", association=nn))
    theirs = (res.mean(best, "E", association=nn), again.mean(best, "E", association=nn))
    if not all(map(math.isfinite, (*ours, *theirs))):
        return lines, []
    kept = (theirs[0] < ours[0]) == (theirs[1] < ours[1])
    lines.append(
        f"\nThe first seeds' best baseline, {name}, has E {theirs[0]:.2f} on the first seeds and "
        f"{theirs[1]:.2f} on these; "
        f"ours {ours[0]:.2f} and {ours[1]:.2f}: "
        + ("the order of the two holds.\n" if kept else "their order flips.\n")
    )
    if kept:
        return lines, []
    return lines, [
        f"{_place_name(res.meta)}: the differences between the approaches do not replicate: on "
        f"{rep.get('runs')} further seeds the first seeds' best baseline ({name}, {theirs[0]:.2f}) has "
        f"{theirs[1]:.2f}, ours {ours[0]:.2f} -> {ours[1]:.2f}."
    ]
