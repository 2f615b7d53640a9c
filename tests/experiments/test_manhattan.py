"""experiments.manhattan helpers: the representative seed of Fig. 1 / Fig. 5 and the significance table."""

import pytest

from experiments.common.tables import significance_table
from experiments.manhattan import representative_seed
from lmslam.results import summarize_runs


def row(approach: str, seed: int, e: float, failed: bool = False) -> dict:
    return {"approach": approach, "seed": seed, "E": e, "trans_err": e / 10, "rot_err": e / 100, "ate": e,
            "failed": failed, "association": "nn"}  # fmt: skip


def test_representative_seed_is_the_median_gain() -> None:
    # gains (never - ours): seed 1: 1, seed 2: 5, seed 3: 9, seed 4 failed (left out)
    rows = [row("never", s, e) for s, e in ((1, 4), (2, 8), (3, 12), (4, 9))]
    rows += [row("ours", 1, 3), row("ours", 2, 3), row("ours", 3, 3), row("ours", 4, 0, failed=True)]
    assert representative_seed(rows, "nn") == 2
    assert representative_seed(rows, "nn", quantile=0.9) == 3
    assert representative_seed(rows, "jcbb") is None
    # a Never that ran once stands for every seed (a recorded run)
    single = [row("never", 9, 10)] + [row("ours", s, e) for s, e in ((1, 2), (2, 6), (3, 9))]
    assert representative_seed(single, "nn") == 2


def test_significance_table_rows() -> None:
    rows = [row("ours", s, 2 + s % 3) for s in range(9)] + [row("never", s, 10 + s % 3) for s in range(9)]
    text = significance_table(summarize_runs(rows, ["association"], ["E", "trans_err", "rot_err", "ate"]),
                              ["ours", "never"], "nn")  # fmt: skip
    lines = text.splitlines()
    assert (
        lines[2].startswith("| Our approach | 3.00 ± ")
        and "| 0.27 |" in lines[2]
        and lines[2].endswith("| 9 (0) |")
    )
    assert lines[3].startswith("| Never | 11.00 ± ") and "<0.001 / <0.001 / <0.001" in lines[3]


def test_the_rule_search_tries_each_place_class_and_all_of_them_at_every_gap() -> None:
    from experiments.common.settings import RuleSearch
    from lmslam.errors import ConfigError
    from lmslam.world.types import Place

    rules = RuleSearch(runs=2, gaps=(0.0, 3.0)).rules([Place.CORRIDOR, Place.JUNCTION])
    assert list(rules) == [f"{w}, gap {g} m" for w in ("corridor", "junction", "any place") for g in (0, 3)]
    assert rules["any place, gap 3 m"].params.places == ("corridor", "junction")
    assert rules["junction, gap 0 m"].params.min_gap_m == 0.0
    assert list(RuleSearch(gaps=(2.0,)).rules([Place.DOORWAY])) == ["doorway, gap 2 m"]  # one class: no "any"
    for bad in ({"runs": -1}, {"gaps": ()}, {"gaps": (1.0, float("inf"))}):
        with pytest.raises(ConfigError):
            RuleSearch(**bad)


@pytest.mark.parametrize(
    "key", ["world_seed", "evaluation.seed", "replication.seed", "rule_search.seed", "learn.seed"]
)
def test_a_negative_seed_in_the_drivers_config_names_its_key(tmp_path, key) -> None:
    from experiments.common.cli import parse_args
    from experiments.manhattan import Manhattan
    from lmslam.errors import ConfigError

    with pytest.raises(ConfigError, match=f"'{key}': a seed must be an integer >= 0, got -1"):
        Manhattan(parse_args("manhattan", "t", ["--out", str(tmp_path), "--quick", "--set", f"{key}=-1"]))


def test_a_config_without_approaches_evaluates_every_approach_and_paired_is_not_one(tmp_path) -> None:
    """The paired critic's column is the Fig. 3 driver's own section: as a default approach it made a
    config that leaves `approaches` out fail under a key the user never wrote ('policy')."""
    from experiments.common.cli import parse_args
    from experiments.common.settings import PAIRED, Evaluation
    from experiments.manhattan import Manhattan
    from lmslam.errors import ConfigError

    empty = tmp_path / "empty.toml"
    empty.write_text("")
    exp = Manhattan(parse_args("manhattan", "t", ["--out", str(tmp_path / "out"), "--config", str(empty)]))
    assert PAIRED not in exp.config.evaluation.approaches and "ours" in exp.config.evaluation.approaches
    assert exp.plan().runs > 0
    with pytest.raises(ConfigError, match="'evaluation.approaches': 'paired' is not evaluated"):
        Evaluation(approaches=("ours", PAIRED))
