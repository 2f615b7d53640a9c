"""The marker-benefit experiment (beyond the paper): what a noise scale changes, its config errors, and one
tiny run end to end into its results folder and the report."""

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from experiments.common.environments import real_maps_available
from experiments.common.experiment import main
from experiments.common.runs import PLACE_KEYS
from experiments.marker_benefit import (
    PLAIN_METRICS,
    SCALED_SIGMAS,
    Headroom,
    MarkerBenefit,
    MarkerBenefitConfig,
    gain_by_returns,
    gain_table,
    headroom_stats,
    passes_stats,
    plain_rule,
    scaled_noise,
    schedule_passes,
)
from lmslam.config import replace
from lmslam.errors import ConfigError
from lmslam.policy.baselines import RandomPolicy
from lmslam.report import build_report
from lmslam.sim.episode import EpisodeConfig, run_episode, run_seeds
from lmslam.world import environment_title, load_environment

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
[headroom]
runs = 2
schedules = 2
select_draws = 2
environments_real = ["fr079-a"]
environments_procedural = ["office-6"]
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
        ({"noise_scales": (0.0, 1.0)}, "noise_scales"),  # no odometry noise: nothing for markers to fix
        ({"consistency_runs": -1}, "consistency_runs"),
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
    # its tables pair runs by seed and noise scale alone: a second front end would be mixed into them
    two = 'evaluation.associations=["nn", "jcbb"]'
    code = main(MarkerBenefit, ["--out", str(tmp_path / "x"), "--set", two])
    assert code == 2 and "compares one front end" in capsys.readouterr().err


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
        "returns.png",
        "headroom-manhattan.png",
    ):
        assert (out / name).is_file(), name
    with (out / "runs.csv").open() as fh:
        runs = list(csv.DictReader(fh))
    main_runs = [r for r in runs if float(r["noise_scale"]) != 1.0]  # the evaluation's and the plain rule's
    assert len(main_runs) == 2 * 8 and {float(r["noise_scale"]) for r in main_runs} == {0.5, 2.0}
    assert len({r["fingerprint"] for r in main_runs}) == 2 * 2 * 2  # approach x scale x rule
    # the headroom at x1 in two environments: 2 seeds x 2 schedules x 3 sensor draws, Never and
    # Equidistant on 2 of them
    assert len(runs) - len(main_runs) == 2 * 2 * (2 * 3 + 2 * 2)
    indoor = "fr079-a" if real_maps_available() else "office-6"
    assert {r["environment"] for r in runs if float(r["noise_scale"]) == 1.0} == {"manhattan", indoor}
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
    assert "![Marker returns](marker_benefit/returns.png)" in report
    assert "What a return is worth, at x0.5, pooled over the deploying approaches" in report
    assert "## What a marker seen again is worth" in table and "| Marker returns |" in table
    # the pose-covariance check: both front ends at every scale, in the table, meta.json and the report
    honest = json.loads((out / "meta.json").read_text())["pose_consistency"]
    assert set(honest) == {"as configured", "rebuilt every scan", "rebuilt every scan, NN association"}
    assert set(honest["as configured"]) == {"0.5", "2"}
    cells = [cell for by_scale in honest.values() for cell in by_scale.values()]
    assert all(0.0 <= cell["beyond_999"] <= 1.0 and cell["poses"] > 0 for cell in cells)
    assert "## Is the SLAM's pose covariance honest?" in table and "| local map rebuilt every scan |" in table
    assert "Is the SLAM's pose covariance honest? With the true associations, at x0.5" in report
    assert "With the associations NN makes itself, rebuilt every scan, it is" in report
    assert "| local map rebuilt every scan, NN association |" in table
    room = json.loads((out / "meta.json").read_text())["headroom"]["manhattan"]
    assert room["seeds"] == 2 and room["schedules"] == 2 and "scatter" not in room
    assert "## Does it matter where the markers go? (headroom)" in table
    assert "Does it matter where the markers go? In Manhattan, of 2 random schedules per seed" in report
    assert "![Headroom, Manhattan](marker_benefit/headroom-manhattan.png)" in report
    assert f"In {environment_title(indoor)}, of 2 random schedules" in report
    assert (out / f"headroom-{indoor}.png").is_file()
    assert report.count("The clairvoyant choices' drops") == 2 and "(the largest difference: " in report
    assert "Where the clairvoyant choices dropped their markers" in table
    assert set(room["passes"]) == {"before", "after"} and room["passes"]["after"]["n"] <= 2
    # the paper's plain new-feature rule: the evaluation's seeds again, in meta.json, table.md and the report
    plain = json.loads((out / "meta.json").read_text())["plain_rule"]
    assert plain["runs"] == 2 and plain["new_feature_confidence"] == 0.95
    cells = {(r["noise_scale"], r["approach"], r["metric"]): r["n"] for r in plain["summary"]}
    assert cells == {(s, a, m): 2 for s in (0.5, 2.0) for a in ("always", "never") for m in PLAIN_METRICS}
    assert "## Under the paper's plain nearest-neighbour rule" in table
    assert "Never's E per scale under this rule: x0.5: " in table
    assert "Under the paper's plain nearest-neighbour rule (every observation left unpaired" in report
    assert "at x0.5 is " in report and "The best deployment keeps " in report


