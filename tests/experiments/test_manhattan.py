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
    # an even count: the median is one of the two middle gains (seed 4's 9), not a value between them
    middle = [row("never", s, 20.0) for s in (1, 2, 3, 4)]
    middle += [row("ours", s, 20.0 - g) for s, g in ((1, 5), (2, 1), (3, 13), (4, 9))]
    assert representative_seed(middle, "nn") == 4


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
    legend = ("± is the half-width of the 95 % confidence interval of the mean; the p columns are two-sided "
              "t-tests (Welch; paired by seed) of ours (the blank row) against each row, for E / "
              "translational / rotational error.")  # fmt: skip
    assert lines[4:] == ["", legend]


def test_the_significance_tables_line_names_the_approach_it_tests_against() -> None:
    """The blank row's approach, by its row label; a table without that row says what ± is only."""
    summary = summarize_runs([row(a, s, 1.0 + s) for a in ("ours", "never", "always") for s in range(4)],
                             ["association"], ["E", "trans_err", "rot_err"])  # fmt: skip
    text = significance_table(summary, ["always", "never"], "nn", versus="always")
    assert text.endswith("of Always (the blank row) against each row, for E / translational / rotational "
                         "error.\n")
    text = significance_table(summary, ["always", "never"], "nn", versus="ours")
    assert text.endswith("\n\n± is the half-width of the 95 % confidence interval of the mean.\n")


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


@pytest.mark.parametrize("module", ["manhattan", "crossval"])
def test_replication_seeds_shared_with_the_evaluation_are_refused_by_the_estimate(tmp_path, capsys, module):
    """The estimate passed them and the run stopped at its start."""
    from tests.experiments.helpers import estimate_error

    err = estimate_error(module, tmp_path, capsys, "evaluation.seed=9", "replication.seed=9")
    assert err == (f"python -m experiments.{module}: error: config key 'replication.seed': its seeds share "
                   "100 with evaluation.seed's; choose another root")  # fmt: skip


@pytest.mark.parametrize("module", ["manhattan", "crossval"])
def test_rule_search_seeds_shared_with_held_out_ones_are_refused_as_its_config_loads(
    tmp_path, capsys, module
) -> None:
    """As the replication's: the error named only evaluation.seed's where it met the replication's, and came
    once planning began."""
    from tests.experiments.helpers import estimate_error

    err = estimate_error(module, tmp_path, capsys, "replication.seed=3", "replication.runs=5",
                         "rule_search.seed=3", "rule_search.runs=2")  # fmt: skip
    assert err == (f"python -m experiments.{module}: error: config key 'rule_search.seed': its seeds share "
                   "2 with evaluation.seed's and replication.seed's; choose another root")  # fmt: skip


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


def test_the_place_table_shows_every_class_with_decision_points_and_the_marker_returns() -> None:
    """A class where no marker went but the robot decided stays a column: its 0 share says where not."""
    from experiments.common.runs import PLACE_KEYS
    from experiments.manhattan import place_table

    zero = dict.fromkeys(PLACE_KEYS, 0.0)
    shares = {"ours": ({**zero, "corridor": 1.0}, {**zero, "corridor": 0.75, "junction": 0.25}, 4)}
    summary = [
        {"association": "nn", "approach": "ours", "metric": "marker_returns", "mean": 2.5},
        {"association": "nn", "approach": "ours", "metric": "markers_dropped", "mean": 4.0},
        {"association": "jcbb", "approach": "ours", "metric": "marker_returns", "mean": 7.0},
    ]
    lines = place_table(shares, summary, "nn").splitlines()
    assert lines[0] == "| Approach | corridor | junction | marker returns per run |"
    assert lines[2] == "| Our approach | 1.00 (0.75) | 0.00 (0.25) | 2.5 |"  # drops (decisions), NN's returns


def three_approaches(offsets: dict[str, float], seeds: range) -> list[dict]:
    return [row(a, s, e + s % 2) for a, e in offsets.items() for s in seeds]


def test_the_replication_section_orders_each_seed_set_by_its_own_means() -> None:
    from experiments.common.settings import Replication
    from experiments.manhattan import replication_section

    metrics = ["E", "trans_err", "rot_err", "ate"]
    first = three_approaches({"ours": 2.0, "always": 4.0, "never": 5.0}, range(4))
    again = three_approaches({"ours": 6.0, "always": 1.0, "never": 3.0}, range(10, 14))
    summaries = [summarize_runs(rows, ["association"], metrics) for rows in (again, first + again, first)]
    approaches = ["ours", "always", "never"]
    text = "\n".join(replication_section(*summaries, approaches, "nn", Replication(runs=4, seed=6)))
    assert "Order by mean E, first seeds: Our approach 2.50 < Always 4.50 < Never 5.50." in text
    assert "Order by mean E, replication: Always 1.50 < Never 3.50 < Our approach 6.50." in text
    assert "p (paired) of ours against each: Always 0.29, Never 1.00." in text  # not ours against itself


