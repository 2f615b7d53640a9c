"""The report's Table I section (Sec. V-A): the real-robot experiment, simulated."""

from __future__ import annotations

from typing import Any

from lmslam.report.common import (
    ALPHA,
    METRIC_NAMES,
    Results,
    approach_label,
    association_label,
    failures_note,
    figure,
    fixed,
    learning_line,
    learning_runs,
    mean_diagnostics,
    mode_line,
    power_sentence,
    robust_variant,
    significance,
    why_not,
    with_ci,
)
from lmslam.report.paper import PAPER_TABLE1
from lmslam.results import markdown_table

#: The section's heading in REPORT.md.
TITLE = "Table I analog: the real-robot experiment, simulated (Sec. V-A)"


def section(res: Results) -> tuple[str, list[str]]:
    m = res.meta
    assoc = m.get("associations", ["nn"])
    nn = assoc[0]
    det = m.get("detector", {})
    lines = [f"## {TITLE}\n", mode_line(res)]
    where = "" if m.get("real_maps") else " (a procedural office building: the real maps were not found)"
    lines.append(
        f"**Substitution:** no robot; the experiment is **simulated**: `{m.get('environment')}`{where}, "
        f"{m.get('n_features')} features, detector radius {det.get('radius')} m with range noise "
        f"{det.get('range_sigma')} m (the RFID reader's very noisy range), {m.get('runs')} runs, "
        f"policy learned in simulation: {learning_line(m.get('learning', {}))}.\n"
    )
    rows = []
    for a in ("ours", "never"):
        cells = []
        for k, d in (("E", 2), ("trans_err", 2), ("rot_err", 3)):
            cells += [fixed(PAPER_TABLE1[a][k], 2), with_ci(res.row(a, k, association=nn), d)]
        rows.append([approach_label(a), *cells])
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
    tests = significance(res, ["ours", "never"], ("E", "trans_err", "rot_err"), association=nn)
    lower = [
        k
        for k in ("E", "trans_err", "rot_err")
        if res.mean("ours", k, association=nn) < res.mean("never", k, association=nn)
    ]
    notes = []
    paper = {a: PAPER_TABLE1[a]["E"] for a in ("ours", "never")}
    claim = (
        f"**Paper:** a moderate reduction of E ({paper['ours']:.2f} vs {paper['never']:.2f}) gives a large "
        "improvement of the pose errors."
    )
    verdict = (
        f"**Here:** ours is lower than Never in "
        f"{', '.join(METRIC_NAMES[k] for k in lower) or 'none of the three errors'}; significantly (p < "
        f"{ALPHA}) {tests.counts('errors')}{' (' + '; '.join(tests.misses) + ')' if tests.misses else ''}."
    )
    cut = {k: 1 - res.mean("ours", k, association=nn) / res.mean("never", k, association=nn)
           for k in ("trans_err", "rot_err")}  # fmt: skip
    paper_cut = {k: 1 - PAPER_TABLE1["ours"][k] / PAPER_TABLE1["never"][k] for k in cut}
    size = (f"its translational error is {_versus(cut['trans_err'])} Never's and its rotational error "
            f"{_versus(cut['rot_err'])}, against the paper's {paper_cut['trans_err']:.0%} and "
            f"{paper_cut['rot_err']:.0%} below")  # fmt: skip
    verdict += f" In size, {size}."
    if tests.lower < tests.tested or min(cut.values()) < 0.5 * min(paper_cut.values()):
        notes.append(f"Table I analog: {size}; significantly {tests.counts('errors')}.")
    if len(lower) < 3:
        means = {a: res.mean(a, "E", association=nn) for a in ("ours", "never")}
        causes = mean_diagnostics(res, ("ours", "never"), {"association": nn})
        gain = paper["ours"] / paper["never"]
        verdict += " " + why_not(means, learning_runs(m), gain, "Table I", None, causes)
    relation = res.setting("episode", "evaluation", "relation_distance_m")
    metric = "" if relation is None else (
        f" The pose errors are mean relative errors over pose pairs about {relation:g} m apart along the "
        "path (`lmslam.metrics`, after Burgard et al. 2009); the paper's come from that framework with "
        "reference poses from Monte Carlo localization and relations of its own, so their sizes compare "
        "only roughly.")  # fmt: skip
    lines.append(
        f"\n{claim} {verdict}{metric} With {m.get('runs')} runs the test has little power (the paper's ten "
        f"real runs give no test or spread). {power_sentence(res.rows('E', association=nn))}\n"
    )
    if len(assoc) > 1:
        rows = [
            [approach_label(a), *(with_ci(res.row(a, "E", association=x)) for x in assoc)]
            for a in ("ours", "never")
        ]
        def shown(a: str, x: str) -> list[Any]:
            rows = [res.row(a, k, association=x) or {} for k in METRIC_NAMES]
            return [r.get(f) for r in rows for f in ("mean", "half")]

        same = all(shown(a, x) == shown(a, nn) for a in ("ours", "never") for x in assoc)
        lines += [
            "Beyond the paper, other association front ends:\n",
            markdown_table(["Approach", *(f"E ({association_label(x)})" for x in assoc)], rows),
        ]
        if same:
            lines.append(
                "\nEvery front end gives the same means and intervals here: front ends differ only where "
                "a scan's observations compete for the same features, which with this detector's radius "
                "did not happen in these runs."
            )
    lines += robust_variant(res, ["ours", "never"], nn, heuristics=False)
    return "\n".join(
        lines + [failures_note(res, association=nn), "\n", figure(res, "table1.png", "Table I analog")]
    ), notes


def _versus(cut: float) -> str:
    """How far below (a positive ``cut``, a share) or above Never's an error is, as a reader says it."""
    percent = round(100 * cut)
    if percent == 0:
        return "level with"
    return f"{abs(percent)}% {'below' if percent > 0 else 'above'}"
