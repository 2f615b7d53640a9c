"""Table II: its tables of ours against each approach (p-values, how far the runs can see) and the
driver end to end in a tiny configuration, replication included."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from experiments.common.experiment import main
from experiments.crossval import Crossval, p_cell, power_cell, versus_table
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
    powers = versus_table(summary, ["ours", "density", "never"], ["intel-a", "fr101"], "nn", power_cell)
    needed = paired_runs_needed(never["diff_paired"], never["sd_paired"])
    found = paired_detectable(never["sd_paired"], 20)
    assert f"| Never | {needed:,.0f} ({found:.2f}) | 2 (0.00) |" in powers  # fr101: 3 less on every seed
    assert "| Density | ∞ (0.00) | ∞ (0.00) |" in powers  # the same E on every seed: no difference
    ps = versus_table(summary, ["ours", "never"], ["intel-a"], "nn", p_cell)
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


def test_a_crossval_rule_search_on_the_replication_seeds_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run(tmp_path, "y", "--estimate", "--set", "rule_search.seed=6") == 2  # the replication's root
    err = capsys.readouterr().err
    assert "'rule_search.seed'" in err and "share 2 with" in err and "Traceback" not in err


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


def e_row(env: str, approach: str, mean: float, p_welch: float = np.nan, p_paired: float = np.nan) -> dict:
    return {"association": "nn", "environment": env, "approach": approach, "metric": "E", "mean": mean,
            "half": 0.5, "n": 3, "std": 0.4, "p_welch": p_welch, "p_paired": p_paired}  # fmt: skip


def test_table_ii_averages_over_every_environment_or_gives_none() -> None:
    """An approach missing in one environment has no average: the mean of the rest would not compare."""
    from experiments.common.tables import lookup
    from experiments.crossval import average_row, cv_table

    summary = [e_row("office-1", "ours", 2.0), e_row("office-2", "ours", 3.0),
               e_row("office-1", "never", 5.0)]  # fmt: skip
    lines = cv_table(summary, ["ours", "never"], ["office-1", "office-2"], "nn").splitlines()
    assert lines[2] == "| Our approach | 2.00 ± 0.50 | 3.00 ± 0.50 | 2.50 |"
    assert lines[3] == "| Never | 5.00 ± 0.50 | – | – |"
    assert np.isnan(average_row(lookup(summary, "association", "environment"), "nn", "never",
                                ["office-1", "office-2"]))  # fmt: skip


def test_power_and_paired_cells() -> None:
    """Too few pairs to say what they find: no number of seeds either."""
    from experiments.crossval import paired_cell

    assert power_cell({"sd_paired": 1.0, "n_paired": 1, "diff_paired": 0.5}) == "–"
    row = {"sd_paired": 1.0, "n_paired": 20, "diff_paired": 0.5, "p_paired": 0.012, "p_welch": 0.3}
    found, needed = paired_detectable(1.0, 20), paired_runs_needed(0.5, 1.0)
    assert paired_cell(row) == f"0.012; {needed:,.0f} ({found:.2f})"


def test_the_rule_search_section_names_each_folds_rule_and_its_p_values() -> None:
    from experiments.crossval import FOLD_RULE, rule_search_section

    envs = ["office-1", "office-2"]
    search = {
        "association": "nn", "runs": 2, "seed": 777, "rules": 5,
        "best": {"office-1": "corridor, gap 3 m", "office-2": "room, gap 3 m"},
        "training": {"office-1": {"rule": 1.25, "equidistant": 2.75},
                     "office-2": {"rule": 3.5, "equidistant": 4.5}},
        "held_out": [e_row("office-1", FOLD_RULE, 2.0), e_row("office-1", "ours", 3.0, 0.011, 0.022),
                     e_row("office-2", FOLD_RULE, 4.0), e_row("office-2", "ours", 1.0, 0.033, 0.044)],
        "both": [e_row("office-1", FOLD_RULE, 2.5), e_row("office-1", "ours", 3.5, 0.055, 0.066)],
    }  # fmt: skip
    text = "\n".join(rule_search_section(search, ["ours"], envs))
    assert "| office-1 | corridor, gap 3 m | 1.25 | 2.75 |" in text
    assert "| office-2 | room, gap 3 m | 3.50 | 4.50 |" in text
    welch, paired = text.split("Two-sided p-values (Welch)")[1].split("paired by seed:")
    assert "| Our approach | 0.011 | 0.033 |" in welch  # on the evaluation's seeds: Welch
    assert "| Our approach | 0.066 | – |" in paired  # over both seed sets: paired by seed
    assert rule_search_section({}, ["ours"], envs) == []


CV_SEARCH = """
environments_real = ["office-1", "office-2", "office-3"]
environments_procedural = ["office-1", "office-2", "office-3"]
[evaluation]
runs = 3
seed = 5
approaches = ["ours", "always", "never"]
associations = ["nn", "jcbb"]
[rule_search]
runs = 2
gaps = [3.0]
"""


def crossval(tmp_path: Path, *changes: str) -> Crossval:
    from experiments.common.cli import parse_args

    cfg = tmp_path / "search.toml"
    cfg.write_text(CV_SEARCH)
    sets = [x for change in changes for x in ("--set", change)]
    args = ["--out", str(tmp_path / "out"), "--config", str(cfg), *sets]
    return Crossval(parse_args("crossval", "t", args))


def test_the_estimate_counts_every_run_of_every_fold(tmp_path: Path) -> None:
    # per environment: 3 approaches x 3 seeds x 2 associations and 2 replication seeds; every rule (5) and
    # Equidistant on 2 training seeds; the fold's rule on the evaluation's and the replication's seeds
    runs = crossval(tmp_path, "replication.runs=2").plan().runs
    assert runs == 3 * (3 * (3 * 2 + 2) + 6 * 2 + (3 + 2))


def test_each_fold_learns_in_the_other_environments_only(tmp_path: Path) -> None:
    exp = crossval(tmp_path)
    assert exp._fold("office-2").environments == ("office-1", "office-3")


#: (mean E of the runs that did not fail, failed runs of the 2) per training environment and rule: each
#: fold's rule has the fewest failed runs in its two training environments, then the lowest mean there.
#: Office-1 held out: corridor fails both its runs in office-3 (no mean: infinite), room (mean 3) and
#: junction (3.5) one each; office-2 held out: all three fail twice, junction has the lowest mean; office-3
#: held out: corridor alone never fails. Every other rule fails every run.
TRAINING = {
    "office-1": {"corridor": (4, 0), "room": (4, 1), "junction": (1, 1)},
    "office-2": {"corridor": (4, 0), "room": (2, 0), "junction": (3, 0)},
    "office-3": {"corridor": (4, 2), "room": (4, 1), "junction": (4, 1)},
}


def test_each_fold_chooses_the_rule_with_the_fewest_failed_runs_then_the_lowest_mean_where_it_learned(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import experiments.crossval as cv
    from experiments.common.settings import episode_seeds

    exp = crossval(tmp_path)
    training_seeds = episode_seeds(exp.config.rule_search.seed, 2)

    def evaluate(tasks, *_, **__):
        rows = []
        for t in tasks:
            e, failed = 5.0, False  # Equidistant; and every held-out run
            if t.key["approach"] == "rule" and t.seed in training_seeds:
                places = t.policy.params.places  # one class, or all of them ("any place")
                by_class = TRAINING[t.key["environment"]] if len(places) == 1 else {}
                mean, fails = by_class.get(places[0], (9, 2))
                e, failed = mean, training_seeds.index(t.seed) < fails
            rows.append({**t.key, "failed": failed, **dict.fromkeys(("E", "trans_err", "rot_err", "ate"), e)})
        return rows

    monkeypatch.setattr(cv, "evaluate", evaluate)
    first = [{"association": assoc, "environment": env, "approach": a, "seed": s, "failed": False,
              **dict.fromkeys(("E", "trans_err", "rot_err", "ate"), e)}
             for assoc, e in (("nn", 3.0), ("jcbb", 7.0)) for env in TRAINING for a in ("ours", "never")
             for s in (1, 2, 3)]  # fmt: skip
    got = exp.rule_search(None, first, [])
    assert got["best"] == {"office-1": "room, gap 3 m", "office-2": "junction, gap 3 m",
                           "office-3": "corridor, gap 3 m"}  # fmt: skip
    assert got["training"]["office-1"] == {"rule": 3.0, "equidistant": 5.0}  # room: (2 + 4) / 2
    held = {(r["association"], r["environment"], r["approach"]): (r["n"], r["mean"])
            for r in got["held_out"] if r["metric"] == "E"}  # fmt: skip
    assert held == {("nn", env, a): (3, e) for env in TRAINING
                    for a, e in (("Best rule of the fold", 5.0), ("ours", 3.0), ("never", 3.0))}  # fmt: skip


def test_the_tables_give_each_further_front_end_once_and_both_seed_sets_their_count(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import experiments.figures
    from experiments.common.learning import Learned

    monkeypatch.setattr(experiments.figures, "grouped_bars", lambda *_, **__: None)  # slow to draw
    exp = crossval(tmp_path, "replication.runs=2")
    envs = exp.environments

    def runs(association: str, seeds: range) -> list[dict]:
        columns = ("E", "trans_err", "rot_err", "ate", "E_unrecognised", "marker_returns", "markers_dropped")
        return [{"association": association, "environment": env, "approach": a, "seed": s, "failed": False,
                 **dict.fromkeys(columns, e + s % 2)}
                for env in envs for a, e in (("ours", 2.0), ("always", 3.0), ("never", 5.0))
                for s in seeds]  # fmt: skip

    learned = Learned(None, tmp_path / "learn" / "fold", 1.0, 4, 1, 0, "budget", False, "replace")
    folds = {env: learned.summary() for env in envs}
    exp.summarize(runs("nn", range(3)) + runs("jcbb", range(3)), folds, runs("nn", range(10, 12)), [], {})
    table = (tmp_path / "out" / "table.md").read_text()
    headings = [line for line in table.splitlines() if line.startswith("## E, association")]
    assert headings == ["## E, association NN (the paper's Table II)",
                        "## E, association JCBB (beyond the paper; 3 runs, the same policies)"]  # fmt: skip
    assert "Both sets together (5 seeds per approach and environment), mean E:" in table


def test_without_ours_no_fold_learns_and_the_first_approach_is_the_reference(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """No learner and no learning folder per fold, none of their episodes in the estimate; the tables test
    the first approach listed against each, and say once why nothing was learned."""
    import experiments.crossval as cv

    from .helpers import run_learning_nothing

    tiny = TINY.replace('["ours", "always", "never"]', '["always", "never"]').replace("runs = 3", "runs = 2")
    tiny = tiny.replace("[rule_search]\nruns = 2", "[rule_search]\nruns = 0")
    _, table, meta = run_learning_nothing(cv, Crossval, tiny, tmp_path, monkeypatch)
    assert meta["folds"] == {} and meta["reference"] == "always" and "not_learned" in meta
    why = "Nothing learned: 'ours' is not among evaluation.approaches"
    assert table.count(why) == 1 and "ours" not in table.replace(why, "").lower() and "held out:" not in table
    assert "Two-sided p-values of Always against each approach (Welch / paired by seed)" in table
    assert "| Always vs. |" in table and "Always against each, paired by seed over both sets" in table
    section = build_report(tmp_path).split("## Table II")[1].split("\n## ")[0]
    assert "Nothing learned here" in section and "| Environment | Approach | E |" in section
