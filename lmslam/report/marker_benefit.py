"""The report's section beyond the paper on how much markers can gain at all: E relative to Never per
odometry-noise scale, the plain nearest-neighbour rule, pose consistency and the headroom of a
clairvoyant deployment."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from lmslam.report.common import (
    Results,
    approach_label,
    as_float,
    cause_parts,
    figure,
    fixed,
    mean_diagnostics,
    mode_line,
    with_ci,
)
from lmslam.report.paper import PAPER_RATIOS, PAPER_TABLE2
from lmslam.results import (
    markdown_table,
    plural,
)
from lmslam.stats import format_p
from lmslam.world.registry import environment_title

#: The section's heading in REPORT.md.
TITLE = "Beyond the paper: how much markers can gain at all"


def section(res: Results) -> tuple[str, list[str]]:
    """Beyond the paper: E relative to Never per odometry-noise scale, against the paper's Table II ratios."""
    m = res.meta
    scales = [float(s) for s in m.get("noise_scales", [])]
    approaches = [a for a in m.get("approaches", []) if a != "never"]

    def ratio(a: str, s: float) -> float:
        return as_float((res.row(a, "E", noise_scale=s) or {}).get("ratio_to_reference"))

    lines = [f"## {TITLE}\n", mode_line(res)]
    lines.append(
        f"`{m.get('environment')}`, {m.get('runs')} runs per approach and noise scale, the same seeds at "
        "every scale; every odometry-noise sigma (simulation and SLAM model) times the scale. E relative to "
        "Never's at the same scale, against the paper's Table II averages:\n"
    )
    rows = [
        [approach_label(a), *(fixed(ratio(a, s)) for s in scales), fixed(PAPER_RATIOS.get(a, math.nan))]
        for a in approaches
    ]
    never_paper = f"1 ({PAPER_TABLE2['never'][-1]:.2f})"
    rows.append(
        ["Never (its E)", *(with_ci(res.row("never", "E", noise_scale=s)) for s in scales), never_paper]
    )
    lines.append(markdown_table(["Approach", *(f"x{s:g}" for s in scales), "paper"], rows))
    finite = {s: [(r, a) for a in approaches if math.isfinite(r := ratio(a, s))] for s in scales}
    best = {s: min(pairs) for s, pairs in finite.items() if pairs}  # per scale: (lowest ratio, approach)
    notes = []
    if best:
        at = min(best, key=lambda s: best[s])
        low, who = best[at]
        span = f"x{min(best):g} to x{max(best):g}"
        text = (
            f"\nThe best of these deployments (the baselines and heuristics; no learned policy runs here) "
            f"keeps at least {low:.2f} of Never's E at every noise scale from {span} "
            f"(lowest: {approach_label(who)} at x{at:g}); in the paper, Always alone keeps "
            f"{PAPER_RATIOS['always']:.2f} and the learned policy {PAPER_RATIOS['ours']:.2f}."
        )
        if low > PAPER_RATIOS["always"]:
            never = res.row("never", "E", noise_scale=at) or {}
            gain = as_float(never.get("mean")) * (1.0 - low)
            text += (
                " Markers gain less in this environment than in the paper's Table II at every noise level "
                "tried, so a "
                f"policy has less to win: at x{at:g} the best deployment removes {gain:.2f} E on average, "
                f"against a run-to-run standard deviation of Never's E of {as_float(never.get('std')):.2f}."
            )
            notes.append(
                f"Markers gain less in `{m.get('environment')}` than in the paper's Table II: the best "
                f"baseline or heuristic keeps >= {low:.2f} of Never's E at every odometry noise from {span} "
                f"(the paper's Always {PAPER_RATIOS['always']:.2f}; {m.get('runs')} runs per approach and "
                f"scale, Never's E at x{at:g} {with_ci(never)}); see the marker_benefit section."
            )
        lines.append(text + "\n")
    if scales:
        at = 1.0 if 1.0 in scales else scales[0]
        parts = cause_parts(mean_diagnostics(res, [*approaches, "never"], {"noise_scale": at}))
        if parts:
            lines.append(f"Where E comes from, at x{at:g}: " + "; ".join(parts) + ".\n")
        lines += _plain_rule(res, approaches, scales, at)
        honest = {k: v.get(f"{at:g}") for k, v in (m.get("pose_consistency") or {}).items()}
        if honest.get("as configured") and honest.get("rebuilt every scan"):
            mine, every = honest["as configured"], honest["rebuilt every scan"]
            share = as_float(mine.get("beyond_999"))
            verdict = (  # ten times the tail of a consistent estimator
                "over-confident, and every association gate, computed from it, with it"
                if share > 0.01
                else "about consistent"
            )
            lines.append(
                f"Is the SLAM's pose covariance honest? With the true associations, at x{at:g}, {share:.1%} "
                f"of the poses lie beyond chi2_3(0.999) (0.1 % if consistent; median NEES "
                f"{as_float(mine.get('median')):.2f} against 2.37): {verdict}. Rebuilt every scan "
                f"(`slam.local_map_scans = 1`) it is {as_float(every.get('beyond_999')):.1%} "
                f"({as_float(every.get('median')):.2f}).{_own_associations(honest.get(OWN_ASSOCIATIONS))}"
                f"{_overconfident_elsewhere(m.get('pose_consistency') or {}, at)}\n"
            )
        gains = m.get("gain_by_returns", {}).get(f"{at:g}", {})
        if gains:
            lo, hi = min(gains, key=int), max(gains, key=int)
            lines.append(
                f"What a return is worth, at x{at:g}, pooled over the deploying approaches: E minus Never's "
                f"E on the same seed is {_gain(gains[lo])} in runs whose markers came back {lo} times and "
                f"{_gain(gains[hi])} in runs with {hi} or more returns (more returns also mean a path that "
                "revisits more, so this is an association, not a controlled effect).\n"
            )
    rooms = {env: room for env, room in (m.get("headroom") or {}).items() if room.get("seeds", 0) >= 2}
    lines += [_headroom(env, room) for env, room in rooms.items()]
    figures = [figure(res, "benefit.png", "Marker benefit"), figure(res, "returns.png", "Marker returns")]
    figures += [figure(res, f"headroom-{env}.png", f"Headroom, {environment_title(env)}") for env in rooms]
    return "\n".join(lines + ["\n", *figures]), notes


