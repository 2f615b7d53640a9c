"""The session driver's own options: bad ones end it in one line before any experiment runs."""

from __future__ import annotations

import pytest

from experiments import run_all


@pytest.mark.parametrize("extra", [[], ["--estimate"]])
def test_zero_workers_is_one_line_and_exit_code_2(extra: list[str], tmp_path, capsys) -> None:
    """It was passed on to no driver (0 is falsy), so the estimate took it and a run raised a traceback."""
    args = ["--quick", "--only", "real_robot", "--workers", "0", "--out", str(tmp_path), *extra]
    assert run_all.main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "option '--workers': must be >= 1, got 0" in err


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
