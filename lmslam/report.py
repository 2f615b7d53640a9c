"""``results/REPORT.md``: every experiment's tables and figures next to the paper's numbers.

Everything measured comes from the experiments' results folders (``summary.csv``, ``meta.json``,
``table.md`` and the figures); the only numbers written here are the paper's own (Tables I and II, the
Victoria Park values of Sec. V-E, the learning time of Sec. V-A). Each section states the paper's claim,
whether our measurements bear it out, and, where they do not or where the numbers differ much, the best
explanation we have. A missing experiment is reported as not run.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from lmslam.results import (
    META_FILE,
    SUMMARY_FILE,
    TABLE_FILE,
    VERSIONS_FILE,
    markdown_table,
    plural,
    read_summary,
)
from lmslam.stats import format_p, paired_detectable, paired_runs_needed, significance_threshold

REPORT_FILE = "REPORT.md"
#: Significance level of the paper's tests (Sec. V-B: "on a 95 % confidence level").
ALPHA = 0.05
#: Power at which the report says how large a difference its runs can find.
POWER = 0.8

#: Table II of the paper (E per held-out environment), FR106 is the fifth column.
PAPER_TABLE2_ENVS = ("Intel A", "Intel B", "FR079 A", "FR079 B", "FR106")
PAPER_TABLE2 = {
    "ours": (4.30, 0.45, 2.62, 2.39, 5.29, 3.01),
    "density": (4.95, 0.53, 3.03, 2.74, 7.99, 3.85),
    "always": (6.18, 1.36, 5.75, 4.87, 10.30, 5.69),
    "equidistant": (7.09, 1.80, 7.12, 5.84, 10.59, 6.49),
    "random": (6.65, 4.93, 7.68, 7.34, 13.07, 7.93),
    "never": (14.32, 10.24, 15.58, 14.64, 26.67, 16.29),
}
#: E relative to Never in the paper (Table II averages): how much each deployment gains there.
PAPER_RATIOS = {a: v[-1] / PAPER_TABLE2["never"][-1] for a, v in PAPER_TABLE2.items() if a != "never"}
#: Our environments in the order of the paper's columns (FR101 stands in for FR106).
TABLE2_REAL = ("intel-a", "intel-b", "fr079-a", "fr079-b", "fr101")
#: Sec. V-E, Victoria Park: E per approach.
PAPER_VICTORIA_PARK = {"ours": 10.0, "equidistant": 20.0, "always": 26.0, "random": 78.0, "never": 130.0}
#: Table I (real robot, ten runs): E, translational error [m], rotational error [rad].
PAPER_TABLE1 = {
    "ours": {"E": 19.30, "trans_err": 0.88, "rot_err": 0.09},
    "never": {"E": 23.10, "trans_err": 3.68, "rot_err": 0.24},
}
#: Sec. V-A: learning took 2,800 episodes in 37.48 minutes (multi-threaded, Intel Core i7 2.8 GHz).
PAPER_LEARNING = {"episodes": 2800, "minutes": 37.48}

#: Approach keys in the paper's table order, and how tables name them.
LABELS = {
    "ours": "Our approach",
    "density": "Density",
    "uncertainty": "Uncertainty",
    "doorway": "Doorway",
    "always": "Always",
    "equidistant": "Equidistant",
    "random": "Random",
    "never": "Never",
}
METRIC_NAMES = {"E": "E", "trans_err": "translational error", "rot_err": "rotational error"}
ORDER = (
    "manhattan", "crossval", "sensor_range", "victoria_park", "real_robot", "marker_benefit", "robust_backend"
)


class Results:
    """One experiment's results folder, read back."""

    def __init__(self, root: Path, name: str) -> None:
        self.name = name
        self.path = root / name
        self.summary = read_summary(self.path / SUMMARY_FILE) if (self.path / SUMMARY_FILE).is_file() else []
        meta = self.path / META_FILE
        self.meta: dict[str, Any] = json.loads(meta.read_text(encoding="utf-8")) if meta.is_file() else {}
        table = self.path / TABLE_FILE
        self.table = table.read_text(encoding="utf-8") if table.is_file() else ""

    @property
    def ok(self) -> bool:
        return bool(self.summary and self.meta)

    def rows(self, metric: str = "E", **where: Any) -> list[dict[str, Any]]:
        """The summary rows of ``metric`` whose group columns match ``where``, every approach."""
        return summary_rows(self.summary, metric, **where)

    def row(self, approach: str, metric: str = "E", **where: Any) -> dict[str, Any] | None:
        """The summary row of ``approach`` and ``metric`` whose group columns match ``where``."""
        return next((r for r in self.rows(metric, **where) if r["approach"] == approach), None)

    def mean(self, approach: str, metric: str = "E", **where: Any) -> float:
        r = self.row(approach, metric, **where)
        return _f(r["mean"]) if r is not None else math.nan

    def kept(self, part: str, summary: str = "summary") -> Results:
        """The folder read with the summary rows meta.json keeps under ``part`` (a replication's, a robust
        back end's), its ``summary`` entry; no rows without them."""
        return self.with_summary((self.meta.get(part) or {}).get(summary) or [])

    def with_summary(self, rows: Sequence[Mapping[str, Any]]) -> Results:
        """The same folder read with other summary rows (e.g. a replication's, kept in meta.json, where
        NaN was written as null)."""
        other = copy.copy(self)
        other.summary = [{k: (math.nan if v is None else v) for k, v in r.items()} for r in rows]
        return other


def summary_rows(summary: Sequence[Mapping[str, Any]], metric: str, **where: Any) -> list[dict[str, Any]]:
    """The rows of ``summary`` (`lmslam.results.summarize_runs`) of ``metric`` whose group columns match
    ``where``."""
    return [
        dict(r)
        for r in summary
        if r["metric"] == metric and all(_same(r.get(k), v) for k, v in where.items())
    ]


def error_moves(
    before: Sequence[Mapping[str, Any]],
    after: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    **where: Any,
) -> str:
    """How the mean errors of each of ``approaches`` moved from one summary of some seeds (``before``) to
    another of the same seeds (``after``): "Our approach E 3.00 -> 2.90, transl. [m] 0.189 -> 0.172, ..."."""

    def mean(summary: Sequence[Mapping[str, Any]], approach: str, metric: str) -> str:
        r = next((r for r in summary_rows(summary, metric, **where) if r["approach"] == approach), None)
        return _num(_f(r["mean"]) if r is not None else math.nan, DIGITS[metric])

    return "; ".join(
        f"{LABELS.get(a, a)} "
        + ", ".join(f"{name} {mean(before, a, m)} -> {mean(after, a, m)}" for m, name in UNITS.items())
        for a in approaches
    )


#: The errors `error_moves` names, with their units, and the digits they are written with.
UNITS = {"E": "E", "trans_err": "transl. [m]", "rot_err": "rot. [rad]"}
DIGITS = {"E": 2, "trans_err": 3, "rot_err": 4}


def _same(a: Any, b: Any) -> bool:
    try:
        return float(a) == float(b)
    except (TypeError, ValueError):
        return str(a) == str(b)


