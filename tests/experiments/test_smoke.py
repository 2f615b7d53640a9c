"""End to end: one driver (Manhattan) in a tiny configuration, its results folder, resuming, --force, and
the same numbers with one worker and with two."""

import csv
import json
import time
from pathlib import Path

import pytest

from experiments.common.experiment import main
from experiments.manhattan import Manhattan
from lmslam.report import build_report

TINY = """
environment = "manhattan"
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
seed = 7
gaps = [0.0, 3.0]
[paired_critic]
episodes = 2
[learn]
episodes = 4
seed = 9
"""

VOLATILE = {"wall_s"}  # the only column allowed to differ between identical runs


def run(tmp: Path, out: str, *extra: str) -> int:
    cfg = tmp / "tiny.toml"
    cfg.write_text(TINY)
    return main(Manhattan, ["--config", str(cfg), "--out", str(tmp / out), "--quiet", *extra])


def rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "runs.csv").open() as fh:
        return [{k: v for k, v in r.items() if k not in VOLATILE} for r in csv.DictReader(fh)]


@pytest.mark.slow
def test_manhattan_driver_end_to_end(tmp_path: Path) -> None:
    assert run(tmp_path, "a", "--workers", "1") == 0
    out = tmp_path / "a"
    for name in (
        "config.toml",
        "seeds.json",
        "versions.json",
        "runs.csv",
        "summary.csv",
        "table.md",
        "meta.json",
        "fig3.png",
        "fig3.pdf",
        "fig1.png",
        "fig1.pdf",
        "timing.json",
    ):
        assert (out / name).is_file(), name
    journal = rows(out)
    first = [r for r in journal if r["approach"] in ("ours", "always", "never")]
    assert len(first) == 9 + 6 + 6
    # the rule search: 6 rules (corridor, junction, any place x 2 gaps) and Equidistant on its 2 training
    # seeds, then the best rule on the 3 evaluation seeds and the 2 of the replication
    paired = [r for r in journal if r["approach"] == "paired"]
    search = [r for r in journal if r not in first and r not in paired]
    assert len(search) == 6 * 2 + 2 + 3 + 2 and {r["approach"] for r in search} == {"rule", "equidistant"}
    assert len(list((out / "learn").glob("*/policy.json"))) == 2  # ours, and the paired critic's
    meta = json.loads((out / "meta.json").read_text())
    # the replication's runs are journalled with the others but summarised apart, over their own seeds
    seeds = json.loads((out / "seeds.json").read_text())
    assert {int(r["seed"]) for r in first} == {*seeds["evaluation"], *seeds["replication"]}
    assert len(seeds["replication"]) == 2 and not set(seeds["replication"]) & set(seeds["evaluation"])
    again = [r for r in meta["replication"]["summary"] if r["metric"] == "E"]
    assert {r["approach"]: r["n"] for r in again} == {"ours": 2, "always": 2, "never": 2}
    assert {r["n"] for r in meta["replication"]["pooled"]} == {3 + 2}  # both sets, E only
    assert {r["approach"]: r["n_paired"] for r in meta["replication"]["pooled"]} == {
        "ours": 0, "always": 5, "never": 5
    }  # fmt: skip
    # the robust back end's runs repeat the first evaluation seeds, told apart by their episode config
    robust = meta["robust_backend"]
    assert robust["kernel"] == "cauchy" and robust["runs"] == 2
    assert {r["approach"]: r["n"] for r in robust["summary"] if r["metric"] == "E"} == {
        "ours": 2, "always": 2, "never": 2
    }  # fmt: skip
    fingerprints = {r["approach"]: set() for r in first}
    for r in first:
        fingerprints[r["approach"]].add(r["fingerprint"])
    assert all(len(f) == 2 for f in fingerprints.values())
    with (out / "summary.csv").open() as fh:
        assert {r["n"] for r in csv.DictReader(fh) if r["metric"] == "E"} == {"3"}
    table = (out / "table.md").read_text()
    assert "## Replication: the same policies on 2 further seeds (root 6, NN)" in table
    assert "Both sets together, paired by seed: " in table
    assert "p (paired) of ours against each: Always " in table
    assert "How far 5 paired seeds can see" in table
    power = next(line for line in table.splitlines() if line.startswith("How far 5 paired seeds"))
    assert power.count("Always ") == 1  # E's comparisons only, one per approach
    assert (
        "## With a robust back end: the same policies and seeds, cauchy feature factors "
        "(beyond the paper, NN)" in table
    )
    assert "Gaussian -> cauchy, the same seeds: Our approach E " in table
    assert meta["learning"]["episodes"] == 4 and meta["mode"] == "full"
    assert "| Our approach |" in (out / "table.md").read_text()
    # where the markers went: the meta's counts are the journal's
    gaussian = {r["fingerprint"] for r in first if int(r["seed"]) in seeds["replication"]}
    always = [
        r
        for r in first
        if r["approach"] == "always"
        and r["fingerprint"] in gaussian
        and int(r["seed"]) in seeds["evaluation"]
    ]
    assert len(always) == 3
    assert meta["place_shares"]["always"]["n"] == sum(int(r["markers_dropped"]) for r in always) > 0
    assert "never" not in meta["place_shares"]
    assert "## Where the markers go (NN)" in (out / "table.md").read_text()
    rule = meta["rule_search"]
    labels = [f"{w}, gap {g} m" for w in ("corridor", "junction", "any place") for g in (0, 3)]
    assert rule["runs"] == 2 and rule["rules"] == 6 and rule["best"] in labels
    trained = {r["approach"]: r["n"] for r in rule["training"]}
    assert trained == {**dict.fromkeys(labels, 2), "equidistant": 2}
    means = {r["approach"]: r["mean"] for r in rule["training"] if r["approach"] in labels}
    assert means[rule["best"]] == min(means.values())
    held = {r["approach"]: r["n"] for r in rule["held_out"] if r["metric"] == "E"}
    assert held == {rule["best_name"]: 3, "ours": 3, "always": 3, "never": 3}
    held_rows = [r for r in search if int(r["seed"]) in seeds["evaluation"] + seeds["replication"]]
    assert len(held_rows) == 5 and len({r["fingerprint"] for r in held_rows}) == 1  # the best rule only
    both = {r["approach"]: r["n"] for r in rule["both"]}
    assert both == {rule["best_name"]: 5, "ours": 5, "always": 5, "never": 5}
    assert "## Is it the learner? A direct search over rules" in table and f"| {rule['best_name']} |" in table
    # the paired critic: its learning counts the twins, its policy runs on both seed sets beside the others
    pc = meta["paired_critic"]
    assert pc["learning"]["episodes"] == 2 and pc["learning"]["twin_episodes"] > 0 and len(paired) == 5
    assert {r["approach"]: r["n"] for r in pc["held_out"] if r["metric"] == "E"} == {
        "paired": 3, "ours": 3, "always": 3, "never": 3
    }  # fmt: skip
    assert {r["approach"]: r["n"] for r in pc["both"]} == {"paired": 5, "ours": 5, "always": 5, "never": 5}
    assert "## Is it the critic's noise? The paired critic" in table and "| Ours, paired critic |" in table

    wall = json.loads((out / "timing.json").read_text())["wall_s"]
    assert meta["wall_s"] == pytest.approx(wall, abs=0.1) and wall > 0

    # a second run finds everything done: same journal, nothing recomputed, its time added
    stamp = (out / "runs.csv").stat().st_mtime_ns
    assert run(tmp_path, "a", "--workers", "1") == 0
    assert (out / "runs.csv").stat().st_mtime_ns == stamp
    assert json.loads((out / "timing.json").read_text())["wall_s"] > wall

    # same seeds, same numbers with two workers, and after --force
    assert run(tmp_path, "b", "--workers", "2") == 0
    key = lambda r: (r["approach"], r["seed"], r["fingerprint"])  # noqa: E731
    assert sorted(rows(tmp_path / "b"), key=key) == sorted(journal, key=key)
    t0 = time.perf_counter()
    assert run(tmp_path, "a", "--workers", "1", "--force") == 0
    forced = time.perf_counter() - t0
    assert sorted(rows(out), key=key) == sorted(journal, key=key)
    assert json.loads((out / "meta.json").read_text())["wall_s"] <= forced + 0.1  # --force: from zero

    root = tmp_path / "root"  # a results root holding only this experiment
    root.mkdir()
    (root / "manhattan").symlink_to(out)
    report = build_report(root)
    assert (
        "## Fig. 1 and Fig. 3" in report and "Not run" in report and "![Fig. 3](manhattan/fig3.png)" in report
    )
    assert "**Is it the learner?** (beyond the paper) A direct search over 6 rules" in report
    assert "**Is it the critic's noise?** (beyond the paper) The learner again with the paired" in report


