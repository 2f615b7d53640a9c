"""The Victoria Park driver on the data set's first 600 poses: learning, the evaluation, its robust back end
(the same seeds again under a cauchy kernel, told apart by fingerprint) into table.md, meta.json and the
report, and the robust runs' config check."""

import csv
import json
from pathlib import Path

import pytest

from experiments.common.experiment import main
from experiments.victoria_park import VictoriaPark
from lmslam.report import build_report

TINY = """
dataset = "victoria-park"
[deployment]
markers = 2
decision_every_m = 20.0
poses = 600
[slam]
optimizer = "gauss-newton"
max_iterations = 2
[evaluation]
runs = 2
seed = 3
approaches = ["ours", "equidistant", "never"]
associations = ["nn"]
[robust_backend]
runs = 2
[learn]
seed = 5
episodes = 4
min_count = 2
[learn.policy.bins]
battery_edges = [50.0]
markers_edges = [3.0]
distance_edges = [20.0]
"""


def test_victoria_park_with_a_robust_back_end(tmp_path: Path) -> None:
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "victoria_park"
    args = ["--config", str(cfg), "--out", str(out), "--quiet", "--workers", "1"]
    assert main(VictoriaPark, args) == 0
    with (out / "runs.csv").open() as fh:
        runs = list(csv.DictReader(fh))
    # ours and Equidistant on 2 seeds, Never once (it cannot vary), each with both back ends
    assert len(runs) == 2 * (2 + 2 + 1) and len({r["fingerprint"] for r in runs}) == 6
    assert {r["association"] for r in runs} == {"nn"}
    meta = json.loads((out / "meta.json").read_text())
    rb = meta["robust_backend"]
    assert rb["kernel"] == "cauchy" and rb["runs"] == 2
    assert {r["approach"] for r in rb["summary"]} == {"ours", "equidistant", "never"}
    assert {r["n"] for r in rb["gaussian"] if r["metric"] == "E"} == {1, 2}
    with (out / "summary.csv").open() as fh:  # the Gaussian runs' only
        assert {int(r["n"]) for r in csv.DictReader(fh) if r["metric"] == "E"} == {1, 2}
    assert "## With a robust back end: the same policies and seeds, cauchy feature factors" in (
        out / "table.md"
    ).read_text()
    report = build_report(tmp_path)
    assert "**Robust back end** (beyond the paper): the same policies on the same 2 seeds" in report
    vp = report.split("## Fig. 5")[1]
    assert "experiments/robust_backend.py" not in vp and "With the robust back end: " in vp
    assert "the paper's ordering" in vp.split("With the robust back end: ")[1]
    assert main(VictoriaPark, args) == 0  # finished runs are not run again
    with (out / "runs.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == len(runs)


def test_more_robust_runs_than_evaluation_runs_is_one_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(VictoriaPark, ["--out", str(tmp_path / "x"), "--set", "robust_backend.runs=11", "--estimate"])
    err = capsys.readouterr().err
    assert code == 2 and "robust_backend.runs" in err and "Traceback" not in err


@pytest.mark.parametrize("approach", ["density", "uncertainty"])
def test_the_heuristics_that_need_a_map_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], approach: str
) -> None:
    change = f"evaluation.approaches=['never', '{approach}']"
    args = ["--out", str(tmp_path / "x"), "--estimate", "--set", change]
    assert main(VictoriaPark, args) == 2
    err = capsys.readouterr().err
    assert f"'evaluation.approaches': ['{approach}'] need a map" in err and "Traceback" not in err


def driver(tmp_path: Path, *changes: str) -> VictoriaPark:
    from experiments.common.cli import parse_args

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    sets = [x for change in changes for x in ("--set", change)]
    return VictoriaPark(parse_args("victoria_park", "t", ["--out", str(tmp_path / "vp"), "--config", str(cfg),
                                                          "--estimate", *sets]))  # fmt: skip


