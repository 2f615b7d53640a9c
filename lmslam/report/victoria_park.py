"""The report's Fig. 5 section (Sec. V-E): Victoria Park, with simulated markers."""

from __future__ import annotations

import math

from lmslam.report.common import (
    Results,
    approach_label,
    as_float,
    ascending,
    association_label,
    failures_note,
    figure,
    fixed,
    learning_line,
    mean_diagnostics,
    mode_line,
    power_sentence,
    robust_variant,
    spreads,
    why_not,
    with_ci,
)
from lmslam.report.paper import PAPER_VICTORIA_PARK
from lmslam.results import markdown_table
from lmslam.stats import format_p

#: The section's heading in REPORT.md.
TITLE = "Fig. 5: Victoria Park (Sec. V-E)"


def section(res: Results) -> tuple[str, list[str]]:
    m = res.meta
    nn = m.get("associations", ["nn"])[0]
    approaches = [
        a for a in ("ours", "equidistant", "always", "random", "never") if a in m.get("approaches", [])
    ]
    lines = [f"## {TITLE}\n", mode_line(res)]
    lines.append(
        f"`{m.get('dataset')}`, {as_float(m.get('length_m')):.0f} m, {m.get('decision_points')} decision "
        "points. **Substitution:** the data set has no markers and no true trajectory; as in the paper "
        "their observations are simulated: markers lie on the trajectory estimated with the "
        "ground-truth associations and are observed with the data set's sensor model (its maximum range "
        f"and bearing, its noise; detection probability {as_float(m.get('detection_probability')):.2f} "
        "per pose in view); pose errors are against that trajectory. No place class (outdoors); "
        f"Density is not applicable, as in the paper. Policy learned and evaluated on the same run: "
        f"{learning_line(m.get('learning', {}))}.\n"
    )
    rows = []
    for a in approaches:
        r = res.row(a, "E", association=nn)
        paper = PAPER_VICTORIA_PARK[a]
        rows.append(
            [
                approach_label(a),
                fixed(paper, 0),
                with_ci(r, 1),
                fixed(paper / PAPER_VICTORIA_PARK["never"]),
                fixed(r["ratio_to_reference"]) if r else "–",
                "" if a == "ours" or r is None else format_p(r["p_welch"]),
                with_ci(res.row(a, "trans_err", association=nn), 2),
                str(r["n"]) if r else "0",
            ]
        )
    lines.append(
        markdown_table(
            [
                "Approach",
                "E paper",
                "E ours",
                "÷ Never paper",
                "÷ Never ours",
                "p (Welch) vs ours",
                "transl. error [m]",
                "runs",
            ],
            rows,
        )
    )
    means = {a: res.mean(a, "E", association=nn) for a in approaches}

    def p_vs_ours(b: str) -> str:  # a pair with ours: is the difference more than the runs' spread?
        r = res.row(b, "E", association=nn)
        return f", p = {format_p(r['p_welch'])} (Welch)" if r and math.isfinite(r["p_welch"]) else ""

    broken = [
        f"{approach_label(a)} ({means[a]:.1f}) ≥ {approach_label(b)} ({means[b]:.1f})"
        f"{p_vs_ours(b) if a == 'ours' else ''}"
        for a, b in zip(approaches, approaches[1:], strict=False)
        if not means[a] < means[b]
    ]
    notes = []
    claim = "**Paper:** ours (10) < Equidistant (20) < Always (26) < Random (78) < Never (130)."
    if broken:
        verdict = f"**Here:** the ordering does not hold: {'; '.join(broken)}."
        notes.append("Victoria Park: the paper's ordering does not hold.")
        gain = PAPER_VICTORIA_PARK["ours"] / PAPER_VICTORIA_PARK["never"]
        spread = spreads(res, approaches, nn)
        causes = mean_diagnostics(res, approaches, {"association": nn})
        verdict += "\n\n" + why_not(means, [], gain, "Sec. V-E", spread, causes)  # convergence: said below
    else:
        verdict = "**Here:** the ordering holds."
    lines.append(f"\n{claim} {verdict} {power_sentence(res.rows('E', association=nn))}\n")
    never = means.get("never", math.nan)
    if math.isfinite(never) and never > 1.5 * PAPER_VICTORIA_PARK["never"]:
        lines.append(
            f"Our Never makes E = {never:.0f} against the paper's 130: our nearest-neighbour front end "
            "(95 % gate, greedy one-to-one pairing, the new-feature rule of lmslam.slam) splits many more "
            "trees into several features than the paper's did; the paper itself notes that the vanilla "
            "NN filter performs especially badly here. Compare the ratios to Never.\n"
        )
    lines += _other_associations(res, approaches, m.get("associations", ["nn"])[1:])
    learning = m.get("learning", {})
    if not learning.get("converged"):
        lines.append(
            "The Victoria Park policy did not converge by the paper's criterion: learning stopped after "
            f"{learning.get('episodes', '?')} episodes ({learning.get('stop_reason', 'reason unknown')}), "
            "each a replay of the whole 4 km run.\n"
        )
    lines += robust_variant(res, approaches, nn, heuristics=False)
    robust = res.kept("robust_backend")
    kernel = {a: robust.mean(a, "E", association=nn) for a in approaches}
    if robust.summary and all(math.isfinite(e) for e in kernel.values()):
        order = sorted(approaches, key=lambda a: kernel[a])  # ``approaches`` are in the paper's order
        ranked = ascending({approach_label(a): kernel[a] for a in order}, digits=1, show="{name} ({value})")
        holds = "holds" if order == list(approaches) else "does not hold"
        lines.append(f"With the robust back end: {ranked}: the paper's ordering {holds} there.\n")
    return "\n".join(lines + [failures_note(res), "\n", figure(res, "fig5.png", "Fig. 5")]), notes


def _other_associations(res: Results, approaches: list[str], others: list[str]) -> list[str]:
    """E and its ratio to Never under each front end beyond the first: a greedy NN pairing turns on near
    ties between trees here, so the ratios of a joint test (JCBB) say how much of Fig. 5 is the markers."""
    shown = [x for x in others if res.row("never", "E", association=x)]
    if not shown:
        return []
    rows = []
    for a in approaches:
        cells = []
        for x in shown:
            r = res.row(a, "E", association=x)
            cells += [with_ci(r, 1), fixed(r["ratio_to_reference"]) if r else "–"]
        rows.append([approach_label(a), *cells])
    header = [h for x in shown for h in (f"E ({association_label(x)})", f"÷ Never ({association_label(x)})")]
    return [
        "Beyond the paper, the same policies and seeds with other association front ends (each ratio to "
        "that front end's Never):\n",
        markdown_table(["Approach", *header], rows),
        "",
    ]
