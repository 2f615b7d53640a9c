"""What every section of the report shares: reading a results folder back, formatting its numbers, and
the sentences on significance, power and why ours does not win, written the same way in each section."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from lmslam.plugins import is_spec, short_name
from lmslam.report.paper import PAPER_ROBOT
from lmslam.results import (
    META_FILE,
    SUMMARY_COLUMNS,
    SUMMARY_FILE,
    TABLE_FILE,
    markdown_table,
    plural,
    read_summary,
)
from lmslam.stats import format_p, paired_detectable, paired_runs_needed, significance_threshold

#: Significance level of the paper's tests (Sec. V-B: "on a 95 % confidence level").
ALPHA = 0.05
#: Power at which the report says how large a difference its runs can find.
POWER = 0.8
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
    "paired": "Ours, paired critic",
}
METRIC_NAMES = {"E": "E", "trans_err": "translational error", "rot_err": "rotational error"}
#: The baselines of the paper's Sec. V-B (Uncertainty, Doorway and the paired critic are ours).
PAPER_BASELINES = ("density", "always", "equidistant", "random", "never")


def approach_label(approach: str) -> str:
    """How tables and figures name an approach: the paper's name, or a policy of one's own (an import spec)
    by its `short_name`."""
    if approach in LABELS:
        return LABELS[approach]
    return short_name(approach) if is_spec(approach) else approach


def association_label(name: str) -> str:
    """How tables name an association method: NN, JCBB; one of one's own by its `short_name`."""
    return short_name(name) if is_spec(name) else name.upper()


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
        config = self.path / "config.toml"
        self.config: dict[str, Any] = (
            tomllib.loads(config.read_text(encoding="utf-8")) if config.is_file() else {}
        )

    def setting(self, *keys: str) -> Any:
        """The value at ``keys`` of the config the experiment ran with (config.toml), None if absent."""
        node: Any = self.config
        for key in keys:
            node = node.get(key) if isinstance(node, dict) else None
        return node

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
        return as_float(r["mean"]) if r is not None else math.nan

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
        return fixed(as_float(r["mean"]) if r is not None else math.nan, DIGITS[metric])

    return "; ".join(
        f"{approach_label(a)} "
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


def as_float(x: Any) -> float:
    """A number read back from meta.json (null there, for NaN, becomes NaN here)."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def fixed(x: float, digits: int = 2) -> str:
    return f"{x:.{digits}f}" if math.isfinite(x) else "–"


def ascending(means: Mapping[str, float], digits: int = 2, show: str = "{name} {value}") -> str:
    """``means`` (name -> value) from the lowest up, each as ``show``, joined by "<", or by "=" where two
    print the same at ``digits`` (a strict order the printed numbers do not show would mislead)."""
    order = sorted(means, key=means.__getitem__)
    text = [f"{means[k]:.{digits}f}" for k in order]
    parts = [show.format(name=k, value=v) for k, v in zip(order, text, strict=True)]
    out = parts[0] if parts else ""
    for a, b, part in zip(text, text[1:], parts[1:], strict=False):
        out += f" {'=' if a == b else '<'} {part}"
    return out


def with_ci(r: Mapping[str, Any] | None, digits: int = 2) -> str:
    if r is None or not math.isfinite(r["mean"]):
        return "–"
    if not math.isfinite(r["half"]):
        return fixed(r["mean"], digits)
    return f"{r['mean']:.{digits}f} ± {r['half']:.{digits}f}"


def runs_cell(r: Mapping[str, Any] | None) -> str:
    """``"100 (3)"``: runs of a summary row and how many of them failed (left out of the means)."""
    return "–" if r is None else f"{int(r['n']) + int(r['failed'])} ({int(r['failed'])})"


def failures_note(res: Results, **where: Any) -> str:
    """A sentence on the runs SLAM failed in (gtsam errors), by approach, when there are any."""
    failed: dict[str, int] = {}
    total: dict[str, int] = {}
    for r in res.summary:
        if r["metric"] == "E" and all(_same(r.get(k), v) for k, v in where.items()):
            failed[r["approach"]] = failed.get(r["approach"], 0) + int(r["failed"])
            total[r["approach"]] = total.get(r["approach"], 0) + int(r["n"]) + int(r["failed"])
    if not any(failed.values()):
        return ""
    parts = [f"{approach_label(a)} {failed[a]} of {total[a]}" for a in failed if failed[a]]
    return (
        "Runs in which SLAM failed (a gtsam error, returned as a failed episode) are left out of the means "
        f"and tests: {', '.join(parts)}. Failures that concentrate in the approaches that deploy markers "
        "bias their means; they point at the SLAM back end, not at the policies.\n"
    )


def figure(res: Results, name: str, caption: str) -> str:
    path = res.path / name
    return f"![{caption}]({res.name}/{name})\n" if path.is_file() else f"*({name} missing)*\n"


def mode_line(res: Results) -> str:
    m = res.meta
    wall = f", {m['wall_s'] / 60:.1f} min wall time over its sessions" if "wall_s" in m else ""
    return f"*{m.get('mode', '?')} run, {plural(m.get('workers', '?'), 'worker')}{wall}.*\n"


def described(name: str) -> str:
    """': what the registry says of it' for a registry environment, else nothing."""
    from lmslam.errors import LmslamError
    from lmslam.world.registry import description

    try:
        return f": {description(name).rstrip('.')}"
    except LmslamError:
        return ""


def setup_line(res: Results) -> str:
    """The world and the robot an experiment ran with, from its config.toml: the paper states its set-up
    in prose, so a reader compares it here without opening the config."""
    env = str(res.meta.get("environment") or res.setting("environment"))
    sim = res.setting("episode", "sim") or {}
    if not sim:
        return ""
    det, battery = sim.get("detector", {}), sim.get("battery", {})
    features = res.setting("n_features")
    count = f"; {features} features instead" if features else ""
    return (
        f"Set-up: `{env}`{described(env)}{count}. The robot carries {sim.get('markers')} markers, drives "
        f"{battery.get('capacity_m')} m on a battery, decides every {sim.get('decision_every_m')} m and "
        f"detects features within {det.get('radius')} m (range sigma {det.get('range_sigma')} m, bearing "
        f"sigma {det.get('bearing_sigma')} rad; the paper's: {PAPER_ROBOT['markers']} markers, "
        f"{PAPER_ROBOT['radius']} m); the SLAM front end gates at "
        f"{res.setting('episode', 'slam', 'confidence')} (`{res.name}/config.toml` has the rest).\n"
    )


def learning_line(learning: Mapping[str, Any]) -> str:
    conv = (
        "converged (policy stable)"
        if learning.get("converged")
        else f"stopped: {learning.get('stop_reason')}"
    )
    return (
        f"{learning.get('episodes')} episodes, {plural(learning.get('generations'), 'critic generation')}, "
        f"{as_float(learning.get('wall_s')) / 60:.1f} min, {conv}{resolution_note(learning)}"
    )


def resolution_note(learning: Mapping[str, Any]) -> str:
    """The clause ", its choice resolved in k of n states ..." for a learning summary that knows it
    (``Learned``): how many of the policy's choices rest on a significant Q difference rather than on the
    critic's noise."""
    if "resolved" not in learning:
        return ""
    alpha = learning.get("alpha", 0.05)
    if not learning.get("decided"):
        note = ", the prior in every state (no critic converged)"
    else:
        note = (
            f", its choice resolved in {learning['resolved']} of the {learning.get('decided')} states it "
            f"decides (sign of Q(drop) - Q(keep) significant at {alpha:g}; `lmslam policy show`)"
        )
    if cut := learning.get("open_critic"):
        promoted = ""
        if learning.get("promoted_at_budget"):
            promoted = " (its rows that passed the convergence test make the policy: at_budget = promote)"
        note += (
            f"; in the critic the budget cut off{promoted}, Q(drop) - Q(keep) had a significant sign for "
            f"dropping in {cut['drop']} and for keeping in {cut['keep']} of the {cut['compared']} states it "
            "compared"
        )
        if promoted and not learning.get("decided") and cut["drop"] + cut["keep"]:
            note += " (none of them yet within the convergence test's tolerance)"
    return note


def unlearned_section(res: Results, title: str) -> str:
    """The section of a learning driver that learned nothing (meta.json's ``not_learned`` says why): the
    paper's claims are about ours, so none is checked; its first association's E of every approach against
    the reference it compared with instead stands in (its table.md, at the end, has the rest)."""
    m = res.meta
    nn = m.get("associations", ["nn"])[0]
    ref = approach_label(m["reference"])
    rows = res.rows("E", association=nn)
    groups = [k for k in (rows[0] if rows else {}) if k not in (*SUMMARY_COLUMNS, "association")]
    table = [[*(str(r[g]) for g in groups), approach_label(r["approach"]), with_ci(r),
              format_p(r["p_welch"]), format_p(r["p_paired"]), runs_cell(r)] for r in rows]  # fmt: skip
    head = [*(g.replace("_", " ").capitalize() for g in groups), "Approach", "E", f"p (Welch) {ref} vs. it",
            f"p (paired) {ref} vs. it", "runs (failed)"]  # fmt: skip
    return "\n".join([
        f"## {title}\n",
        mode_line(res),
        f"Nothing learned here: {m['not_learned']}, so no claim of the paper (all are about ours) is "
        f"checked. Every comparison is of {ref} against each; E with {association_label(nn)} "
        f"({res.name}/table.md below has every section):\n",
        markdown_table(head, table),
        "",
        failures_note(res, association=nn),
    ])  # fmt: skip


def learning_runs(meta: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """Every learning summary of an experiment: one, one per fold (crossval) or one per range (Fig. 4)."""
    if "folds" in meta:
        return list(meta["folds"].values())
    learning = meta.get("learning", {})
    if learning and all(isinstance(v, Mapping) for v in learning.values()):
        return list(learning.values())
    return [learning] if learning else []


class Significance(NamedTuple):
    """How ours fares in pairwise tests: the pairs where it is significantly lower and higher, the pairs
    tested, and one line per approach naming the errors where it is not lower."""

    lower: int
    higher: int
    tested: int
    misses: list[str]

    def counts(self, what: str = "approach/error pairs") -> str:
        """"lower in L and higher in H of T ``what``": a count of wins alone hides the losses."""
        return f"lower in {self.lower} and higher in {self.higher} of {self.tested} {what}"


def significance(
    res: Results, approaches: Sequence[str], metrics: Sequence[str], test: str = "p_welch", **where: Any
) -> Significance:
    """Ours against each approach in each of ``metrics``, by the p-values of ``test`` ("p_welch" or
    "p_paired")."""
    short = {"E": "E", "trans_err": "transl.", "rot_err": "rot."}
    lower = higher = tested = 0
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
            significant = r[test] < ALPHA
            if mine["mean"] < r["mean"] and significant:
                lower += 1
                continue
            worse = mine["mean"] > r["mean"]
            higher += worse and significant
            side = (" (ours significantly higher)" if significant else " (ours higher)") if worse else ""
            side = " (equal means)" if mine["mean"] == r["mean"] else side
            failed.append(f"{short.get(m, m)} p = {format_p(r[test])}{side}")
        if failed:
            misses.append(f"{approach_label(a)}: {', '.join(failed)}")
    return Significance(lower, higher, tested, misses)


def why_not(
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
    ``spread`` to (standard deviation, runs), ``causes`` to their mean diagnostics (`mean_diagnostics`);
    ``paper_gain`` is ours / Never in the paper's ``source``."""
    parts = []
    never = means.get("never", math.nan)
    best = best_baseline(means)
    if best is not None and math.isfinite(never) and never > 0:
        gain, ours = means[best] / never, means.get("ours", math.nan) / never
        parts.append(
            f"the best baseline ({approach_label(best)}) reaches {gain:.2f} of Never's E here"
            f"{f' (ours {ours:.2f})' if math.isfinite(ours) else ''}, while the paper's best approach "
            f"(its ours) reaches {paper_gain:.2f} ({source}): how much markers can gain at all"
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
    parts += cause_parts(causes or {})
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
            if mostly_unresolved(resolved, decided)
            else f"in the learned {it}, {share}"
        )
    return ("Why, as far as we can tell: " + "; ".join(parts) + ".\n") if parts else ""


def mostly_unresolved(resolved: int, decided: int) -> bool:
    """Whether fewer than half of the states a policy decides rest on a significant Q difference: the one
    threshold at which the report calls its choices mostly the critic's noise."""
    return resolved < decided / 2


def best_baseline(means: Mapping[str, float]) -> str | None:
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


def power_sentence(rows: Sequence[Mapping[str, Any]], reference: str = "ours") -> str:
    """How far the paired comparisons of ours (or the ``reference`` these rows are tested against, as a
    sentence names it) with the other approaches can see, from ``summarize_runs`` rows of one metric: the
    smallest true difference the paired test finds with ``POWER`` from these pairs, and the pairs a true
    difference as large as each measured one would need. "" without pairs."""
    if len(metrics := {r["metric"] for r in rows}) > 1:
        raise ValueError(f"power_sentence takes the rows of one metric, got {sorted(metrics)}")
    rows = [r for r in rows if r.get("n_paired", 0) >= 2 and math.isfinite(r.get("sd_paired", math.nan))]
    if not rows:
        return ""
    detectable, needed = zip(*map(paired_reach, rows), strict=True)

    def span(values: Sequence[float], digits: int) -> str:
        lo, hi = (f"{f(values):.{digits}f}" for f in (min, max))
        return lo if lo == hi else f"{lo} to {hi}"

    label = [approach_label(r["approach"]) for r in rows]
    pairs = list(zip(label, needed, strict=True))
    seeds = ", ".join(f"{format_seeds(n)} ({a})" for a, n in pairs if math.isfinite(n))
    same = [a for a, n in pairs if not math.isfinite(n)]
    takes = f"; a true difference as large as each measured one would take {seeds} seeds" if seeds else ""
    none = f"; with {' and '.join(same)} no difference was measured" if same else ""

    metric = rows[0]["metric"]
    others = "the others" if len(rows) > 1 else approach_label(rows[0]["approach"])
    return (
        f"How far {span([r['n_paired'] for r in rows], 0)} paired seeds can see (two-sided paired t-test "
        f"at {ALPHA:g}, {100 * POWER:g} % power): the per-seed differences of {metric} between {reference} "
        f"and {others} have standard deviations of {span([r['sd_paired'] for r in rows], 2)}, so only true "
        f"differences of {span(detectable, 2)} {metric} or more are found reliably{takes}{none}."
    )


def cause_parts(causes: Mapping[str, Mapping[str, float]]) -> list[str]:
    """How often the markers came back into view (each a loop closure) and the share of Never's E that
    is features seen again and taken for new ones (``E_unrecognised``)."""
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
            "new ones"
        )
    return parts


def mean_diagnostics(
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


def spreads(res: Results, approaches: Sequence[str], association: str) -> dict[str, tuple[float, int]]:
    """(standard deviation of E, runs) per approach, for why_not."""
    rows = {a: res.row(a, "E", association=association) for a in approaches}
    return {a: (as_float(r["std"]), int(r["n"])) for a, r in rows.items() if r is not None}


def robust_variant(res: Results, approaches: Sequence[str], nn: str, heuristics: bool = True) -> list[str]:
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
        won = significance(robust, approaches, errors, test, association=nn)
        everywhere = [
            approach_label(a)
            for a in approaches
            if a != "ours"
            and (one := significance(robust, [a], errors, test, association=nn)).lower == one.tested > 0
        ]
        against = f" (lower in all three errors than {', '.join(everywhere)})" if everywhere else ""
        return f"{won.counts()} {how}{against}"

    welch, paired = wins("p_welch", "by Welch's test"), wins("p_paired", "paired by seed")
    shown = [a for a in ("ours", "never") if a in approaches]
    moves = error_moves(gaussian.summary, robust.summary, shown, association=nn)
    return [
        f"\n**Robust back end** (beyond the paper): the same policies on the same {rb.get('runs')} seeds "
        f"with {rb.get('kernel')} feature factors in iSAM2 (scale {rb.get('scale')}, markers Gaussian"
        f"{'; experiments/robust_backend.py has the heuristics on fresh seeds' if heuristics else ''}). Ours "
        f"is significantly {welch}, and {paired}. Gaussian -> {rb.get('kernel')}: "
        f"{moves}.\n"
    ]
