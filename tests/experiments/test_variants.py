"""The sweeps beyond the paper (robust back end, place recognition): config errors, and one tiny run each
end to end into its results folder and the report."""

import csv
import json
from pathlib import Path

import pytest

from experiments.aliasing import Aliasing
from experiments.common.experiment import main
from experiments.place_recognition import COLUMN, PlaceRecognition
from experiments.robust_backend import RobustBackend
from lmslam.report import build_report

TINY = """
environments = ["{environment}"]
environments_real = []
environments_procedural = []
{variants}
[episode.sim.battery]
capacity_m = {capacity}
[evaluation]
runs = 2
seed = 5
approaches = ["always", "never"]
associations = ["nn"]
"""


@pytest.mark.parametrize(
    ("driver", "change", "key", "why"),
    [
        (RobustBackend, 'kernels=["none"]', "'kernels'", "at least 2 values, each once"),
        (RobustBackend, 'kernels=["none", "tukey"]', "'kernels'", "tukey"),
        (RobustBackend, "robust_scale=0", "'robust_scale'", "> 0"),
        (RobustBackend, 'evaluation.approaches=["always"]', "evaluation.approaches", "needs 'never'"),
        (PlaceRecognition, "probabilities=[0.1, 0.1]", "'probabilities'", "at least 2 values, each once"),
        (PlaceRecognition, "probabilities=[0, 1.5]", "'probabilities'", "[0, 1]"),
        (PlaceRecognition, 'evaluation.approaches=["ours"]', "evaluation.approaches", "learns nothing"),
        (PlaceRecognition, "episode.sim.loop_closures.radius_m=0", "loop_closures.radius_m", "> 0"),
        # what the variants set cannot also be set for all of them
        (PlaceRecognition, "episode.sim.loop_closures.probability=0.3",
         "episode.sim.loop_closures.probability", "set by 'probabilities'"),
        (RobustBackend, "episode.slam.robust_kernel='huber'", "episode.slam.robust_kernel",
         "set by 'kernels'"),
        (RobustBackend, "episode.slam.robust_scale=2.0", "episode.slam.robust_scale",
         "set by 'robust_scale'"),
        (Aliasing, "false_probabilities=[2.0]", "'false_probabilities'", "[0, 1]"),
        (Aliasing, "false_probabilities=[0.01, 0.0100000001]", "'false_probabilities'",
         "each once (as printed)"),
        (Aliasing, "probability=0", "'false_probabilities'", "needs loop_closures.probability > 0"),
        (Aliasing, 'kernels=["none", "none"]', "'kernels'", "one or more values, each once"),
        (Aliasing, "episode.sim.loop_closures.probability=0.2",
         "episode.sim.loop_closures.probability", "set by 'probability'"),
    ],
)
def test_bad_settings_are_one_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], driver: type, change: str, key: str, why: str
) -> None:
    code = main(driver, ["--out", str(tmp_path / "x"), "--estimate", "--set", change])  # missed: no run
    err = capsys.readouterr().err
    assert code == 2 and key in err and why in err and "Traceback" not in err


