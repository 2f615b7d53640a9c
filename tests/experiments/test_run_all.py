"""The session driver's own options: bad ones end it in one line before any experiment runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from experiments import run_all
from experiments.common.cli import QUICK_RESULTS_DIR, RESULTS_DIR
from lmslam import report
from lmslam.errors import Terminated


@pytest.mark.parametrize("extra", [[], ["--estimate"]])
def test_zero_workers_is_one_line_and_exit_code_2(extra: list[str], tmp_path, capsys) -> None:
    """It was passed on to no driver (0 is falsy), so the estimate took it and a run raised a traceback."""
    args = ["--quick", "--only", "real_robot", "--workers", "0", "--out", str(tmp_path), *extra]
    assert run_all.main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "option '--workers': must be >= 1, got 0" in err
    assert err.startswith("python -m experiments.run_all: error: ")  # as argparse names the command


def test_an_estimate_of_all_changes_nothing_on_disk_not_even_with_force(tmp_path, capsys) -> None:
    """The drivers it makes are estimates too: with --force they had cleared what they were to count."""
    journal = tmp_path / "real_robot" / "runs.csv"
    journal.parent.mkdir()
    journal.write_text("approach,seed\n")
    args = ["--only", "real_robot,robust_backend", "--force", "--estimate", "--out", str(tmp_path)]
    assert run_all.main(args) == 0
    assert journal.read_text() == "approach,seed\n"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["real_robot", "runs.csv"]
    assert "[all] estimate" in capsys.readouterr().out


def test_the_results_root_defaults_by_mode() -> None:
    assert run_all.parse_args([]).out == RESULTS_DIR
    assert run_all.parse_args(["--quick"]).out == QUICK_RESULTS_DIR
    assert run_all.parse_args(["--quick", "--out", "elsewhere"]).out == Path("elsewhere")


@pytest.mark.parametrize(("only", "why"), [("real_robot2", "names no experiment: 'real_robot2'"),
                                          ("real", "names no experiment: 'real'"), (",", "names none"),
                                          ("real_robot,fig-1", "names no experiment: 'fig-1'")])  # fmt: skip
def test_only_takes_whole_names(only: str, why: str, tmp_path, capsys) -> None:
    """A name it does not know is refused also beside one it does (``fig-1`` is a make target, not a name:
    it ran real_robot alone)."""
    assert run_all.main(["--only", only, "--estimate", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--only {why} (the experiments: manhattan, real_robot" in err
    assert err.startswith("python -m experiments.run_all: error: ")


@pytest.fixture
def no_report(monkeypatch: pytest.MonkeyPatch) -> list[Path]:
    """``write_report`` recording the roots it was called for, writing nothing."""
    roots: list[Path] = []
    def write_report(root, options=()) -> Path:
        roots.append(Path(root))
        return Path(root) / "REPORT.md"

    monkeypatch.setattr(report, "write_report", write_report)
    return roots


def test_experiments_run_in_their_order_and_only_all_of_them_record_the_timing(
    no_report: list[Path], tmp_path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    ran: list = []

    def run(experiments, workers, estimate_only=False) -> int:
        ran.append([(e.name, e.mode) for e in experiments])
        return 0

    monkeypatch.setattr(run_all, "run_experiments", run)
    assert run_all.main(["--quick", "--only", "real_robot,manhattan", "--out", str(tmp_path)]) == 0
    assert ran == [[("manhattan", "quick"), ("real_robot", "quick")]]  # not in the order of --only
    assert no_report == [tmp_path] and not (tmp_path / "timing.json").exists()
    assert run_all.main(["--quick", "--workers", "1", "--out", str(tmp_path / "all")]) == 0
    assert [name for name, _ in ran[1]] == [e.name for e in run_all.EXPERIMENTS]
    timing = json.loads((tmp_path / "all" / "timing.json").read_text())
    assert (timing["mode"], timing["workers"]) == ("quick", 1)
    assert "[all]" in capsys.readouterr().out


def test_a_session_ended_by_sigterm_writes_no_report(
    no_report: list[Path], tmp_path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    def terminated(experiments, workers, estimate_only=False) -> int:
        raise Terminated()

    monkeypatch.setattr(run_all, "run_experiments", terminated)
    assert run_all.main(["--quick", "--only", "real_robot", "--out", str(tmp_path)]) == 143
    assert no_report == [] and not (tmp_path / "timing.json").exists()
    assert "terminated" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "runs", "options"),
    [
        ([], "`make table-2` runs it", ""),
        (["--quick"], "--only crossval --quick` runs it", " --quick"),
        (["--out", "resall"], "--only crossval --out resall` runs it", " --out resall"),
        (["--quick", "--out", "r a"], "--only crossval --quick --out 'r a'` runs it", " --quick --out 'r a'"),
        (["--quick", "--out", "results/quick"], "--only crossval --quick` runs it", " --quick"),  # default
    ],
)
def test_the_reports_hints_for_experiments_not_run_carry_the_results_root(
    tmp_path, monkeypatch: pytest.MonkeyPatch, argv, runs, options
) -> None:
    """Without the --out given, the hints would run or estimate the experiment in results/ instead."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(run_all, "run_experiments", lambda experiments, workers, estimate_only=False: 0)
    assert run_all.main(["--only", "real_robot", "--quiet", *argv]) == 0
    root = run_all.parse_args(argv).out
    hint = (root / "REPORT.md").read_text().split("## Table II")[1].split("\n## ")[0]
    assert f"Not run here (no summary in {root / 'crossval'}): `" in hint
    assert runs in hint
    assert f"`.venv/bin/python -m experiments.run_all --only crossval{options} --estimate` says how" in hint
