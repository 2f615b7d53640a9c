"""The report's Fig. 4 section (Sec. V-D): how the learned policy adapts to the sensor range, with the
Doorway heuristic beside it."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from lmslam.report.common import (
    ALPHA,
    Results,
    as_float,
    figure,
    learning_line,
    mode_line,
    mostly_unresolved,
    with_ci,
)
from lmslam.results import markdown_table
from lmslam.stats import format_p, share_above, share_larger

#: The section's heading in REPORT.md.
TITLE = "Fig. 4: adaptation to the sensor range (Sec. V-D)"


def _panel_evidence(learning: Mapping[str, Any], ranges: Sequence[float]) -> list[str]:
    """How many of each range's choices rest on evidence (learning summaries with ``resolved``); none
    where a range's policy does not record it."""
    runs = [learning.get(f"{r:g}", {}) for r in ranges]
    if not runs or not all("resolved" in lr and lr.get("decided") for lr in runs):
        return []
    counts = ", ".join(
        f"{lr['resolved']} of {lr['decided']} at {r:g} m" for r, lr in zip(ranges, runs, strict=True)
    )
    few = mostly_unresolved(*(sum(lr[k] for lr in runs) for k in ("resolved", "decided")))
    return [
        f"How much of the panels is evidence: the choice of a state is resolved (a significant Q difference) "
        f"in {counts}" + (": most of what tells the panels apart is the critics' noise.\n" if few else ".\n")
    ]


def section(res: Results) -> tuple[str, list[str]]:
    m = res.meta
    shares = m.get("place_shares", {})
    ranges = [float(r) for r in m.get("ranges", [])]
    lines = [f"## {TITLE}\n", mode_line(res)]
    where = (
        "FR101, standing in for the paper's FR106 (no public map)"
        if m.get("real_maps")
        else f"{m.get('environment')}, a procedural office building (the real maps were not found)"
    )
    lines.append(
        f"One policy learned per detector range in {where}; "
        + "; ".join(f"{r:g} m: {learning_line(m.get('learning', {}).get(f'{r:g}', {}))}" for r in ranges)
        + ".\n"
    )
    places = ("room", "doorway", "corridor", "junction")
    rows = []
    for r in ranges:
        s = shares.get(f"{r:g}", {})
        rows.append(
            [
                f"{r:g} m",
                str(s.get("n", 0)),
                *(
                    f"{as_float(s.get('drops', {}).get(p)):.0%} "
                    f"({as_float(s.get('decisions', {}).get(p)):.0%})"
                    for p in places
                ),
                with_ci(res.row("ours", "E", sensor_range=r)),
                with_ci(res.row("never", "E", sensor_range=r)),
            ]
        )
    lines.append(
        "Share of the drops per place class (in brackets: share of the decision points there, what a "
        "place-blind policy would give), and E:\n"
    )
    lines.append(markdown_table(["Range", "drops", *places, "E ours", "E never"], rows))
    notes: list[str] = []
    lines.append(
        "**Paper:** with 0.5 m the policy strongly prefers doorways; with a larger range the distance to "
        "the nearest marker matters more and the place class less."
    )
    if ranges:
        small, large = min(ranges), max(ranges)
        lines += _doorway_preference(
            shares.get(f"{small:g}", {}), shares.get(f"{large:g}", {}), small, large, notes
        )
        lines += _doorway_line(res, small)
        spread = m.get("policy_spread", {})
        sp = {r: spread.get(f"{r:g}", {}) for r in (small, large)}
        dist = [as_float(sp[r].get("distance")) for r in (small, large)]
        place = [as_float(sp[r].get("place")) for r in (small, large)]
        if all(math.isfinite(x) for x in dist + place):
            holds = dist[1] > dist[0] and place[1] < place[0]
            lines.append(
                "How much p(drop | s) changes along each axis of Fig. 4 (mean range over the learned cells), "
                f"across distance bins / across place classes: {small:g} m {dist[0]:.2f} / {place[0]:.2f}, "
                f"{large:g} m {dist[1]:.2f} / {place[1]:.2f}: distance mattering more and place less with "
                f"the larger range {'holds' if holds else 'does not show'}.\n"
            )
            if not holds:
                notes.append("Fig. 4: the larger range does not shift the policy from place to distance.")
        else:
            lines.append("Too few learned cells of Fig. 4 to compare how place and distance matter.\n")
        lines += _panel_evidence(m.get("learning", {}), ranges)
    lines += [
        "\n",
        figure(res, "fig4.png", "Fig. 4"),
        figure(res, "fig4_places.png", "Fig. 4, drops per place"),
    ]
    return "\n".join(lines), notes


