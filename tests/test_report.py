"""lmslam.report on hand-made results folders: the paper's numbers beside ours, verdicts that follow the
measurements, substitutions, missing experiments."""

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lmslam.report import build_report, write_report
from lmslam.results import ResultsFolder, summarize_runs
from lmslam.stats import mean_ci, paired_detectable, paired_runs_needed, significance_threshold

METRICS = ("E", "trans_err", "rot_err", "ate")


def fake_rows(means: dict[str, float], runs: int = 8, **groups: object) -> list[dict]:
    """Runs whose E is ``mean + (-1.5, -0.5, 0.5, 1.5, ...)``: exact means, some spread."""
    offsets = np.linspace(-1.5, 1.5, runs)
    rows = []
    for approach, mean in means.items():
        for seed, off in enumerate(offsets):
            e = mean + off
            rows.append(
                {
                    **groups,
                    "approach": approach,
                    "seed": seed,
                    "E": e,
                    "trans_err": e / 10,
                    "rot_err": e / 100,
                    "ate": e / 5,
                    "failed": False,
                }
            )
    return rows


def half(runs: int, scale: float = 1.0) -> float:
    """The CI half-width of ``fake_rows``' spread."""
    return mean_ci(np.linspace(-1.5, 1.5, runs) * scale).half


def make(
    root: Path, name: str, rows: list[dict], group_by: list[str], meta: dict, versus: str = "ours"
) -> None:
    folder = ResultsFolder(root / name)
    folder.write_summary(summarize_runs(rows, group_by, METRICS, versus=versus))
    folder.write_meta({"experiment": name, "mode": "full", "workers": 2, "wall_s": 600.0, **meta})
    folder.write_table(f"# {name} table\n")


LEARNING = {
    "episodes": 1400,
    "generations": 4,
    "wall_s": 540.0,
    "stop_reason": "policy stable",
    "converged": True,
}
ENVS = ["intel-a", "intel-b", "fr079-a", "fr079-b", "fr101"]


def test_report_puts_paper_and_measured_numbers_side_by_side(tmp_path: Path) -> None:
    cv = []
    for k, env in enumerate(ENVS):  # ours lowest everywhere; never's mean 10 + k
        cv += fake_rows(
            {"ours": 2.0 + k, "always": 5.0 + k, "never": 10.0 + k}, association="nn", environment=env
        )
    make(
        tmp_path,
        "crossval",
        cv,
        ["association", "environment"],
        {
            "environments": ENVS,
            "real_maps": True,
            "runs": 8,
            "associations": ["nn"],
            "approaches": ["ours", "always", "never"],
            "folds": {env: {**LEARNING, "improvement": "accumulate"} for env in ENVS},
        },
    )
    # Victoria Park: equidistant (40) beats ours (41), always (30) beats both: the paper's ordering breaks
    vp = fake_rows(
        {"ours": 41.0, "equidistant": 40.0, "always": 30.0, "random": 80.0, "never": 300.0}, association="nn"
    )
    make(
        tmp_path,
        "victoria_park",
        vp,
        ["association"],
        {
            "dataset": "victoria-park",
            "runs": 8,
            "approaches": ["ours", "equidistant", "always", "random", "never"],
            "associations": ["nn"],
            "learning": {
                **LEARNING,
                "converged": False,
                "stop_reason": "episode budget",
                "improvement": "accumulate",
                "promoted_at_budget": True,
            },
            "detection_probability": 1.0,
            "decision_points": 201,
            "length_m": 4026.0,
        },
    )
    make(
        tmp_path,
        "manhattan",
        fake_rows({"ours": 3.0, "random": 9.0, "never": 16.0}, association="nn"),
        ["association"],
        {
            "environment": "manhattan",
            "runs": 8,
            "associations": ["nn"],
            "approaches": ["ours", "random", "never"],
            "learning": LEARNING,
            "place_shares": {
                "ours": {
                    "drops": {"corridor": 0.5, "junction": 0.5},
                    "decisions": {"corridor": 0.8, "junction": 0.2},
                }
            },
        },
    )
    text = build_report(tmp_path)

    # Table II: the paper's averages and ours (mean of the per-environment means: 4, 7, 12)
    assert "16.29" in text and "3.01" in text
    assert f"| Our approach | 4.30 | 2.00 ± {half(8):.2f} |" in text  # paper Intel A beside ours
    line = next(x for x in text.splitlines() if x.startswith("| Never | 14.32"))
    assert "| 16.29 | 12.00 | 1.00 | 1.00 |" in line
    assert "| 3.01 | 4.00 | 0.18 | 0.33 |" in next(
        x for x in text.splitlines() if x.startswith("| Our approach | 4.30")
    )
    assert "**Here:** holds (lowest mean E in every held-out environment and on average)." in text

    # Victoria Park: paper 130 / 78 / 26 / 20 / 10 beside ours, and the broken pair named
    for v in ("| 130 |", "| 78 |", "| 26 |", "| 20 |", "| 10 |"):
        assert v in text
    # a pair with ours says whether the difference is more than the spread of the runs
    assert "the ordering does not hold: Our approach (41.0) ≥ Equidistant (40.0), p = 0." in text
    assert "; Equidistant (40.0) ≥ Always (30.0)." in text
    assert "Victoria Park: the paper's ordering does not hold." in text
    assert "E = 300 against the paper's 130" in text  # our Never is far off: the explanation is given
    assert "did not converge" in text
    # how low ours would have to be to beat the best baseline (Always, 30) significantly with 8 runs
    edge = significance_threshold(30.0, float(np.linspace(-1.5, 1.5, 8).std(ddof=1)), 8)
    assert f"with 8 runs (at its spread), ours would need E <= {edge:.2f} ({edge / 300:.2f} of Never" in text
    # the experiments whose critics accumulated are named, once; manhattan (the paper's rule) is not
    assert text.count("mirror-descent policy iteration") == 1
    assert "**Policy improvement (beyond the paper)** in crossval, victoria_park:" in text
    # only the experiment whose cut-off learner returned the open critic's rows is named for that
    assert "**Policy at the budget (beyond the paper)** in victoria_park:" in text

    # Manhattan: ours significantly lower than both others in all three errors
    assert "**Here:** holds: ours is significantly lower in all 6 approach/error pairs." in text
    # the place class ours prefers most above its share of the decision points
    assert "Where ours puts its markers: 0.50 of its drops are at junctions, which hold 0.20 of" in text
    # learning time against the paper's 2,800 episodes in 37.48 min
    assert "2,800 episodes in 37.48 min" in text and "1,400 episodes in 9.00 min (0.39 s per episode" in text
    # substitutions, and the experiments that did not run
    assert "FR101 (another Freiburg office building) takes its column in Table II." in text
    assert "**Victoria Park markers are simulated**" in text and "procedural office buildings" not in text
    assert "Table I is simulated" not in text  # real_robot did not run: its substitution is not claimed
    assert "## Table I analog: the real-robot experiment, simulated (Sec. V-A)\n\nNot run here" in text
    assert "## Fig. 4: adaptation to the sensor range (Sec. V-D)\n\nNot run here" in text
    assert "`make fig-4` runs it" in text
    assert "<summary>crossval/table.md</summary>" in text
    assert "came back into view" not in text  # summaries without the diagnostics: no claim about them


def test_report_explains_with_marker_returns_and_unrecognised_features(tmp_path: Path) -> None:
    returns = {"ours": 3.0, "equidistant": 2.0, "always": 1.0, "random": 0.5, "never": 0.0}
    rows = fake_rows({"ours": 41.0, "equidistant": 40.0, "always": 30.0, "random": 80.0, "never": 300.0})
    for r in rows:
        r.update(association="nn", E_unrecognised=0.8 * r["E"], marker_returns=returns[r["approach"]])
    folder = ResultsFolder(tmp_path / "victoria_park")
    diagnostics = ("E_unrecognised", "marker_returns")
    folder.write_summary(summarize_runs(rows, ["association"], (*METRICS, *diagnostics)))
    folder.write_meta(
        {"experiment": "victoria_park", "mode": "full", "workers": 2, "wall_s": 60.0, "runs": 8,
         "approaches": list(returns), "associations": ["nn"], "dataset": "victoria-park"}
    )  # fmt: skip
    folder.write_table("# victoria_park table\n")
    text = build_report(tmp_path)
    assert (
        "the deployed markers came back into view after the robot had left them 3.0 times per run under ours "
        "and at most 2.0 times per run under any baseline (each return is one loop closure)" in text
    )
    assert "0.80 of Never's E are features seen again and taken for new ones" in text
    # the same offsets on every seed: paired differences without spread, settled by any two seeds
    assert "How far 8 paired seeds can see" in text and "2 (Random), 2 (Never) seeds." in text


