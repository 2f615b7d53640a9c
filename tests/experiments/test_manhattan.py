"""experiments.manhattan helpers: the representative seed of Fig. 1 / Fig. 5 and the significance table."""

from experiments.common import significance_table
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