def test_the_plain_rule_turns_the_ambiguity_gate_off() -> None:
    base = EpisodeConfig()
    plain = plain_rule(base)
    assert plain is not None and plain.slam.new_feature_confidence == base.slam.confidence
    assert replace(plain, **{"slam.new_feature_confidence": base.slam.new_feature_confidence}) == base
    assert plain_rule(plain) is None  # already plain: nothing to compare
    assert MarkerBenefitConfig(plain_rule_runs=80).plain_runs == 50  # at most the evaluation's seeds
    with pytest.raises(ConfigError, match="plain_rule_runs"):
        MarkerBenefitConfig(plain_rule_runs=-1)
    none = MarkerBenefitConfig(plain_rule_runs=0, consistency_runs=0)  # 0: neither
    assert none.plain_runs == 0 and none.consistency_runs == 0


def test_marker_benefit_reuses_its_consistency_check(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import experiments.marker_benefit as mb

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    args = ["--config", str(cfg), "--out", str(tmp_path / "mb"), "--quiet", "--workers", "1",
            "--set", "consistency_runs=1", "--set", "headroom.runs=0"]  # fmt: skip
    assert main(MarkerBenefit, args) == 0
    first = json.loads((tmp_path / "mb" / "meta.json").read_text())["pose_consistency"]

    def again(*_: object) -> None:
        raise AssertionError("recomputed although nothing changed")

    monkeypatch.setattr(mb, "pose_consistency", again)
    assert main(MarkerBenefit, args) == 0
    assert json.loads((tmp_path / "mb" / "meta.json").read_text())["pose_consistency"] == first


@pytest.mark.parametrize(("key", "value"), [("runs", -1), ("schedules", 1), ("select_draws", 0)])
def test_bad_headroom_is_one_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str], key: str,
                                         value: int) -> None:  # fmt: skip
    args = ["--out", str(tmp_path / "x"), "--set", f"headroom.{key}={value}", "--estimate"]
    code = main(MarkerBenefit, args)
    err = capsys.readouterr().err
    assert code == 2 and f"headroom.{key}" in err and "Traceback" not in err


def headroom_rows(
    draws: dict[int, dict[int, list[float]]],
    fixed: dict[tuple[str, int], list[float]],
    junction_drops: bool = False,
) -> tuple[list[dict], dict]:
    """The runs of a headroom study and what each fingerprint stands for, (label, draw): ``draws[draw][seed]``
    the E of each schedule, ``fixed[(label, draw)]`` Never's or Equidistant's E on seeds 1 and 2. Schedule k
    drops one marker in a corridor and k * k at junctions with ``junction_drops``, else none."""
    what, rows = {}, []

    def add(label: object, draw: int, values: dict[int, float]) -> None:
        what[f"fp-{label}-{draw}"] = (label, draw)
        places = {f"drops_{p}": 0 for p in PLACE_KEYS}
        if junction_drops and isinstance(label, int):
            places.update(drops_corridor=1, drops_junction=label * label)
        rows.extend({"fingerprint": f"fp-{label}-{draw}", "seed": seed, "E": e, "failed": False, **places}
                    for seed, e in values.items())  # fmt: skip

    for draw, by_seed in draws.items():
        for k in range(len(next(iter(by_seed.values())))):
            add(k, draw, {seed: v[k] for seed, v in by_seed.items()})
    for (label, draw), values in fixed.items():
        add(label, draw, dict(zip((1, 2), values, strict=True)))
    return rows, what