def test_bad_config_key_is_one_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(tmp_path, "c", "--set", "evaluation.bogus=1") == 2
    err = capsys.readouterr().err
    assert "evaluation.bogus" in err and "Traceback" not in err
    assert run(tmp_path, "c", "--set", "replication.runs=-1") == 2
    assert "'replication.runs'" in capsys.readouterr().err
    assert run(tmp_path, "c", "--set", "robust_backend.runs=4") == 2  # more than the evaluation's 3 seeds
    assert "'robust_backend.runs': at most evaluation.runs (3)" in capsys.readouterr().err
    assert run(tmp_path, "c", "--set", "robust_backend.kernel='tukey'") == 2
    assert "'robust_backend.kernel'" in capsys.readouterr().err
    assert run(tmp_path, "c", "--set", "rule_search.gaps=[1.0, -2.0]") == 2
    assert "'rule_search.gaps'" in capsys.readouterr().err
    assert run(tmp_path, "c", "--set", "rule_search.seed=5") == 2  # the evaluation's root
    assert "'rule_search.seed'" in capsys.readouterr().err


def test_a_replication_on_the_evaluation_seeds_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run(tmp_path, "d", "--set", "replication.seed=5") == 2  # the evaluation's root
    err = capsys.readouterr().err
    assert "'replication.seed'" in err and "share 2 with evaluation.seed's" in err and "Traceback" not in err
    assert not (tmp_path / "d" / "learn").exists()  # refused before learning


def test_a_rule_search_on_the_replication_seeds_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The rule's held-out runs are compared with the replication's, seed by seed: a training seed among
    them would be one run counted in both."""
    assert run(tmp_path, "e", "--estimate", "--set", "rule_search.seed=6") == 2  # the replication's root
    err = capsys.readouterr().err
    assert "'rule_search.seed'" in err and "share 2 with" in err and "Traceback" not in err