def _f(x: Any) -> float:
    """A number read back from meta.json (null there, for NaN, becomes NaN here)."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _num(x: float, digits: int = 2) -> str:
    return f"{x:.{digits}f}" if math.isfinite(x) else "–"


def _ci(r: Mapping[str, Any] | None, digits: int = 2) -> str:
    if r is None or not math.isfinite(r["mean"]):
        return "–"
    if not math.isfinite(r["half"]):
        return _num(r["mean"], digits)
    return f"{r['mean']:.{digits}f} ± {r['half']:.{digits}f}"


def _runs(r: Mapping[str, Any] | None) -> str:
    """``"100 (3)"``: runs of a summary row and how many of them failed (left out of the means)."""
    return "–" if r is None else f"{int(r['n']) + int(r['failed'])} ({int(r['failed'])})"


def _failures(res: Results, **where: Any) -> str:
    """A sentence on the runs SLAM failed in (gtsam errors), by approach, when there are any."""
    failed: dict[str, int] = {}
    total: dict[str, int] = {}
    for r in res.summary:
        if r["metric"] == "E" and all(_same(r.get(k), v) for k, v in where.items()):
            failed[r["approach"]] = failed.get(r["approach"], 0) + int(r["failed"])
            total[r["approach"]] = total.get(r["approach"], 0) + int(r["n"]) + int(r["failed"])
    if not any(failed.values()):
        return ""
    parts = [f"{LABELS.get(a, a)} {failed[a]} of {total[a]}" for a in failed if failed[a]]
    return (
        "Runs in which SLAM failed (a gtsam error, returned as a failed episode) are left out of the means "
        f"and tests: {', '.join(parts)}. Failures that concentrate in the approaches that deploy markers "
        "bias their means; they point at the SLAM back end, not at the policies.\n"
    )


def _figure(res: Results, name: str, caption: str) -> str:
    path = res.path / name
    return f"![{caption}]({res.name}/{name})\n" if path.is_file() else f"*({name} missing)*\n"


def _mode_line(res: Results) -> str:
    m = res.meta
    wall = f", {m['wall_s'] / 60:.1f} min wall time over its sessions" if "wall_s" in m else ""
    return f"*{m.get('mode', '?')} run, {m.get('workers', '?')} workers{wall}.*\n"


def _learning_line(learning: Mapping[str, Any]) -> str:
    conv = (
        "converged (policy stable)"
        if learning.get("converged")
        else f"stopped: {learning.get('stop_reason')}"
    )
    return (
        f"{learning.get('episodes')} episodes, {plural(learning.get('generations'), 'critic generation')}, "
        f"{_f(learning.get('wall_s')) / 60:.1f} min, {conv}{resolution_note(learning)}"
    )


def resolution_note(learning: Mapping[str, Any]) -> str:
    """", its choice resolved in k of n states ..." for a learning summary that knows it (``Learned``):
    how many of the policy's choices rest on a significant Q difference rather than on the critic's noise."""
    if "resolved" not in learning:
        return ""
    if not learning.get("decided"):
        return ", the prior in every state (no critic converged)"
    return (
        f", its choice resolved in {learning['resolved']} of the {learning.get('decided')} states it decides "
        f"(sign of Q(drop) - Q(keep) significant at {learning.get('alpha', 0.05):g}; `lmslam policy show`)"
    )


def _learning_runs(meta: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """Every learning summary of an experiment: one, one per fold (crossval) or one per range (Fig. 4)."""
    if "folds" in meta:
        return list(meta["folds"].values())
    learning = meta.get("learning", {})
    if learning and all(isinstance(v, Mapping) for v in learning.values()):
        return list(learning.values())
    return [learning] if learning else []


def _significance(
    res: Results, approaches: Sequence[str], metrics: Sequence[str], test: str = "p_welch", **where: Any
) -> tuple[int, int, list[str]]:
    """(approach/metric pairs where ours is significantly lower, pairs tested, one line per approach naming
    the errors where it is not, with the p-values of ``test``: "p_welch" or "p_paired")."""
    short = {"E": "E", "trans_err": "transl.", "rot_err": "rot."}
    better = tested = 0
    misses = []
    for a in approaches:
        if a == "ours":
            continue
        failed = []
        for m in metrics:
            r, mine = res.row(a, m, **where), res.row("ours", m, **where)
            if r is None or mine is None:
                continue
            tested += 1
            if mine["mean"] < r["mean"] and r[test] < ALPHA:
                better += 1
            else:
                higher = " (ours higher)" if mine["mean"] >= r["mean"] else ""
                failed.append(f"{short.get(m, m)} p = {format_p(r[test])}{higher}")
        if failed:
            misses.append(f"{LABELS.get(a, a)}: {', '.join(failed)}")
    return better, tested, misses


def _why_not(
    means: Mapping[str, float],
    learning: Sequence[Mapping[str, Any]],
    paper_gain: float,
    source: str,
    spread: Mapping[str, tuple[float, int]] | None = None,
    causes: Mapping[str, Mapping[str, float]] | None = None,
) -> str:
    """The best explanation the measurements offer when ours does not win: how much markers can gain at
    all here (the best baseline's E relative to Never, against the paper's), how low ours would have to be
    to beat that baseline significantly with these runs, how often the markers were seen again and how
    much of E they could prevent, and whether the learning converged. ``means`` maps approaches to mean E,
    ``spread`` to (standard deviation, runs), ``causes`` to their mean diagnostics (`_causes`);
    ``paper_gain`` is ours / Never in the paper's ``source``."""
    parts = []
    never = means.get("never", math.nan)
    best = _best_baseline(means)
    if best is not None and math.isfinite(never) and never > 0:
        gain = means[best] / never
        parts.append(
            f"the best baseline ({LABELS.get(best, best)}) reaches {gain:.2f} of Never's E here, while the "
            f"paper's ours reaches {paper_gain:.2f} ({source})"
        )
        std, n = (spread or {}).get(best, (math.nan, 0))
        edge = significance_threshold(means[best], std, n, ALPHA)
        if math.isfinite(edge):
            parts.append(
                f"to be significantly below it with {n} runs (at its spread), ours would need E <= "
                f"{edge:.2f} ({edge / never:.2f} of Never's)"
                if edge > 0
                else f"no E >= 0 is significantly below it with {n} runs at its spread"
            )
    parts += _cause_parts(causes or {})
    unconverged = [lr for lr in learning if not lr.get("converged")]
    if unconverged:
        eps = ", ".join(str(lr.get("episodes")) for lr in unconverged)
        parts.append(
            f"{len(unconverged)} of {len(learning)} learning runs stopped at their budget before "
            f"the policy was stable ({eps} episodes)"
        )
    known = [lr for lr in learning if "resolved" in lr and lr.get("decided")]
    if known:
        resolved, decided = (sum(int(lr.get(k) or 0) for lr in known) for k in ("resolved", "decided"))
        one = len(known) == 1
        it, rests, decides = ("policy", "rests", "it decides") if one else ("policies", "rest", "they decide")
        share = f"Q(drop) - Q(keep) has a significant sign in {resolved} of the {decided} states {decides}"
        parts.append(
            f"the learned {it} {rests} on evidence in few states: {share} (the other choices are the "
            "critic's noise; 'policy stable' means that no choice flipped significantly, not that the "
            "choices are known to be right)"
            if resolved < decided / 2
            else f"in the learned {it}, {share}"
        )
    return ("Why, as far as we can tell: " + "; ".join(parts) + ".\n") if parts else ""


def _best_baseline(means: Mapping[str, float]) -> str | None:
    """The approach other than ours and Never with the lowest finite mean E; None if there is none."""
    baselines = {a: v for a, v in means.items() if a not in ("ours", "never") and math.isfinite(v)}
    return min(baselines, key=baselines.__getitem__) if baselines else None


def paired_reach(row: Mapping[str, Any]) -> tuple[float, float]:
    """For one ``summarize_runs`` row: the smallest true difference its paired test finds with ``POWER``
    from its pairs, and the pairs a true difference as large as the measured one would need."""
    return (
        paired_detectable(row["sd_paired"], row["n_paired"], ALPHA, POWER),
        paired_runs_needed(row["diff_paired"], row["sd_paired"], ALPHA, POWER),
    )


