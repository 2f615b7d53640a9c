"""The Table I analog driver on a tiny budget: learning, ours against Never, and the robust back end's runs
of the same seeds (told apart by fingerprint) into table.md, meta.json and the report."""

import csv
import json
from pathlib import Path

from experiments.common.experiment import main
from experiments.real_robot import RealRobot
from lmslam.report import build_report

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
    with (out / "summary.csv").open() as fh:  # the Gaussian runs' only
        assert {int(r["n"]) for r in csv.DictReader(fh) if r["metric"] == "E"} == {2}
    assert "## With a robust back end" in (out / "table.md").read_text()
    table1 = build_report(tmp_path).split("## Table I analog")[1]
    assert "**Robust back end** (beyond the paper): the same policies on the same 2 seeds" in table1
