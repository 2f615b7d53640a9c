"""The Density tuner: it writes the grid point with the lowest mean E, records the numbers revision, and
tuning some scenarios keeps the file's other tables, but only from a file tuned on the current model."""

from __future__ import annotations

from concurrent.futures import Executor, Future
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from experiments import tune_density
from lmslam.config import read_toml, to_dict
from lmslam.errors import LmslamError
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
    err = capsys.readouterr().err
    assert err.startswith("python -m experiments.tune_density: error: ") and "no-such-map" in err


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
    err = capsys.readouterr().err
    said = f"python -m experiments.tune_density: error: argument --out: {tmp_path} is a folder"
    assert stop.value.code == 2 and said in err


def test_the_shipped_values_were_tuned_on_the_current_model() -> None:
    """A change that bumps NUMBERS_REVISION must re-tune Density (python -m experiments.tune_density), as
    the paper tuned it for the system it ran."""
    from lmslam.paths import repo_data

    assert tuned_revision(repo_data() / "density_tuned.toml") == NUMBERS_REVISION


def test_the_grid_is_every_combination_in_order() -> None:
    points = tune_density.grid_points()
    assert len(points) == 4 * 3 * 2 == len({tuple(to_dict(p).items()) for p in points})
    first = DensityParams(obstacle_threshold=0.1, marker_bandwidth=2.0, marker_threshold=0.2)
    assert points[0] == replace(DensityParams(), **to_dict(first))
    def values(p: DensityParams) -> tuple[float, float, float]:
        return p.obstacle_threshold, p.marker_bandwidth, p.marker_threshold

    assert values(points[1]) == (0.1, 2.0, 0.6) and values(points[-1]) == (0.45, 8.0, 0.6)


def test_each_scenario_gets_its_lowest_mean_e_and_default_the_best_relative_one(
    two_points: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Relative to each scenario's best, 0.1 is best on average (1.09 vs 2); in absolute E, 0.45 would."""
    means = {"manhattan": np.array([1.0, 3.0]), "manhattan-2": np.array([20.0, 17.0])}
    monkeypatch.setattr(tune_density, "tune", lambda executor, names, runs: {s: means[s] for s in names})
    out = tmp_path / "tuned.toml"
    args = ["--scenarios", "manhattan,manhattan-2", "--runs", "1", "--workers", "1", "--out", str(out)]
    assert tune_density.main(args) == 0
    assert load_tuned("manhattan", out).obstacle_threshold == 0.1
    assert load_tuned("manhattan-2", out).obstacle_threshold == 0.45
    assert load_tuned("elsewhere", out).obstacle_threshold == 0.1  # [default]


def test_tuning_every_scenario_needs_no_current_file(tmp_path: Path) -> None:
    out = tmp_path / "tuned.toml"
    out.write_text(OTHER)  # of no revision: nothing of it is kept, and that is no error
    assert tune_density.kept_tables(out, [*tune_density.SCENARIOS, "office"]) == {}
    assert tune_density.kept_tables(out, list(tune_density.SCENARIOS)) == {}


class Inline(Executor):
    def submit(self, fn, /, *args, **kwargs) -> Future:  # type: ignore[override]
        done: Future = Future()
        done.set_result(fn(*args, **kwargs))
        return done


def test_tune_averages_each_point_over_the_seeds_it_did_not_fail(
    two_points: None, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from lmslam.sim.episode import run_seeds

    seeds = list(run_seeds(tune_density.TUNING_SEED, 3))
    e = {0.1: [1.0, 2.0, 3.0], 0.45: [np.nan, 4.0, 6.0]}

    def episode_e(scenario: str, params: DensityParams, seed: int) -> float:
        return np.nan if scenario == "failing" else e[params.obstacle_threshold][seeds.index(seed)]

    monkeypatch.setattr(tune_density, "episode_e", episode_e)
    means = tune_density.tune(Inline(), ["manhattan"], 3)
    np.testing.assert_allclose(means["manhattan"], [2.0, 5.0])
    assert "manhattan    best E   2.00" in capsys.readouterr().out
    with pytest.raises(LmslamError, match="every tuning episode of failing failed"):
        tune_density.tune(Inline(), ["manhattan", "failing"], 3)


def test_every_option_says_what_it_takes_and_its_default(capsys) -> None:
    """--help is the reference for the options usage.md names (--scenarios, --runs, --out)."""
    import re

    with pytest.raises(SystemExit):
        tune_density.main(["--help"])
    options = " ".join(capsys.readouterr().out.split("options:")[1].split())
    helps = dict(re.findall(r"(--\w+) [A-Z]+ (.*?)(?= --\w+ [A-Z]+ |$)", options))
    for option, default in (("--scenarios", ",".join(tune_density.SCENARIOS)), ("--runs", "30"),
                            ("--out", f"data/{tune_density.TUNED_FILE}")):  # fmt: skip
        assert f"(default {default}" in helps[option], (option, helps)