def run_tiny(
    tmp_path: Path, driver: type, variants: str, environment: str = "manhattan", capacity: float = 12.0
) -> tuple[list[dict], dict, str, str]:
    """The runs, meta.json, table.md and the report of a tiny run of ``driver``."""
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY.format(variants=variants, environment=environment, capacity=capacity))
    out = tmp_path / driver.name
    assert main(driver, ["--config", str(cfg), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    with (out / "runs.csv").open() as fh:
        runs = list(csv.DictReader(fh))
    meta = json.loads((out / "meta.json").read_text())
    return runs, meta, (out / "table.md").read_text(), build_report(tmp_path)


def same_seeds_other_numbers(runs: list[dict], column: str, values: tuple[str, str]) -> None:
    """The same seeds under both variants, and different fingerprints: the variant decides the numbers."""
    assert len(runs) == 8 and {r[column] for r in runs} == set(values)
    by = {v: {r["seed"] for r in runs if r[column] == v} for v in values}
    assert by[values[0]] == by[values[1]]
    assert len({r["fingerprint"] for r in runs if r["approach"] == "never"}) == 2


def test_robust_backend_end_to_end(tmp_path: Path) -> None:
    runs, meta, table, report = run_tiny(tmp_path, RobustBackend, 'kernels = ["none", "cauchy"]')
    same_seeds_other_numbers(runs, "robust_kernel", ("none", "cauchy"))
    assert "loop_closures" not in runs[0]  # an optional column only the place-recognition driver keeps
    assert meta["kernels"] == meta["variants"] == ["none", "cauchy"] and meta["environments"] == ["manhattan"]
    assert "## Manhattan" in table and "| Always |" in table and "E, cauchy (÷ Never, p)" in table
    assert "## Beyond the paper: what markers gain with a robust back end" in report
    assert "| Approach | Manhattan, none | Manhattan, cauchy |" in report


def test_place_recognition_end_to_end(tmp_path: Path) -> None:
    # a route of 20 m through the office rooms comes back to places it passed 10 m before
    variants = "probabilities = [0.0, 1.0]\n[episode.sim.loop_closures]\nradius_m = 1.5"
    runs, meta, table, report = run_tiny(tmp_path, PlaceRecognition, variants, "office-6", 20.0)
    same_seeds_other_numbers(runs, COLUMN, ("0.0", "1.0"))
    assert meta["variant_labels"] == ["P = 0", "P = 1"] and "Back within 1.5 m" in meta["variant_description"]
    # no place recognition finds nothing; certain recognition finds some on a route that comes back, the same
    # for every approach (the route does not depend on the decisions)
    none, every = meta["per_episode"]["loop closures"]["office-6"]
    assert none == 0 and every > 0
    found = {(r["approach"], r["seed"]): int(r["loop_closures"]) for r in runs if r[COLUMN] == "1.0"}
    assert {found["always", s] for _, s in found} == {found["never", s] for _, s in found}
    assert sum(found.values()) / len(found) == pytest.approx(every, abs=0.005)  # meta rounds to 2 places
    assert "E, P = 1 (÷ Never, p)" in table
    assert f"Loop closures per episode: P = 0: 0.0; P = 1: {every:.1f}." in table
    assert "## Beyond the paper: what markers gain on a robot with place recognition" in report
    assert f"| Loop closures per episode | 0.0 | {every:.1f} |" in report


def test_aliasing_needs_two_variants(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--out", str(tmp_path / "x"), "--estimate", "--set", "false_probabilities=[0.0]",
            "--set", 'kernels=["none"]']  # fmt: skip
    assert main(Aliasing, argv) == 2
    assert "'false_probabilities': with the kernels, name at least two variants" in capsys.readouterr().err


def test_aliasing_end_to_end(tmp_path: Path) -> None:
    variants = 'probability = 0.1\nfalse_probabilities = [0.0, 0.5]\nkernels = ["cauchy"]'
    runs, meta, table, report = run_tiny(tmp_path, Aliasing, variants, "office-6", 20.0)
    same_seeds_other_numbers(runs, "aliasing", ("false 0, cauchy", "false 0.5, cauchy"))
    false = meta["per_episode"]["false loop closures"]["office-6"]
    assert false[0] == 0 < false[1] <= meta["per_episode"]["loop closures"]["office-6"][1]
    assert all(int(r["false_loop_closures"]) <= int(r["loop_closures"]) for r in runs)
    assert "False loop closures per episode: false 0, cauchy: 0.0;" in table
    assert "## Beyond the paper: what markers gain when place recognition aliases" in report
    assert "![Aliasing, office-6](aliasing/bars-office-6.png)" in report


def test_the_aliasing_bars_name_each_variant_in_words(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """The tables' "false 0.01, none" is shorthand; the figure's axis says what it means."""
    import experiments.figures
    from experiments.aliasing import variant_tick
    from experiments.common.cli import parse_args

    assert variant_tick(0.01, "none") == "false loops\n0.01 per step\nGaussian back end"
    assert variant_tick(0.0, "cauchy") == "no false loops\n\nCauchy kernel"  # the lines align across bars
    calls: list[dict] = []
    monkeypatch.setattr(experiments.figures, "grouped_bars", lambda *a, **kw: calls.append(kw))
    exp = Aliasing(parse_args("aliasing", "t", ["--out", str(tmp_path / "x"), "--estimate"]))
    labels = ["false 0, none", "false 0.01, none", "false 0, cauchy", "false 0.01, cauchy"]
    exp.draw([], {"environments": ["manhattan"], "variant_labels": labels})
    (kw,) = calls
    assert kw["ticks"] == [variant_tick(0.0, "none"), variant_tick(0.01, "none"), variant_tick(0.0, "cauchy"),
                           variant_tick(0.01, "cauchy")]  # fmt: skip
    assert "back end" in kw["xlabel"]


@pytest.mark.parametrize("driver", [RobustBackend, Aliasing])
def test_every_variant_runs_its_kernel_at_the_configured_scale(tmp_path: Path, driver: type) -> None:
    from experiments.common.cli import parse_args

    args = ["--out", str(tmp_path / "x"), "--estimate", "--set", "robust_scale=2.5"]
    exp = driver(parse_args(driver.name, "t", args))
    scales = [overrides["slam.robust_scale"] for _, overrides in exp.variants().values()]
    assert len(scales) >= 2 and set(scales) == {2.5}
    if driver is RobustBackend:  # meta.json says at which scale
        assert exp.extra_meta([]) == {"kernels": list(exp.config.kernels), "robust_scale": 2.5}