def _doorway_preference(
    small: Mapping[str, Any], large: Mapping[str, Any], r_small: float, r_large: float, notes: list[str]
) -> list[str]:
    """Whether the small-range policy prefers doorways as the paper's Fig. 4 says: its share of drops in
    doorways significantly above the doorways' share of its decision points, and above the large-range
    policy's share (one-sided exact tests, so that one drop more or fewer does not decide it); adds to
    ``notes`` when not. No line without the shares."""
    d_small, d_large = (as_float(x.get("drops", {}).get("doorway")) for x in (small, large))
    c_small = as_float(small.get("decisions", {}).get("doorway"))
    n_small, n_large = int(small.get("n", 0)), int(large.get("n", 0))
    if not all(math.isfinite(x) for x in (d_small, c_small, d_large)) or not (n_small and n_large):
        return []
    k_small, k_large = round(d_small * n_small), round(d_large * n_large)
    above_blind = share_above(k_small, n_small, c_small)
    above_large = share_larger(k_small, n_small, k_large, n_large)
    holds = above_blind < ALPHA and above_large < ALPHA
    if not holds:
        notes.append("Fig. 4: the small-range policy does not prefer doorways more than the large-range one.")
    return [
        f"**Here:** at {r_small:g} m {k_small} of {n_small} drops ({d_small:.0%}) are in doorways, which are "
        f"{c_small:.0%} of the decision points (one-sided binomial p = {format_p(above_blind)}); at "
        f"{r_large:g} m {k_large} of {n_large} ({d_large:.0%}; one-sided Fisher p = {format_p(above_large)} "
        f"that the {r_small:g} m share is larger): the doorway preference "
        f"{'holds' if holds else 'is not shown'}.\n"
    ]


def _doorway_line(res: Results, radius: float) -> list[str]:
    """The Doorway heuristic beside the learned policy at ``radius``: whether markers in doorways, which
    the paper's Fig. 4 says a small detector should prefer, come back more often and lower E here."""
    door = res.row("doorway", "E", sensor_range=radius)
    if door is None or res.row("ours", "E", sensor_range=radius) is None:
        return []

    def per_marker(a: str) -> float:
        dropped = res.mean(a, "markers_dropped", sensor_range=radius)
        return res.mean(a, "marker_returns", sensor_range=radius) / dropped if dropped > 0 else math.nan

    e = {a: res.mean(a, "E", sensor_range=radius) for a in ("doorway", "ours", "never")}
    back = {a: per_marker(a) for a in ("doorway", "ours")}
    line = (
        f"Doorway (beyond the paper: a marker at every doorway passed, Fig. 4's explanation as a rule) at "
        f"{radius:g} m: E {e['doorway']:.2f} against ours {e['ours']:.2f} (paired p "
        f"{format_p(door['p_paired'])}) and Never {e['never']:.2f}; its "
        f"{res.mean('doorway', 'markers_dropped', sensor_range=radius):.1f} markers per run came back into "
        f"view {back['doorway']:.2f} times each, ours {back['ours']:.2f}"
    )
    if door["p_paired"] < ALPHA and e["doorway"] < e["ours"]:
        line += ": markers in doorways lower E here, a preference the learned policy did not find"
    elif back["doorway"] > back["ours"]:
        line += (
            ": markers in doorways are seen again more often here, but E is not significantly lower with "
            "them than with the learned policy's: a preference for doorways shows no gain in E here"
        )
    return [line + ".\n"]