def test_the_robust_section_moves_only_the_evaluated_of_ours_and_never_and_is_empty_without_runs() -> None:
    from experiments.common.settings import RobustVariant
    from experiments.manhattan import robust_section

    metrics = ["E", "trans_err", "rot_err", "ate"]
    gaussian, kernel = (
        summarize_runs(three_approaches({"ours": ours, "always": always}, range(4)), ["association"], metrics)
        for ours, always in ((2.0, 4.0), (6.0, 1.0))
    )
    robust = RobustVariant(kernel="cauchy", runs=4)
    text = "\n".join(robust_section(kernel, gaussian, ["ours", "always"], "nn", robust))
    moves = text.split("Gaussian -> cauchy, the same seeds: ")[1]
    assert moves.startswith("Our approach E 2.50 -> 6.50, transl. [m] 0.250 -> 0.650, ")
    assert "Never" not in moves  # not evaluated here: no move to report
    assert robust_section([], gaussian, ["ours", "always"], "nn", robust) == []


def test_the_rule_search_section_lists_the_rules_by_their_mean_e_and_equidistant_once() -> None:
    from experiments.manhattan import rule_search_section

    training = [
        {"approach": a, "metric": "E", "mean": e, "half": 0.5, "n": 2, "std": 0.3, "p_paired": p}
        for a, e, p in (("equidistant", 3.0, float("nan")), ("corridor, gap 3 m", 4.0, 0.2),
                        ("corridor, gap 0 m", 2.0, 0.04))
    ]  # fmt: skip
    search = {"training": training, "runs": 2, "seed": 7, "rules": 2, "best": "corridor, gap 0 m",
              "best_name": "Best rule (corridor, gap 0 m)", "association": "nn", "held_out": [],
              "both": []}  # fmt: skip
    text = "\n".join(rule_search_section(search, ["ours"]))
    lines = [line for line in text.splitlines() if line.startswith("| ")]
    assert [line.split(" | ")[0] for line in lines[2:5]] == ["| corridor, gap 0 m", "| corridor, gap 3 m",
                                                            "| Equidistant"]  # fmt: skip
    assert lines[2].endswith("| 0.040 |") and sum("Equidistant" in line for line in lines) == 1
    assert rule_search_section({}, ["ours"]) == []


def test_the_both_sets_line_gives_each_approachs_mean_and_paired_p() -> None:
    from experiments.manhattan import both_sets_line

    both = [
        {"approach": "Best rule (x)", "metric": "E", "mean": 2.0, "n": 5, "p_paired": float("nan"),
         "p_welch": 0.5},
        {"approach": "never", "metric": "E", "mean": 4.0, "n": 5, "p_paired": 0.012, "p_welch": 0.3},
    ]  # fmt: skip
    assert both_sets_line(both, "Best rule (x)", ["ours", "never"]) == [
        "Over the evaluation's and the replication's seeds (5 runs, paired by seed) it has E 2.00: "
        "Never 4.00 (p 0.012).\n"
    ]
    assert both_sets_line([], "Best rule (x)", ["never"]) == []  # no replication


SEARCH = """
[evaluation]
runs = 3
seed = 5
approaches = ["ours", "always", "never"]
associations = ["nn", "jcbb"]
[rule_search]
runs = 2
seed = 7
gaps = [0.0, 3.0]
[paired_critic]
episodes = 2
"""


def manhattan(tmp_path):
    from experiments.common.cli import parse_args
    from experiments.manhattan import Manhattan

    cfg = tmp_path / "search.toml"
    cfg.write_text(SEARCH)
    return Manhattan(parse_args("manhattan", "t", ["--out", str(tmp_path / "out"), "--config", str(cfg)]))


def evaluated_rows(e_of):
    """A stand-in for experiments.common.runs.evaluate: each task's key with E (None: a failed run)."""

    def evaluate(tasks, *_, **__):
        out = []
        for t in tasks:
            e = e_of(t)
            errors = dict.fromkeys(("E", "trans_err", "rot_err", "ate"), e or 0.0)
            out.append({**t.key, "failed": e is None, **errors})
        return out

    return evaluate


def evaluation_rows(association: str, offset: float) -> list[dict]:
    return [{**row(a, s, e + offset), "association": association}
            for a, e in (("ours", 3.0), ("always", 4.0), ("never", 6.0)) for s in (11, 12, 13)]  # fmt: skip