def format_seeds(n: float) -> str:
    """A number of seeds, "12,345"; "∞" where no difference was measured."""
    return f"{n:,.0f}" if math.isfinite(n) else "∞"


def power_sentence(rows: Sequence[Mapping[str, Any]]) -> str:
    """How far the paired comparisons of ours with the other approaches can see, from ``summarize_runs``
    rows of one metric: the smallest true difference the paired test finds with ``POWER`` from these pairs,
    and the pairs a true difference as large as each measured one would need. "" without pairs."""
    rows = [r for r in rows if r.get("n_paired", 0) >= 2 and math.isfinite(r.get("sd_paired", math.nan))]
    if not rows:
        return ""
    detectable, needed = zip(*map(paired_reach, rows), strict=True)

    def span(values: Sequence[float], digits: int) -> str:
        lo, hi = (f"{f(values):.{digits}f}" for f in (min, max))
        return lo if lo == hi else f"{lo} to {hi}"

    label = [LABELS.get(r["approach"], r["approach"]) for r in rows]
    seeds = ", ".join(f"{a} {format_seeds(n)}" for a, n in zip(label, needed, strict=True))

    metric = rows[0]["metric"]
    others = "the others" if len(rows) > 1 else LABELS.get(rows[0]["approach"], rows[0]["approach"])
    return (
        f"How far {span([r['n_paired'] for r in rows], 0)} paired seeds can see (two-sided paired t-test "
        f"at {ALPHA:g}, {100 * POWER:g} % power): the per-seed differences of {metric} between ours and "
        f"{others} have standard deviations of {span([r['sd_paired'] for r in rows], 2)}, so only true "
        f"differences of {span(detectable, 2)} {metric} or more are found reliably; a true difference as "
        f"large as each measured one would take {seeds} seeds."
    )


def _cause_parts(causes: Mapping[str, Mapping[str, float]]) -> list[str]:
    """How often the markers came back into view (each a loop closure) and the share of Never's E that
    is features seen again and taken for new ones (what such a loop closure can prevent)."""
    parts = []
    returns = {a: c["marker_returns"] for a, c in causes.items() if a != "never" and "marker_returns" in c}
    if returns:
        others = [v for a, v in returns.items() if a != "ours"]
        ours = f"{returns['ours']:.1f} times per run under ours" if "ours" in returns else ""
        most = f"at most {max(others):.1f} times per run under any baseline" if others else ""
        parts.append(
            f"the deployed markers came back into view after the robot had left them "
            f"{' and '.join(x for x in (ours, most) if x)} (each return is one loop closure)"
        )
    never = causes.get("never", {})
    if never.get("E", 0) > 0 and "E_unrecognised" in never:
        parts.append(
            f"{never['E_unrecognised'] / never['E']:.2f} of Never's E are features seen again and taken for "
            "new ones, which only a marker seen shortly before the revisit can prevent"
        )
    return parts


def _causes(
    res: Results, approaches: Sequence[str], *groups: Mapping[str, Any]
) -> dict[str, dict[str, float]]:
    """Per approach, E and the diagnostics ``E_unrecognised`` and ``marker_returns`` averaged over the
    summary groups ``groups`` (one per held-out environment in Table II); missing where a summary predates
    them."""
    out: dict[str, dict[str, float]] = {}
    for a in approaches:
        for metric in ("E", "E_unrecognised", "marker_returns"):
            values = [res.mean(a, metric, **g) for g in groups]
            if values and all(math.isfinite(v) for v in values):
                out.setdefault(a, {})[metric] = sum(values) / len(values)
    return out


def _place_preference(shares: Mapping[str, Any]) -> str:
    """Where ours drops most above the share of the decision points a place class holds (one sentence;
    empty when ours drops nowhere above that share or the summary is missing)."""
    drops, decisions = shares.get("drops", {}), shares.get("decisions", {})
    lift = {p: _f(drops.get(p)) / d for p, d in decisions.items() if p != "none" and _f(d) > 0}
    lift = {p: v for p, v in lift.items() if math.isfinite(v)}
    if not lift or max(lift.values()) <= 1.0:
        return ""
    p = max(lift, key=lambda k: lift[k])
    return (
        f"Where ours puts its markers: {_f(drops[p]):.2f} of its drops are at {p}s, which hold "
        f"{_f(decisions[p]):.2f} of the decision points (a place preference it learned; "
        "manhattan/table.md has every approach's).\n"
    )


def _spreads(res: Results, approaches: Sequence[str], association: str) -> dict[str, tuple[float, int]]:
    """(standard deviation of E, runs) per approach, for _why_not."""
    rows = {a: res.row(a, "E", association=association) for a in approaches}
    return {a: (_f(r["std"]), int(r["n"])) for a, r in rows.items() if r is not None}


