"""The report's sections on the sweeps beyond the paper (`experiments/common/variants.py`): E relative to
Never's and the translational error under each variant, and what each variant changes against the first."""

from __future__ import annotations

import dataclasses
import math
import shlex
from collections.abc import Mapping, Sequence
from typing import Any

from lmslam.report.common import (
    ALPHA,
    Results,
    approach_label,
    as_float,
    association_label,
    figure,
    fixed,
    mode_line,
)
from lmslam.results import markdown_table
from lmslam.stats import format_p
from lmslam.world.registry import environment_title


@dataclasses.dataclass(frozen=True)
class _Cells:
    """The summary rows of one sweep by approach, metric, environment and variant."""

    res: Results
    column: str

    def row(self, a: str, metric: str, env: str, v: Any) -> Mapping[str, Any]:
        return self.res.row(a, metric, environment=env, **{self.column: v}) or {}

    def value(self, a: str, metric: str, env: str, v: Any) -> float:
        """E relative to Never's (Never: its own E), or the mean of another metric."""
        key = "ratio_to_reference" if metric == "E" and a != "never" else "mean"
        return as_float(self.row(a, metric, env, v).get(key))

    def below_never(self, approaches: Sequence[str], env: str, v: Any) -> int:
        """How many of ``approaches`` have an E below Never's, paired p < ALPHA."""
        rows = [self.row(a, "E", env, v) for a in approaches]
        return sum(as_float(r.get("ratio_to_reference")) < 1 and as_float(r.get("p_paired")) < ALPHA
                   for r in rows)  # fmt: skip


def section(res: Results, title: str) -> tuple[str, list[str]]:
    """The section headed ``title``: what the variants are (the driver's words in meta.json), the table
    (with a row per count the driver averaged per episode), a sentence per environment and variant
    against the first, and the driver's figures."""
    m = res.meta
    lines = [f"## {title}\n", mode_line(res)]
    if "variants" not in m:  # a meta.json written before the sweeps shared this section
        quick = " --quick" if m.get("mode") == "quick" else ""
        command = f"python -m experiments.{res.name}{quick} --out {shlex.quote(str(res.path))}"
        lines.append(f"Its meta.json predates this report: `{command}` rewrites it from the journalled runs, "
                     "running none again.\n")  # fmt: skip
        return "\n".join(lines), []
    cells = _Cells(res, str(m.get("variant_column", "")))
    variants, labels = list(m["variants"]), list(m.get("variant_labels", []))
    envs = list(m.get("environments", []))
    approaches = [a for a in m.get("approaches", []) if a != "never"]
    assoc = list(m.get("associations", ["nn"]))
    front = "" if assoc == ["nn"] else f", association {', '.join(map(association_label, assoc))}"
    lines.append(
        f"{m.get('runs')} runs per approach, environment and variant{front}, the same seeds everywhere. "
        f"{m.get('variant_description', '')} "
        "E relative to Never's under the same variant / translational error [m], and how many deployments "
        f"have an E significantly below Never's (paired t-test, p < {ALPHA:g}):\n"
    )
    rows = [
        [approach_label(a), *(f"{fixed(cells.value(a, 'E', e, v))} / {cells.value(a, 'trans_err', e, v):.3f}"
                             for e in envs for v in variants)]
        for a in [*approaches, "never"]
    ]  # fmt: skip
    rows[-1][0] = "Never (its E)"
    below = [f"{cells.below_never(approaches, e, v)} of {len(approaches)}" for e in envs for v in variants]
    rows.append(["Significantly below Never's E", *below])
    for what, per_env in (m.get("per_episode") or {}).items():
        counts = [n for e in envs for n in per_env.get(e, [math.nan] * len(variants))]
        rows.append([f"{what.capitalize()} per episode", *(f"{n:.1f}" for n in counts)])
    head = [f"{environment_title(e)}, {k}" for e in envs for k in labels]
    lines.append(markdown_table(["Approach", *head], rows))
    for e in envs:
        for alt in range(1, len(variants)):
            lines += _change(cells, e, approaches, (variants[0], variants[alt]), (labels[0], labels[alt]))
    lines += [figure(res, name, caption) for name, caption in (m.get("figures") or {}).items()]
    return "\n".join(lines), []


def _change(
    cells: _Cells, env: str, approaches: Sequence[str], variants: tuple[Any, Any], labels: tuple[str, str]
) -> list[str]:
    """What the second variant changes against the first in ``env``: the best deployment's E relative to
    Never's (with its paired p; every approach that ties for best is named), Never's own E, the deploying
    approaches' translational errors."""
    ref, alt = variants
    best, tr = {}, {}
    for v in variants:
        by = {a: cells.value(a, "E", env, v) for a in approaches}
        low = min(by.values(), default=math.nan)
        if not math.isfinite(low):
            return []
        tied = [a for a in approaches if by[a] == low]
        p = ", ".join(format_p(as_float(cells.row(a, "E", env, v).get("p_paired"))) for a in tied)
        best[v] = (low, " and ".join(approach_label(a) for a in tied), p)
        tr[v] = [cells.value(a, "trans_err", env, v) for a in approaches]
    if not all(math.isfinite(x) for x in (*tr[ref], *tr[alt])):
        return []
    never = {(m, v): cells.value("never", m, env, v) for m in ("E", "trans_err") for v in variants}
    (r0, who0, p0), (r1, who1, p1) = best[ref], best[alt]
    return [
        f"In {environment_title(env)}, {labels[1]} instead of {labels[0]} takes the best deployment from "
        f"{r0:.2f} ({who0}, paired p {p0}) to {r1:.2f} ({who1}, p {p1}) of Never's E (Never's own E "
        f"{never['E', ref]:.2f} -> {never['E', alt]:.2f}) and the deploying approaches' translational error "
        f"from {min(tr[ref]):.3f}-{max(tr[ref]):.3f} to {min(tr[alt]):.3f}-{max(tr[alt]):.3f} m (Never's "
        f"{never['trans_err', ref]:.3f} -> {never['trans_err', alt]:.3f}).\n"
    ]