def test_the_rule_search_picks_the_rule_with_the_fewest_failed_runs_then_the_lowest_mean(
    tmp_path, monkeypatch
) -> None:
    """Equidistant, the lowest E, is the yardstick and no candidate; a rule whose second run failed has the
    lowest mean of the rules but loses to one that never failed; the worst rules have E 9."""
    import experiments.manhattan as mh
    from experiments.common.settings import episode_seeds

    exp = manhattan(tmp_path)
    failing_seed = episode_seeds(7, 2)[1]

    def e_of(task):
        if task.key["approach"] == "equidistant":
            return 1.0
        params = task.policy.params
        if params.places == ("junction",) and params.min_gap_m == 0.0:
            return None if task.seed == failing_seed else 1.5
        if params.places == ("corridor",) and params.min_gap_m == 3.0:
            return 2.5
        return 9.0

    monkeypatch.setattr(mh, "evaluate", evaluated_rows(e_of))
    first = evaluation_rows("nn", 0.0) + evaluation_rows("jcbb", 10.0)
    got = exp.rule_search(None, first, [])
    assert got["best"] == "corridor, gap 3 m" and got["best_name"] == "Best rule (corridor, gap 3 m)"
    assert got["rules"] == 6 and got["association"] == "nn"
    failed = {r["approach"]: r["failed"] for r in got["training"]}
    assert failed["junction, gap 0 m"] == 1 and failed["equidistant"] == 0
    held = {(r["association"], r["approach"]): (r["n"], r["mean"])
            for r in got["held_out"] if r["metric"] == "E"}  # fmt: skip
    assert held == {("nn", "Best rule (corridor, gap 3 m)"): (3, 2.5), ("nn", "ours"): (3, 3.0),
                    ("nn", "always"): (3, 4.0), ("nn", "never"): (3, 6.0)}  # fmt: skip


def test_the_paired_critics_ranges_are_over_the_states_with_both_q_hats(tmp_path, monkeypatch) -> None:
    import numpy as np

    import experiments.manhattan as mh
    from experiments.common.learning import Learned
    from lmslam.learn.config import LearnConfig
    from lmslam.policy.tabular import SoftmaxPolicy

    bins = LearnConfig().policy.bins
    q, q_se = np.full((bins.n_states, 2), np.nan), np.full((bins.n_states, 2), np.nan)
    q[:3], q_se[:3] = [[1.0, 3.0], [2.0, 1.5], [np.nan, 4.0]], [[0.3, 0.4], [0.6, 0.8], [np.nan, 0.1]]
    policy = SoftmaxPolicy(bins, q, q_se=q_se)
    learned = Learned(policy, tmp_path / "learn" / "paired", 1.0, 2, 1, 0, "budget", False, "replace")
    monkeypatch.setattr(mh, "learn", lambda *_, **__: learned)
    monkeypatch.setattr(mh, "evaluate", evaluated_rows(lambda task: 2.0))
    got = manhattan(tmp_path).paired_critic(None, evaluation_rows("nn", 0.0), [])
    assert got["states"] == 2 and got["diff"] == [-0.5, 2.0] and got["se"] == pytest.approx([0.5, 1.0])
    assert got["p_drop"] == pytest.approx(sorted(policy.p_drop_[:2]))
    held = {r["approach"]: r["n"] for r in got["held_out"] if r["metric"] == "E"}
    assert held == {"paired": 3, "ours": 3, "always": 3, "never": 3} and got["both"] == []


WITHOUT_OURS = """
[episode.sim.battery]
capacity_m = 12.0
[evaluation]
runs = 3
seed = 5
approaches = ["always", "never"]
associations = ["nn"]
[replication]
runs = 2
seed = 6
[robust_backend]
runs = 2
[rule_search]
runs = 2
seed = 7
gaps = [3.0]
[paired_critic]
episodes = 2
[learn]
episodes = 4
"""


def test_without_ours_nothing_is_learned_and_the_first_approach_is_the_reference(
    tmp_path, monkeypatch
) -> None:
    """A user's own approaches get the driver's tables without a learner: no learning episodes in the
    estimate, no learner called, no learning folder, no paired critic (it examines the learner); the rule
    search still runs, and every comparison is of the first approach listed, named as such."""
    import experiments.manhattan as mh
    from experiments.common.settings import NOT_LEARNED
    from lmslam.report import build_report

    from .helpers import run_learning_nothing

    _, table, meta = run_learning_nothing(mh, mh.Manhattan, WITHOUT_OURS, tmp_path, monkeypatch)
    assert meta["reference"] == "always" and meta["not_learned"] == NOT_LEARNED
    assert meta["learning"] == {} and meta["paired_critic"] == {} and meta["rule_search"]["best"]
    why = "Nothing learned: 'ours' is not among evaluation.approaches, so every comparison is of Always"
    assert table.count(f"{why} against each.") == 1
    assert "p (paired) of Always against each: Never " in table and "learned in" not in table
    assert "ours" not in table.replace(why, "").lower()  # nor Fig. 1's panel: Always against Never
    assert "\n## A direct search over rules (beyond the paper, 2 training seeds, root 7)" in table
    assert "learner" not in table  # the rule search's heading asks of the learner only where there is one
    report = build_report(tmp_path)
    assert "stop rule is ours" not in report and "Manhattan: nothing learned ('ours' is not among" in report
    section = report.split("## Fig. 1 and Fig. 3")[1].split("\n## ")[0]
    assert "Nothing learned here: 'ours' is not among evaluation.approaches" in section
    assert "| Approach | E | p (Welch) Always vs. it |" in section and "Policy learned" not in section
