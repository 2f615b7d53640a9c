"""The Table I analog driver on a tiny budget: learning, ours against Never, and the robust back end's runs
of the same seeds (told apart by fingerprint) into table.md, meta.json and the report."""

import csv
import json
from pathlib import Path

from experiments.common.environments import real_maps_available
from experiments.common.experiment import main
from experiments.real_robot import RealRobot
from lmslam.policy.tabular import SoftmaxPolicy
from lmslam.report import build_report
from lmslam.sim.config import Detector

TINY = """
n_features = 70
[episode.sim.detector]
radius = 0.9
range_sigma = 0.3
[episode.sim.battery]
capacity_m = 20.0
[evaluation]
runs = 2
seed = 3
approaches = ["ours", "never"]
associations = ["nn"]
[robust_backend]
runs = 2
[learn]
seed = 4
episodes = 8
min_count = 2
"""


def test_real_robot_with_a_robust_back_end(tmp_path: Path) -> None:
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "real_robot"
    assert main(RealRobot, ["--config", str(cfg), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    with (out / "runs.csv").open() as fh:
        runs = list(csv.DictReader(fh))
    assert len(runs) == 2 * 2 * 2 and len({r["fingerprint"] for r in runs}) == 4  # two back ends
    rb = json.loads((out / "meta.json").read_text())["robust_backend"]
    assert rb["runs"] == 2 and {r["approach"] for r in rb["summary"]} == {"ours", "never"}
    assert len(rb["fingerprints"]) == 2 and set(rb["fingerprints"]) < {r["fingerprint"] for r in runs}
    used = json.loads((out / "meta.json").read_text())["runs_used"]["fingerprints"]
    gaussian = [r for r in runs if r["fingerprint"] not in rb["fingerprints"]]  # told apart by these alone
    assert len(gaussian) == 4 and set(used) == {r["fingerprint"] for r in runs}
    with (out / "summary.csv").open() as fh:  # the Gaussian runs' only
        assert {int(r["n"]) for r in csv.DictReader(fh) if r["metric"] == "E"} == {2}
    table = (out / "table.md").read_text()
    assert "## With a robust back end" in table
    # what the simulated RFID reader was, and the map it ran in, as meta.json and the table say
    meta = json.loads((out / "meta.json").read_text())
    assert meta["detector"] == {"radius": 0.9, "range_sigma": 0.3, "bearing_sigma": Detector().bearing_sigma}
    assert meta["n_features"] == 70 and meta["real_maps"] == real_maps_available()
    assert ("procedural office building" in table) == (not real_maps_available())
    # the policy was learned with the evaluation's 70 features, not the map's default
    learned = SoftmaxPolicy.load(next((out / "learn").glob("*/policy.json")))
    assert learned.metadata["config"]["n_features"] == 70
    table1 = build_report(tmp_path).split("## Table I analog")[1]
    assert "**Robust back end** (beyond the paper): the same policies on the same 2 seeds" in table1


def test_the_estimate_notes_the_procedural_stand_in_only_without_the_real_maps(tmp_path: Path) -> None:
    from experiments.common.cli import parse_args

    plan = RealRobot(parse_args("real_robot", "t", ["--out", str(tmp_path / "rr"), "--estimate"])).plan()
    assert any("real maps not found" in note for note in plan.notes) == (not real_maps_available())


def test_without_ours_table_i_compares_the_first_approach_with_the_others(tmp_path, monkeypatch) -> None:
    """Ours is all Table I is about, but the same runs of other approaches are natural to compare: nothing
    learned, the first approach listed the reference of every test."""
    import experiments.real_robot as rr

    from .helpers import run_learning_nothing

    config = TINY.replace('["ours", "never"]', '["always", "never"]')
    _, table, meta = run_learning_nothing(rr, RealRobot, config, tmp_path, monkeypatch)
    assert ("2 runs (full run). Nothing learned: 'ours' is not among evaluation.approaches, so every "
            "comparison is of Always against each.") in table  # fmt: skip
    assert "| Always | " in table and "Our approach" not in table and "learned in" not in table
    assert meta["reference"] == "always" and meta["learning"] == {}
    assert {r["approach"] for r in meta["robust_backend"]["summary"]} == {"always", "never"}
    assert "Nothing learned here" in build_report(tmp_path).split("## Table I analog")[1]
