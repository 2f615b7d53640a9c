"""The marker-benefit experiment (beyond the paper): what a noise scale changes, its config errors, and one
tiny run end to end into its results folder and the report."""

import csv
import dataclasses
import json
from pathlib import Path

import pytest

from experiments.common import main
from experiments.marker_benefit import SCALED_SIGMAS, MarkerBenefit, MarkerBenefitConfig, scaled_noise
from lmslam.errors import ConfigError
from lmslam.report import build_report
from lmslam.sim.episode import EpisodeConfig

TINY = """
environment = "manhattan"
noise_scales = [0.5, 2.0]
[episode.sim.battery]
capacity_m = 12.0
[evaluation]
runs = 2
seed = 5
approaches = ["always", "never"]
associations = ["nn"]
"""


def test_a_noise_scale_multiplies_every_motion_sigma_and_nothing_else() -> None:
    base = EpisodeConfig()
    scaled = scaled_noise(base, 3.0)
    for name in ("along", "across", "along_per_rad", "rot_per_m", "rot_per_rad", "floor_xy", "floor_theta"):
        factor = 3.0 if name in SCALED_SIGMAS else 1.0
        assert getattr(scaled.sim.motion, name) == pytest.approx(factor * getattr(base.sim.motion, name))
    assert dataclasses.replace(scaled, sim=base.sim) == base  # the rest of the episode is untouched


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"noise_scales": (1.0, -2.0)}, "noise_scales"),
        ({"noise_scales": ()}, "noise_scales"),
    ],
)
def test_bad_noise_scales_are_one_clear_error(changes: dict, key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        MarkerBenefitConfig(**changes)


def test_bad_approaches_are_one_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for approaches, why in ((["ours", "never"], "learns nothing"), (["always"], "needs 'never'")):
        code = main(
            MarkerBenefit, ["--out", str(tmp_path / "x"), "--set", f"evaluation.approaches={approaches}"]
        )
        err = capsys.readouterr().err
        assert code == 2 and "evaluation.approaches" in err and why in err and "Traceback" not in err


def test_marker_benefit_end_to_end(tmp_path: Path) -> None:
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "marker_benefit"
    assert main(MarkerBenefit, ["--config", str(cfg), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    for name in (
        "config.toml",
        "seeds.json",
        "runs.csv",
        "summary.csv",
        "table.md",
        "meta.json",
        "benefit.png",
    ):
        assert (out / name).is_file(), name
    with (out / "runs.csv").open() as fh:
        runs = list(csv.DictReader(fh))
    assert len(runs) == 8 and {float(r["noise_scale"]) for r in runs} == {0.5, 2.0}
    # the same seeds at both scales, and more odometry noise gives Never larger pose errors
    assert {r["seed"] for r in runs if r["noise_scale"] == "0.5"} == {
        r["seed"] for r in runs if r["noise_scale"] == "2.0"
    }
    never = {float(r["noise_scale"]): 0.0 for r in runs}
    for r in runs:
        if r["approach"] == "never":
            never[float(r["noise_scale"])] += float(r["trans_err"])
    assert never[2.0] > never[0.5]
    assert json.loads((out / "meta.json").read_text())["noise_scales"] == [0.5, 2.0]
    table = (out / "table.md").read_text()
    assert "| Always |" in table and "noise x2" in table
    report = build_report(tmp_path)
    assert "## Beyond the paper: how much markers can gain at all" in report
    assert "![Marker benefit](marker_benefit/benefit.png)" in report