# --- sections ------------------------------------------------------------------------------------------
def _manhattan(res: Results) -> tuple[str, list[str]]:
    m = res.meta
    assoc = m.get("associations", ["nn"])
    nn = assoc[0]
    approaches = m.get("approaches", [])
    lines = ["## Fig. 1 and Fig. 3: the Manhattan world (Sec. V-B)\n", _mode_line(res)]
    lines.append(
        f"Policy learned in `{m.get('environment')}`: {_learning_line(m.get('learning', {}))}. "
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
                LABELS.get(a, a),
                _ci(r[0]),
                _num(r[0]["ratio_to_reference"]),
                _ci(r[1], 3),
                _ci(r[2], 3),
                "" if a == "ours" else " / ".join(format_p(x["p_welch"]) if x else "–" for x in r),
                _runs(r[0]),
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
    better, tested, misses = _significance(res, approaches, ("E", "trans_err", "rot_err"), association=nn)
    notes = []
    claim = (
        "**Paper:** ours significantly outperforms all other approaches in all three errors at the 95 % "
        "level (Fig. 3 gives bars, no numbers)."
    )
    if misses:
        verdict = (
            f"**Here:** it does not hold everywhere: ours is significantly lower in {better} of {tested} "
            f"approach/error pairs; not against {'; '.join(misses)}."
        )
        notes.append(
            f"Manhattan: ours is significantly better in {better} of {tested} approach/error pairs, "
            "not in all."
        )
        means = {a: res.mean(a, "E", association=nn) for a in approaches}
        verdict += "\n\n" + _why_not(
            means,
            _learning_runs(m),
            3.01 / 16.29,
            "Table II average",
            _spreads(res, approaches, nn),
            _causes(res, approaches, {"association": nn}),
        )
    else:
        verdict = f"**Here:** holds: ours is significantly lower in all {tested} approach/error pairs."
    lines += [f"\n{claim} {verdict}\n", _place_preference(m.get("place_shares", {}).get("ours", {}))]
    replication, note = _replication(res, approaches, nn)
    lines += replication
    notes += note
    lines += _robust_variant(res, approaches, nn)
    lines += _rule_search(res, approaches)
    if len(assoc) > 1:
        rows = [[LABELS.get(a, a), *(_ci(res.row(a, "E", association=x)) for x in assoc)] for a in approaches]
        lines += [
            "\nBeyond the paper, E with other association front ends (the NN-learned policies):\n",
            markdown_table(["Approach", *(f"E ({x.upper()})" for x in assoc)], rows),
        ]
    lines += [
        _failures(res, association=nn),
        "\n",
        _figure(res, "fig3.png", "Fig. 3"),
        _figure(res, "fig1.png", "Fig. 1"),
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
        f"{LABELS.get(a, a)} {others[a]['mean']:.2f}, p {format_p(others[a]['p_welch'])}"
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
    if rule2 is not None and ours2 is not None and eq2 is not None:
        text += (
            f"; over the evaluation's and the replication's seeds ({rule2['n']} runs) it has "
            f"{rule2['mean']:.2f} against ours {ours2['mean']:.2f} and Equidistant {eq2['mean']:.2f} "
            f"(paired p {format_p(ours2['p_paired'])} and {format_p(eq2['p_paired'])})"
        )
        if rule2["mean"] < ours2["mean"] and ours2["p_paired"] < ALPHA:
            below.append("ours")
    flattered = fit["p_paired"] < ALPHA and fit["mean"] < fit_eq["mean"] and "equidistant" not in below
    if "ours" in below:
        text += ": a rule over these features beats the learned policy, so the learner misses it."
    elif flattered and "equidistant" in others:
        text += (
            ". Its lead on the training seeds does not hold on fresh ones (the best of many rules on a few "
            "seeds is flattered), and over these features the search finds nothing the learned policy misses."
        )
    else:
        text += ": over these features the search finds nothing the learned policy misses."
    return [text + "\n"]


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
            [LABELS.get(a, a), _ci(res.row(a, "E", association=nn)), _ci(ps[0]), welch, _ci(pooled), paired]
        )
    better, tested, _ = _significance(again, approaches, errors, association=nn)
    ours_both = both.mean("ours", "E", association=nn)
    below = [
        LABELS.get(a, a)
        for a in approaches
        if (r := both.row(a, "E", association=nn)) is not None
        and a != "ours"
        and r["p_paired"] < ALPHA
        and ours_both < r["mean"]
    ]
    head = [
        "Approach", "E, first seeds", "E, replication", "p (Welch) ours vs. it, replication: E / tr / rot",
        "E, both sets", "p (paired) ours vs. it, both sets",
    ]  # fmt: skip
    lines = [
        f"\n**Replication** (beyond the paper): the same policies on {rep.get('runs')} further seeds "
        f"(root {rep.get('seed')}). Ours is significantly lower in {better} of {tested} approach/error "
        "pairs there. Over both seed sets, paired by seed, ours has a significantly lower E than "
        f"{', '.join(below) if below else 'no other approach'}.\n",
        markdown_table(head, rows),
    ]
    if sentence := power_sentence(both.rows("E", association=nn)):
        lines.append(f"\n{sentence}\n")
    best = _best_baseline({a: res.mean(a, "E", association=nn) for a in approaches})
    if best is None:
        return lines, []
    name = LABELS.get(best, best)
    ours = (res.mean("ours", "E", association=nn), again.mean("ours", "E", association=nn))
    theirs = (res.mean(best, "E", association=nn), again.mean(best, "E", association=nn))
    if not all(map(math.isfinite, (*ours, *theirs))):
        return lines, []
    kept = (theirs[0] < ours[0]) == (theirs[1] < ours[1])
    lines.append(
        f"\nThe first seeds' best baseline, {name}, has E {theirs[0]:.2f} there and {theirs[1]:.2f} here; "
        f"ours {ours[0]:.2f} and {ours[1]:.2f}: "
        + ("the order of the two holds.\n" if kept else "their order flips.\n")
    )
    if kept:
        return lines, []
    return lines, [
        f"Manhattan: the differences between the approaches do not replicate: on {rep.get('runs')} further "
        f"seeds the first seeds' best baseline ({name}, {theirs[0]:.2f}) has {theirs[1]:.2f}, ours "
        f"{ours[0]:.2f} -> {ours[1]:.2f}."
    ]


def _robust_variant(res: Results, approaches: Sequence[str], nn: str, heuristics: bool = True) -> list[str]:
    """A driver's comparison again with a robust back end (the same policies and seeds): how many of the
    approach/error pairs ours wins there, against whom in every error, and how the pose errors of ours and
    Never moved from the Gaussian back end's; no lines without such runs. ``heuristics``: point to
    experiments/robust_backend.py, which has the heuristics in that environment."""
    rb = res.meta.get("robust_backend") or {}
    robust, gaussian = res.kept("robust_backend"), res.kept("robust_backend", "gaussian")
    if not robust.summary:
        return []
    errors = ("E", "trans_err", "rot_err")

    def wins(test: str, how: str) -> str:
        better, tested, _ = _significance(robust, approaches, errors, test, association=nn)
        everywhere = [
            LABELS.get(a, a)
            for a in approaches
            if a != "ours"
            and (won := _significance(robust, [a], errors, test, association=nn))[0] == won[1] > 0
        ]
        against = ", ".join(everywhere) or "none"
        return f"{better} of {tested} approach/error pairs {how} (in all three errors against {against})"

    welch, paired = wins("p_welch", "by Welch's test"), wins("p_paired", "paired by seed")
    shown = [a for a in ("ours", "never") if a in approaches]
    moves = error_moves(gaussian.summary, robust.summary, shown, association=nn)
    return [
        f"\n**Robust back end** (beyond the paper): the same policies on the same {rb.get('runs')} seeds "
        f"with {rb.get('kernel')} feature factors in iSAM2 (scale {rb.get('scale')}, markers Gaussian"
        f"{'; experiments/robust_backend.py has the heuristics on fresh seeds' if heuristics else ''}). Ours "
        f"is significantly lower there in {welch}, and in {paired}. Gaussian -> {rb.get('kernel')}: "
        f"{moves}.\n"
    ]


def _crossval(res: Results) -> tuple[str, list[str]]:
    m = res.meta
    envs = list(m.get("environments", []))
    real = bool(m.get("real_maps"))
    nn = m.get("associations", ["nn"])[0]
    approaches = [a for a in m.get("approaches", []) if a in PAPER_TABLE2] + [
        a for a in m.get("approaches", []) if a not in PAPER_TABLE2
    ]
    lines = ["## Table II: five-fold cross-validation (Sec. V-C)\n", _mode_line(res)]
    where = (
        "the real maps; FR101 stands in for the paper's FR106, which has no public map"
        if real
        else "procedural office buildings (the real maps were not found), so the columns do not correspond "
        "to the paper's environments one by one: compare the averages and the orderings"
    )
    lines.append(
        f"Environments: {', '.join(envs)} ({where}). {m.get('runs')} runs per approach and held-out "
        "environment; each policy learned in the other four.\n"
    )
    comparable = real and tuple(envs) == TABLE2_REAL
    head = ["Approach"]
    for k, e in enumerate(envs):
        head += [f"{PAPER_TABLE2_ENVS[k]} paper", f"{e} ours"] if comparable else [e]
    head += ["Average paper", "Average ours", "÷ Never paper", "÷ Never ours"]
    rows = []
    averages: dict[str, float] = {}
    for a in approaches:
        averages[a] = _average_e(res, a, envs, nn)
        paper = PAPER_TABLE2.get(a)
        cells = []
        for k, e in enumerate(envs):
            r = res.row(a, "E", association=nn, environment=e)
            cells += [_num(paper[k]) if paper else "–", _ci(r)] if comparable else [_ci(r)]
        rows.append([LABELS.get(a, a), *cells])
    never_avg = averages.get("never", math.nan)
    for row, a in zip(rows, approaches, strict=True):
        paper = PAPER_TABLE2.get(a)
        row += [
            _num(paper[-1]) if paper else "–",
            _num(averages[a]),
            _num(paper[-1] / PAPER_TABLE2["never"][-1]) if paper else "–",
            _num(averages[a] / never_avg) if never_avg else "–",
        ]
    lines.append(markdown_table(head, rows))
    notes = []
    lowest = _lowest_in(res, approaches, envs, nn)
    claim = "**Paper:** ours has the lowest E on average and in every single environment."
    avg_low = all(averages["ours"] <= v for v in averages.values()) if "ours" in averages else False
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
        learning = _learning_runs(m)
        causes = _causes(res, approaches, *({"association": nn, "environment": e} for e in envs))
        verdict += "\n\n" + _why_not(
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
            f"Our Never averages E = {never_avg:.2f} against the paper's 16.29: our simulated robot makes "
            "fewer wrong associations (fewer features per view, its noise, the 150 m battery), so the "
            "absolute numbers are smaller; the ratios to Never are the comparable quantity.\n"
        )
    return "\n".join(
        lines + [_failures(res, association=nn), "\n", _figure(res, "table2.png", "Table II")]
    ), notes


def _fold_rules(
    res: Results, approaches: Sequence[str], envs: Sequence[str]
) -> tuple[list[str], list[str]]:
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
        lowest_average = all(average["ours"] <= v for v in average.values())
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
    return [r for r in rows if math.isfinite(_f(r.get("sd_paired")))]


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
        f"{LABELS.get(a, a)} {_average_e(gaussian, a, envs, nn):.2f} -> {_average_e(robust, a, envs, nn):.2f}"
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


def _lowest_in(
    res: Results, approaches: Sequence[str], envs: Sequence[str], nn: str, who: str = "ours"
) -> list[str]:
    """The environments of ``envs`` where ``who`` has the lowest mean E."""
    return [e for e in envs if _is_lowest(res, who, approaches, association=nn, environment=e)]


def _is_lowest(res: Results, approach: str, approaches: Sequence[str], **where: Any) -> bool:
    mine = res.mean(approach, "E", **where)
    others = [res.mean(a, "E", **where) for a in approaches if a != approach]
    return math.isfinite(mine) and all(not math.isfinite(o) or mine <= o for o in others)


def _panel_evidence(learning: Mapping[str, Any], ranges: Sequence[float]) -> list[str]:
    """How many of each range's choices rest on evidence (learning summaries with ``resolved``); none
    where a range's policy does not record it."""
    runs = [learning.get(f"{r:g}", {}) for r in ranges]
    if not runs or not all("resolved" in lr and lr.get("decided") for lr in runs):
        return []
    counts = ", ".join(
        f"{lr['resolved']} of {lr['decided']} at {r:g} m" for r, lr in zip(ranges, runs, strict=True)
    )
    few = sum(lr["resolved"] for lr in runs) < sum(lr["decided"] for lr in runs) / 2
    return [
        f"How much of the panels is evidence: the choice of a state is resolved (a significant Q difference) "
        f"in {counts}"
        + (": most of what tells the panels apart is the critics' noise.\n" if few else ".\n")
    ]


def _sensor_range(res: Results) -> tuple[str, list[str]]:
    m = res.meta
    shares = m.get("place_shares", {})
    ranges = [float(r) for r in m.get("ranges", [])]
    lines = ["## Fig. 4: adaptation to the sensor range (Sec. V-D)\n", _mode_line(res)]
    where = (
        "FR101, standing in for the paper's FR106 (no public map)"
        if m.get("real_maps")
        else f"{m.get('environment')}, a procedural office building (the real maps were not found)"
    )
    lines.append(
        f"One policy learned per detector range in {where}; "
        + "; ".join(f"{r:g} m: {_learning_line(m.get('learning', {}).get(f'{r:g}', {}))}" for r in ranges)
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
                    f"{_f(s.get('drops', {}).get(p)):.0%} ({_f(s.get('decisions', {}).get(p)):.0%})"
                    for p in places
                ),
                _ci(res.row("ours", "E", sensor_range=r)),
                _ci(res.row("never", "E", sensor_range=r)),
            ]
        )
    lines.append(
        "Share of the drops per place class (in brackets: share of the decision points there, what a "
        "place-blind policy would give), and E:\n"
    )
    lines.append(markdown_table(["Range", "drops", *places, "E ours", "E never"], rows))
    notes = []
    lines.append(
        "**Paper:** with 0.5 m the policy strongly prefers doorways; with a larger range the distance to "
        "the nearest marker matters more and the place class less."
    )
    if ranges:
        small, large = min(ranges), max(ranges)
        d_small = _f(shares.get(f"{small:g}", {}).get("drops", {}).get("doorway"))
        c_small = _f(shares.get(f"{small:g}", {}).get("decisions", {}).get("doorway"))
        d_large = _f(shares.get(f"{large:g}", {}).get("drops", {}).get("doorway"))
        if math.isfinite(d_small) and math.isfinite(c_small) and math.isfinite(d_large):
            holds = d_small > c_small and d_small > d_large
            lines.append(
                f"**Here:** at {small:g} m {d_small:.0%} of the drops are in doorways (doorways are "
                f"{c_small:.0%} of the decision points), at {large:g} m {d_large:.0%}: the doorway "
                f"preference {'holds' if holds else 'does not show'}.\n"
            )
            if not holds:
                notes.append(
                    "Fig. 4: the small-range policy does not prefer doorways more than the large-range one."
                )
        lines += _doorway_line(res, small)
        spread = m.get("policy_spread", {})
        sp = {r: spread.get(f"{r:g}", {}) for r in (small, large)}
        dist = [_f(sp[r].get("distance")) for r in (small, large)]
        place = [_f(sp[r].get("place")) for r in (small, large)]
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
        _figure(res, "fig4.png", "Fig. 4"),
        _figure(res, "fig4_places.png", "Fig. 4, drops per place"),
    ]
    return "\n".join(lines), notes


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
            "them than with the learned policy's, so it has little to gain from preferring doorways"
        )
    return [line + ".\n"]