def test_report_gives_victoria_parks_ratios_under_the_other_front_ends(tmp_path: Path) -> None:
    means = {
        "nn": {"ours": 41.0, "equidistant": 40.0, "always": 30.0, "random": 80.0, "never": 300.0},
        "jcbb": {"ours": 20.0, "equidistant": 10.0, "always": 30.0, "random": 60.0, "never": 100.0},
    }
    rows = [r for x, m in means.items() for r in fake_rows(m, association=x)]
    meta = {"dataset": "victoria-park", "runs": 8, "approaches": list(means["nn"])}
    make(tmp_path, "victoria_park", rows, ["association"], {**meta, "associations": ["nn", "jcbb"]})
    text = build_report(tmp_path)
    assert "| Approach | E (JCBB) | ÷ Never (JCBB) |" in text
    assert f"| Equidistant | 10.0 ± {half(8):.1f} | 0.10 |" in text  # against JCBB's Never, not NN's
    assert f"| Never | 100.0 ± {half(8):.1f} | 1.00 |" in text
    make(tmp_path, "victoria_park", rows[: len(rows) // 2], ["association"], {**meta, "associations": ["nn"]})
    assert "E (JCBB)" not in build_report(tmp_path)  # a run with one front end: no such table


def test_report_table1_and_procedural_maps(tmp_path: Path) -> None:
    rows = fake_rows({"ours": 18.0, "never": 25.0}, runs=10, association="nn")
    make(
        tmp_path,
        "real_robot",
        rows,
        ["association"],
        {
            "environment": "office-8",
            "real_maps": False,
            "runs": 10,
            "approaches": ["ours", "never"],
            "associations": ["nn"],
            "detector": {"radius": 0.9, "range_sigma": 0.3, "bearing_sigma": 0.05},
            "n_features": 70,
            "learning": LEARNING,
        },
    )
    timing = {"mode": "full", "workers": 2, "total_s": 600.0, "session_s": 120.0}
    (tmp_path / "timing.json").write_text(json.dumps(timing))
    path = write_report(tmp_path)
    text = path.read_text()
    assert path.name == "REPORT.md"
    # a run_all resumed after a kill: all sessions, and the last one apart
    assert ("Wall time of all experiments: 10.0 min over every session (the last `run_all`, report included: "
            "2.0 min;") in text
    assert "Ours, on 2 worker processes on this machine: the Table I analog" in text
    assert "little power (the paper's ten real runs give no test or spread). How far 10 paired seeds" in text
    assert "differences of E between ours and Never have standard deviations of 0.00" in text
    h = half(10)
    assert (
        f"| Our approach | 19.30 | 18.00 ± {h:.2f} | 0.88 | 1.80 ± {h / 10:.2f} | 0.09 | 0.180 ± "
        f"{h / 100:.3f} |"
    ) in text
    assert f"| Never | 23.10 | 25.00 ± {h:.2f} | 3.68 |" in text
    assert "procedural office buildings (office-<seed>)" in text  # no real maps: said plainly
    assert "significantly (p < 0.05) lower in 3 and higher in 0 of 3 errors." in text
    # the paper's claim is the size of the pose errors' fall (76 % and 62 %), not its significance
    size = ("its translational error is 28% below Never's and its rotational error 28% below, against the "
            "paper's 76% and 62% below")
    assert f"In size, {size}." in text
    assert f"- Table I analog: {size}; significantly lower in 3 and higher in 0 of 3 errors." in text


def test_report_sensor_range_verdicts(tmp_path: Path) -> None:
    rows = []
    for r in (2.0, 0.5):
        rows += fake_rows({"ours": 3.0, "never": 6.0}, association="nn", sensor_range=r)
    shares = {
        "2": {
            "drops": {"room": 0.2, "doorway": 0.1, "corridor": 0.7},
            "decisions": {"doorway": 0.05},
            "n": 50,
        },
        "0.5": {
            "drops": {"room": 0.1, "doorway": 0.6, "corridor": 0.3},
            "decisions": {"doorway": 0.05},
            "n": 50,
        },
    }
    spread = {"2": {"distance": 0.8, "place": 0.1}, "0.5": {"distance": 0.2, "place": 0.9}}
    meta = {
        "environment": "fr101",
        "real_maps": True,
        "ranges": [2.0, 0.5],
        "runs": 8,
        "learning": {"2": LEARNING, "0.5": LEARNING},
        "place_shares": shares,
        "policy_spread": spread,
    }
    make(tmp_path, "sensor_range", rows, ["association", "sensor_range"], meta)
    text = build_report(tmp_path)
    assert (
        "at 0.5 m 30 of 50 drops (60%) are in doorways, which are 5% of the decision points (one-sided "
        "binomial p = <0.001); at 2 m 5 of 50 (10%; one-sided Fisher p = <0.001 that the 0.5 m share is "
        "larger): the doorway preference holds." in text
    )
    assert "0.5 m 0.20 / 0.90, 2 m 0.80 / 0.10" in text and "the larger range holds" in text
    assert "Fig. 4:" not in text.split("## Where the paper's claims do not hold here")[1].split("##")[0]
    assert "How much of the panels is evidence" not in text  # the policies record no standard errors
    # with them: how many choices each range's policy resolved, and whether that is few
    for resolved, few in ((0, True), (13, False)):  # 1 + 13 of 28: no longer few
        known = LEARNING | {"decided": 14, "resolved": resolved, "alpha": 0.05}
        make(tmp_path, "sensor_range", rows, ["association", "sensor_range"],
             meta | {"learning": {"2": known, "0.5": known | {"resolved": 1}}})  # fmt: skip
        text = build_report(tmp_path)
        counts = f"{resolved} of 14 at 2 m, 1 of 14 at 0.5 m"
        assert f"is resolved (a significant Q difference) in {counts}" in text
        assert ("the critics' noise" in text) == few


DOORWAY_METRICS = (*METRICS, "markers_dropped", "marker_returns")


def doorway_rows(doorway_e: float) -> list[dict]:
    """Fig. 4's 0.5 m runs of ours, Never and the doorway heuristic, whose 2 markers per run come back into
    view 0.8 times each, ours 0.2."""
    dropped = {"ours": 5, "never": 0, "doorway": 2}
    returns = {"ours": 1.0, "never": 0.0, "doorway": 1.6}
    rows = fake_rows({"ours": 3.0, "never": 3.1, "doorway": doorway_e}, association="nn", sensor_range=0.5)
    for r in rows:
        r.update(markers_dropped=dropped[r["approach"]], marker_returns=returns[r["approach"]])
    return rows


def doorway_folder(tmp_path: Path, rows: list[dict]) -> ResultsFolder:
    """A sensor_range results folder of ``rows`` at 0.5 m in FR101."""
    folder = ResultsFolder(tmp_path / "sensor_range")
    folder.write_summary(summarize_runs(rows, ["association", "sensor_range"], DOORWAY_METRICS))
    folder.write_meta(
        {"experiment": "sensor_range", "mode": "full", "workers": 2, "wall_s": 60.0, "environment": "fr101",
         "real_maps": True, "ranges": [0.5], "runs": 8, "learning": {"0.5": LEARNING},
         "place_shares": {"0.5": {"drops": {"doorway": 0.0}, "decisions": {"doorway": 0.02}, "n": 40}}}
    )  # fmt: skip
    folder.write_table("# sensor_range table\n")
    return folder


def test_report_compares_the_doorway_heuristic_at_the_small_range(tmp_path: Path) -> None:
    rows = doorway_rows(3.2)
    folder = doorway_folder(tmp_path, rows)
    text = build_report(tmp_path)
    assert (
        "at 0.5 m: E 3.20 against ours 3.00 (paired p <0.001) and Never 3.10; its 2.0 markers per run came "
        "back into view 0.80 times each, ours 0.20: markers in doorways are seen again more often here, but "
        "E is not significantly lower with them" in text
    )
    lower = [{**r, "E": r["E"] - 0.4} if r["approach"] == "doorway" else r for r in rows]  # 2.80 < 3.00
    folder.write_summary(summarize_runs(lower, ["association", "sensor_range"], DOORWAY_METRICS))
    assert "markers in doorways lower E here, a preference the learned policy did not find" in build_report(
        tmp_path
    )


@pytest.mark.parametrize(
    ("experiment", "column", "variants", "labels", "meta", "said"),
    [
        ("robust_backend", "robust_kernel", ["none", "cauchy"], ["none", "cauchy"], {}, []),
        ("place_recognition", "loop_closure_probability", [0.0, 0.5], ["P = 0", "P = 0.5"],
         {"per_episode": {"loop closures": {"manhattan": [0.0, 29.8]}},
          "figures": {"curves-manhattan.png": "Place recognition, Manhattan"}},
         ["| Loop closures per episode | 0.0 | 29.8 |", "![Place recognition, Manhattan]"]),
        ("aliasing", "aliasing", ["false 0, cauchy", "false 0.5, cauchy"],
         ["false 0, cauchy", "false 0.5, cauchy"], {}, []),
    ],
)  # fmt: skip
def test_report_says_what_a_variant_changes(
    tmp_path: Path, experiment: str, column: str, variants: list[Any], labels: list[str],
    meta: dict[str, Any], said: list[str]
) -> None:  # fmt: skip
    rows = []
    per_variant = ({"always": 3.0, "random": 3.5, "never": 4.0}, {"always": 2.0, "random": 2.0, "never": 5.0})
    for v, means in zip(variants, per_variant, strict=True):
        rows += fake_rows(means, association="nn", environment="manhattan", **{column: v})
    make(
        tmp_path, experiment, rows, ["environment", column, "association"],
        {"environments": ["manhattan"], "variant_column": column, "variants": variants,
         "variant_labels": labels, "runs": 8, "approaches": ["always", "random", "never"],
         "variant_description": "What the variants are.", **meta}, versus="never",
    )  # fmt: skip
    ResultsFolder(tmp_path / experiment).figure("curves-manhattan").write_bytes(b"png")
    text = build_report(tmp_path)
    assert "| Always | 0.75 / 0.300 | 0.40 / 0.200 |" in text and "| Never (its E) | 4.00 / 0.400 |" in text
    assert f"| Approach | Manhattan, {labels[0]} | Manhattan, {labels[1]} |" in text
    assert "the same seeds everywhere. What the variants are. E relative to Never's" in text
    assert "| Significantly below Never's E | 2 of 2 | 2 of 2 |" in text
    # a tie for the best deployment names both, each with its p
    assert (
        f"In Manhattan, {labels[1]} instead of {labels[0]} takes the best deployment from 0.75 (Always, "
        "paired p <0.001) to 0.40 (Always and Random, p <0.001, <0.001) of Never's E (Never's own E 4.00 -> "
        "5.00) and the deploying approaches' translational error from 0.300-0.350 to 0.200-0.200 m (Never's "
        "0.400 -> 0.500)." in text
    )
    assert all(s in text for s in said)
    # beyond the paper, it checks none of its claims: the report must not say they all hold
    assert "- None was checked: no experiment here compares" in text and "Every claim checked" not in text


def test_report_reads_null_numbers_back(tmp_path: Path) -> None:
    rows = fake_rows({"ours": 3.0, "never": 6.0}, association="nn", sensor_range=1.0)
    meta = {
        "environment": "fr101", "real_maps": True, "ranges": [1.0], "runs": 8, "learning": {"1": LEARNING},
        "place_shares": {"1": {"drops": {}, "decisions": {}, "n": 0}},
        "policy_spread": {"1": {"distance": float("nan"), "place": float("nan")}},
    }  # fmt: skip
    make(tmp_path, "sensor_range", rows, ["association", "sensor_range"], meta)
    assert "Too few learned cells" in build_report(tmp_path)


def test_report_says_when_the_manhattan_ranking_does_not_replicate(tmp_path: Path) -> None:
    approaches = ["ours", "uncertainty", "never"]
    first = fake_rows({"ours": 3.0, "uncertainty": 2.5, "never": 3.5}, association="nn")
    again = fake_rows({"ours": 2.9, "uncertainty": 3.2, "never": 3.4}, association="nn")
    meta = {
        "environment": "manhattan", "runs": 8, "associations": ["nn"], "approaches": approaches,
        "learning": LEARNING,  # the summary in meta.json: ours' p-values are NaN, written as null
        "replication": {"runs": 8, "seed": 2014, "association": "nn",
                        "summary": summarize_runs(again, ["association"], METRICS),
                        "pooled": summarize_runs(first + [{**r, "seed": r["seed"] + 8} for r in again],
                                                 ["association"], ["E"])},
    }  # fmt: skip
    make(tmp_path, "manhattan", first, ["association"], meta)
    text = build_report(tmp_path)
    assert "the same policies on 8 further seeds (root 2014). Ours is significantly lower in 0 and" in text
    # pooled, 16 paired seeds: ours (2.95) below never (3.45) by 0.5 on every seed, above uncertainty (2.85)
    assert "Over both seed sets, paired by seed, ours has a significantly lower E than Never.\n" in text
    line = f"| Uncertainty | 2.50 ± {half(8):.2f} | 3.20 ± {half(8):.2f} | "
    assert line in text and "| 2.85 ± " in next(x for x in text.splitlines() if x.startswith(line))
    assert "has E 2.50 on the first seeds and 3.20 on these; ours 3.00 and" in text
    assert "their order flips." in text
    # how far the 16 pairs see, with each approach's seeds needed in the sentence
    assert "How far 16 paired seeds can see (two-sided paired t-test at 0.05, 80 % power)" in text
    pooled = {r["approach"]: r for r in meta["replication"]["pooled"]}
    sd, diff = pooled["uncertainty"]["sd_paired"], pooled["uncertainty"]["diff_paired"]
    assert pooled["never"]["diff_paired"] == pytest.approx(-0.5) and pooled["never"]["n_paired"] == 16
    assert f"{paired_runs_needed(diff, sd):,.0f} (Uncertainty), 2 (Never) seeds." in text  # never: no spread
    assert f"differences of {paired_detectable(0.0, 16):.2f} to {paired_detectable(sd, 16):.2f} E" in text
    # the verdict list names it
    assert "- Manhattan: the differences between the approaches do not replicate: on 8 further seeds the " \
        "first seeds' best baseline (Uncertainty, 2.50) has 3.20, ours 3.00 -> " in text  # fmt: skip
    assert "## Fig. 1 and Fig. 3: the Manhattan world (Sec. V-B)\n" in text
    # the driver run elsewhere (--set environment=fr079-a) says where, in the heading and the verdicts
    make(tmp_path, "manhattan", first, ["association"], {**meta, "environment": "fr079-a"})
    text = build_report(tmp_path)
    assert "## Fig. 1 and Fig. 3: the Manhattan world (Sec. V-B), run in FR079 A\n" in text
    assert "- FR079 A: the differences between the approaches do not replicate" in text
    assert "- FR079 A: ours is significantly lower in" in text and "- Manhattan:" not in text

    # where the order holds, nothing is claimed; without a replication, no paragraph
    meta["replication"]["summary"] = summarize_runs(first, ["association"], METRICS)
    make(tmp_path, "manhattan", first, ["association"], meta)
    text = build_report(tmp_path)
    assert "the order of the two holds." in text and "do not replicate" not in text
    del meta["replication"]
    make(tmp_path, "manhattan", first, ["association"], meta)
    assert "**Replication**" not in build_report(tmp_path)
    # paired over both sets, the errors where ours is significantly higher are named
    worse = fake_rows({"ours": 3.0, "uncertainty": 3.0, "never": 2.0}, runs=16, association="nn")
    rep = {"runs": 8, "seed": 2014, "association": "nn",
           "summary": summarize_runs(again, ["association"], METRICS),
           "pooled": summarize_runs(worse, ["association"], METRICS)}  # fmt: skip
    make(tmp_path, "manhattan", first, ["association"], {**meta, "replication": rep})
    assert "lower E than no other approach, and significantly higher errors than Never (E, translational " \
           "error, rotational error).\n" in build_report(tmp_path)


def test_report_gives_the_manhattan_comparison_with_a_robust_back_end(tmp_path: Path) -> None:
    approaches = ["ours", "uncertainty", "never"]
    first = fake_rows({"ours": 3.0, "uncertainty": 2.5, "never": 3.5}, association="nn")
    robust = fake_rows({"ours": 1.0, "uncertainty": 1.2, "never": 4.0}, association="nn")
    meta = {
        "environment": "manhattan", "runs": 8, "associations": ["nn"], "approaches": approaches,
        "learning": LEARNING,
        "robust_backend": {"kernel": "cauchy", "scale": 1.0, "runs": 8, "association": "nn",
                           "summary": summarize_runs(robust, ["association"], METRICS),
                           "gaussian": summarize_runs(first, ["association"], METRICS)},
    }  # fmt: skip
    make(tmp_path, "manhattan", first, ["association"], meta)
    text = build_report(tmp_path)
    # ours far below Never in every error (E 1 vs 4 at a spread of 1.5), not below Uncertainty (1.0 vs 1.2)
    assert (
        "**Robust back end** (beyond the paper): the same policies on the same 8 seeds with cauchy feature "
        "factors in iSAM2 (scale 1.0, markers Gaussian;" in text
    )
    # Welch: only Never; paired by seed, the differences are the same on every seed, so Uncertainty too
    assert (
        "Ours is significantly lower in 3 and higher in 0 of 6 approach/error pairs by Welch's test (lower "
        "in all three errors than Never), and lower in 6 and higher in 0 of 6 approach/error pairs paired by "
        "seed (lower in all three errors than Uncertainty, Never)." in text
    )
    assert (
        "Gaussian -> cauchy: Our approach E 3.00 -> 1.00, transl. [m] 0.300 -> 0.100, rot. [rad] 0.0300 -> "
        "0.0100; Never E 3.50 -> 4.00, transl. [m] 0.350 -> 0.400, rot. [rad] 0.0350 -> 0.0400." in text
    )
    del meta["robust_backend"]
    make(tmp_path, "manhattan", first, ["association"], meta)
    assert "**Robust back end**" not in build_report(tmp_path)


def test_report_says_how_far_table_two_sees_paired_by_seed(tmp_path: Path) -> None:
    """Two held-out environments, ours against Always and Never: in intel-a ours is clearly below Never
    and clearly above Always (paired), in intel-b nowhere clearly different."""
    rng = np.random.default_rng(3)
    rows = []
    shifts = {"intel-a": {"always": -2.0, "never": 3.0}, "intel-b": {"always": 0.0, "never": 0.0}}
    for env, shift in shifts.items():
        base = rng.normal(5.0, 1.0, 12)
        noise = {a: rng.normal(0.0, 0.5, 12) for a in ("ours", "always", "never")}
        for seed in range(12):
            for a in ("ours", "always", "never"):
                e = base[seed] + shift.get(a, 0.0) + noise[a][seed]
                key = {"association": "nn", "environment": env, "approach": a, "seed": seed, "failed": False}
                rows.append({**key, "E": e, "trans_err": e / 10, "rot_err": e / 100, "ate": e / 5})
    meta = {
        "environments": ["intel-a", "intel-b"], "real_maps": True, "runs": 12, "associations": ["nn"],
        "approaches": ["ours", "always", "never"], "folds": {e: LEARNING for e in shifts},
    }  # fmt: skip
    make(tmp_path, "crossval", rows, ["association", "environment"], meta)
    text = build_report(tmp_path)
    summary = summarize_runs(rows, ["association", "environment"], ["E"])
    paired = [r for r in summary if r["approach"] != "ours"]
    found = [paired_detectable(r["sd_paired"], 12) for r in paired]
    needed = [paired_runs_needed(r["diff_paired"], r["sd_paired"]) for r in paired]
    assert {(r["environment"], r["approach"]): r["p_paired"] < 0.05 for r in paired} == {
        ("intel-a", "always"): True, ("intel-a", "never"): True,
        ("intel-b", "always"): False, ("intel-b", "never"): False,
    }  # fmt: skip
    assert (
        "Paired by seed (12 paired seeds per approach and environment), ours is significantly lower in 1 and "
        "significantly higher in 1 of the 4 approach/environment pairs. These runs find true differences of "
        f"{min(found):.2f} to {max(found):.2f} E reliably (two-sided paired t-test at 0.05, 80 % power); "
        f"{sum(n > 1000 for n in needed)} of the measured differences would need more than 1,000 seeds"
    ) in text


def test_report_gives_table_two_with_a_robust_back_end(tmp_path: Path) -> None:
    envs = ["intel-a", "intel-b"]
    approaches = ["ours", "always", "never"]
    gaussian, robust = [], []
    for env in envs:  # Gaussian: Always lowest in both; robust: ours lowest in both, by 2 E on every seed
        gaussian += fake_rows({"ours": 3.0, "always": 2.0, "never": 5.0}, association="nn", environment=env)
        robust += fake_rows({"ours": 1.0, "always": 3.0, "never": 6.0}, association="nn", environment=env)
    group = ["association", "environment"]
    meta = {
        "environments": envs, "real_maps": True, "runs": 8, "associations": ["nn"], "approaches": approaches,
        "folds": {e: LEARNING for e in envs},
        "robust_backend": {"kernel": "cauchy", "scale": 1.0, "runs": 8, "association": "nn",
                           "summary": summarize_runs(robust, group, METRICS),
                           "gaussian": summarize_runs(gaussian, group, METRICS)},
    }  # fmt: skip
    make(tmp_path, "crossval", gaussian, group, meta)
    text = build_report(tmp_path)
    assert (
        "**Robust back end** (beyond the paper): the same policies on the same 8 seeds per environment with "
        "cauchy feature factors in iSAM2 (scale 1.0, markers Gaussian). Ours has the lowest mean E in 2 of 2 "
        "environments there (Gaussian, the same seeds: 0); paired by seed, ours is significantly lower in 4 "
        "and significantly higher in 0 of the 4 approach/environment pairs. Average E, Gaussian -> cauchy: "
        "Our approach 3.00 -> 1.00; Always 2.00 -> 3.00; Never 5.00 -> 6.00." in text
    )
    del meta["robust_backend"]
    make(tmp_path, "crossval", gaussian, group, meta)
    assert "**Robust back end**" not in build_report(tmp_path)


def test_report_says_when_table_two_does_not_replicate(tmp_path: Path) -> None:
    envs = ["intel-a", "intel-b"]
    approaches = ["ours", "always", "never"]
    first, again = [], []
    for env in envs:  # ours lowest on the first seeds, Always on the second
        first += fake_rows({"ours": 2.0, "always": 3.0, "never": 5.0}, association="nn", environment=env)
        again += fake_rows({"ours": 3.5, "always": 2.5, "never": 5.0}, association="nn", environment=env)
    group = ["association", "environment"]
    pooled = first + [{**r, "seed": r["seed"] + 8} for r in again]
    meta = {
        "environments": envs, "real_maps": True, "runs": 8, "associations": ["nn"], "approaches": approaches,
        "folds": {e: LEARNING for e in envs},
        "replication": {"runs": 8, "seed": 2022, "association": "nn",
                        "summary": summarize_runs(again, group, METRICS),
                        "pooled": summarize_runs(pooled, group, ["E"])},
    }  # fmt: skip
    make(tmp_path, "crossval", first, group, meta)
    text = build_report(tmp_path)
    assert (
        "**Replication** (beyond the paper): the same policies on 8 further seeds per environment (root "
        "2022). Ours has the lowest mean E in 0 of 2 environments there (first seeds: 2) and not the lowest "
        "average (3.50; first seeds 2.00)." in text
    )
    assert "Paired by seed (16 paired seeds per approach and environment, both seed sets)" in text
    note = "- Table II: on 8 further seeds per environment ours has the lowest mean E in 0 of 2 environments"
    assert f"{note} (first seeds: 2)." in text
    meta["replication"]["summary"] = summarize_runs(first, group, METRICS)  # the order holds: no note
    make(tmp_path, "crossval", first, group, meta)
    assert "- Table II: on 8 further seeds" not in build_report(tmp_path)


def test_report_says_whether_the_past_or_the_future_tells_good_drop_places_apart() -> None:
    from lmslam.report.marker_benefit import _headroom_passes

    def cell(r: float, half: float, n: int = 40) -> dict:
        return {"r": r, "half": half, "n": n, "slope": r / 2}

    future = _headroom_passes({"after": cell(-0.12, 0.09), "before": cell(0.02, 0.06)})
    assert "drop places at r = -0.12 ± 0.09 (-0.06 E per return)" in future
    assert "earlier passes there at r = +0.02 ± 0.06 (95 % CI over seeds)" in future
    assert future.endswith("which no policy knows, not by its past.")
    past = _headroom_passes({"after": cell(-0.12, 0.09), "before": cell(-0.10, 0.06)})
    assert past.endswith("(95 % CI over seeds).") and "no policy knows" not in past
    neither = _headroom_passes({"after": cell(-0.08, 0.09), "before": cell(0.01, 0.06)})
    assert neither.endswith(": neither tells good places apart beyond the noise.")
    assert _headroom_passes({}) == ""
    assert _headroom_passes({"after": cell(0, 0, 0), "before": cell(0, 0, 0)}) == ""  # no seed had spread


def test_report_says_how_much_of_the_plain_rules_E_comes_without_drift(tmp_path: Path) -> None:
    from lmslam.report.common import Results
    from lmslam.report.marker_benefit import _plain_rule

    first = [r for s in (0.5, 1.0) for r in fake_rows({"always": 3.0, "never": 4.0}, noise_scale=s)]

    def plain(quiet: float) -> list[dict]:  # Never's E 10 at x1 and `quiet` at x0.5; Always keeps 0.9
        rows = fake_rows({"always": 9.0, "never": 10.0}, noise_scale=1.0)
        rows += fake_rows({"always": 0.9 * quiet, "never": quiet}, noise_scale=0.5)
        for r in rows:
            r["E_unrecognised"] = r["E"] / 2
        return summarize_runs(rows, ["noise_scale"], ("E", "E_unrecognised"), versus="never")

    without, alike = "most of it does not come with the drift (the rule", "most of it comes with the drift"
    for quiet, verdict in ((8.0, without), (3.0, alike)):
        rule = {"runs": 8, "new_feature_confidence": 0.95, "summary": plain(quiet)}
        make(tmp_path, "marker_benefit", first, ["noise_scale"], {"plain_rule": rule})
        (text,) = _plain_rule(Results(tmp_path, "marker_benefit"), ["always"], [0.5, 1.0], 1.0)
        assert f"= 0.95; 8 seeds) Never's E at x1 is 10.00 ± {half(8):.2f}" in text
        assert "against 4.00 with the configured ambiguity gate" in text
        assert f"and {quiet:.2f} at x0.5 ({quiet / 10:.2f} of it): {verdict}" in text
        assert "0.50 of it are features seen again" in text
        assert text.endswith("The best deployment keeps 0.90 of it (Always).\n")
    make(tmp_path, "marker_benefit", first, ["noise_scale"], {})
    assert _plain_rule(Results(tmp_path, "marker_benefit"), ["always"], [0.5, 1.0], 1.0) == []


def test_report_says_whether_a_direct_rule_search_finds_what_the_learner_misses(tmp_path: Path) -> None:
    from lmslam.report.common import Results
    from lmslam.report.manhattan import _rule_search

    def search(train: dict[str, float], held: dict[str, float]) -> dict:
        best = min((a for a in train if a != "equidistant"), key=train.__getitem__)
        name = f"Best rule ({best})"
        held_out = summarize_runs(
            fake_rows({name if a == "best" else a: e for a, e in held.items()}, association="nn"),
            ["association"], METRICS, versus=name,
        )  # fmt: skip
        training = summarize_runs(fake_rows(train), [], ("E",), versus="equidistant")
        return {"runs": 8, "seed": 7, "rules": 2, "best": best, "best_name": name, "association": "nn",
                "training": training, "held_out": held_out, "both": []}  # fmt: skip

    def text(rule: dict) -> str:
        make(tmp_path, "manhattan", fake_rows({"ours": 3.0}, association="nn"), ["association"],
             {"rule_search": rule})  # fmt: skip
        (line,) = _rule_search(Results(tmp_path, "manhattan"), ["ours", "equidistant", "never"])
        return line

    # fake_rows' runs differ by the same offsets, so every paired difference is exact (p 0)
    held = {"best": 3.0, "ours": 3.0, "equidistant": 3.0, "never": 9.0}
    flattered = text(search({"a": 2.0, "b": 2.5, "equidistant": 3.0}, held))
    assert "over 2 rules" in flattered and "8 training seeds: the best there, a, has E 2.00" in flattered
    assert "against Equidistant's 3.00 on the same seeds (paired p <0.001)" in flattered
    assert "On the evaluation's seeds it has E 3.00 (Our approach 3.00, p 1.00; Equidistant 3.00" in flattered
    assert "below 1 of the 3 approaches in E. Its lead over Equidistant on the training" in flattered
    beats = text(search({"a": 2.0, "equidistant": 3.0}, {"best": 1.0, "ours": 6.0, "equidistant": 6.0}))
    assert beats.endswith("beats the learned policy, so the learner misses it.\n")
    nothing = text(search({"a": 3.0, "equidistant": 3.0}, {"best": 3.0, "ours": 3.0, "equidistant": 3.0}))
    assert nothing.endswith("E; over these features the search finds no rule significantly better than the "
                            "learned policy.\n")  # fmt: skip
    # over both seed sets, paired by seed, the rule is below ours: that is a rule the learner misses
    rule = search({"a": 3.0, "equidistant": 3.0}, {"best": 3.0, "ours": 3.0, "equidistant": 3.0})
    pooled = {rule["best_name"]: 2.0, "ours": 3.0, "equidistant": 3.0}
    rule["both"] = summarize_runs(fake_rows(pooled, runs=16, association="nn"), ["association"], ("E",),
                                  versus=rule["best_name"])  # fmt: skip
    paired = text(rule)
    assert "the replication's seeds (16 runs) it has 2.00 against ours 3.00" in paired
    assert "and Equidistant 3.00 (paired p <0.001 and <0.001)" in paired
    assert paired.endswith("beats the learned policy, so the learner misses it.\n")
    # below Never over both seed sets where ours is not (no replication of ours here): as good, not better
    level_rows = fake_rows({rule["best_name"]: 3.0, "ours": 3.0, "equidistant": 3.0, "never": 5.0}, runs=16,
                           association="nn")  # fmt: skip
    rule["both"] = summarize_runs(level_rows, ["association"], ("E",), versus=rule["best_name"])
    level = text(rule)
    assert "it is significantly below Never, where ours is not" in level
    assert level.endswith("a rule at least as good as the learned policy, but none significantly better.\n")
    make(tmp_path, "manhattan", fake_rows({"ours": 3.0}, association="nn"), ["association"], {})
    assert _rule_search(Results(tmp_path, "manhattan"), ["ours"]) == []


def test_report_says_whether_the_folds_rules_beat_the_learned_policies(tmp_path: Path) -> None:
    from lmslam.report.common import Results
    from lmslam.report.crossval import _fold_rules

    name = "Best rule of the fold"

    def summary(rule_e: dict[str, float], metrics: tuple[str, ...] = METRICS) -> list[dict]:
        rows = []  # ours has E 3 everywhere; Never 9
        for env, e in rule_e.items():
            rows += fake_rows({name: e, "ours": 3.0, "never": 9.0}, association="nn", environment=env)
        return summarize_runs(rows, ["association", "environment"], metrics, versus=name)

    def text(rule_e: dict[str, float], both: dict[str, float] | None = None) -> str:
        rule = {"runs": 40, "rules": 20, "name": name, "association": "nn", "held_out": summary(rule_e),
                "best": dict.fromkeys(rule_e, "junction, gap 3 m"),
                "both": summary(both, ("E",)) if both else []}  # fmt: skip
        make(tmp_path, "crossval", fake_rows({"ours": 3.0}, association="nn", environment="a"),
             ["association", "environment"], {"rule_search": rule})  # fmt: skip
        lines, notes = _fold_rules(Results(tmp_path, "crossval"), ["ours", "never"], ["a", "b"])
        noted.append(notes)
        return lines[0] if lines else ""

    noted: list[list[str]] = []  # the notes of each call
    better = text({"a": 1.0, "b": 2.9})
    assert noted[-1] == ["Table II: a simple rule chosen in the same training environments is significantly "
                         "below ours in 1 (a) of 2 environments (the rule search)."]  # fmt: skip
    assert "A direct search over 20 rules" in better and "(40 seeds each)" in better
    assert "the chosen rules average E 1.95 against ours 3.00" in better
    assert "lower than ours in 2 of 2 environments, significantly below it in 1 and above it in 0" in better
    assert "lowest mean E of all in 2: a rule chosen in the same training environments generalises" in better
    same = text({"a": 3.0, "b": 3.1})
    assert "lower than ours in 0 of 2 environments, significantly below it in 0 and above it in 0" in same
    assert same.endswith("finds nothing that the learned policies miss.\n") and noted[-1] == []
    mixed = text({"a": 1.0, "b": 5.0})
    assert "over the evaluation's and the replication's" not in mixed  # no replication
    assert "below it in 1 and above it in 1 (Welch)" in mixed
    assert mixed.endswith("neither is better everywhere.\n")
    assert text({}) == ""
    pooled = text({"a": 3.0, "b": 3.1}, both={"a": 2.0, "b": 3.0})  # below ours in a over both seed sets
    assert "over the evaluation's and the replication's seeds they average 2.50 against ours 3.00" in pooled
    assert "paired by seed, are significantly below ours in 1 (a) and above it in 0" in pooled
    assert pooled.endswith("generalises better: the learner misses it.\n")


@pytest.mark.parametrize(("resolved", "decided"), [(1, 15), (12, 15), (None, 15), (0, 0)])
def test_report_says_on_how_much_evidence_the_learned_policy_rests(tmp_path: Path, resolved, decided) -> None:
    rows = fake_rows({"ours": 25.5, "never": 25.0}, runs=10, association="nn")  # ours does not win: why
    known = {} if resolved is None else {"resolved": resolved, "alpha": 0.05}
    learning = LEARNING | {"decided": decided} | known
    make(tmp_path, "real_robot", rows, ["association"],
         {"environment": "office-8", "real_maps": False, "runs": 10, "approaches": ["ours", "never"],
          "associations": ["nn"], "detector": {"radius": 0.9, "range_sigma": 0.3, "bearing_sigma": 0.05},
          "n_features": 70, "learning": learning})  # fmt: skip
    text = build_report(tmp_path)
    if resolved is None or not decided:  # a policy.json from before the standard errors: nothing said
        assert "states it decides" not in text
        assert ("the prior in every state (no critic converged)" in text) == (resolved is not None)
        return
    assert f"its choice resolved in {resolved} of the 15 states it decides" in text  # the learning line
    share = f"Q(drop) - Q(keep) has a significant sign in {resolved} of the 15 states it decides"
    assert share in text
    few = "'policy stable' means that no choice flipped significantly, not that the choices are known"
    assert (few in text) == (resolved == 1)


def test_the_learning_line_says_what_the_critic_the_budget_cut_off_found() -> None:
    from lmslam.report.common import learning_line

    cut = LEARNING | {"converged": False, "stop_reason": "budget", "resolved": 0, "decided": 0}
    line = learning_line(cut | {"open_critic": {"compared": 14, "drop": 6, "keep": 0}})
    assert line.endswith(
        "the prior in every state (no critic converged); in the critic the budget cut off, Q(drop) - "
        "Q(keep) had a significant sign for dropping in 6 and for keeping in 0 of the 14 states it compared"
    )
    # promoted, yet the prior: the significant signs had not passed the tolerance (the wording had said both)
    line = learning_line(cut | {"open_critic": {"compared": 14, "drop": 6, "keep": 0},
                                "promoted_at_budget": True})  # fmt: skip
    assert line.endswith("states it compared (none of them yet within the convergence test's tolerance)")
    assert "cut off" not in learning_line(cut)  # a summary from before the open critic was kept


def test_report_calls_a_place_preference_learned_only_where_the_choices_are_resolved() -> None:
    from lmslam.report.manhattan import _place_preference

    shares = {"drops": {"corridor": 0.6, "junction": 0.4}, "decisions": {"corridor": 0.8, "junction": 0.2}}
    for learning, said in (
        ({}, "(a place preference it learned;"),  # a summary from before the standard errors
        ({"resolved": 9, "decided": 15}, "(a place preference it learned;"),
        ({"resolved": 2, "decided": 15}, "(with its choice resolved in only 2 of the 15 states it decides"),
    ):
        text = _place_preference(shares, learning)
        assert text.startswith("Where ours puts its markers: 0.40 of its drops are at junctions")
        assert said in text
    assert _place_preference({"drops": {"junction": 0.1}, "decisions": {"junction": 0.2}}, {}) == ""


@pytest.mark.parametrize(("ours", "side"), [(25.0, " (equal means)"), (25.5, " (ours higher)"), (24.9, "")])
def test_report_says_which_side_a_difference_that_is_not_significant_lies_on(
    tmp_path: Path, ours: float, side: str
) -> None:
    rows = fake_rows({"ours": ours, "never": 25.0}, runs=10, association="nn")
    make(tmp_path, "real_robot", rows, ["association"],
         {"environment": "office-8", "real_maps": False, "runs": 10, "approaches": ["ours", "never"],
          "associations": ["nn"], "detector": {"radius": 0.9, "range_sigma": 0.3, "bearing_sigma": 0.05},
          "n_features": 70, "learning": LEARNING})  # fmt: skip
    text = build_report(tmp_path)
    assert re.search(rf"errors \(Never: E p = [0-9.]+{re.escape(side)}, transl\.", text)


def test_the_versions_line_names_the_commits_that_computed_the_runs(tmp_path: Path) -> None:
    import json

    from lmslam.report import build_report
    from lmslam.results import git_commit

    versions = {"python": "3.11.7", "gtsam": "4.3.0"}
    for name in ("manhattan", "real_robot"):
        make(tmp_path, name, fake_rows({"ours": 2.0, "never": 3.0}, association="nn"), ["association"],
             {"environment": "fr079", "detector": {"radius": 0.9, "range_sigma": 0.3}, "n_features": 70,
              "associations": ["nn"], "approaches": ["ours", "never"], "learning": LEARNING})  # fmt: skip
        (tmp_path / name / "runs.csv").write_text("header\n" + "row\n" * 16)

    def sessions(name: str, *commits: tuple[str, int]) -> None:
        doc = {"sessions": [{**versions, "git_commit": c, "runs_at_start": n} for c, n in commits]}
        (tmp_path / name / "versions.json").write_text(json.dumps(doc))

    # manhattan: 10 runs on one commit, 6 on a dirty tree, then a session that only rewrote the outputs
    sessions("manhattan", ("a" * 40, 0), ("b" * 40 + "-dirty", 10), ("c" * 40, 16))
    sessions("real_robot", ("a" * 40, 0))
    text = build_report(tmp_path)
    assert ("Versions of the code that computed the runs: python 3.11.7, gtsam 4.3.0; the git commits each "
            "folder's sessions ran, with the runs each added (-dirty: the working tree had changes not yet "
            "committed): manhattan aaaaaaa (10 runs), bbbbbbb-dirty (6 runs); real_robot aaaaaaa (16 runs). "
            f"This report was written by git_commit {git_commit()}.") in text  # fmt: skip
    assert ("the RFID reader (a circular field of view of radius 0.9 m, the paper's; range sigma 0.3 m and "
            "bearing sigma") in text and "70 tags" in text  # fmt: skip
    sessions("manhattan", ("a" * 40, 0), ("c" * 40, 16))
    assert f"gtsam 4.3.0, git_commit {'a' * 40}. This report was" in build_report(tmp_path)  # c added nothing
    sessions("manhattan", (git_commit(), 0))
    sessions("real_robot", (git_commit(), 0))
    assert "This report was written" not in build_report(tmp_path)  # the runs' code wrote it
    (tmp_path / "real_robot" / "versions.json").write_text(json.dumps({**versions, "git_commit": "d" * 40}))
    assert "the last session that wrote the folder, not necessarily the code" in build_report(tmp_path)


def test_the_substitutions_name_the_front_end_gate_and_the_stop_rule_from_the_config(tmp_path: Path) -> None:
    make(tmp_path, "manhattan", fake_rows({"ours": 3.0, "uncertainty": 2.5, "never": 3.5}, association="nn"),
         ["association"],
         {"environment": "manhattan", "approaches": ["ours", "uncertainty", "never"]})  # fmt: skip
    assert "ambiguity gate" not in build_report(tmp_path)  # without its config.toml nothing is claimed
    (tmp_path / "manhattan" / "config.toml").write_text(
        '[episode.slam]\nconfidence = 0.95\nnew_feature_confidence = 0.99\noptimizer = "dogleg"\n'
        "max_iterations = 7\n[learn]\nalpha = 0.1\ntolerance = 0.5\nmin_count = 12\nmin_fraction = 0.2\n"
        "patience = 3\n[learn.policy]\ntau = 0.25\nprior_drop = 0.05\n"
    )
    text = build_report(tmp_path)
    assert "iSAM2 (dogleg steps, up to 7 relinearizations per update)" in text
    assert "within the chi2_2(0.95) gate" in text and "chi2_2(0.99) *ambiguity gate*" in text
    assert "confidence 0.9, tolerance 0.5 E, at least 12 first visits" in text and "at least 20% of" in text
    assert "for 3 generations" in text and "(tau 0.25)" in text and "prior p(drop) of 0.05" in text
    assert "**Uncertainty (beyond the paper)**" in text and "Density is tuned" not in text
    assert "`±` is the half-width of the 95 % confidence interval" in text


def test_the_report_says_on_which_model_density_was_tuned(tmp_path: Path) -> None:
    from lmslam.report import _density_tuning
    from lmslam.results import NUMBERS_REVISION

    make(tmp_path, "manhattan", fake_rows({"density": 3.0, "never": 3.5}, association="nn"), ["association"],
         {"environment": "manhattan", "approaches": ["density", "never"]})  # fmt: skip
    text = build_report(tmp_path)
    assert f"tuning seeds no evaluation uses (tuned at numbers revision {NUMBERS_REVISION})." in text
    tuned = tmp_path / "tuned.toml"
    tuned.write_text(f"numbers_revision = {NUMBERS_REVISION - 1}\n")
    assert f"**the numbers are at revision {NUMBERS_REVISION}**" in _density_tuning(tuned)


def test_an_order_of_means_says_where_the_printed_numbers_tie() -> None:
    from lmslam.report.common import ascending

    assert ascending({"B": 2.581, "A": 2.41, "C": 2.579}) == "A 2.41 < C 2.58 = B 2.58"
    assert ascending({"X": 15.44, "Y": 9.6}, digits=1, show="{name} ({value})") == "Y (9.6) < X (15.4)"
    assert ascending({}) == ""


def test_a_pose_error_above_nevers_is_said_to_be_above() -> None:
    from lmslam.report.real_robot import _versus

    assert (_versus(0.104), _versus(-0.052), _versus(-0.004)) == ("10% below", "5% above", "level with")


def test_a_sweep_whose_meta_predates_the_shared_section_says_how_to_rewrite_it(tmp_path: Path) -> None:
    rows = fake_rows({"always": 3.0, "never": 4.0}, association="nn", environment="manhattan",
                     robust_kernel="none")  # fmt: skip
    old_meta = {"environments": ["manhattan"], "kernels": ["none"], "runs": 8, "approaches": ["always"]}
    make(tmp_path, "robust_backend", rows, ["environment", "robust_kernel", "association"], old_meta)
    text = build_report(tmp_path)
    command = f"python -m experiments.robust_backend --out {tmp_path / 'robust_backend'}"  # its own folder
    assert f"`{command}` rewrites it from the journalled runs, running none" in text


def test_one_worker_is_singular() -> None:
    from lmslam.results import plural

    texts = (plural(1, "worker"), plural(2, "worker"), plural("?", "worker"))
    assert texts == ("1 worker", "2 workers", "? workers")


def _results(tmp_path: Path, rows: list[dict]) -> Any:
    """A results folder read back with hand-made summary rows."""
    from lmslam.report.common import Results

    return Results(tmp_path, "none").with_summary(rows)


def test_numbers_an_interval_and_a_runs_cell_as_tables_write_them() -> None:
    from lmslam.report.common import fixed, format_seeds, runs_cell, with_ci

    assert (fixed(3.14159), fixed(0.1234, 3)) == ("3.14", "0.123")
    assert fixed(float("inf")) == "–" and fixed(float("nan")) == "–"
    assert with_ci({"mean": 2.0, "half": 0.5}) == "2.00 ± 0.50"
    assert with_ci({"mean": 2.0, "half": float("nan")}) == "2.00"  # one run: no interval
    assert with_ci({"mean": float("nan"), "half": 0.5}) == "–" and with_ci(None) == "–"
    assert runs_cell({"n": 97, "failed": 3}) == "100 (3)" and runs_cell(None) == "–"
    assert (format_seeds(12345.4), format_seeds(float("inf"))) == ("12,345", "∞")


def test_significance_counts_only_a_lower_mean_with_p_below_alpha(tmp_path: Path) -> None:
    from lmslam.report.common import significance

    res = _results(tmp_path, [
        {"metric": "E", "approach": "ours", "mean": 2.0},
        {"metric": "E", "approach": "always", "mean": 3.0, "p_welch": 0.01},  # lower, significant
        {"metric": "E", "approach": "random", "mean": 3.0, "p_welch": 0.05},  # p = alpha: not below it
        {"metric": "E", "approach": "never", "mean": 2.0, "p_welch": 0.01},  # equal means: not lower
    ])  # fmt: skip
    won = significance(res, ["ours", "always", "random", "never"], ["E"])
    assert (won.lower, won.higher, won.tested) == (1, 0, 3)
    assert won.misses == ["Random: E p = 0.050", "Never: E p = 0.010 (equal means)"]
    # a significantly higher mean is counted, and said, apart from a higher one within the noise
    res = _results(tmp_path, [
        {"metric": "E", "approach": "ours", "mean": 2.0},
        {"metric": "E", "approach": "always", "mean": 1.0, "p_welch": 0.01},
        {"metric": "E", "approach": "random", "mean": 1.5, "p_welch": 0.30},
    ])  # fmt: skip
    won = significance(res, ["ours", "always", "random"], ["E"])
    assert (won.lower, won.higher, won.tested) == (0, 1, 2)
    assert won.misses == [
        "Always: E p = 0.010 (ours significantly higher)", "Random: E p = 0.30 (ours higher)"
    ]
    assert won.counts() == "lower in 0 and higher in 1 of 2 approach/error pairs"


def test_the_best_baseline_is_neither_ours_nor_never() -> None:
    from lmslam.report.common import best_baseline

    assert best_baseline({"ours": 1.0, "never": 2.0, "always": 3.0, "random": float("nan")}) == "always"
    assert best_baseline({"ours": 1.0, "never": 2.0}) is None


def test_how_far_two_pairs_see(tmp_path: Path) -> None:
    from lmslam.report.common import power_sentence

    row = {"metric": "E", "approach": "never", "n_paired": 2, "sd_paired": 1.0, "diff_paired": 0.5}
    assert power_sentence([row]).startswith("How far 2 paired seeds can see")
    assert power_sentence([row | {"n_paired": 1}]) == ""
    both = power_sentence([row, row | {"approach": "always", "diff_paired": 0.0}])
    assert both.endswith("would take 34 (Never) seeds; with Always no difference was measured.")  # not ∞


def test_diagnostics_are_averaged_only_over_groups_that_all_have_them(tmp_path: Path) -> None:
    from lmslam.report.common import mean_diagnostics

    res = _results(tmp_path, [
        {"metric": "E", "approach": "ours", "environment": "a", "mean": 2.0},
        {"metric": "E", "approach": "ours", "environment": "b", "mean": 4.0},
        {"metric": "marker_returns", "approach": "ours", "environment": "a", "mean": 1.0},
    ])  # fmt: skip
    assert mean_diagnostics(res, ["ours"], {"environment": "a"}, {"environment": "b"}) == {"ours": {"E": 3.0}}


def test_the_failures_note_names_only_approaches_that_failed(tmp_path: Path) -> None:
    from lmslam.report.common import failures_note

    res = _results(tmp_path, [
        {"metric": "E", "approach": "ours", "n": 7, "failed": 1},
        {"metric": "E", "approach": "never", "n": 8, "failed": 0},
    ])  # fmt: skip
    assert "and tests: Our approach 1 of 8. Failures" in failures_note(res)
    none_failed = _results(tmp_path, [{"metric": "E", "approach": "never", "n": 8, "failed": 0}])
    assert failures_note(none_failed) == ""


def test_a_share_below_or_above_nevers_rounds_to_the_nearest_percent() -> None:
    from lmslam.report.real_robot import _versus

    assert (_versus(0.096), _versus(-0.096), _versus(0.004)) == ("10% below", "10% above", "level with")


def test_a_gain_is_written_with_its_sign() -> None:
    from lmslam.report.marker_benefit import _gain

    assert _gain({"mean": 0.5, "half": 0.25, "n": 3}) == "+0.50 ± 0.25 (3 runs)"
    assert _gain({"mean": -0.96, "half": None, "n": 1}) == "-0.96 (1 run)"


def test_a_learning_summary_holding_a_mapping_is_one_run() -> None:
    from lmslam.report.common import learning_runs

    one = LEARNING | {"open_critic": {"compared": 14, "drop": 6, "keep": 0}}
    assert learning_runs({"learning": one}) == [one]
    assert learning_runs({"learning": {"0.9": LEARNING, "2.0": LEARNING}}) == [LEARNING, LEARNING]
    assert learning_runs({}) == []


def test_paired_comparisons_at_p_equal_to_alpha_are_not_significant(tmp_path: Path) -> None:
    from lmslam.report.crossval import _is_lowest, _paired_rows, _paired_wins
    from lmslam.report.manhattan import _paired_above

    rows = [{"p_paired": 0.05, "diff_paired": -1.0}, {"p_paired": 0.01, "diff_paired": -1.0},
            {"p_paired": 0.05, "diff_paired": 1.0}]  # fmt: skip
    assert _paired_wins(rows).startswith("ours is significantly lower in 1 and significantly higher in 0 of")
    res = _results(tmp_path, [
        {"metric": "E", "approach": "ours", "association": "nn", "environment": "a", "mean": 2.0},
        {"metric": "E", "approach": "always", "association": "nn", "environment": "a", "mean": 3.0,
         "p_paired": 0.05, "n_paired": 2, "sd_paired": 1.0},
        {"metric": "E", "approach": "never", "association": "nn", "environment": "a", "mean": 2.0,
         "p_paired": 0.01, "n_paired": 2, "sd_paired": 1.0},
    ])  # fmt: skip
    assert _paired_above(res, 2.5, ["always", "never"], "nn") == []  # always: above, but p = alpha
    assert [r["approach"] for r in _paired_rows(res, ["ours", "always", "never"], ["a"], "nn")] == ["always",
                                                                                                    "never"]
    assert _is_lowest(res, "ours", ["ours", "always", "never"], association="nn", environment="a")  # a tie


def test_the_learning_time_says_whether_each_learning_run_ended_stable(tmp_path: Path) -> None:
    for name, learning in (("manhattan", LEARNING),
                           ("real_robot", LEARNING | {"converged": False, "stop_reason": "episode budget"})):
        make(tmp_path, name, fake_rows({"ours": 2.0, "never": 3.0}, association="nn"), ["association"],
             {"environment": "office-8", "associations": ["nn"], "approaches": ["ours", "never"],
              "learning": learning})  # fmt: skip
    text = build_report(tmp_path)
    assert "Manhattan, 1,400 episodes in 9.00 min (0.39 s per episode; policy stable)." in text
    assert "counterpart, 1,400 episodes in 9.00 min (0.39 s per episode; stopped: episode budget);" in text


def test_the_substitutions_name_the_association_variants_only_beyond_the_first(tmp_path: Path) -> None:
    means = {"ours": 41.0, "equidistant": 40.0, "always": 30.0, "random": 80.0, "never": 300.0}
    rows = [r for x in ("nn", "jcbb") for r in fake_rows(means, association=x)]
    meta = {"dataset": "victoria-park", "runs": 8, "approaches": list(means)}
    make(tmp_path, "victoria_park", rows, ["association"], {**meta, "associations": ["nn", "jcbb"]})
    assert "**Association variants (beyond the paper)** in victoria_park (JCBB): evaluations" in build_report(
        tmp_path
    )
    make(tmp_path, "victoria_park", rows, ["association"], {**meta, "associations": ["nn"]})
    assert "Association variants" not in build_report(tmp_path)


def test_fr101_stands_in_for_fr106_in_fig_4_too(tmp_path: Path) -> None:
    """sensor_range names one ``environment``, not a list of them."""
    rows = fake_rows({"ours": 3.0, "never": 6.0}, association="nn", sensor_range=1.0)
    meta = {"environment": "fr101", "real_maps": True, "ranges": [1.0], "runs": 8,
            "learning": {"1": LEARNING}}  # fmt: skip
    make(tmp_path, "sensor_range", rows, ["association", "sensor_range"], meta)
    assert "FR101 (another Freiburg office building) takes its place in Fig. 4." in build_report(tmp_path)


def test_a_quick_run_is_said_to_check_the_pipeline_not_the_claims(tmp_path: Path) -> None:
    rows = fake_rows({"ours": 2.0, "never": 3.0}, association="nn")
    meta = {"environment": "manhattan", "associations": ["nn"], "approaches": ["ours", "never"]}
    make(tmp_path, "manhattan", rows, ["association"], meta)
    assert "**This is a quick run**" not in build_report(tmp_path)
    make(tmp_path, "manhattan", rows, ["association"], {**meta, "mode": "quick"})
    text = build_report(tmp_path)
    assert "Mode: quick." in text and "**This is a quick run**: few runs" in text
    assert "In a quick run, read these as checks of the pipeline" in text  # above its list of failed claims
    assert "**Where ours is only the prior**" not in text  # no learning summary: nothing said of it


def test_the_report_names_the_experiments_whose_learned_policy_is_the_prior(tmp_path: Path) -> None:
    rows = fake_rows({"ours": 2.0, "never": 3.0}, association="nn")
    meta = {"environment": "manhattan", "associations": ["nn"], "approaches": ["ours", "never"]}
    make(tmp_path, "manhattan", rows, ["association"], {**meta, "learning": {**LEARNING, "decided": 4}})
    rows = fake_rows({"ours": 3.0, "never": 6.0}, association="nn", sensor_range=1.0)
    learning = {"0.5": {**LEARNING, "decided": 3}, "1": {**LEARNING, "decided": 0}}
    make(tmp_path, "sensor_range", rows, ["association", "sensor_range"],
         {"environment": "fr101", "real_maps": True, "ranges": [0.5, 1.0], "runs": 8, "learning": learning})
    text = build_report(tmp_path)
    assert "**Where ours is only the prior**: in sensor_range (1 of 2 policies), the learned" in text
    make(tmp_path, "manhattan", rows, ["association"], {**meta, "learning": {**LEARNING, "decided": 0}})
    assert "only the prior**: in manhattan, sensor_range (1 of 2 policies), the" in build_report(tmp_path)


def test_a_report_whose_checked_claims_all_hold_says_so(tmp_path: Path) -> None:
    make(tmp_path, "manhattan", fake_rows({"ours": 3.0, "random": 9.0, "never": 16.0}, association="nn"),
         ["association"], {"environment": "manhattan", "runs": 8, "associations": ["nn"],
                           "approaches": ["ours", "random", "never"], "learning": LEARNING})  # fmt: skip
    text = build_report(tmp_path)
    assert "## Where the paper's claims do not hold here\n\n- Every claim checked below holds in these " \
        "results.\n" in text  # fmt: skip


def test_a_folder_with_a_meta_but_no_summary_is_not_run(tmp_path: Path) -> None:
    make(tmp_path, "manhattan", fake_rows({"ours": 3.0, "never": 16.0}, association="nn"), ["association"],
         {"environment": "manhattan", "associations": ["nn"], "approaches": ["ours", "never"]})  # fmt: skip
    (tmp_path / "manhattan" / "summary.csv").unlink()
    text = build_report(tmp_path)
    assert "## Fig. 1 and Fig. 3: the Manhattan world (Sec. V-B)\n\nNot run here" in text
    assert "Mode: nothing run." in text


def test_a_sections_mode_line_gives_its_wall_time_in_minutes(tmp_path: Path) -> None:
    make(tmp_path, "manhattan", fake_rows({"ours": 3.0, "never": 16.0}, association="nn"), ["association"],
         {"environment": "manhattan", "associations": ["nn"], "approaches": ["ours", "never"]})  # fmt: skip
    assert "*full run, 2 workers, 10.0 min wall time over its sessions.*" in build_report(tmp_path)


def test_the_learning_line_gives_the_default_alpha_and_a_promoted_open_critic() -> None:
    from lmslam.report.common import learning_line

    known = LEARNING | {"resolved": 3, "decided": 14}
    assert "its choice resolved in 3 of the 14 states it decides (sign of Q(drop) - Q(keep) significant at " \
        "0.05;" in learning_line(known)  # fmt: skip
    cut = known | {"open_critic": {"compared": 14, "drop": 6, "keep": 0}}
    promoted = "(its rows that passed the convergence test make the policy: at_budget = promote)"
    assert f"the critic the budget cut off {promoted}, Q(drop) - Q(keep) had" in learning_line(
        cut | {"promoted_at_budget": True}
    )
    assert promoted not in learning_line(cut) and promoted not in learning_line(
        cut | {"promoted_at_budget": False}
    )


def test_why_not_names_only_the_learning_runs_that_stopped_at_their_budget() -> None:
    from lmslam.report.common import why_not

    means = {"ours": 3.0, "always": 2.0, "never": 4.0}
    cut = LEARNING | {"converged": False, "episodes": 900}
    text = why_not(means, [LEARNING, cut], 0.2, "Table II")
    assert "1 of 2 learning runs stopped at their budget before the policy was stable (900 episodes)" in text
    assert "stopped at their budget" not in why_not(means, [LEARNING], 0.2, "Table II")


def test_a_place_preference_needs_more_drops_than_the_share_of_the_decision_points() -> None:
    from lmslam.report.manhattan import _place_preference

    level = {"drops": {"corridor": 0.8, "junction": 0.2}, "decisions": {"corridor": 0.8, "junction": 0.2}}
    assert _place_preference(level, {}) == ""  # drops exactly where the decisions are: no preference


def test_the_manhattan_verdict_counts_the_paired_wins_apart_from_welchs(tmp_path: Path) -> None:
    # the same offsets on every seed: paired, Uncertainty's 0.2 above ours is significant, by Welch it is not
    rows = fake_rows({"ours": 3.0, "uncertainty": 3.2, "never": 16.0}, association="nn")
    make(tmp_path, "manhattan", rows, ["association"],
         {"environment": "manhattan", "runs": 8, "associations": ["nn"],
          "approaches": ["ours", "uncertainty", "never"], "learning": LEARNING})  # fmt: skip
    text = build_report(tmp_path)
    assert ("- Manhattan: ours is significantly lower in 3 and higher in 0 of 6 approach/error pairs by "
            "Welch's test (6 lower and 0 higher paired by seed); against the paper's own baselines, lower in "
            "3 of 3.") in text  # fmt: skip


def test_the_paired_critics_policy_names_who_lies_below_and_who_above_it(tmp_path: Path) -> None:
    from lmslam.report.common import Results
    from lmslam.report.manhattan import _paired_critic

    both = summarize_runs(fake_rows({"paired": 3.0, "ours": 4.0, "never": 2.0}, runs=16, association="nn"),
                          ["association"], ("E",), versus="paired")  # fmt: skip
    pc = {"association": "nn", "phrase": "2 generations", "states": 0, "both": both}
    make(tmp_path, "manhattan", fake_rows({"ours": 3.0}, association="nn"), ["association"],
         {"paired_critic": pc})  # fmt: skip
    (text,) = _paired_critic(Results(tmp_path, "manhattan"), ["ours", "never"])
    assert "in 2 generations: it measured no difference yet (none passed its convergence test), so its " \
        "policy is the prior. Over the evaluation's and the replication's seeds (16 runs) its policy has " \
        "E 3.00 against ours 4.00 (paired p <0.001)" in text  # fmt: skip
    assert text.endswith("significantly below it, paired: Never; significantly above it: Our approach.\n")


def test_a_rule_significantly_above_an_approach_is_not_counted_below_it(tmp_path: Path) -> None:
    from lmslam.report.common import Results
    from lmslam.report.manhattan import _rule_search

    name = "Best rule (a)"
    held = summarize_runs(fake_rows({name: 5.0, "ours": 3.0, "equidistant": 8.0, "never": 9.0},
                                    association="nn"), ["association"], METRICS, versus=name)  # fmt: skip
    training = summarize_runs(fake_rows({"a": 2.0, "equidistant": 3.0}), [], ("E",), versus="equidistant")
    rule = {"runs": 8, "seed": 7, "rules": 2, "best": "a", "best_name": name, "association": "nn",
            "training": training, "held_out": held, "both": []}  # fmt: skip
    make(tmp_path, "manhattan", fake_rows({"ours": 3.0}, association="nn"), ["association"],
         {"rule_search": rule})  # fmt: skip
    (text,) = _rule_search(Results(tmp_path, "manhattan"), ["ours", "equidistant", "never"])
    assert "is significantly below 2 of the 3 approaches in E" in text  # Equidistant and Never, not ours
    assert "the learner misses it" not in text


def test_table_two_shows_every_paper_number_beside_ours_on_the_real_maps(tmp_path: Path) -> None:
    approaches = ["ours", "density", "always", "equidistant", "random", "never"]
    rows = []
    for env in ENVS:
        rows += fake_rows(dict(zip(approaches, (2.0, 3.0, 4.0, 5.0, 6.0, 10.0), strict=True)),
                          association="nn", environment=env)  # fmt: skip
    meta = {"environments": ENVS, "real_maps": True, "runs": 8, "associations": ["nn"],
            "approaches": approaches, "folds": {e: LEARNING for e in ENVS}}  # fmt: skip
    make(tmp_path, "crossval", rows, ["association", "environment"], meta)
    text = build_report(tmp_path)
    assert ("| Approach | Intel A paper | Intel A ours | Intel B paper | Intel B ours | FR079 A paper | "
            "FR079 A ours | FR079 B paper | FR079 B ours | FR106 paper | FR101 (for FR106) ours | Average "
            "paper | Average ours | ÷ Never paper | ÷ Never ours |") in text  # fmt: skip
    # Table II of the paper, row by row (Intel A, Intel B, FR079 A, FR079 B, FR106, average)
    paper = {
        "Our approach": "4.30 0.45 2.62 2.39 5.29 3.01", "Density": "4.95 0.53 3.03 2.74 7.99 3.85",
        "Always": "6.18 1.36 5.75 4.87 10.30 5.69", "Equidistant": "7.09 1.80 7.12 5.84 10.59 6.49",
        "Random": "6.65 4.93 7.68 7.34 13.07 7.93", "Never": "14.32 10.24 15.58 14.64 26.67 16.29",
    }  # fmt: skip
    for label, numbers in paper.items():
        cells = next(x for x in text.splitlines() if x.startswith(f"| {label} |")).split(" | ")
        assert " ".join(cells[1:11:2]) + " " + cells[11] == numbers


def test_table_two_on_other_real_maps_has_no_paper_columns_per_environment(tmp_path: Path) -> None:
    envs = ["intel-a", "intel-b"]
    rows = [r for e in envs for r in fake_rows({"ours": 2.0, "never": 10.0}, association="nn", environment=e)]
    make(tmp_path, "crossval", rows, ["association", "environment"],
         {"environments": envs, "real_maps": True, "runs": 8, "associations": ["nn"],
          "approaches": ["ours", "never"], "folds": {e: LEARNING for e in envs}})  # fmt: skip
    text = build_report(tmp_path)
    header = "| Approach | Intel A | Intel B | Average paper | Average ours | ÷ Never paper | ÷ Never ours |"
    assert header in text
    h = half(8)
    assert f"| Our approach | 2.00 ± {h:.2f} | 2.00 ± {h:.2f} | 3.01 | 2.00 | 0.18 | 0.20 |" in text


@pytest.mark.parametrize(("never", "said"), [(5.0, True), (12.0, False)])
def test_table_two_explains_a_never_far_below_the_papers(tmp_path: Path, never: float, said: bool) -> None:
    envs = ["intel-a", "intel-b"]
    rows = [r for e in envs
            for r in fake_rows({"ours": 2.0, "never": never}, association="nn", environment=e)]  # fmt: skip
    make(tmp_path, "crossval", rows, ["association", "environment"],
         {"environments": envs, "real_maps": True, "runs": 8, "associations": ["nn"],
          "approaches": ["ours", "never"], "folds": {e: LEARNING for e in envs}})  # fmt: skip
    text = build_report(tmp_path)
    assert (f"Our Never averages E = {never:.2f} against the paper's 16.29." in text) == said


def test_ours_is_lowest_where_another_approach_has_no_mean(tmp_path: Path) -> None:
    from lmslam.report.crossval import _lowest_in

    res = _results(tmp_path, [
        {"metric": "E", "approach": "ours", "association": "nn", "environment": "a", "mean": 2.0},
        {"metric": "E", "approach": "always", "association": "nn", "environment": "a", "mean": 3.0},
        {"metric": "E", "approach": "ours", "association": "nn", "environment": "b", "mean": 2.0},
        {"metric": "E", "approach": "always", "association": "nn", "environment": "b", "mean": float("nan")},
    ])  # fmt: skip
    assert _lowest_in(res, ["ours", "always", "never"], ["a", "b"], "nn") == ["a", "b"]



def test_an_approach_without_an_average_does_not_keep_ours_from_the_lowest(tmp_path: Path) -> None:
    """Every Always run failed in intel-b: it has no average, and ours, lowest wherever it was compared,
    holds Table II's claim."""
    envs, rows = ["intel-a", "intel-b"], []
    for e in envs:
        rows += fake_rows({"ours": 2.0, "always": 3.0, "never": 10.0}, association="nn", environment=e)
    for r in rows:
        r["failed"] = r["failed"] or (r["approach"] == "always" and r["environment"] == "intel-b")
    make(tmp_path, "crossval", rows, ["association", "environment"],
         {"environments": envs, "real_maps": True, "runs": 8, "associations": ["nn"],
          "approaches": ["ours", "always", "never"], "folds": {e: LEARNING for e in envs}})  # fmt: skip
    text = build_report(tmp_path)
    assert "**Here:** holds (lowest mean E in every held-out environment and on average)." in text
    assert "Table II: ours is not the lowest everywhere." not in text

def marker_benefit_meta(**extra: object) -> dict:
    """A marker_benefit meta.json: the pose-consistency check, the gain by returns and two headrooms (one on
    a single seed, too few to show) at x1."""
    from lmslam.report.marker_benefit import OWN_ASSOCIATIONS

    room = {
        "seeds": 3, "schedules": 5, "select_draws": 1, "correlation": 0.3, "p_welch_vs_equidistant": 0.01,
        "place_sd": 0.4, "needed_runs": 40, "needed_vs_equidistant": 2.5,
        "first": {"best": 2.0, "best_first": 2.0},
        "test": {"best": 3.2, "best_first": 3.3, "mean": 3.5, "equidistant": 3.0, "never": 4.0},
        "drop_shares": {"chosen": {"doorway": 0.33, "room": 0.60, "corridor": 0.07},
                        "all": {"doorway": 0.30, "room": 0.62, "corridor": 0.08}},
    }  # fmt: skip
    return {
        "environment": "manhattan", "runs": 8, "noise_scales": [0.5, 1.0],
        "approaches": ["always", "equidistant", "never"],
        "pose_consistency": {"as configured": {"1": {"beyond_999": 0.05, "median": 4.0}},
                             "rebuilt every scan": {"1": {"beyond_999": 0.002, "median": 2.4}},
                             OWN_ASSOCIATIONS: {"1": {"beyond_999": 0.03, "median": 3.1}}},
        "gain_by_returns": {"1": {"0": {"mean": 0.0, "half": 0.1, "n": 10},
                                  "2": {"mean": -0.5, "half": 0.2, "n": 8},
                                  "10": {"mean": -1.2, "half": 0.3, "n": 5}}},
        "headroom": {"manhattan": room, "office-6": room | {"seeds": 1}},
        **extra,
    }  # fmt: skip


def test_report_says_how_much_markers_can_gain_at_all(tmp_path: Path) -> None:
    # the best deployment: Always at x0.5 (0.90 of Never's E), Equidistant at x1 (0.80)
    rows = fake_rows({"always": 3.6, "equidistant": 3.8, "never": 4.0}, noise_scale=0.5)
    rows += fake_rows({"always": 7.2, "equidistant": 6.4, "never": 8.0}, noise_scale=1.0)
    make(tmp_path, "marker_benefit", rows, ["noise_scale"], marker_benefit_meta())
    text = build_report(tmp_path)
    assert ("keeps at least 0.80 of Never's E at every noise scale from x0.5 to x1 (lowest: Equidistant at "
            "x1); in the paper, Always alone keeps 0.35 and the learned policy 0.18.") in text  # fmt: skip
    sd = float(np.linspace(-1.5, 1.5, 8).std(ddof=1))
    assert ("so a policy has less to win: at x1 the best deployment removes 1.60 E on average, against a "
            f"run-to-run standard deviation of Never's E of {sd:.2f}.") in text  # fmt: skip
    assert "- Markers gain less in `manhattan` than in the paper's Table II: the best baseline or " \
        "heuristic keeps >= 0.80 of Never's E at every odometry noise from x0.5 to x1 (the paper's Always " \
        f"0.35; 8 runs per approach and scale, Never's E at x1 8.00 ± {half(8):.2f})" in text  # fmt: skip
    assert ("at x1, 5.0% of the poses lie beyond chi2_3(0.999) (0.1 % if consistent; median NEES 4.00 "
            "against 2.37): over-confident, and every association gate, computed from it, with it. Rebuilt "
            "every scan (`slam.local_map_scans = 1`) it is 0.2% (2.40). With the associations NN makes "
            "itself, rebuilt every scan, it is 3.0% (3.10): over-confident, with the association's own "
            "errors the only change.") in text  # fmt: skip
    # the returns' counts are numbers: 10 is the most, not "2"
    assert ("is +0.00 ± 0.10 (10 runs) in runs whose markers came back 0 times and -1.20 ± 0.30 (5 runs) in "
            "runs with 10 or more returns") in text  # fmt: skip
    # the headroom: on one seed it is not shown
    assert "Does it matter where the markers go? In Manhattan, of 5 random schedules per seed (3 seeds" in (
        text
    )
    assert "In office-6" not in text and "headroom-office-6" not in text
    assert "correlates between the first and the test draw at 0.30: most of a lucky schedule's lead is the " \
        "sensor noise's" in text  # fmt: skip
    # lowest on the test draw among the random schedules, but above Equidistant: not below it, whatever p says
    assert "The clairvoyant choice is not significantly below Equidistant on the test draw (p = 0.010" in text
    assert ("The clairvoyant choices' drops fall on the place classes as all schedules' do (the largest "
            "difference: doorway 33% of their drops against 30%)") in text  # fmt: skip
    # where a deployment keeps less of Never's E than the paper's Always, nothing is said to be missing
    rows = [{**r, "E": r["E"] - 4.4} if r["approach"] == "equidistant" and r["noise_scale"] == 1.0 else r
            for r in rows]  # fmt: skip
    make(tmp_path, "marker_benefit", rows, ["noise_scale"], marker_benefit_meta())
    text = build_report(tmp_path)
    assert "(lowest: Equidistant at x1)" in text and "Markers gain less" not in text


def test_the_plain_rule_at_a_single_noise_scale_says_nothing_of_the_drift(tmp_path: Path) -> None:
    from lmslam.report.common import Results
    from lmslam.report.marker_benefit import _plain_rule

    rows = fake_rows({"always": 9.0, "never": 10.0}, noise_scale=1.0)
    for r in rows:
        r["E_unrecognised"] = r["E"] / 2
    summary = summarize_runs(rows, ["noise_scale"], ("E", "E_unrecognised"), versus="never")
    rule = {"runs": 8, "new_feature_confidence": 0.95, "summary": summary}
    make(tmp_path, "marker_benefit", fake_rows({"always": 3.0, "never": 4.0}, noise_scale=1.0),
         ["noise_scale"], {"plain_rule": rule})  # fmt: skip
    (text,) = _plain_rule(Results(tmp_path, "marker_benefit"), ["always"], [1.0], 1.0)
    assert "(the paper's Never: 16.29 on average in Table II); 0.50 of it are features seen again" in text


def test_report_notes_where_fig_4s_claims_do_not_show(tmp_path: Path) -> None:
    rows = [r for s in (2.0, 0.5) for r in fake_rows({"ours": 3.0, "never": 6.0}, association="nn",
                                                     sensor_range=s)]  # fmt: skip
    # at 0.5 m more drops in doorways than at 2 m, but fewer than the doorways' share of the decision points
    shares = {"2": {"drops": {"doorway": 0.04}, "decisions": {"doorway": 0.2}, "n": 50},
              "0.5": {"drops": {"doorway": 0.1}, "decisions": {"doorway": 0.2}, "n": 50}}  # fmt: skip
    spread = {"2": {"distance": 0.1, "place": 0.9}, "0.5": {"distance": 0.2, "place": 0.1}}
    make(tmp_path, "sensor_range", rows, ["association", "sensor_range"],
         {"environment": "fr101", "real_maps": True, "ranges": [2.0, 0.5], "runs": 8,
          "learning": {"2": LEARNING, "0.5": LEARNING}, "place_shares": shares, "policy_spread": spread})
    text = build_report(tmp_path)
    assert "at 0.5 m 5 of 50 drops (10%) are in doorways, which are 20% of the decision points (one-sided " \
        "binomial p = 0.98); at 2 m 2 of 50 (4%; one-sided Fisher p = 0.22 that the 0.5 m share is " \
        "larger): the doorway preference is not shown." in text  # fmt: skip
    assert "0.5 m 0.20 / 0.10, 2 m 0.10 / 0.90: distance mattering more and place less with the larger " \
        "range does not show." in text  # fmt: skip
    assert "- Fig. 4: the small-range policy does not prefer doorways more than the large-range one." in text
    assert "- Fig. 4: the larger range does not shift the policy from place to distance." in text


def test_one_doorway_drop_more_by_share_is_no_doorway_preference() -> None:
    from lmslam.report.sensor_range import _doorway_preference

    # a quick run's counts: one doorway drop at each range, 1/24 against 1/27 and the doorways' 2 %
    small = {"drops": {"doorway": 1 / 24}, "decisions": {"doorway": 0.017}, "n": 24}
    large = {"drops": {"doorway": 1 / 27}, "decisions": {"doorway": 0.019}, "n": 27}
    notes: list[str] = []
    (line,) = _doorway_preference(small, large, 0.5, 2.0, notes)
    assert "at 0.5 m 1 of 24 drops (4%) are in doorways" in line and "at 2 m 1 of 27 (4%;" in line
    assert line.endswith("the doorway preference is not shown.\n") and len(notes) == 1
    assert _doorway_preference(small, {}, 0.5, 2.0, notes) == []  # no shares at the large range: no verdict


def test_a_doorway_heuristic_lower_but_not_significantly_is_not_said_to_lower_e(tmp_path: Path) -> None:
    rows = doorway_rows(2.9)
    for r in rows:  # Doorway 0.1 below ours on average, +-1 around it seed by seed: no paired significance
        if r["approach"] == "doorway":
            r["E"] += 1.0 if r["seed"] % 2 else -1.0
    doorway_folder(tmp_path, rows)
    text = build_report(tmp_path)
    assert "at 0.5 m: E 2.90 against ours 3.00 (paired p 0." in text
    assert "lower E here" not in text and "a preference for doorways shows no gain in E here." in text


def test_a_tie_breaks_victoria_parks_strict_ordering(tmp_path: Path) -> None:
    means = {"ours": 20.0, "equidistant": 20.0, "always": 26.0, "random": 78.0, "never": 130.0}
    make(tmp_path, "victoria_park", fake_rows(means, association="nn"), ["association"],
         {"dataset": "victoria-park", "runs": 8, "approaches": list(means), "associations": ["nn"],
          "learning": LEARNING})  # fmt: skip
    text = build_report(tmp_path)
    assert "**Here:** the ordering does not hold: Our approach (20.0) ≥ Equidistant (20.0), p = " in text


def table1(learning: dict = LEARNING, associations: tuple[str, ...] = ("nn",)) -> dict:
    """The meta.json of a Table I analog run."""
    return {"environment": "office-8", "real_maps": False, "runs": 10, "approaches": ["ours", "never"],
            "associations": list(associations), "n_features": 70, "learning": learning,
            "detector": {"radius": 0.9, "range_sigma": 0.3, "bearing_sigma": 0.05}}  # fmt: skip


def test_table1_notes_a_large_fall_of_the_pose_errors_that_is_not_significant(tmp_path: Path) -> None:
    rows = []  # two runs each: ours 60 % below Never in every error, at a spread no test resolves
    for approach, values in (("ours", (1.0, 19.0)), ("never", (24.0, 26.0))):
        for seed, e in enumerate(values):
            rows.append({"association": "nn", "approach": approach, "seed": seed, "E": e, "trans_err": e / 10,
                         "rot_err": e / 100, "ate": e / 5, "failed": False})  # fmt: skip
    unstable = LEARNING | {"converged": False, "stop_reason": "episode budget"}
    make(tmp_path, "real_robot", rows, ["association"], table1(unstable))
    text = build_report(tmp_path)
    size = ("its translational error is 60% below Never's and its rotational error 60% below, against the "
            "paper's 76% and 62% below")  # fmt: skip
    assert f"- Table I analog: {size}; significantly lower in 0 and higher in 0 of 3 errors." in text
    # lower in every error: no explanation of why ours does not win, though its learning was cut off
    assert "Why, as far as we can tell" not in text


def test_table1_says_when_every_front_end_gives_the_same_numbers(tmp_path: Path) -> None:
    rows = [r for x in ("nn", "jcbb")
            for r in fake_rows({"ours": 18.0, "never": 25.0}, runs=10, association=x)]  # fmt: skip
    make(tmp_path, "real_robot", rows, ["association"], table1(associations=("nn", "jcbb")))
    said = "Every front end gives the same means and intervals here"
    assert said in build_report(tmp_path)
    rows = [{**r, "E": r["E"] + 1.0} if r["association"] == "jcbb" else r for r in rows]
    make(tmp_path, "real_robot", rows, ["association"], table1(associations=("nn", "jcbb")))
    text = build_report(tmp_path)
    assert "| Approach | E (NN) | E (JCBB) |" in text and said not in text


def test_a_variant_counts_only_deployments_below_nevers_e(tmp_path: Path) -> None:
    column = "robust_kernel"
    rows = []  # Random is significantly above Never's E under both kernels: not below it
    for v in ("none", "cauchy"):
        rows += fake_rows({"always": 3.0, "random": 5.0, "never": 4.0}, association="nn",
                          environment="manhattan", **{column: v})  # fmt: skip
    make(tmp_path, "robust_backend", rows, ["environment", column, "association"],
         {"environments": ["manhattan"], "variant_column": column, "variants": ["none", "cauchy"],
          "variant_labels": ["none", "cauchy"], "runs": 8, "approaches": ["always", "random", "never"]},
         versus="never")  # fmt: skip
    assert "| Significantly below Never's E | 1 of 2 | 1 of 2 |" in build_report(tmp_path)


def test_the_robust_back_end_names_no_approach_it_did_not_run(tmp_path: Path) -> None:
    from lmslam.report.common import Results, robust_variant

    first = fake_rows({"ours": 3.0, "uncertainty": 2.5, "never": 3.5}, association="nn")
    robust = fake_rows({"ours": 1.0, "never": 4.0}, association="nn")  # Uncertainty not run robustly
    rb = {"kernel": "cauchy", "scale": 1.0, "runs": 8, "association": "nn",
          "summary": summarize_runs(robust, ["association"], METRICS),
          "gaussian": summarize_runs(first, ["association"], METRICS)}  # fmt: skip
    make(tmp_path, "manhattan", first, ["association"], {"robust_backend": rb})
    (text,) = robust_variant(Results(tmp_path, "manhattan"), ["ours", "uncertainty", "never"], "nn")
    assert ("Ours is significantly lower in 3 and higher in 0 of 3 approach/error pairs by Welch's test "
            "(lower in all three errors than Never), and lower in 3 and higher in 0 of 3 approach/error "
            "pairs paired by seed (lower in all three errors than Never).") in text  # fmt: skip


def test_victoria_parks_order_with_the_robust_back_end_runs_from_the_lowest_e(tmp_path: Path) -> None:
    gaussian = {"ours": 41.0, "equidistant": 40.0, "always": 30.0, "random": 80.0, "never": 300.0}
    group = ["association"]
    for robust, order, holds in (
        ({"ours": 9.0, "equidistant": 12.0, "always": 20.0, "random": 50.0, "never": 70.0},
         "Our approach (9.0) < Equidistant (12.0) < Always (20.0) < Random (50.0) < Never (70.0)", "holds"),
        ({"ours": 15.0, "equidistant": 12.0, "always": 20.0, "random": 50.0, "never": 70.0},
         "Equidistant (12.0) < Our approach (15.0) < Always (20.0) < Random (50.0) < Never (70.0)",
         "does not hold"),
    ):  # fmt: skip
        rb = {"kernel": "cauchy", "scale": 1.0, "runs": 8, "association": "nn",
              "summary": summarize_runs(fake_rows(robust, association="nn"), group, METRICS),
              "gaussian": summarize_runs(fake_rows(gaussian, association="nn"), group, METRICS)}  # fmt: skip
        make(tmp_path, "victoria_park", fake_rows(gaussian, association="nn"), group,
             {"dataset": "victoria-park", "runs": 8, "approaches": list(gaussian), "associations": ["nn"],
              "learning": LEARNING, "robust_backend": rb})  # fmt: skip
        text = build_report(tmp_path)
        assert f"With the robust back end: {order}: the paper's ordering {holds} there.\n" in text


def test_fig_4_says_nothing_of_the_evidence_unless_every_range_records_it(tmp_path: Path) -> None:
    rows = [r for s in (2.0, 0.5) for r in fake_rows({"ours": 3.0, "never": 6.0}, association="nn",
                                                     sensor_range=s)]  # fmt: skip
    known = LEARNING | {"decided": 14, "resolved": 3, "alpha": 0.05}
    make(tmp_path, "sensor_range", rows, ["association", "sensor_range"],
         {"environment": "fr101", "real_maps": True, "ranges": [2.0, 0.5], "runs": 8,
          "learning": {"2": known, "0.5": LEARNING}})  # fmt: skip
    text = build_report(tmp_path)
    assert "## Fig. 4: adaptation to the sensor range (Sec. V-D)" in text
    assert "How much of the panels is evidence" not in text


def test_the_noise_scales_where_the_configured_estimator_is_over_confident_are_named() -> None:
    from lmslam.report.marker_benefit import _overconfident_elsewhere

    shares = {"as configured": {"0.5": {"beyond_999": 0.0}, "1": {"beyond_999": 0.002},
                                "2": {"beyond_999": 0.035}, "4": {"beyond_999": 0.2}}}  # fmt: skip
    assert _overconfident_elsewhere(shares, 1.0) == (
        " As configured it is over-confident at x2 (3.5%), x4 (20.0%): the gates there are too narrow."
    )
    at_x4 = _overconfident_elsewhere(shares, 4.0)
    assert at_x4.startswith(" As configured it is over-confident at x2 (3.5%):")
    assert _overconfident_elsewhere({}, 1.0) == ""
    assert _overconfident_elsewhere({"as configured": {}}, 1.0) == ""


def test_fig_3_states_the_world_and_the_robot_it_ran_with(tmp_path: Path) -> None:
    """From the config the run wrote: the paper states its set-up in prose, the report beside it."""
    make(tmp_path, "manhattan", fake_rows({"ours": 3.0, "never": 4.0}, association="nn"), ["association"],
         {"environment": "manhattan", "approaches": ["ours", "never"], "runs": 8})  # fmt: skip
    assert "Set-up:" not in build_report(tmp_path)  # no config.toml: nothing made up
    (tmp_path / "manhattan" / "config.toml").write_text(
        'environment = "manhattan"\nn_features = 48\n[episode.sim]\nmarkers = 3\ndecision_every_m = 1.0\n'
        "[episode.sim.detector]\nradius = 1.5\nrange_sigma = 0.05\nbearing_sigma = 0.02\n"
        "[episode.sim.battery]\ncapacity_m = 300.0\n[episode.slam]\nconfidence = 0.99\n"
    )
    text = build_report(tmp_path)
    assert "Set-up: `manhattan`: The paper's Manhattan-like world (Sec. V-B, Fig. 1): 6 x 6 blocks" in text
    assert ("; 48 features instead. The robot carries 3 markers, drives 300.0 m on a battery, decides every "
            "1.0 m and detects features within 1.5 m (range sigma 0.05 m, bearing sigma 0.02 rad; the "
            "paper's: 5 markers, 2.0 m); the SLAM front end gates at 0.99 (`manhattan/config.toml` has the "
            "rest).") in text  # fmt: skip


def test_a_report_of_nothing_run_has_no_empty_section_and_no_pool_of_none(tmp_path: Path) -> None:
    from lmslam.report import build_report

    text = build_report(tmp_path)
    assert "Not run here" in text and "None worker" not in text and "## Substitutions" not in text


def test_the_report_names_an_association_method_of_ones_own_by_its_short_name(tmp_path: Path) -> None:
    """As the drivers' tables do: not its whole spec in capitals."""
    mine = "mylab.association:nn_gate_90"
    means = {"ours": 41.0, "equidistant": 40.0, "always": 30.0, "random": 80.0, "never": 300.0}
    rows = [r for x in ("nn", mine) for r in fake_rows(means, association=x)]
    meta = {"dataset": "victoria-park", "runs": 8, "approaches": list(means), "associations": ["nn", mine]}
    make(tmp_path, "victoria_park", rows, ["association"], meta)
    text = build_report(tmp_path)
    assert "| Approach | E (nn_gate_90) | ÷ Never (nn_gate_90) |" in text
    assert "in victoria_park (nn_gate_90): evaluations" in text and mine.upper() not in text


def test_a_sweeps_section_names_an_association_method_other_than_nn(tmp_path: Path) -> None:
    """Else its numbers read as plain NN's."""
    mine, rows = "mylab.association:nn_gate_90", []
    for v, means in (("none", {"always": 3.0, "never": 4.0}), ("cauchy", {"always": 2.0, "never": 5.0})):
        rows += fake_rows(means, association=mine, environment="manhattan", robust_kernel=v)
    meta = {"environments": ["manhattan"], "variant_column": "robust_kernel", "variants": ["none", "cauchy"],
            "variant_labels": ["none", "cauchy"], "runs": 8, "approaches": ["always", "never"],
            "variant_description": "Kernels.", "associations": [mine]}  # fmt: skip
    groups = ["environment", "robust_kernel", "association"]
    make(tmp_path, "robust_backend", rows, groups, meta, versus="never")
    text = build_report(tmp_path)
    assert "8 runs per approach, environment and variant, association nn_gate_90, the same seeds" in text
    nn = [{**r, "association": "nn"} for r in rows]
    make(tmp_path, "robust_backend", nn, groups, {**meta, "associations": ["nn"]}, versus="never")
    assert "8 runs per approach, environment and variant, the same seeds" in build_report(tmp_path)
