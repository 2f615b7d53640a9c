"""The Markdown tables of the drivers' table.md: the significance table (mean and 95 % CI, ratio to Never,
Welch and paired t-tests of ours, or the evaluation's reference without it, against each approach) and E per
association method."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from experiments.common.evaluation import association_summary
from experiments.common.runs import METRICS
from experiments.common.settings import NOT_LEARNED, Evaluation, RobustVariant
from lmslam.report.common import approach_label, association_label
from lmslam.results import markdown_table
from lmslam.stats import format_p

METRIC_LABELS = {
    "E": "E",
    "trans_err": "translational error [m]",
    "rot_err": "rotational error [rad]",
    "ate": "ATE [m]",
}


#: What a heading adds where the paper's association method, NN, is the one evaluated.
PAPERS_SETTING = " (the paper's setting)"


def robust_intro(robust: RobustVariant, association: str, per: str = "") -> list[str]:
    """The heading and first sentence of a driver's robust-back-end section; ``per``: what the seeds are
    counted per (" per environment")."""
    return [
        f"## With a robust back end: the same policies and seeds, {robust.kernel} feature factors "
        f"(beyond the paper, {association_label(association)})\n",
        f"The evaluation's first {robust.runs} seeds{per} again, the feature observations in iSAM2 under a "
        f"{robust.kernel} kernel (scale {robust.scale:g}), the markers' Gaussian; nothing relearned.\n",
    ]


def lookup(summary: Iterable[Mapping[str, Any]], *group_cols: str) -> dict[tuple[Any, ...], Any]:
    """Summary rows by (group values..., approach, metric)."""
    return {(*(r[g] for g in group_cols), r["approach"], r["metric"]): r for r in summary}


def cell(row: Mapping[str, Any] | None, digits: int = 2) -> str:
    """``mean ± half`` of a summary row (``–`` when missing)."""
    from lmslam.stats import MeanCI, format_ci

    if row is None:
        return "–"
    return format_ci(MeanCI(row["mean"], row["half"], int(row["n"]), row["std"]), digits)


def reference_name(approach: str, start: bool = False) -> str:
    """How a sentence names the approach the comparisons are of (`Evaluation.reference`): "ours", as the
    paper says, else as the tables label it ("Always"); ``start``: opening a sentence ("Ours")."""
    name = "ours" if approach == "ours" else approach_label(approach)
    return name[:1].upper() + name[1:] if start else name


def nothing_learned(evaluation: Evaluation) -> str:
    """A learning driver's sentence at the top of its table.md where it learned nothing: why, and what the
    comparisons are of instead."""
    return (f"Nothing learned: {NOT_LEARNED}, so every comparison is of "
            f"{reference_name(evaluation.reference)} against each.")  # fmt: skip


def rule_search_heading(search: Mapping[str, Any], approaches: Sequence[str], seeds: str = "") -> str:
    """The rule search's heading: where ours is evaluated it asks whether the learner falls short; else it
    is a comparison of its own. ``seeds``: how its training seeds are counted (" per environment")."""
    question = "Is it the learner? " if "ours" in approaches else ""
    return (f"## {question}A direct search over rules (beyond the paper, {search['runs']} training "
            f"seeds{seeds}, root {search['seed']})\n")  # fmt: skip


def significance_table(
    summary: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    association: str,
    group: Sequence[Any] = (),
    versus: str = "ours",
) -> str:
    """Approach x (E, translational, rotational error): mean ± 95 % CI, ratio of E to Never, and the
    two-sided Welch and paired t-tests of ``versus`` (the approach the summary tests every other one
    against) against the approach; the line under it says what ± and the p columns are
    (`significance_legend`)."""
    by = lookup(summary, *(["association"] if not group else [*group]))
    head = [
        "Approach",
        "E",
        "E / Never",
        "transl. error [m]",
        "rot. error [rad]",
        "p (Welch) E / tr / rot",
        "p (paired) E / tr / rot",
        "runs (failed)",
    ]
    rows = []
    gkey = (association,) if not group else tuple(group)
    for a in approaches:
        if (*gkey, a, "E") not in by:
            continue
        e = by[(*gkey, a, "E")]
        tr, rot = by.get((*gkey, a, "trans_err")), by.get((*gkey, a, "rot_err"))
        ratio = e["ratio_to_reference"]
        pw = " / ".join(format_p(by[(*gkey, a, m)]["p_welch"]) for m in METRICS[:3])
        pp = " / ".join(format_p(by[(*gkey, a, m)]["p_paired"]) for m in METRICS[:3])
        rows.append(
            [
                approach_label(a),
                cell(e),
                f"{ratio:.2f}" if math.isfinite(ratio) else "–",
                cell(tr, 3),
                cell(rot, 3),
                pw if a != versus else "",
                pp if a != versus else "",
                f"{e['n'] + e['failed']} ({e['failed']})",
            ]
        )
    tested = versus if any(row[0] == approach_label(versus) for row in rows) else None
    return f"{markdown_table(head, rows)}\n{significance_legend(tested)}\n"


def significance_legend(versus: str | None) -> str:
    """The line under a significance table: what ± is, and what the p columns test (``versus``: the
    approach every row is t-tested against, the blank row; None where the table has none, and its p columns
    are empty)."""
    ci = "± is the half-width of the 95 % confidence interval of the mean"
    if versus is None:
        return f"{ci}."
    return (f"{ci}; the p columns are two-sided t-tests (Welch; paired by seed) of {reference_name(versus)} "
            "(the blank row) against each row, for E / translational / rotational error.")  # fmt: skip


def association_table(
    summary: Sequence[Mapping[str, Any]],
    approaches: Sequence[str],
    associations: Sequence[str],
    metric: str = "E",
) -> str:
    """Approach x association method: mean ± CI of ``metric`` (the association variants beyond the paper)."""
    by = lookup(summary, "association")
    rows = [[approach_label(a), *(cell(by.get((m, a, metric))) for m in associations)] for a in approaches]
    return markdown_table(["Approach", *(f"{metric} ({association_label(m)})" for m in associations)], rows)


def results_sections(
    summary: Sequence[Mapping[str, Any]], evaluation: Evaluation, rows: Sequence[Mapping[str, Any]]
) -> list[str]:
    """The Markdown sections every driver's table.md shares: the significance table (the evaluation's
    reference against each) of the first (the paper's) association method and, when more were run, E per
    association method on the seeds all of them ran (from the evaluation's ``rows``)."""
    nn = evaluation.associations[0]
    text = [
        f"## Association {association_label(nn)}{PAPERS_SETTING if nn == 'nn' else ''}\n",
        significance_table(summary, evaluation.approaches, nn, versus=evaluation.reference),
    ]
    if len(evaluation.associations) > 1:
        same = association_summary(rows, evaluation.associations, evaluation.reference)
        text += [
            f"## E with other association front ends (beyond the paper; the same policies, on the "
            f"{same['runs']} seeds every method ran)\n",
            association_table(same["summary"], evaluation.approaches, evaluation.associations),
        ]
    return text
