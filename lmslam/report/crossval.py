"""The report's Table II section (Sec. V-C): five-fold cross-validation over the real maps, with the
driver's replication, robust back end and per-fold rule search."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from lmslam.report.common import (
    ALPHA,
    POWER,
    Results,
    approach_label,
    as_float,
    failures_note,
    figure,
    fixed,
    learning_runs,
    mean_diagnostics,
    mode_line,
    paired_reach,
    why_not,
    with_ci,
)
from lmslam.report.paper import PAPER_TABLE2, PAPER_TABLE2_ENVS, TABLE2_REAL
from lmslam.results import markdown_table
from lmslam.world.registry import environment_title

#: The section's heading in REPORT.md.
TITLE = "Table II: five-fold cross-validation (Sec. V-C)"


def section(res: Results) -> tuple[str, list[str]]:
    m = res.meta
    envs = list(m.get("environments", []))
    real = bool(m.get("real_maps"))
    nn = m.get("associations", ["nn"])[0]
    approaches = [a for a in m.get("approaches", []) if a in PAPER_TABLE2] + [
        a for a in m.get("approaches", []) if a not in PAPER_TABLE2
    ]
    lines = [f"## {TITLE}\n", mode_line(res)]
    where = (
        "the real maps; FR101 stands in for the paper's FR106, which has no public map"
        if real
        else "procedural office buildings (the real maps were not found), so the columns do not correspond "
        "to the paper's environments one by one: compare the averages and the orderings"
    )
    lines.append(
        f"Environments: {', '.join(f'`{e}`' for e in envs)} ({where}). {m.get('runs')} runs per approach "
        "and held-out environment; each policy learned in the other four.\n"
    )
    comparable = real and tuple(envs) == TABLE2_REAL
    head = ["Approach"]
    for k, e in enumerate(envs):
        title = environment_title(e)
        head += [f"{PAPER_TABLE2_ENVS[k]} paper", f"{title} ours"] if comparable else [title]
    head += ["Average paper", "Average ours", "÷ Never paper", "÷ Never ours"]
    rows = []
    averages: dict[str, float] = {}
    for a in approaches:
        averages[a] = _average_e(res, a, envs, nn)
        paper = PAPER_TABLE2.get(a)
        cells = []
        for k, e in enumerate(envs):
            r = res.row(a, "E", association=nn, environment=e)
            cells += [fixed(paper[k]) if paper else "–", with_ci(r)] if comparable else [with_ci(r)]
        rows.append([approach_label(a), *cells])
    never_avg = averages.get("never", math.nan)
    for row, a in zip(rows, approaches, strict=True):
        paper = PAPER_TABLE2.get(a)
        row += [
            fixed(paper[-1]) if paper else "–",
            fixed(averages[a]),
            fixed(paper[-1] / PAPER_TABLE2["never"][-1]) if paper else "–",
            fixed(averages[a] / never_avg) if never_avg else "–",
        ]
    lines.append(markdown_table(head, rows))
    notes = []
    lowest = _lowest_in(res, approaches, envs, nn)
    claim = "**Paper:** ours has the lowest E on average and in every single environment."
    avg_low = _lowest_average(averages)
    if len(lowest) == len(envs) and avg_low:
        verdict = "**Here:** holds (lowest mean E in every held-out environment and on average)."
    else:
        missing = [e for e in envs if e not in lowest]
        verdict = (
            f"**Here:** ours has the lowest mean E in {len(lowest)} of {len(envs)} environments"
            f"{' (not in ' + ', '.join(missing) + ')' if missing else ''}, and "
            f"{'the lowest' if avg_low else 'not the lowest'} average."
        )
        notes.append("Table II: ours is not the lowest everywhere.")
        learning = learning_runs(m)
        causes = mean_diagnostics(res, approaches, *({"association": nn, "environment": e} for e in envs))
        verdict += "\n\n" + why_not(
            averages, learning, PAPER_TABLE2["ours"][-1] / PAPER_TABLE2["never"][-1], "Table II", None, causes
        )
    lines.append(f"\n{claim} {verdict}\n")
    replication, note = _crossval_replication(
        res, approaches, envs, nn, len(lowest), averages.get("ours", math.nan)
    )
    lines += replication
    notes += note
    lines += _crossval_robust(res, approaches, envs, nn)
    rules, note = _fold_rules(res, approaches, envs)
    lines += rules
    notes += note
    if math.isfinite(never_avg) and never_avg < 0.5 * PAPER_TABLE2["never"][-1]:
        lines.append(
            f"Our Never averages E = {never_avg:.2f} against the paper's 16.29. Where it was measured (the "
            "marker_benefit section, on its environment), most of such a gap is the front end's new-feature "
            "rule (`slam.new_feature_confidence`: an observation outside the pairing gate but inside a wider "
            "ambiguity gate of a feature is dropped, not made a new feature), not the drift: under the "
            "paper's plain nearest-neighbour rule Never's E is several times higher. The ratios to Never are "
            "the comparable quantity.\n"
        )
    return "\n".join(
        lines + [failures_note(res, association=nn), "\n", figure(res, "table2.png", "Table II")]
    ), notes


def _fold_rules(res: Results, approaches: Sequence[str], envs: Sequence[str]) -> tuple[list[str], list[str]]:
    """Table II's rule search: the rule each fold chose in its four training environments, held out against
    ours and the baselines, and whether the learner misses a better policy over these features (lines of
    the section); and a note where the chosen rules are significantly below ours. Nothing without a
    search."""
    rs = res.meta.get("rule_search") or {}
    held = res.kept("rule_search", "held_out")
    name, nn = rs.get("name", ""), rs.get("association", "nn")
    envs = [e for e in envs if held.row(name, association=nn, environment=e) is not None]
    if not envs or "ours" not in approaches:
        return [], []
    lower, below, above = _rule_vs_ours(held, name, envs, nn, "p_welch")
    lowest = _lowest_in(held, [name, *approaches], envs, nn, who=name)
    text = (
        f"\n**Is it the learner?** (beyond the paper) A direct search over {rs.get('rules')} rules on the "
        "place class and the distance to the nearest marker, each fold choosing the rule with the lowest "
        f"mean E in its four training environments ({rs.get('runs')} seeds each), as its policy was learned "
        f"there. Held out, the chosen rules average E {_average_e(held, name, envs, nn):.2f} against ours "
        f"{_average_e(held, 'ours', envs, nn):.2f}; they are lower than ours in {len(lower)} of {len(envs)} "
        f"environments, significantly below it in {len(below)} and above it in {len(above)} (Welch), and "
        f"have the lowest mean E of all in {len(lowest)}"
    )
    both = res.kept("rule_search", "both")
    if both.summary:
        _, below2, above2 = _rule_vs_ours(both, name, envs, nn, "p_paired")
        rule_avg, ours_avg = (_average_e(both, a, envs, nn) for a in (name, "ours"))
        text += (
            f"; over the evaluation's and the replication's seeds they average {rule_avg:.2f} against ours "
            f"{ours_avg:.2f} and, paired by seed, are significantly "
            f"below ours in {_listed(below2)} and above it in {_listed(above2)}"
        )
        below, above = [*below, *below2], [*above, *above2]
    if below and not above:
        text += ": a rule chosen in the same training environments generalises better: the learner misses it."
    elif not below:
        text += ": the search finds nothing that the learned policies miss."
    else:
        text += ": neither is better everywhere."
    note = [
        f"Table II: a simple rule chosen in the same training environments is significantly below ours in "
        f"{_listed(sorted(set(below)))} of {len(envs)} environments (the rule search)."
    ]
    return [text + "\n"], note if below else []


def _listed(envs: Sequence[str]) -> str:
    """``"2 (intel-a, fr079-b)"``: how many environments, and which."""
    return f"{len(envs)} ({', '.join(envs)})" if envs else "0"


def _rule_vs_ours(
    res: Results, name: str, envs: Sequence[str], nn: str, test: str
) -> tuple[list[str], list[str], list[str]]:
    """The environments where rule ``name`` has a lower mean E than ours, where it is significantly below
    ours by ``test`` ("p_welch" or "p_paired", from ours' summary rows against it), and where above."""
    lower: list[str] = []
    below: list[str] = []
    above: list[str] = []
    for e in envs:
        ours, rule = (res.row(a, association=nn, environment=e) for a in ("ours", name))
        if ours is None or rule is None:
            continue
        lower += [e] if rule["mean"] < ours["mean"] else []
        if ours[test] < ALPHA:
            (below if rule["mean"] < ours["mean"] else above).append(e)
    return lower, below, above


def _crossval_replication(
    res: Results, approaches: Sequence[str], envs: Sequence[str], nn: str, lowest: int, ours_average: float
) -> tuple[list[str], list[str]]:
    """Table II on the replication's seeds beside the first seeds' (``lowest``: the environments where ours
    had the lowest mean E there, ``ours_average`` its average), then `_crossval_reach` over both seed sets
    (over the first alone without a replication); and a note when ours is lowest in fewer environments on
    the new seeds."""
    rep = res.meta.get("replication") or {}
    again, both = res.kept("replication"), res.kept("replication", "pooled")
    lines, notes = [], []
    if again.summary:
        lowest_again = len(_lowest_in(again, approaches, envs, nn))
        average = {a: _average_e(again, a, envs, nn) for a in approaches}
        lowest_average = _lowest_average(average)
        lines.append(
            f"**Replication** (beyond the paper): the same policies on {rep.get('runs')} further seeds per "
            f"environment (root {rep.get('seed')}). Ours has the lowest mean E in {lowest_again} of "
            f"{len(envs)} environments there (first seeds: {lowest}) and "
            f"{'the lowest' if lowest_average else 'not the lowest'} average ({average['ours']:.2f}; first "
            f"seeds {ours_average:.2f}).\n"
        )
        if lowest_again < lowest:
            notes.append(
                f"Table II: on {rep.get('runs')} further seeds per environment ours has the lowest mean E in "
                f"{lowest_again} of {len(envs)} environments (first seeds: {lowest})."
            )
    reach = _crossval_reach(both, approaches, envs, nn, ", both seed sets") if both.summary else ""
    reach = reach or _crossval_reach(res, approaches, envs, nn)
    return ([*lines, reach] if reach else lines), notes


def _paired_rows(
    res: Results, approaches: Sequence[str], envs: Sequence[str], nn: str
) -> list[dict[str, Any]]:
    """The E rows of every approach but ours in ``envs`` that have paired runs to test."""
    rows = [
        r
        for e in envs
        for r in res.rows("E", association=nn, environment=e)
        if r["approach"] != "ours" and r["approach"] in approaches and r.get("n_paired", 0) >= 2
    ]
    return [r for r in rows if math.isfinite(as_float(r.get("sd_paired")))]


def _paired_wins(rows: Sequence[Mapping[str, Any]]) -> str:
    """How often ours is significantly lower and higher than the others in ``rows``, paired by seed."""
    lower = sum(r["p_paired"] < ALPHA and r["diff_paired"] < 0 for r in rows)
    higher = sum(r["p_paired"] < ALPHA and r["diff_paired"] > 0 for r in rows)
    return (
        f"ours is significantly lower in {lower} and significantly higher in {higher} of the {len(rows)} "
        "approach/environment pairs"
    )


def _crossval_reach(
    res: Results, approaches: Sequence[str], envs: Sequence[str], nn: str, label: str = ""
) -> str:
    """Table II paired by seed: in how many approach/environment pairs ours is significantly lower or
    higher, the smallest difference the runs find with ``POWER``, and how many of the measured differences
    would need more than 1,000 seeds; "" without paired runs."""
    rows = _paired_rows(res, approaches, envs, nn)
    if not rows:
        return ""
    found, needed = zip(*map(paired_reach, rows), strict=True)
    seeds = sorted({r["n_paired"] for r in rows})
    return (
        f"Paired by seed ({'-'.join(map(str, seeds))} paired seeds per approach and environment{label}), "
        f"{_paired_wins(rows)}. These runs find true differences of {min(found):.2f} to "
        f"{max(found):.2f} E reliably (two-sided paired t-test at {ALPHA:g}, {100 * POWER:g} % power); "
        f"{sum(n > 1000 for n in needed)} of the measured differences would need more than 1,000 seeds "
        "to show (crossval/table.md gives each).\n"
    )


def _crossval_robust(res: Results, approaches: Sequence[str], envs: Sequence[str], nn: str) -> list[str]:
    """Table II with a robust back end (the same policies and seeds): where ours has the lowest mean E
    there and on the Gaussian runs of the same seeds, the paired tests, and how the average E moved."""
    rb = res.meta.get("robust_backend") or {}
    robust, gaussian = res.kept("robust_backend"), res.kept("robust_backend", "gaussian")
    if not robust.summary:
        return []

    moves = "; ".join(
        f"{approach_label(a)} {_average_e(gaussian, a, envs, nn):.2f} -> "
        f"{_average_e(robust, a, envs, nn):.2f}"
        for a in approaches
    )
    return [
        f"**Robust back end** (beyond the paper): the same policies on the same {rb.get('runs')} seeds per "
        f"environment with {rb.get('kernel')} feature factors in iSAM2 (scale {rb.get('scale')}, markers "
        f"Gaussian). Ours has the lowest mean E in {len(_lowest_in(robust, approaches, envs, nn))} of "
        f"{len(envs)} environments there (Gaussian, the same seeds: "
        f"{len(_lowest_in(gaussian, approaches, envs, nn))}); paired by seed, "
        f"{_paired_wins(_paired_rows(robust, approaches, envs, nn))}. Average E, Gaussian -> "
        f"{rb.get('kernel')}: {moves}.\n"
    ]


def _average_e(res: Results, approach: str, envs: Sequence[str], nn: str) -> float:
    """Table II's "Average": the mean over ``envs`` of ``approach``'s mean E (NaN if one is missing)."""
    if not envs:
        return math.nan
    return sum(res.mean(approach, "E", association=nn, environment=e) for e in envs) / len(envs)


def _lowest_average(averages: dict[str, float]) -> bool:
    """Whether ours has the lowest average; an approach without one (no mean in some environment) is left
    out, as `_is_lowest` leaves out one without a mean."""
    ours = averages.get("ours", math.nan)
    return math.isfinite(ours) and all(not math.isfinite(v) or ours <= v for v in averages.values())


def _lowest_in(
    res: Results, approaches: Sequence[str], envs: Sequence[str], nn: str, who: str = "ours"
) -> list[str]:
    """The environments of ``envs`` where ``who`` has the lowest mean E."""
    return [e for e in envs if _is_lowest(res, who, approaches, association=nn, environment=e)]


def _is_lowest(res: Results, approach: str, approaches: Sequence[str], **where: Any) -> bool:
    mine = res.mean(approach, "E", **where)
    others = [res.mean(a, "E", **where) for a in approaches if a != approach]
    return math.isfinite(mine) and all(not math.isfinite(o) or mine <= o for o in others)