def test_headroom_stats_on_a_hand_made_case() -> None:
    """Two seeds, three schedules, two selection draws (0, 1) and a test draw (2). Both seeds' schedule 1 is
    best on the mean of the selection draws; on the first draw alone seed 1's schedule 0 and seed 2's
    schedule 2 are best, and seed 2's schedule 1 is worst."""
    h = Headroom(runs=2, schedules=3, select_draws=2)
    draws = {
        0: {1: [0, 2, 4], 2: [3, 5, 1]},
        1: {1: [4, 1, 0], 2: [3, 0, 5]},
        2: {1: [1, 3, 5], 2: [2, 1, 6]},
    }
    fixed = {("never", 0): [6, 7], ("never", 2): [8, 9], ("equidistant", 0): [2, 3],
             ("equidistant", 2): [4, 5]}  # fmt: skip
    rows, what = headroom_rows(draws, fixed, junction_drops=True)
    got = headroom_stats(rows, what, h)
    assert got["seeds"] == 2 and got["select_draws"] == 2
    assert got["first"] == {"best": 3.5, "best_first": 0.5, "worst": 4.5, "mean": 2.5, "never": 6.5,
                            "equidistant": 2.5}  # fmt: skip
    assert got["test"] == {"best": 2.0, "best_first": 3.5, "worst": 3.0, "mean": 3.0, "never": 8.5,
                           "equidistant": 4.5}  # fmt: skip
    r = (1.0 - 10.0 / np.sqrt(8.0 * 14.0)) / 2  # first vs test draw: seed 1 r = 1, seed 2 r = -10 / sqrt(112)
    assert got["correlation"] == pytest.approx(r)
    assert got["gain"]["mean"] == pytest.approx(-1.0)  # the choice on the test draw: (3 - 3) and (1 - 3)
    assert got["within_seed_sd"] == pytest.approx(2.0)
    assert got["place_sd"] == pytest.approx(2.0 * np.sqrt(r))
    # the choice (schedule 1 on both seeds) drops 1 + 1 in corridors and at junctions; all schedules
    # 6 in corridors and 2 * (0 + 1 + 4) at junctions
    shares = got["drop_shares"]
    assert shares["chosen"]["corridor"] == 0.5 and shares["chosen"]["junction"] == 0.5
    assert shares["all"]["corridor"] == pytest.approx(6 / 16) and shares["all"]["room"] == 0.0
    # the schedules' mean E over the three draws: seed 1 (5/3, 2, 3), seed 2 (8/3, 2, 4). Later returns fall
    # with E on both seeds (r = -1, slope -1/3); earlier passes rise with it on seed 2 and are all equal on
    # seed 1, which leaves that seed out of their correlation
    passes = {1: np.array([[1, 4], [1, 3], [1, 0]]), 2: np.array([[8, 4], [6, 6], [12, 0]])}
    with_passes = headroom_stats(rows, what, h, passes)["passes"]
    assert with_passes["after"]["r"] == pytest.approx(-1.0) and with_passes["after"]["n"] == 2
    assert with_passes["after"]["slope"] == pytest.approx(-1 / 3)
    assert with_passes["before"]["r"] == pytest.approx(1.0) and with_passes["before"]["n"] == 1
    assert with_passes["before"]["slope"] == pytest.approx(1 / 3)
    assert "passes" not in got
    # a failed run drops its seed from every statistic
    rows[0] = {**rows[0], "failed": True}
    assert headroom_stats(rows, what, h)["seeds"] == 1


def test_passes_stats_without_spread_are_nan() -> None:
    flat = passes_stats(np.ones((2, 3)), [np.zeros((3, 2)), np.zeros((3, 2))])
    assert flat["after"]["n"] == 0 and np.isnan(flat["after"]["r"]) and np.isnan(flat["after"]["slope"])


