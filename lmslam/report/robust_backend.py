"""The report's section beyond the paper on what markers gain with a robust back end."""

from __future__ import annotations

import math

from lmslam.report.common import LABELS, Results, as_float, fixed, mode_line
from lmslam.results import markdown_table
from lmslam.world.registry import environment_title

#: The section's heading in REPORT.md.
TITLE = "Beyond the paper: what markers gain with a robust back end"
#: The paper has no robust back end: this section checks none of its claims.
CHECKS_CLAIMS = False


def section(res: Results) -> tuple[str, list[str]]:
    """Beyond the paper: E relative to Never and the translational error with each back-end kernel."""
    m = res.meta
    kernels, envs = list(m.get("kernels", [])), list(m.get("environments", []))
    approaches = [a for a in m.get("approaches", []) if a != "never"]

    def value(a: str, metric: str, env: str, k: str) -> float:
        r = res.row(a, metric, environment=env, robust_kernel=k) or {}
        return as_float(r.get("ratio_to_reference" if metric == "E" and a != "never" else "mean"))

    lines = [f"## {TITLE}\n", mode_line(res)]
    lines.append(
        f"{m.get('runs')} runs per approach, environment and kernel, the same seeds everywhere; the kernel "
        f"(scale {as_float(m.get('robust_scale')):g}) acts on the feature observations in iSAM2, markers "
        "stay Gaussian. E relative to Never's with the same kernel / translational error [m]:\n"
    )
    rows = [
        [LABELS.get(a, a), *(f"{fixed(value(a, 'E', e, k))} / {value(a, 'trans_err', e, k):.3f}"
                             for e in envs for k in kernels)]
        for a in [*approaches, "never"]
    ]  # fmt: skip
    rows[-1][0] = "Never (its E)"
    head = [f"{environment_title(e)}, {k}" for e in envs for k in kernels]
    lines.append(markdown_table(["Approach", *head], rows))
    if len(kernels) >= 2:
        ref, alt = kernels[0], kernels[1]
        for e in envs:
            best = {k: min((value(a, "E", e, k) for a in approaches), default=math.nan) for k in (ref, alt)}
            tr = {k: [value(a, "trans_err", e, k) for a in approaches] for k in (ref, alt)}
            if not all(math.isfinite(x) for x in (*best.values(), *tr[ref], *tr[alt])):
                continue
            lines.append(
                f"In {environment_title(e)}, {alt} instead of {ref} takes the best deployment from "
                f"{best[ref]:.2f} to {best[alt]:.2f} of Never's E (Never's own E "
                f"{value('never', 'E', e, ref):.2f} -> {value('never', 'E', e, alt):.2f}) and the deploying "
                "approaches' translational error from "
                f"{min(tr[ref]):.3f}-{max(tr[ref]):.3f} to {min(tr[alt]):.3f}-{max(tr[alt]):.3f} m (Never's "
                f"{value('never', 'trans_err', e, ref):.3f} -> {value('never', 'trans_err', e, alt):.3f}).\n"
            )
    return "\n".join(lines), []
