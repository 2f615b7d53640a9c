"""Table II: its tables of ours against each approach (p-values, how far the runs can see) and the
driver end to end in a tiny configuration, replication included."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from experiments.common.experiment import main
from experiments.crossval import Crossval, ours_vs_table, p_cell, power_cell
from lmslam.report import build_report
from lmslam.results import summarize_runs
from lmslam.stats import format_p, paired_detectable, paired_runs_needed
from lmslam.world.registry import environment_title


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



TINY = """
environments_real = ["intel-b", "fr079-b"]
environments_procedural = ["office-1", "office-2"]
[episode.sim.battery]
capacity_m = 12.0
[evaluation]
runs = 3
seed = 5
approaches = ["ours", "always", "never"]
associations = ["nn"]
[replication]
runs = 2
seed = 6
[robust_backend]
kernel = "cauchy"
runs = 2
[rule_search]
runs = 2
gaps = [3.0]
[learn]
episodes = 4
seed = 9
"""


def run(tmp: Path, out: str, *extra: str) -> int:
    cfg = tmp / "tiny.toml"
    cfg.write_text(TINY)
    argv = ["--config", str(cfg), "--out", str(tmp / out), "--quiet", "--workers", "1", *extra]
    return main(Crossval, argv)


@pytest.mark.slow
def test_crossval_driver_end_to_end_with_a_replication(tmp_path: Path) -> None:
    assert run(tmp_path, "cv") == 0
    out = tmp_path / "cv"
    meta = json.loads((out / "meta.json").read_text())
    envs = meta["environments"]
    assert len(envs) == 2 and set(meta["folds"]) == set(envs)
    with (out / "runs.csv").open() as fh:
        journal = list(csv.DictReader(fh))
    runs = [r for r in journal if r["approach"] in ("ours", "always", "never")]
    # environments x approaches x (evaluation + replication + robust back end seeds)
    assert len(runs) == 2 * 3 * (3 + 2 + 2)
    # the rule search: 5 rules (4 place classes and any, 1 gap) and Equidistant on 2 seeds in both
    # environments, then each fold's rule on the 3 evaluation and 2 replication seeds of its held-out one
    search = [r for r in journal if r not in runs]
    assert len(search) == 6 * 2 * 2 + 2 * 5 and {r["approach"] for r in search} == {"rule", "equidistant"}
    rule = meta["rule_search"]
    assert rule["rules"] == 5 and set(rule["best"]) == set(envs) and rule["name"] == "Best rule of the fold"
    assert all(set(t) == {"rule", "equidistant"} for t in rule["training"].values())
    held = {(r["environment"], r["approach"]): r["n"] for r in rule["held_out"] if r["metric"] == "E"}
    assert held == {(e, a): 3 for e in envs for a in ("Best rule of the fold", "ours", "always", "never")}
    evaluation = json.loads((out / "seeds.json").read_text())["evaluation"]
    chosen = [r for r in search if int(r["seed"]) in evaluation]
    assert len(chosen) == 6 and {r["environment"] for r in chosen} == set(envs)
    both = {(r["environment"], r["approach"]): r["n"] for r in rule["both"]}
    assert both == {(e, a): 5 for e in envs for a in ("Best rule of the fold", "ours", "always", "never")}
    # the replication is journalled with the others and summarised apart, over its own seeds
    seeds = json.loads((out / "seeds.json").read_text())
    assert len(seeds["replication"]) == 2 and not set(seeds["replication"]) & set(seeds["evaluation"])
    with (out / "summary.csv").open() as fh:
        assert {r["n"] for r in csv.DictReader(fh) if r["metric"] == "E"} == {"3"}
    rep = meta["replication"]
    assert rep["runs"] == 2 and {r["n"] for r in rep["summary"] if r["metric"] == "E"} == {2}
    paired = {(r["approach"], r["n_paired"]) for r in rep["pooled"]}
    assert paired == {("ours", 0), ("always", 5), ("never", 5)}
    # the robust back end's runs repeat the first two evaluation seeds, summarised apart
    robust = meta["robust_backend"]
    assert robust["runs"] == 2 and {r["n"] for r in robust["summary"] if r["metric"] == "E"} == {2}
    assert {r["n"] for r in robust["gaussian"] if r["metric"] == "E"} == {2}  # the same two seeds
    assert {int(r["seed"]) for r in runs if r["fingerprint"] in robust_fingerprints(runs)} == set(
        seeds["evaluation"][:2]
    )
    table = (out / "table.md").read_text()
    assert "## Replication: the same policies on 2 further seeds per environment (root 6, NN)" in table
    assert "## With a robust back end: the same policies and seeds, cauchy feature factors" in table
    assert "The evaluation's first 2 seeds per environment again" in table
    assert "Ours against each, paired by seed over both sets" in table
    assert "## Is it the learner? A direct search over rules" in table
    assert "| Best rule of the fold |" in table
    # each fold's learning run, as the learner summed it up
    for env in envs:
        assert f"- {environment_title(env)} held out: {meta['folds'][env]['episodes']} episodes (" in table

    root = tmp_path / "root"  # a results root holding only this experiment
    root.mkdir()
    (root / "crossval").symlink_to(out)
    report = build_report(root)
    assert "**Replication** (beyond the paper): the same policies on 2 further seeds per environment" in (
        report
    )
    assert "Paired by seed (5 paired seeds per approach and environment, both seed sets), ours is" in report
    assert "**Robust back end** (beyond the paper): the same policies on the same 2 seeds per" in report
    assert "**Is it the learner?** (beyond the paper) A direct search over 5 rules" in report
    assert "environments (2 seeds each), as its policy was learned there. Held out" in report


def robust_fingerprints(runs: list[dict[str, str]]) -> set[str]:
    """The fingerprints with two seeds: the robust back end's (the Gaussian runs' have the evaluation's
    three and the replication's two)."""
    seeds = {}
    for r in runs:
        seeds.setdefault(r["fingerprint"], set()).add(int(r["seed"]))
    return {f for f, s in seeds.items() if len(s) == 2}


def test_a_crossval_replication_on_the_evaluation_seeds_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run(tmp_path, "x", "--set", "replication.seed=5") == 2  # the evaluation's root
    err = capsys.readouterr().err
    assert "'replication.seed'" in err and "Traceback" not in err
    assert not (tmp_path / "x" / "learn").exists()  # refused before learning


@pytest.mark.parametrize(
    ("key", "names"),
    [
        ("environments_real", []),
        ("environments_real", ["fr101"]),
        ("environments_procedural", ["office-1", "office-1"]),
    ],
)
def test_a_fold_needs_other_environments_to_learn_on(key: str, names: list[str]) -> None:
    from experiments.crossval import CrossvalConfig
    from lmslam.config import from_dict
    from lmslam.errors import ConfigError

    with pytest.raises(ConfigError, match=f"'{key}': name two or more different environments"):
        from_dict(CrossvalConfig, {key: names})