def test_schedule_passes_after_the_drops_are_the_runs_marker_returns() -> None:
    """The returns counted from the route alone are those the episodes of the same schedules count."""
    c = MarkerBenefitConfig(episode=replace(EpisodeConfig(), **{"sim.battery.capacity_m": 40.0}),
                            headroom=Headroom(runs=2, schedules=3))  # fmt: skip
    seeds = run_seeds(5, 2)
    passes = schedule_passes(c, "manhattan", seeds)
    world = load_environment("manhattan")
    returns = [[run_episode(world, RandomPolicy(draw=k), c.episode, s).marker_returns for k in range(3)]
               for s in seeds]  # fmt: skip
    assert [passes[s][:, 1].tolist() for s in seeds] == returns
    assert sum(map(sum, returns)) > 0 and all(passes[s].shape == (3, 2) for s in seeds)


def test_a_marker_out_of_view_for_less_than_a_detector_diameter_has_not_come_back() -> None:
    """Root 1's first seed: schedule 1's drop place leaves the view and comes back within a drive of at
    least the detector's radius but less than its diameter, which the episode counts as no return."""
    c = MarkerBenefitConfig(episode=replace(EpisodeConfig(), **{"sim.battery.capacity_m": 40.0}),
                            headroom=Headroom(runs=1, schedules=2))  # fmt: skip
    (seed,) = run_seeds(1, 1)
    passes = schedule_passes(c, "manhattan", [seed])
    episode = run_episode(load_environment("manhattan"), RandomPolicy(draw=1), c.episode, seed)
    assert passes[seed][1, 1] == episode.marker_returns == 0


def test_gain_by_returns_pairs_each_run_with_never_on_its_seed() -> None:
    def run(approach: str, seed: int, e: float, returns: int = 0, scale: float = 1.0, failed: bool = False):
        return {"approach": approach, "seed": seed, "E": e, "marker_returns": returns, "noise_scale": scale,
                "failed": failed}  # fmt: skip

    rows = [
        run("never", 1, 10.0), run("never", 2, 4.0), run("never", 3, 7.0, failed=True),
        run("always", 1, 9.0, returns=0), run("random", 1, 6.0, returns=7),  # 7 >= cap 6: last bin
        run("always", 2, 1.0, returns=6), run("random", 2, 5.0, returns=0),
        run("always", 3, 0.0, returns=0),  # its Never failed: no pair, left out
        run("always", 1, 0.0, returns=0, scale=2.0),  # another scale, whose Never is missing
    ]  # fmt: skip
    gains = gain_by_returns(rows, [1.0, 2.0], cap=6)
    assert list(gains) == [1.0, 2.0] and gains[2.0] == {}
    assert sorted(gains[1.0]) == [0, 6]
    assert gains[1.0][0].n == 2 and gains[1.0][0].mean == pytest.approx(0.0)  # -1 and +1
    assert gains[1.0][6].n == 2 and gains[1.0][6].mean == pytest.approx(-3.5)  # -4 and -3
    single = gain_by_returns(rows[:2] + rows[3:4], [1.0])[1.0]  # one pair: a mean, no interval
    assert "| 0 | -1.00 (1) |" in gain_table({1.0: single})


def one_draw_case() -> tuple[list[dict], dict, Headroom]:
    """Two seeds, two schedules, one selection draw (0) and the test draw (1), no drops. Seed 1's schedules
    swap order between the draws (r = -1); seed 2's are equal on the test draw (no correlation)."""
    h = Headroom(runs=2, schedules=2, select_draws=1)
    draws = {0: {1: [1, 3], 2: [2, 4]}, 1: {1: [3, 1], 2: [5, 5]}}
    fixed = {("never", 0): [6, 7], ("never", 1): [8, 9], ("equidistant", 0): [2, 3],
             ("equidistant", 1): [4, 7]}  # fmt: skip
    return (*headroom_rows(draws, fixed), h)