def _plain_rule(res: Results, approaches: Sequence[str], scales: Sequence[float], at: float) -> list[str]:
    """marker_benefit's runs under the paper's plain nearest-neighbour rule (no ambiguity gate): Never's E
    there at ``at`` against the configured rule's and the paper's, what remains of it at the lowest noise
    (splits no drift explains), and how much of it the best deployment keeps; no lines without such runs."""
    rule = res.meta.get("plain_rule") or {}
    plain = res.kept("plain_rule")
    never = plain.row("never", "E", noise_scale=at)
    if never is None:
        return []
    ratios = [
        (r, a)
        for a in approaches
        if math.isfinite(r := as_float((plain.row(a, "E", noise_scale=at) or {}).get("ratio_to_reference")))
    ]
    low = min(scales)
    quiet = plain.mean("never", noise_scale=low)
    drift = ""
    if low < at and math.isfinite(quiet):
        kept = quiet / as_float(never["mean"])
        drift = f", and {quiet:.2f} at x{low:g} ({kept:.2f} of it)" + (
            ": most of it does not come with the drift (the rule's pairing gate alone leaves a consistent "
            f"innovation outside it {1 - as_float(rule.get('new_feature_confidence')):.0%} of the time, "
            "and every such observation makes a new feature)"
            if kept > 0.5
            else ": most of it comes with the drift"
        )
    share = plain.mean("never", "E_unrecognised", noise_scale=at) / as_float(never["mean"])
    text = (
        f"Under the paper's plain nearest-neighbour rule (every observation left unpaired a new feature, "
        f"`slam.new_feature_confidence` = {as_float(rule.get('new_feature_confidence')):g}; "
        f"{rule.get('runs')} seeds) Never's E at x{at:g} is {with_ci(never)} against "
        f"{res.mean('never', noise_scale=at):.2f} with the configured ambiguity gate (the paper's Never: "
        f"{PAPER_TABLE2['never'][-1]:.2f} on average in Table II){drift}; {share:.2f} of it are features "
        "seen again and taken for new ones."
    )
    if ratios:
        best, who = min(ratios)
        text += f" The best deployment keeps {best:.2f} of it ({approach_label(who)})."
    return [text + "\n"]


def _overconfident_elsewhere(consistency: Mapping[str, Mapping[str, Any]], at: float) -> str:
    """The other noise scales where the configured estimator is over-confident (over 1 % of the poses
    beyond chi2_3(0.999), ten times a consistent one's tail): a ratio measured there comes from gates
    that are too narrow."""
    shares = {k: as_float(v.get("beyond_999")) for k, v in (consistency.get("as configured") or {}).items()}
    over = [f"x{k} ({share:.1%})" for k, share in shares.items() if k != f"{at:g}" and share > 0.01]
    if not over:
        return ""
    return f" As configured it is over-confident at {', '.join(over)}: the gates there are too narrow."


#: marker_benefit's pose-consistency row with NN's own associations (its FRONT_ENDS label).
OWN_ASSOCIATIONS = "rebuilt every scan, NN association"


def _own_associations(nn: Mapping[str, Any] | None) -> str:
    """Whether the estimator that is honest under the true associations stays so under NN's own."""
    if not nn:
        return ""
    share = as_float(nn.get("beyond_999"))
    verdict = (
        "over-confident, with the association's own errors the only change"
        if share > 0.01
        else "it stays about consistent"
    )
    return (
        f" With the associations NN makes itself, rebuilt every scan, it is {share:.1%} "
        f"({as_float(nn.get('median')):.2f}): {verdict}."
    )


