"""The Density tuner: it writes the grid point with the lowest mean E, records the numbers revision, and
tuning some scenarios keeps the file's other tables, but only from a file tuned on the current model."""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments import tune_density
from lmslam.config import read_toml
from lmslam.policy.density import DensityParams, load_tuned, tuned_revision
from lmslam.results import NUMBERS_REVISION

OTHER = "[default]\nmarker_threshold = 0.9\n\n[office]\nobstacle_threshold = 0.1\n"


@pytest.fixture
def two_points(monkeypatch: pytest.MonkeyPatch) -> None:
    """A two-point grid, so that a tuning run takes seconds."""
    monkeypatch.setattr(tune_density, "GRID", {"obstacle_threshold": (0.1, 0.45)})


def test_tuning_one_scenario_keeps_the_other_tables(two_points: None, tmp_path: Path, capsys) -> None:
    out = tmp_path / "tuned.toml"
    out.write_text(f"numbers_revision = {NUMBERS_REVISION}\n{OTHER}")
    args = ["--scenarios", "manhattan-2", "--runs", "2", "--workers", "1", "--out", str(out)]
    assert tune_density.main(args) == 0
    assert "manhattan-2 " in capsys.readouterr().out  # its best point and E
    assert tuned_revision(out) == NUMBERS_REVISION
    assert load_tuned("office", out) == DensityParams(obstacle_threshold=0.1)  # kept
    assert load_tuned("elsewhere", out) == DensityParams(marker_threshold=0.9)  # [default] kept
    assert load_tuned("manhattan-2", out).obstacle_threshold in (0.1, 0.45)
    assert set(read_toml(out)) == {"numbers_revision", "default", "office", "manhattan-2"}


def test_a_file_tuned_on_another_model_is_not_merged(two_points: None, tmp_path: Path, capsys) -> None:
    out = tmp_path / "tuned.toml"
    out.write_text(OTHER)  # from before the revision was recorded
    args = ["--scenarios", "manhattan-2", "--runs", "1", "--workers", "1", "--out", str(out)]
    assert tune_density.main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{out}:numbers_revision" in err and "leave out --scenarios" in err
    assert out.read_text() == OTHER  # untouched
    assert tune_density.main(["--scenarios", "no-such-map", "--out", str(out)]) == 2
    assert "no-such-map" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("option", "message"),
    [(["--runs", "0"], "option '--runs': must be >= 1"), (["--scenarios", ""], "option '--scenarios'")],
)
def test_bad_options_fail_in_one_line_before_any_episode(option, message, tmp_path: Path, capsys) -> None:
    out = tmp_path / "tuned.toml"
    args = ["--scenarios", "manhattan-2", *option, "--workers", "1", "--out", str(out)]
    assert tune_density.main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and not out.exists()


def test_an_out_that_cannot_be_written_fails_before_the_grid_search(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as stop:  # argparse's usage error
        tune_density.main(["--scenarios", "manhattan-2", "--out", str(tmp_path)])
    assert stop.value.code == 2 and f"{tmp_path} is a folder" in capsys.readouterr().err


def test_the_shipped_values_were_tuned_on_the_current_model() -> None:
    """A change that bumps NUMBERS_REVISION must re-tune Density (python -m experiments.tune_density), as
    the paper tuned it for the system it ran."""
    from lmslam.paths import repo_data

    assert tuned_revision(repo_data() / "density_tuned.toml") == NUMBERS_REVISION
