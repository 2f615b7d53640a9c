"""experiments.sensor_range's config: the detector radii it learns one policy for each."""

import pytest

from experiments.sensor_range import SensorRangeConfig
from lmslam.config import from_dict
from lmslam.errors import ConfigError


@pytest.mark.parametrize("ranges", [[], [-1.0], [2.0, float("nan")], [1.0, 1.0]])
def test_bad_ranges_name_their_key(ranges: list[float]) -> None:
    with pytest.raises(ConfigError, match="'ranges'"):
        from_dict(SensorRangeConfig, {"ranges": ranges})


def test_the_default_ranges_are_the_papers() -> None:
    assert SensorRangeConfig().ranges == (2.0, 1.0, 0.5)


def test_policy_spread_takes_each_axis_range_over_the_learned_cells(monkeypatch: pytest.MonkeyPatch) -> None:
    """A place column with one learned distance bin has no range along the distance."""
    import numpy as np

    import lmslam.plots.policy
    from experiments.sensor_range import policy_spread

    p = np.array([[0.1, 0.9, 0.7], [0.5, 0.6, 0.3]])  # distance bins x place classes
    learned = np.array([[True, True, False], [True, True, True]])
    monkeypatch.setattr(lmslam.plots.policy, "policy_grid", lambda policy: (p, learned))
    spread = policy_spread(None)
    assert spread["distance"] == pytest.approx((0.4 + 0.3) / 2)  # per place class, over the distance bins
    assert spread["place"] == pytest.approx((0.8 + 0.3) / 2)  # per distance bin, over the place classes


def test_the_tables_share_the_drops_of_ours_over_the_classes_with_decision_points(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where ours dropped, per range, beside where it could have: a class it never dropped at but passed
    is a column; ours is not compared with itself. (The figures are left out: slow to draw.)"""
    import json

    import lmslam.plots.policy
    from experiments.common.cli import parse_args
    from experiments.common.learning import Learned
    from experiments.common.runs import PLACE_KEYS
    from experiments.sensor_range import SensorRange
    from lmslam.learn.config import LearnConfig
    from lmslam.policy.tabular import SoftmaxPolicy

    cfg = tmp_path / "tiny.toml"
    cfg.write_text('ranges = [2.0, 1.0]\n[evaluation]\nruns = 3\napproaches = ["ours", "never"]\n')
    exp = SensorRange(parse_args("sensor_range", "t", ["--out", str(tmp_path / "out"), "--config", str(cfg)]))
    drawn: list[dict] = []
    monkeypatch.setattr(lmslam.plots.policy, "plot_policies",
                        lambda *a, **kw: drawn.append({"args": a, **kw}))  # fmt: skip
    monkeypatch.setattr(exp, "place_figure", lambda *_: None)
    none = {**{f"drops_{p}": 0 for p in PLACE_KEYS}, **{f"decisions_{p}": 0 for p in PLACE_KEYS}}
    metrics = {"trans_err": 0.1, "rot_err": 0.01, "ate": 0.1, "E_unrecognised": 0.0, "marker_returns": 1,
               "markers_dropped": 3}  # fmt: skip
    rows = []
    for r in (2.0, 1.0):
        for seed in range(3):
            common = {"sensor_range": r, "association": "nn", "seed": seed, "failed": False, **metrics,
                      **none, "decisions_corridor": 6, "decisions_junction": 2}  # fmt: skip
            rows += [
                {**common, "approach": "ours", "E": 2.0 + seed, "drops_corridor": 3},
                {**common, "approach": "never", "E": 5.0 + seed, "markers_dropped": 0, "decisions_room": 4},
            ]
    policy = SoftmaxPolicy.uniform(LearnConfig().policy)
    learned = {r: Learned(policy, tmp_path / "learn" / f"r{r:g}", 1.0, 4, 1, 0, "budget", False, "replace")
               for r in (2.0, 1.0)}  # fmt: skip
    exp.summarize(rows, learned)
    table = (tmp_path / "out" / "table.md").read_text()
    assert "| Range | drops (all 3 runs) | corridor | junction |" in table  # not room: only Never passed one
    assert "| 2 m | 9 | 100% (75%) | 0% (25%) |" in table
    e_rows = [line for line in table.splitlines() if line.startswith("| 2 m | ")][1:]
    assert e_rows[0].startswith("| 2 m | Our approach | 3.00 ± ") and " |  | 3.0 | 1.0 |" in e_rows[0]
    assert e_rows[1].startswith("| 2 m | Never | 6.00 ± ") and "| 0.021 | 0.0 | 1.0 |" in e_rows[1]
    meta = json.loads((tmp_path / "out" / "meta.json").read_text())
    assert meta["place_shares"]["1"]["n"] == 9 and meta["place_shares"]["1"]["drops"]["corridor"] == 1.0
    # Fig. 4 has a column for every class a decision point had, learned or not (junction: never dropped at)
    assert [d["places"] for d in drawn] == [["corridor", "junction"]] * 2  # PNG and PDF
    titles = drawn[0]["args"][2]
    assert titles[0] == "sensor range 2 m\nnot converged (budget); every cell the prior"


def test_each_range_learns_in_a_folder_named_by_it(tmp_path) -> None:
    from experiments.common.cli import parse_args
    from experiments.sensor_range import SensorRange

    exp = SensorRange(parse_args("sensor_range", "t", ["--out", str(tmp_path), "--estimate"]))
    names = [exp._folder(r).name for r in (2.0, 0.5)]
    assert [n.split("-")[-2] for n in names] == ["r2", "r0.5"]
    assert names[0].startswith(f"{exp.environment}-r2-")


def test_without_ours_there_is_no_fig_4_and_the_config_says_so() -> None:
    """Fig. 4 is the policies learned per range: without ours one error names the key and says why."""
    with pytest.raises(ConfigError, match=r"'evaluation.approaches': must name 'ours': Fig. 4 is about the "):
        from_dict(SensorRangeConfig, {"evaluation": {"approaches": ["doorway", "never"]}})