def test_the_odometry_is_calibrated_once_per_kernel_under_that_kernel(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A robust kernel down-weights what a heading model too tight disagrees with: its runs need the heading
    noise a replay under that kernel shows, not the Gaussian one's."""
    import importlib

    import lmslam.sim.replay_deployment

    replay = importlib.import_module("lmslam.slam.replay")  # lmslam.slam.replay is also a function's name
    calls = []

    def calibrate(data: object, model: object) -> tuple[float, float, float]:
        calls.append((model.robust_kernel, model.robust_scale))
        return (1.0, 1.0, 9.0 if model.robust_kernel == "none" else 14.0)

    monkeypatch.setattr(replay, "calibrate_odometry", calibrate)
    monkeypatch.setattr(lmslam.sim.replay_deployment, "dataset_slice", lambda name, poses: None)
    exp = driver(tmp_path)
    assert exp._slam("nn").odometry_noise_scale == (1.0, 1.0, 9.0)
    robust = exp._slam("jcbb", robust=True)
    assert robust.odometry_noise_scale == (1.0, 1.0, 14.0) and robust.robust_kernel == "cauchy"
    assert robust.association == "jcbb" and exp._slam("nn").association == "nn"
    assert calls == [("none", 1.0), ("cauchy", 1.0)]  # each once
    plain = driver(tmp_path, "calibrate_odometry=false")._slam("nn", robust=True)
    assert plain.odometry_noise_scale == (1.0, 1.0, 1.0) and len(calls) == 2  # as the data set states it


def test_the_other_front_ends_run_their_own_seeds_and_never_runs_once(tmp_path: Path) -> None:
    exp = driver(tmp_path, "calibrate_odometry=false", 'evaluation.associations=["nn", "jcbb"]',
                 "evaluation.variant_runs=1")  # fmt: skip
    # NN: ours and Equidistant 2 seeds, Never 1; JCBB: 1 seed each; the robust back end: as NN
    assert exp.plan().runs == (2 + 2 + 1) + (1 + 1 + 1) + (2 + 2 + 1)


def test_without_ours_fig_5_shows_the_first_approach_and_learns_nothing(tmp_path: Path, monkeypatch) -> None:
    """Fig. 5's middle panel and every test are of the first approach listed; nothing learned."""
    import experiments.victoria_park as vp

    from .helpers import run_learning_nothing

    config = TINY.replace('["ours", "equidistant", "never"]', '["equidistant", "never"]')
    out, table, meta = run_learning_nothing(vp, VictoriaPark, config, tmp_path, monkeypatch)
    assert meta["reference"] == "equidistant" and meta["learning"] == {} and (out / "fig5.png").is_file()
    why = "Nothing learned: 'ours' is not among evaluation.approaches, so every comparison is of Equidistant"
    assert table.count(why) == 1 and "Policy learned" not in table and "ours" not in table.replace(why, "")
    assert {r["approach"] for r in meta["robust_backend"]["summary"]} == {"equidistant", "never"}


def test_a_resume_with_nothing_to_do_replays_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The ground-truth replays (odometry calibration, reference run) and Fig. 5's runs are kept in the
    results folder: a resume replays none of them, says so in its estimate, and draws the same Fig. 5."""
    import importlib

    import experiments.victoria_park as vp
    import lmslam.sim.replay_deployment

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY.replace("[robust_backend]\nruns = 2", "[robust_backend]\nruns = 0"))
    out = tmp_path / "victoria_park"
    args = ["--config", str(cfg), "--out", str(out), "--quiet", "--workers", "1"]
    assert main(VictoriaPark, args) == 0
    first = {name: (out / name).read_bytes() for name in ("runs.csv", "summary.csv", "table.md", "fig5.png")}
    capsys.readouterr()

    def replayed(*_: object, **__: object) -> None:
        raise AssertionError("replayed on a resume with nothing to do")

    replay = importlib.import_module("lmslam.slam.replay")
    monkeypatch.setattr(replay, "calibrate_odometry", replayed)
    monkeypatch.setattr(lmslam.sim.replay_deployment, "reference_run", replayed)
    monkeypatch.setattr(vp, "reference_run", replayed, raising=False)
    monkeypatch.setattr(vp.ReplayTask, "__call__", replayed)
    assert main(VictoriaPark, args) == 0
    assert "estimate 0 s (0 of 5 evaluation runs to do)" in capsys.readouterr().out
    assert {name: (out / name).read_bytes() for name in first} == first
    (out / "fig5.png").unlink()
    assert main(VictoriaPark, [*args, "--force", "--estimate"]) == 0  # an estimate clears nothing
    assert (out / "replays").is_dir() and len(list((out / "replays").glob("*.npz"))) == 4


def test_fig_5_says_which_seed_its_middle_panel_shows_and_why() -> None:
    from experiments.victoria_park import figure5_title

    rows = [{"approach": a, "association": "nn", "seed": s, "failed": False, "E": e}
            for a, s, e in (("ours", 1, 5.0), ("ours", 2, 7.0), ("ours", 3, 9.0), ("never", 1, 10.0))]
    assert figure5_title("victoria-park", 2, "ours", rows, "nn") == (
        "Fig. 5: estimated landmarks and path, victoria-park, seed 2 (the run with the median gain of Our "
        "approach over Never, of 3 seeds)")
    assert figure5_title("victoria-park", None, "never", rows, "nn") == (
        "Fig. 5: estimated landmarks and path, victoria-park")


def test_the_shipped_configs_temperature_is_half_its_tolerance_as_the_defaults_are():
    """What its comment says of ``[learn.policy] tau``: the rule every learner here follows (PolicyConfig)."""
    from experiments.common.cli import CONFIG_DIR
    from lmslam.config import from_dict, read_toml
    from lmslam.learn.config import LearnConfig

    shipped = from_dict(LearnConfig, read_toml(CONFIG_DIR / "victoria_park.toml")["learn"])
    assert shipped.policy.tau == shipped.tolerance / 2
    assert LearnConfig().policy.tau == LearnConfig().tolerance / 2