def _headroom(env: str, room: Mapping[str, Any]) -> str:
    """The marker_benefit headroom in ``env`` in a paragraph: what a clairvoyant choice among random
    schedules keeps of its lead on a test draw of the sensor noise, and whether it would beat Equidistant."""
    first, test, m = room["first"], room["test"], room.get("select_draws", 1)
    r, p = as_float(room.get("correlation")), as_float(room.get("p_welch_vs_equidistant"))
    where = "most of a lucky schedule's lead is the sensor noise's" if r < 0.5 else "most of it repeats"
    below = p < 0.05 and test["best"] < test["equidistant"]
    beats = "is significantly below" if below else "is not significantly below"
    over = "its first sensor-noise draw" if m == 1 else f"its mean over {m} draws of the sensor noise"
    alone = (
        f"; the one best on the first draw alone has {first['best_first']:.2f} there and "
        f"{test['best_first']:.2f} on the test draw"
        if m > 1
        else ""
    )
    n = room.get("needed_runs")
    runs = f"with {n} runs" if n else "with the Fig. 3 evaluation's runs"
    return (
        f"Does it matter where the markers go? In {environment_title(env)}, of {room.get('schedules')} "
        f"random schedules per seed ({room.get('seeds')} seeds, the configured odometry noise), the one best "
        f"on {over} (a choice that knows the route; E "
        f"{first['best']:.2f} on the first draw) has E "
        f"{test['best']:.2f} on a further draw with the same route and odometry (all schedules "
        f"{test['mean']:.2f}, Equidistant {test['equidistant']:.2f}, Never {test['never']:.2f}){alone}. The "
        f"schedules' E correlates between the first and the test draw at "
        f"{r:.2f}: {where} (read as a variance share, the schedules' own effects spread by about "
        f"{as_float(room.get('place_sd')):.2f} E). The clairvoyant choice {beats} Equidistant on the test "
        f"draw (p = {format_p(p)}, Welch); {runs} at Equidistant's spread a policy would need E <= "
        f"{as_float(room.get('needed_vs_equidistant')):.2f}."
        f"{_headroom_places(room.get('drop_shares') or {})}"
        f"{_headroom_passes(room.get('passes') or {})}\n"
    )


def _headroom_passes(passes: Mapping[str, Mapping[str, float]]) -> str:
    """Whether a schedule's E goes with the route's future at its drop places (the returns a marker there
    gets) or with its past (the passes before the drop, which a policy could learn from)."""
    if not passes or not passes["after"].get("n"):
        return ""
    before, after = passes["before"], passes["after"]

    def shown(c: Mapping[str, float]) -> str:
        return f"r = {as_float(c.get('r')):+.2f} ± {as_float(c.get('half')):.2f}"

    def clear(c: Mapping[str, float]) -> bool:
        return abs(as_float(c.get("r"))) > as_float(c.get("half"))

    said = (
        f" Within a seed, a schedule's E correlates with the later returns to its drop places at "
        f"{shown(after)} ({as_float(after.get('slope')):+.2f} E per return) and with the robot's earlier "
        f"passes there at {shown(before)} (95 % CI over seeds)"
    )
    if clear(before):
        return f"{said}."
    if clear(after):
        future = "good places are told apart by the route's future, which no policy knows, not by its past"
        return f"{said}: {future}."
    return f"{said}: neither tells good places apart beyond the noise."


def _headroom_places(shares: Mapping[str, Mapping[str, float]]) -> str:
    """Whether the clairvoyant choices of the headroom dropped at other place classes than all schedules
    (the place class is the only spatial feature of the paper's state)."""
    chosen, every = shares.get("chosen") or {}, shares.get("all") or {}
    if not chosen or not every:
        return ""
    place = max(chosen, key=lambda p: abs(chosen[p] - every.get(p, 0.0)))
    gap = abs(chosen[place] - every.get(place, 0.0))
    shown = f"{place} {chosen[place]:.0%} of their drops against {every.get(place, 0.0):.0%}"
    if gap < 0.05:  # a few drops per hundred: no preference a policy could learn from the place class
        return (
            " The clairvoyant choices' drops fall on the place classes as all schedules' do (the largest "
            f"difference: {shown}), so the place class, the only spatial feature of the paper's state, does "
            "not tell the good schedules apart."
        )
    return (
        f" The clairvoyant choices' drops differ from all schedules' by up to {100 * gap:.0f} percentage "
        f"points (the largest difference: {shown}); with one chosen schedule per seed, no test here says "
        "whether that is more than chance."
    )


def _gain(cell: Mapping[str, Any]) -> str:
    """'-0.96 ± 1.08 (26 runs)' from a gain_by_returns cell; no interval from a single run."""
    half = as_float(cell.get("half"))
    spread = f" ± {half:.2f}" if math.isfinite(half) else ""
    return f"{as_float(cell.get('mean')):+.2f}{spread} ({plural(cell.get('n'), 'run')})"