def _victoria_park(res: Results) -> tuple[str, list[str]]:
    m = res.meta
    nn = m.get("associations", ["nn"])[0]
    approaches = [
        a for a in ("ours", "equidistant", "always", "random", "never") if a in m.get("approaches", [])
    ]
    lines = ["## Fig. 5: Victoria Park (Sec. V-E)\n", _mode_line(res)]
    lines.append(
        f"`{m.get('dataset')}`, {_f(m.get('length_m')):.0f} m, {m.get('decision_points')} decision "
        "points. **Substitution:** the data set has no markers and no true trajectory; as in the paper "
        "their observations are simulated: markers lie on the trajectory estimated with the "
        "ground-truth associations and are observed with the data set's sensor model (its maximum range "
        f"and bearing, its noise; detection probability {_f(m.get('detection_probability')):.2f} "
        "per pose in view); pose errors are against that trajectory. No place class (outdoors); "
        f"Density is not applicable, as in the paper. Policy learned and evaluated on the same run: "
        f"{_learning_line(m.get('learning', {}))}.\n"
    )
    rows = []
    for a in approaches:
        r = res.row(a, "E", association=nn)
        paper = PAPER_VICTORIA_PARK[a]
        rows.append(
            [
                LABELS[a],
                _num(paper, 0),
                _ci(r, 1),
                _num(paper / PAPER_VICTORIA_PARK["never"]),
                _num(r["ratio_to_reference"]) if r else "–",
                "" if a == "ours" or r is None else format_p(r["p_welch"]),
                _ci(res.row(a, "trans_err", association=nn), 2),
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
        f"{LABELS[a]} ({means[a]:.1f}) ≥ {LABELS[b]} ({means[b]:.1f}){p_vs_ours(b) if a == 'ours' else ''}"
        for a, b in zip(approaches, approaches[1:], strict=False)
        if not means[a] < means[b]
    ]
    notes = []
    claim = "**Paper:** ours (10) < Equidistant (20) < Always (26) < Random (78) < Never (130)."
    if broken:
        verdict = f"**Here:** the ordering does not hold: {'; '.join(broken)}."
        notes.append("Victoria Park: the paper's ordering does not hold.")
        gain = PAPER_VICTORIA_PARK["ours"] / PAPER_VICTORIA_PARK["never"]
        spread = _spreads(res, approaches, nn)
        causes = _causes(res, approaches, {"association": nn})
        verdict += "\n\n" + _why_not(means, [], gain, "Sec. V-E", spread, causes)  # convergence: said below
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
    learning = m.get("learning", {})
    if not learning.get("converged"):
        lines.append(
            "The Victoria Park policy did not converge by the paper's criterion: learning stopped after "
            f"{learning.get('episodes', '?')} episodes ({learning.get('stop_reason', 'reason unknown')}), "
            "each a replay of the whole 4 km run.\n"
        )
    lines += _robust_variant(res, approaches, nn, heuristics=False)
    robust = res.kept("robust_backend")
    kernel = {a: robust.mean(a, "E", association=nn) for a in approaches}
    if robust.summary and all(math.isfinite(e) for e in kernel.values()):
        order = sorted(approaches, key=lambda a: kernel[a])  # ``approaches`` are in the paper's order
        ranked = " < ".join(f"{LABELS[a]} ({kernel[a]:.1f})" for a in order)
        holds = "holds" if order == list(approaches) else "does not hold"
        lines.append(f"With the robust back end: {ranked}: the paper's ordering {holds} there.\n")
    return "\n".join(lines + [_failures(res), "\n", _figure(res, "fig5.png", "Fig. 5")]), notes


def _real_robot(res: Results) -> tuple[str, list[str]]:
    m = res.meta
    assoc = m.get("associations", ["nn"])
    nn = assoc[0]
    det = m.get("detector", {})
    lines = ["## Table I analog: the real-robot experiment, simulated (Sec. V-A)\n", _mode_line(res)]
    where = "" if m.get("real_maps") else " (a procedural office building: the real maps were not found)"
    lines.append(
        f"**Substitution:** no robot; the experiment is **simulated**: `{m.get('environment')}`{where}, "
        f"{m.get('n_features')} features, detector radius {det.get('radius')} m with range noise "
        f"{det.get('range_sigma')} m (the RFID reader's very noisy range), {m.get('runs')} runs, "
        f"policy learned in simulation: {_learning_line(m.get('learning', {}))}.\n"
    )
    rows = []
    for a in ("ours", "never"):
        cells = []
        for k, d in (("E", 2), ("trans_err", 2), ("rot_err", 3)):
            cells += [_num(PAPER_TABLE1[a][k], 2), _ci(res.row(a, k, association=nn), d)]
        rows.append([LABELS[a], *cells])
    lines.append(
        markdown_table(
            [
                "Approach",
                "E paper",
                "E ours",
                "transl. paper [m]",
                "transl. ours [m]",
                "rot. paper [rad]",
                "rot. ours [rad]",
            ],
            rows,
        )
    )
    better, tested, misses = _significance(
        res, ["ours", "never"], ("E", "trans_err", "rot_err"), association=nn
    )
    lower = [
        k
        for k in ("E", "trans_err", "rot_err")
        if res.mean("ours", k, association=nn) < res.mean("never", k, association=nn)
    ]
    notes = []
    claim = (
        "**Paper:** a moderate reduction of E (19.30 vs 23.10) gives a large improvement of the pose errors."
    )
    verdict = (
        f"**Here:** ours is lower than Never in {', '.join(METRIC_NAMES[k] for k in lower) or 'nothing'}; "
        f"significant (p < {ALPHA}) in {better} of {tested}"
        f"{' (not: ' + '; '.join(misses) + ')' if misses else ''}."
    )
    if len(lower) < 3:
        notes.append("Table I analog: ours is not lower than Never in every error.")
        means = {a: res.mean(a, "E", association=nn) for a in ("ours", "never")}
        causes = _causes(res, ("ours", "never"), {"association": nn})
        verdict += " " + _why_not(means, _learning_runs(m), 19.30 / 23.10, "Table I", None, causes)
    lines.append(
        f"\n{claim} {verdict} With {m.get('runs')} runs the test has little power, as the paper's "
        f"ten real runs had. {power_sentence(res.rows('E', association=nn))}\n"
    )
    if len(assoc) > 1:
        rows = [[LABELS[a], *(_ci(res.row(a, "E", association=x)) for x in assoc)] for a in ("ours", "never")]
        lines += [
            "Beyond the paper, other association front ends:\n",
            markdown_table(["Approach", *(f"E ({x.upper()})" for x in assoc)], rows),
        ]
    lines += _robust_variant(res, ["ours", "never"], nn, heuristics=False)
    return "\n".join(
        lines + [_failures(res, association=nn), "\n", _figure(res, "table1.png", "Table I analog")]
    ), notes


def _marker_benefit(res: Results) -> tuple[str, list[str]]:
    """Beyond the paper: E relative to Never per odometry-noise scale, against the paper's Table II ratios."""
    m = res.meta
    scales = [float(s) for s in m.get("noise_scales", [])]
    approaches = [a for a in m.get("approaches", []) if a != "never"]

    def ratio(a: str, s: float) -> float:
        return _f((res.row(a, "E", noise_scale=s) or {}).get("ratio_to_reference"))

    lines = ["## Beyond the paper: how much markers can gain at all\n", _mode_line(res)]
    lines.append(
        f"`{m.get('environment')}`, {m.get('runs')} runs per approach and noise scale, the same seeds at "
        "every scale; every odometry-noise sigma (simulation and SLAM model) times the scale. E relative to "
        "Never's at the same scale, against the paper's Table II averages:\n"
    )
    rows = [
        [LABELS.get(a, a), *(_num(ratio(a, s)) for s in scales), _num(PAPER_RATIOS.get(a, math.nan))]
        for a in approaches
    ]
    never_paper = f"1 ({PAPER_TABLE2['never'][-1]:.2f})"
    rows.append(["Never (its E)", *(_ci(res.row("never", "E", noise_scale=s)) for s in scales), never_paper])
    lines.append(markdown_table(["Approach", *(f"x{s:g}" for s in scales), "paper"], rows))
    finite = {s: [(r, a) for a in approaches if math.isfinite(r := ratio(a, s))] for s in scales}
    best = {s: min(pairs) for s, pairs in finite.items() if pairs}  # per scale: (lowest ratio, approach)
    notes = []
    if best:
        at = min(best, key=lambda s: best[s])
        low, who = best[at]
        span = f"x{min(best):g} to x{max(best):g}"
        text = (
            f"\nThe best deployment keeps at least {low:.2f} of Never's E at every noise scale from {span} "
            f"(lowest: {LABELS.get(who, who)} at x{at:g}); in the paper, Always alone keeps "
            f"{PAPER_RATIOS['always']:.2f} and the learned policy {PAPER_RATIOS['ours']:.2f}."
        )
        if low > PAPER_RATIOS["always"]:
            never = res.row("never", "E", noise_scale=at) or {}
            gain = _f(never.get("mean")) * (1.0 - low)
            text += (
                " Markers gain less in this environment than in the paper's at every noise level tried, so a "
                f"policy has less to win: at x{at:g} the best deployment removes {gain:.2f} E on average, "
                f"against a run-to-run standard deviation of Never's E of {_f(never.get('std')):.2f}."
            )
            notes.append(
                f"Markers gain less in `{m.get('environment')}` than in the paper: the best deployment "
                f"keeps >= {low:.2f} of Never's E at every odometry noise from {span} (the paper's Always "
                f"{PAPER_RATIOS['always']:.2f}); see the marker_benefit section."
            )
        lines.append(text + "\n")
    if scales:
        at = 1.0 if 1.0 in scales else scales[0]
        parts = _cause_parts(_causes(res, [*approaches, "never"], {"noise_scale": at}))
        if parts:
            lines.append(f"Where E comes from, at x{at:g}: " + "; ".join(parts) + ".\n")
        lines += _plain_rule(res, approaches, scales, at)
        honest = {k: v.get(f"{at:g}") for k, v in (m.get("pose_consistency") or {}).items()}
        if honest.get("as configured") and honest.get("rebuilt every scan"):
            mine, every = honest["as configured"], honest["rebuilt every scan"]
            share = _f(mine.get("beyond_999"))
            verdict = (  # ten times the tail of a consistent estimator
                "over-confident: the EKF local map gains information between its rebuilds from iSAM2, and "
                "every association gate shrinks with it"
                if share > 0.01
                else "about consistent"
            )
            lines.append(
                f"Is the SLAM's pose covariance honest? With the true associations, at x{at:g}, {share:.1%} "
                f"of the poses lie beyond chi2_3(0.999) (0.1 % if consistent; median NEES "
                f"{_f(mine.get('median')):.2f} against 2.37): {verdict}. Rebuilt every scan "
                f"(`slam.local_map_scans = 1`) it is {_f(every.get('beyond_999')):.1%} "
                f"({_f(every.get('median')):.2f}).{_own_associations(honest.get(OWN_ASSOCIATIONS))}\n"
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
    figures = [_figure(res, "benefit.png", "Marker benefit"), _figure(res, "returns.png", "Marker returns")]
    figures += [_figure(res, f"headroom-{env}.png", f"Headroom, {env}") for env in rooms]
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
        if math.isfinite(r := _f((plain.row(a, "E", noise_scale=at) or {}).get("ratio_to_reference")))
    ]
    low = min(scales)
    quiet = plain.mean("never", noise_scale=low)
    drift = ""
    if low < at and math.isfinite(quiet):
        kept = quiet / _f(never["mean"])
        drift = f", and {quiet:.2f} at x{low:g} ({kept:.2f} of it)" + (
            f": most of it does not come with the drift but with the pairing gate's tail (a consistent "
            f"innovation falls outside it {1 - _f(rule.get('new_feature_confidence')):.0%} of the time, and "
            "every such observation splits its feature), which no marker seen again prevents"
            if kept > 0.5
            else ": most of it comes with the drift"
        )
    share = plain.mean("never", "E_unrecognised", noise_scale=at) / _f(never["mean"])
    text = (
        f"Under the paper's plain nearest-neighbour rule (every observation left unpaired a new feature, "
        f"`slam.new_feature_confidence` = {_f(rule.get('new_feature_confidence')):g}; {rule.get('runs')} "
        f"seeds) Never's E at x{at:g} is {_ci(never)} against {res.mean('never', noise_scale=at):.2f} with "
        f"the configured ambiguity gate (the paper's Never: {PAPER_TABLE2['never'][-1]:.2f} on average in "
        f"Table II){drift}; {share:.2f} of it are features seen again and taken for new ones."
    )
    if ratios:
        best, who = min(ratios)
        text += f" The best deployment keeps {best:.2f} of it ({LABELS.get(who, who)})."
    return [text + "\n"]


#: marker_benefit's pose-consistency row with NN's own associations (its FRONT_ENDS label).
OWN_ASSOCIATIONS = "rebuilt every scan, NN association"


def _own_associations(nn: Mapping[str, Any] | None) -> str:
    """Whether the estimator that is honest under the true associations stays so under NN's own."""
    if not nn:
        return ""
    share = _f(nn.get("beyond_999"))
    verdict = (
        "the association's own errors make the estimate over-confident, so an honest front end alone does "
        "not keep features seen again inside their gates"
        if share > 0.01
        else "it stays about consistent"
    )
    return (
        f" With the associations NN makes itself, rebuilt every scan, it is {share:.1%} "
        f"({_f(nn.get('median')):.2f}): {verdict}."
    )


def _headroom(env: str, room: Mapping[str, Any]) -> str:
    """The marker_benefit headroom in ``env`` in a paragraph: what a clairvoyant choice among random
    schedules keeps of its lead on a test draw of the sensor noise, and whether it would beat Equidistant."""
    first, test, m = room["first"], room["test"], room.get("select_draws", 1)
    r, p = _f(room.get("correlation")), _f(room.get("p_welch_vs_equidistant"))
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
    return (
        f"Does it matter where the markers go? In `{env}`, of {room.get('schedules')} random schedules per "
        f"seed ({room.get('seeds')} seeds, x1), the one best on {over} (a choice that knows the route; E "
        f"{first['best']:.2f} on the first draw) has E "
        f"{test['best']:.2f} on a further draw with the same route and odometry (all schedules "
        f"{test['mean']:.2f}, Equidistant {test['equidistant']:.2f}, Never {test['never']:.2f}){alone}. The "
        f"schedules' E correlates between the first and the test draw at "
        f"{r:.2f}: {where} (read as a variance share, the schedules' own effects spread by about "
        f"{_f(room.get('place_sd')):.2f} E). The clairvoyant choice {beats} Equidistant on the test draw "
        f"(p = {format_p(p)}, Welch); with 100 runs at Equidistant's spread a policy would need E <= "
        f"{_f(room.get('needed_vs_equidistant')):.2f}.{_headroom_places(room.get('drop_shares') or {})}"
        f"{_headroom_passes(room.get('passes') or {})}\n"
    )


def _headroom_passes(passes: Mapping[str, Mapping[str, float]]) -> str:
    """Whether a schedule's E goes with the route's future at its drop places (the returns a marker there
    gets) or with its past (the passes before the drop, which a policy could learn from)."""
    if not passes or not passes["after"].get("n"):
        return ""
    before, after = passes["before"], passes["after"]

    def shown(c: Mapping[str, float]) -> str:
        return f"r = {_f(c.get('r')):+.2f} ± {_f(c.get('half')):.2f}"

    def clear(c: Mapping[str, float]) -> bool:
        return abs(_f(c.get("r"))) > _f(c.get("half"))

    said = (
        f" Within a seed, a schedule's E correlates with the later returns to its drop places at "
        f"{shown(after)} ({_f(after.get('slope')):+.2f} E per return) and with the robot's earlier passes "
        f"there at {shown(before)} (95 % CI over seeds)"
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
    return f" The clairvoyant choices' drops prefer some place classes (the largest difference: {shown})."


def _gain(cell: Mapping[str, Any]) -> str:
    """'-0.96 ± 1.08 (26 runs)' from a gain_by_returns cell; no interval from a single run."""
    half = _f(cell.get("half"))
    spread = f" ± {half:.2f}" if math.isfinite(half) else ""
    return f"{_f(cell.get('mean')):+.2f}{spread} ({plural(cell.get('n'), 'run')})"


def _robust_backend(res: Results) -> tuple[str, list[str]]:
    """Beyond the paper: E relative to Never and the translational error with each back-end kernel."""
    m = res.meta
    kernels, envs = list(m.get("kernels", [])), list(m.get("environments", []))
    approaches = [a for a in m.get("approaches", []) if a != "never"]

    def value(a: str, metric: str, env: str, k: str) -> float:
        r = res.row(a, metric, environment=env, robust_kernel=k) or {}
        return _f(r.get("ratio_to_reference" if metric == "E" and a != "never" else "mean"))

    lines = ["## Beyond the paper: what markers gain with a robust back end\n", _mode_line(res)]
    lines.append(
        f"{m.get('runs')} runs per approach, environment and kernel, the same seeds everywhere; the kernel "
        f"(scale {_f(m.get('robust_scale')):g}) acts on the feature observations in iSAM2, markers stay "
        "Gaussian. E relative to Never's with the same kernel / translational error [m]:\n"
    )
    rows = [
        [LABELS.get(a, a), *(f"{_num(value(a, 'E', e, k))} / {value(a, 'trans_err', e, k):.3f}"
                             for e in envs for k in kernels)]
        for a in [*approaches, "never"]
    ]  # fmt: skip
    rows[-1][0] = "Never (its E)"
    lines.append(markdown_table(["Approach", *(f"{e}, {k}" for e in envs for k in kernels)], rows))
    if len(kernels) >= 2:
        ref, alt = kernels[0], kernels[1]
        for e in envs:
            best = {k: min((value(a, "E", e, k) for a in approaches), default=math.nan) for k in (ref, alt)}
            tr = {k: [value(a, "trans_err", e, k) for a in approaches] for k in (ref, alt)}
            if not all(math.isfinite(x) for x in (*best.values(), *tr[ref], *tr[alt])):
                continue
            lines.append(
                f"In `{e}`, {alt} instead of {ref} takes the best deployment from {best[ref]:.2f} to "
                f"{best[alt]:.2f} of Never's E (Never's own E {value('never', 'E', e, ref):.2f} -> "
                f"{value('never', 'E', e, alt):.2f}) and the deploying approaches' translational error from "
                f"{min(tr[ref]):.3f}-{max(tr[ref]):.3f} to {min(tr[alt]):.3f}-{max(tr[alt]):.3f} m (Never's "
                f"{value('never', 'trans_err', e, ref):.3f} -> {value('never', 'trans_err', e, alt):.3f}).\n"
            )
    return "\n".join(lines), []


SECTIONS = {
    "manhattan": _manhattan,
    "crossval": _crossval,
    "sensor_range": _sensor_range,
    "victoria_park": _victoria_park,
    "real_robot": _real_robot,
    "marker_benefit": _marker_benefit,
    "robust_backend": _robust_backend,
}


def _learning_speed(results: Mapping[str, Results]) -> str:
    """The paper's 2,800 episodes in 37.48 min against our Manhattan learning run."""
    res = results.get("manhattan")
    paper = (
        f"The paper learned in {PAPER_LEARNING['episodes']:,} episodes in {PAPER_LEARNING['minutes']} min "
        f"({60 * PAPER_LEARNING['minutes'] / PAPER_LEARNING['episodes']:.2f} s per episode, "
        "multi-threaded, Intel Core i7 2.8 GHz)."
    )
    if res is None or not res.ok or "learning" not in res.meta:
        return paper + " Our Manhattan learning run is missing.\n"
    lr = res.meta["learning"]
    eps, wall = int(lr.get("episodes", 0)), _f(lr.get("wall_s"))
    per = wall / eps if eps else math.nan
    return (
        paper + f" Ours (Manhattan, {res.meta.get('workers')} worker processes on this machine): "
        f"{eps:,} episodes in {wall / 60:.2f} min ({per:.2f} s per episode), "
        f"{'converged' if lr.get('converged') else 'stopped: ' + str(lr.get('stop_reason'))}.\n"
    )


def build_report(root: str | Path) -> str:
    """The text of REPORT.md from the results under ``root``."""
    root = Path(root)
    results = {name: Results(root, name) for name in ORDER}
    present = {k: v for k, v in results.items() if v.ok}
    modes = sorted({v.meta.get("mode", "?") for v in present.values()})
    timing_file = root / "timing.json"
    timing = json.loads(timing_file.read_text()) if timing_file.is_file() else {}
    versions = {}
    for v in present.values():
        vf = v.path / VERSIONS_FILE
        if vf.is_file():
            versions = json.loads(vf.read_text())
            break
    out = [
        "# Reproduction report: Deploying Artificial Landmarks to Foster Data Association in SLAM\n",
        "Beinhofer, Kretzschmar, Burgard (ICRA 2013), reproduced with lmslam. Generated from the measured "
        "results in this folder by `lmslam.report` (the paper's numbers are quoted, ours are read from each "
        "experiment's summary.csv).\n",
    ]
    run = f"Mode: {', '.join(modes) or 'nothing run'}."
    if timing:
        run += (
            f" Wall time of all experiments: {_f(timing.get('total_s')) / 60:.1f} min over every session "
            f"(the last `run_all`: {_f(timing.get('session_s', timing.get('total_s'))) / 60:.1f} min; "
            f"{timing.get('mode')}, {timing.get('workers')} workers)."
        )
    if versions:
        run += " Versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()) + "."
    out.append(run + "\n")
    if "quick" in modes:
        out.append(
            "**This is a quick run**: few runs and tiny learning budgets, so the policies are barely "
            "learned and the confidence intervals wide; it checks the pipeline, not the paper's claims.\n"
        )
    out.append("## Substitutions\n")
    subs = [
        "**FR101 stands in for FR106**: the paper's FR106 has no public map; FR101 (another Freiburg "
        "office building) takes its column in Table II and its place in Fig. 4.",
        "**Table I is simulated**: there is no robot; the RFID reader (0.9 m circular field of view, very "
        "noisy range) and 70 tags are simulated in the FR079 map.",
        "**Victoria Park markers are simulated** at the trajectory estimated with the ground-truth "
        "associations (the data set has neither markers nor a true trajectory), observed with the data "
        "set's sensor model.",
        "**Association variants (beyond the paper)**: the same evaluations with JCBB as the front end, "
        "with the policies learned with NN.",
    ]
    accumulated = [
        n
        for n, v in present.items()
        if any(lr.get("improvement") == "accumulate" for lr in _learning_runs(v.meta))
    ]
    if accumulated:
        subs.append(
            f"**Policy improvement (beyond the paper)** in {', '.join(accumulated)}: each converged critic's "
            "Q-hat is added to the actor's (mirror-descent policy iteration) instead of replacing it; "
            '`improvement = "replace"` is the paper\'s rule (lmslam.learn.config.LearnConfig says why).'
        )
    if any(not v.meta.get("real_maps", True) for v in present.values()):
        subs.append(
            "**No real maps here**: the indoor experiments ran on procedural office buildings "
            "(office-<seed>), because the data folder with the Intel, FR079 and FR101 maps was not found."
        )
    out += [f"- {s}" for s in subs] + [""]
    out += ["## Learning time\n", _learning_speed(results)]
    notes: list[str] = []
    body = []
    for name in ORDER:
        res = results[name]
        if not res.ok:
            body.append(f"## {name}\n\nNot run (no summary in {res.path}).\n")
            continue
        text, n = SECTIONS[name](res)
        body.append(text)
        notes += n
    out.append("## Where the paper's claims do not hold here\n")
    out += [f"- {n}" for n in notes] if notes else ["- Every claim checked below holds in these results."]
    out.append("")
    out += body
    out.append("## Per-experiment tables\n")
    for name in ORDER:
        if results[name].table:
            out.append(f"<details><summary>{name}/table.md</summary>\n\n{results[name].table}\n</details>\n")
    return "\n".join(out)


def write_report(root: str | Path) -> Path:
    """Write ``root/REPORT.md`` and return its path."""
    from lmslam.learn.checkpoint import atomic_write_text

    root = Path(root)
    return atomic_write_text(root / REPORT_FILE, build_report(root))
