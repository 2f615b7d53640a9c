"""The robust-back-end experiment (beyond the paper): config errors, and one tiny run end to end into its
results folder and the report."""

import csv
import json
from pathlib import Path

import pytest

from experiments.common.experiment import main
from experiments.robust_backend import RobustBackend
from lmslam.report import build_report

TINY = """
environments = ["manhattan"]
environments_real = []
environments_procedural = []
kernels = ["none", "cauchy"]
[episode.sim.battery]
capacity_m = 12.0
[evaluation]
runs = 2
seed = 5
approaches = ["always", "never"]
associations = ["nn"]
"""


@pytest.mark.parametrize(
    ("change", "key", "why"),
    [
        ('kernels=["none"]', "'kernels'", "at least two"),
        ('kernels=["none", "tukey"]', "'kernels'", "tukey"),
        ("robust_scale=0", "'robust_scale'", "> 0"),
        ('evaluation.approaches=["always"]', "evaluation.approaches", "needs 'never'"),
    ],
)
def test_bad_settings_are_one_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], change: str, key: str, why: str
) -> None:
    code = main(RobustBackend, ["--out", str(tmp_path / "x"), "--set", change])
    err = capsys.readouterr().err
    assert code == 2 and key in err and why in err and "Traceback" not in err


def test_robust_backend_end_to_end(tmp_path: Path) -> None:
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "robust_backend"
    assert main(RobustBackend, ["--config", str(cfg), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    with (out / "runs.csv").open() as fh:
        runs = list(csv.DictReader(fh))
    assert len(runs) == 8 and {r["robust_kernel"] for r in runs} == {"none", "cauchy"}
    # the same seeds with both kernels, and different fingerprints: the kernel decides the numbers
    by = {k: {r["seed"] for r in runs if r["robust_kernel"] == k} for k in ("none", "cauchy")}
    assert by["none"] == by["cauchy"]
    assert len({r["fingerprint"] for r in runs if r["approach"] == "never"}) == 2
    meta = json.loads((out / "meta.json").read_text())
    assert meta["kernels"] == ["none", "cauchy"] and meta["environments"] == ["manhattan"]
    table = (out / "table.md").read_text()
    assert "## Manhattan" in table and "| Always |" in table and "E, cauchy (÷ Never, p)" in table
    report = build_report(tmp_path)
    assert "## Beyond the paper: what markers gain with a robust back end" in report
    assert "| Approach | Manhattan, none | Manhattan, cauchy |" in report
