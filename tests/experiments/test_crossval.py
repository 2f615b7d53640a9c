"""Table II's tables of ours against each approach: p-values and how far the runs can see."""

import numpy as np

from experiments.crossval import ours_vs_table, p_cell, power_cell
from lmslam.results import summarize_runs
from lmslam.stats import format_p, paired_detectable, paired_runs_needed


def test_ours_against_each_approach_per_environment() -> None:
    rng = np.random.default_rng(1)
    noise = rng.normal(0.0, 1.0, 20)
    rows = []
    for seed in range(20):
        for env, never, density in (("intel-a", 5.0 + noise[seed], 3.0), ("fr101", 6.0, 3.0)):
            rows += [
                {"association": "nn", "environment": env, "approach": a, "seed": seed, "E": e,
                 "failed": False}
                for a, e in (("ours", 3.0), ("never", never), ("density", density))
            ]  # fmt: skip
    summary = summarize_runs(rows, ["association", "environment"], ["E"])
    by = {(r["environment"], r["approach"]): r for r in summary}
    never = by[("intel-a", "never")]
    powers = ours_vs_table(summary, ["ours", "density", "never"], ["intel-a", "fr101"], "nn", power_cell)
    needed = paired_runs_needed(never["diff_paired"], never["sd_paired"])
    found = paired_detectable(never["sd_paired"], 20)
    assert f"| Never | {needed:,.0f} ({found:.2f}) | 2 (0.00) |" in powers  # fr101: 3 less on every seed
    assert "| Density | ∞ (0.00) | ∞ (0.00) |" in powers  # the same E on every seed: no difference
    ps = ours_vs_table(summary, ["ours", "never"], ["intel-a"], "nn", p_cell)
    assert f"| Never | {format_p(never['p_welch'])} / {format_p(never['p_paired'])} |" in ps
    assert "| Our approach |" not in ps  # not against itself