def test_headroom_stats_with_a_negative_correlation_a_flat_seed_and_no_drops() -> None:
    from lmslam.stats import paired_ttest, significance_threshold, welch_ttest

    got = headroom_stats(*one_draw_case())
    # the flat seed has no correlation; a negative one leaves no spread to the schedules' own effects
    assert got["correlation"] == pytest.approx(-1.0) and got["correlated_seeds"] == 1
    assert got["within_seed_sd"] == pytest.approx(np.sqrt(2.0)) and got["place_sd"] == 0.0
    assert got["drop_shares"]["chosen"] == dict.fromkeys(PLACE_KEYS, 0.0)  # no drops: no share, not NaN
    # the choice (schedule 0 on both seeds) on the test draw, against Equidistant there
    chosen, equidistant = [3.0, 5.0], [4.0, 7.0]
    assert got["p_paired_vs_equidistant"] == pytest.approx(paired_ttest(chosen, equidistant).p_value)
    assert got["p_welch_vs_equidistant"] == pytest.approx(welch_ttest(chosen, equidistant).p_value)
    assert got["p_paired_vs_equidistant"] != pytest.approx(got["p_welch_vs_equidistant"])
    spread = float(np.std(equidistant, ddof=1))  # the sample's
    assert got["needed_vs_equidistant"] == pytest.approx(significance_threshold(5.5, spread, 100))
    # one seed left: no spread over seeds, no numbers (and no section, no figure)
    rows, what, h = one_draw_case()
    rows[0] = {**rows[0], "failed": True}
    assert headroom_stats(rows, what, h) == {"seeds": 1}


def test_the_headroom_text_with_one_selection_draw() -> None:
    """With one selection draw the clairvoyant choice is the first draw's best: one row, not two."""
    from experiments.marker_benefit import headroom_text

    rows, what, h = one_draw_case()
    stats = headroom_stats(rows, what, h, {1: np.array([[1, 4], [1, 3]]), 2: np.array([[8, 4], [6, 6]])})
    text = "\n".join(headroom_text({"manhattan": stats}))
    assert "The schedule best on the first draw is a clairvoyant choice" in text
    assert "| best on the first draw (clairvoyant) | 1.50 | 4.00 |" in text and "first draw alone" not in text
    assert "most of that spread is luck (the sensor noise)" in text
    assert "a schedule's E (the mean of its 2 draws) correlates at r = +1.00" in text
    lucky = "\n".join(headroom_text({"manhattan": {**stats, "correlation": 0.6}}))
    assert "most of that spread comes with where the markers went" in lucky
    # without a seed where the returns vary there is nothing to say about them
    flat = {**stats, "passes": {**stats["passes"], "after": {**stats["passes"]["after"], "n": 0}}}
    assert "Within a seed, a schedule's E" not in "\n".join(headroom_text({"manhattan": flat}))


def test_drop_shares_name_each_class_that_some_schedule_dropped_at() -> None:
    from experiments.marker_benefit import drop_shares

    none = dict.fromkeys(PLACE_KEYS, 0.0)
    shares = {"chosen": {**none, "corridor": 1.0}, "all": {**none, "corridor": 0.5, "junction": 0.5}}
    assert drop_shares(shares) == "corridor 100% (50%), junction 0% (50%)"
    assert drop_shares({"chosen": none, "all": none}) == "nowhere (no schedule dropped a marker)"


def test_the_ratio_and_cause_tables_give_never_its_e_alone() -> None:
    """Never is the reference: no ratio to itself, and it drops no markers to come back to. A deployment
    without E has no share of it."""
    from experiments.marker_benefit import cause_table, ratio_table
    from lmslam.results import summarize_runs

    def run(approach: str, seed: int, e: float, new: float, returns: int) -> dict:
        return {"noise_scale": 1.0, "association": "nn", "approach": approach, "seed": seed, "E": e,
                "E_unrecognised": new, "marker_returns": returns, "failed": False}  # fmt: skip

    rows = [run("never", s, 4.0 + s, 2.0, 0) for s in range(3)]
    rows += [run("always", s, 0.0, 0.0, 2) for s in range(3)]
    summary = summarize_runs(rows, ["noise_scale", "association"], PLAIN_METRICS, versus="never")
    ratios = ratio_table(summary, ["always", "never"], [1.0]).splitlines()
    assert ratios[2].startswith("| Always | 0.00 ± 0.00 (0.00, p ") and ratios[3] == "| Never | 5.00 ± 2.48 |"
    causes = cause_table(summary, ["always", "never"], [1.0]).splitlines()
    assert causes[2:] == ["| Always | nan; 2.0 |", "| Never | 0.40 |"]


