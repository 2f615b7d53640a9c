from pathlib import Path

from experiments.common import parse_args
from experiments.run_all import parse_args as run_all_args


def test_quick_runs_default_to_their_own_results_folder() -> None:
    """A quick run must never add its runs to a full run's journal (the seeds overlap)."""
    assert parse_args("manhattan", "t", []).out == Path("results/manhattan")
    assert parse_args("manhattan", "t", ["--quick"]).out == Path("results/quick/manhattan")
    assert parse_args("manhattan", "t", ["--quick", "--out", "x"]).out == Path("x")
    assert run_all_args([]).out == Path("results")
    assert run_all_args(["--quick"]).out == Path("results/quick")