def test_the_gain_table_marks_the_last_bin_as_that_many_and_more() -> None:
    from lmslam.stats import mean_ci

    gains = {1.0: {0: mean_ci([1.0, -1.0]), 6: mean_ci([-4.0, -3.0])}}
    lines = gain_table(gains, cap=6).splitlines()
    assert lines[2].startswith("| 0 | +0.00 ± ") and lines[3].startswith("| >= 6 | -3.50 ± ")


def test_the_consistency_table_finds_each_scale_as_meta_json_names_it() -> None:
    from experiments.marker_benefit import consistency_table

    cells = {"0.5": {"beyond_999": 0.002, "median": 2.5}, "2": {"beyond_999": 0.25, "median": 9.0}}
    lines = consistency_table({"as configured": cells}, [0.5, 2.0]).splitlines()
    assert lines[2] == "| local map as configured | 0.2% (2.50) | 25.0% (9.00) |"


def test_force_redoes_the_consistency_check_its_meta_json_holds(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import experiments.marker_benefit as mb
    from experiments.common.cli import parse_args

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    monkeypatch.setattr(mb, "pose_consistency", lambda *_: {"as configured": {"0.5": "new"}})

    def driver(*extra: str) -> MarkerBenefit:
        args = ["--out", str(tmp_path / "mb"), "--config", str(cfg), *extra]
        return MarkerBenefit(parse_args("marker_benefit", "t", args))

    exp = driver()
    key, _ = exp._consistency(None)
    old = {"as configured": {"0.5": "old"}}
    exp.folder.write_meta({"pose_consistency_key": key, "pose_consistency": old})
    exp.folder.close()
    assert driver()._consistency(None) == (key, old)  # unchanged: reused
    assert driver("--force")._consistency(None) == (key, {"as configured": {"0.5": "new"}})


def test_the_estimate_counts_each_run_once(tmp_path: Path) -> None:
    """The headroom's first-draw Never runs at noise x1 are the evaluation's own; no plain-rule runs: none."""
    from experiments.common.cli import parse_args

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)

    def runs(*changes: str) -> int:
        sets = [x for change in changes for x in ("--set", change)]
        args = ["--out", str(tmp_path / "mb"), "--config", str(cfg), "--estimate", *sets]
        return MarkerBenefit(parse_args("marker_benefit", "t", args)).plan().runs

    # 2 scales x 2 approaches x 2 seeds, as many under the plain rule, and in each of the headroom's 2
    # environments 2 seeds x (2 schedules x 3 draws + Never and Equidistant x 2 draws)
    assert runs() == 8 + 8 + 2 * 2 * (2 * 3 + 2 * 2)
    assert runs("noise_scales=[1.0, 2.0]") == 8 + 8 + 40 - 2  # the 2 first-draw Never runs in manhattan
    assert runs("noise_scales=[1.0, 2.0]", "plain_rule_runs=0") == 8 + 40 - 2


def test_a_headroom_of_one_seed_and_the_plain_rule_configured_add_no_sections(tmp_path: Path) -> None:
    """One seed leaves no spread over seeds to show; a configured plain rule has nothing to compare."""
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "mb"
    changes = ["noise_scales=[2.0]", "consistency_runs=0", "headroom.runs=1", "headroom.environments_real=[]",
               "headroom.environments_procedural=[]", "episode.slam.new_feature_confidence=0.95"]
    args = ["--config", str(cfg), "--out", str(out), "--quiet", "--workers", "1"]
    args += [x for change in changes for x in ("--set", change)]
    assert main(MarkerBenefit, args) == 0
    meta, table = json.loads((out / "meta.json").read_text()), (out / "table.md").read_text()
    assert meta["headroom"] == {} and "headroom" not in table and not list(out.glob("headroom-*.png"))
    assert meta["plain_rule"]["runs"] == 0 and meta["plain_rule"]["summary"] == []
    assert "plain nearest-neighbour rule" not in table


def test_the_nees_checks_front_ends_are_the_true_associations_and_nns_own_on_the_every_scan_map() -> None:
    """What ``consistency_runs``' comments (the config's and the dataclass's) say the check runs."""
    from experiments.marker_benefit import FRONT_ENDS

    assert sorted({fe["slam.association"] for fe in FRONT_ENDS.values()}) == ["gt", "nn"]
    own = [fe for fe in FRONT_ENDS.values() if fe["slam.association"] != "gt"]
    assert [fe.get("slam.local_map_scans") for fe in own] == [1]
