"""The learning curve and the log it is read from: E per episode without the failed ones, the actor's mean
E, a dashed line where a critic became the actor, an axis that outliers do not flatten."""

from pathlib import Path

import numpy as np
import pytest

from lmslam.errors import DataFormatError
from lmslam.plots.learning import learning_title, plot_learning_curve, read_log

COLUMNS = ("episode", "generation", "environment", "failed", "E", "actor_mean_E")


@pytest.fixture
def drawn(monkeypatch):
    """The axes of the learning curves plot_learning_curve saves."""
    import lmslam.plots.learning as module

    axes, save = [], module.save

    def keep(fig, path, **kwargs):
        save(fig, path, **kwargs)
        axes.append(fig.axes[0])

    monkeypatch.setattr(module, "save", keep)
    return axes


def curve(e: list[float], generation: list[int], failed: list[int], mean: list[float]) -> dict:
    """A learning log as read_log gives it, episodes numbered from 1."""
    columns = {"generation": generation, "failed": failed, "E": e, "actor_mean_E": mean}
    arrays = {k: np.array(v, dtype=float) for k, v in columns.items()}
    return {"episode": np.arange(1.0, len(e) + 1), **arrays}


def test_read_log_gives_numbers_as_floats_empty_fields_as_nan_and_text_as_strings(tmp_path: Path) -> None:
    log = tmp_path / "log.csv"
    log.write_text(",".join(COLUMNS) + "\n1,0,office-1,0,3,\n2,1,manhattan,1,,2.5\n")
    read = read_log(log)
    assert set(read) == set(COLUMNS)
    np.testing.assert_array_equal(read["episode"], [1.0, 2.0])
    np.testing.assert_array_equal(read["E"], [3.0, np.nan])
    np.testing.assert_array_equal(read["actor_mean_E"], [np.nan, 2.5])
    assert read["environment"].tolist() == ["office-1", "manhattan"]


def test_a_log_of_no_episode_reads_empty_and_plots_bare_axes(tmp_path: Path, drawn) -> None:
    log = tmp_path / "log.csv"
    log.write_text(",".join(COLUMNS) + "\n")
    assert read_log(log) == {}
    out = plot_learning_curve(read_log(log), tmp_path / "curve.png")
    assert out == tmp_path / "curve.png" and out.read_bytes().startswith(b"\x89PNG")
    (ax,) = drawn
    assert ax.get_legend() is None and ax.get_xlabel() == "episode"


@pytest.mark.parametrize("missing", ["episode", "generation", "E", "failed", "actor_mean_E"])
def test_read_log_rejects_a_file_without_a_learning_column(tmp_path: Path, missing: str) -> None:
    log = tmp_path / "log.csv"
    kept = [c for c in COLUMNS if c != missing]
    log.write_text(",".join(kept) + "\n" + ",".join("1" for _ in kept) + "\n")
    with pytest.raises(DataFormatError, match=f"log.csv:1: not a learning log: no column '{missing}'"):
        read_log(log)


def test_the_curve_leaves_the_failed_episodes_out_and_marks_each_new_actor(tmp_path: Path, drawn) -> None:
    log = curve([1.0, 9.0, 2.0, 3.0, 1.0, 2.0, 4.0, 1.0], [0, 0, 0, 1, 1, 1, 2, 2], [0, 1, 0, 0, 1, 0, 0, 0],
                [1.0, 1.0, 1.5, 3.0, 2.0, 2.0, 4.0, 2.5])  # fmt: skip
    plot_learning_curve(log, tmp_path / "curve.png")
    (ax,) = drawn
    (dots,) = ax.collections
    ok = [0, 2, 3, 5, 6, 7]
    np.testing.assert_array_equal(dots.get_offsets(), np.c_[log["episode"][ok], log["E"][ok]])
    switches = [ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert switches == [4.0, 7.0]  # the first episodes of generations 1 and 2
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert sorted(labels) == ["2 failed episodes (not shown)", "E of an episode", "critic becomes actor",
                              "mean E of the current actor"]  # fmt: skip
    (mean,) = [ln for ln in ax.get_lines() if ln.get_label() == "mean E of the current actor"]
    np.testing.assert_array_equal(mean.get_ydata(), log["actor_mean_E"])


def test_the_axis_reaches_the_99th_percentile_or_the_highest_mean_not_an_outlier(tmp_path: Path, drawn):
    e = [1.0] * 199 + [1000.0]  # one outlier among 200
    plot_learning_curve(curve(e, [0] * 200, [0] * 200, [np.nan] + [2.0] * 199), tmp_path / "curve.png")
    (ax,) = drawn
    top = 1.15 * 2.0  # the mean of 2 (the first row's unknown)
    assert ax.get_ylim() == pytest.approx((-0.04 * top, top))


def test_a_curve_of_zeros_or_of_failures_only_still_has_an_axis(tmp_path: Path, drawn) -> None:
    plot_learning_curve(curve([0.0] * 3, [0] * 3, [0] * 3, [0.0] * 3), tmp_path / "zeros.png")
    plot_learning_curve(curve([0.0] * 3, [0] * 3, [1] * 3, [np.nan] * 3), tmp_path / "failed.png")
    plot_learning_curve(curve([2.0, 1.0], [0] * 2, [0, 1], [2.0] * 2), tmp_path / "one.png")
    zeros, failed, one = drawn
    assert zeros.get_ylim() == pytest.approx((-0.04, 1.0))  # a flat line near the bottom
    assert [t.get_text() for t in failed.get_legend().get_texts()][-1] == "3 failed episodes (not shown)"
    assert len(failed.collections[0].get_offsets()) == 0
    assert [t.get_text() for t in one.get_legend().get_texts()][-1] == "1 failed episode (not shown)"


def test_episodes_with_e_0_lie_inside_the_axes_above_its_bottom_edge(tmp_path: Path, drawn) -> None:
    """E = 0 on the bottom spine is hard to see: the axis starts a little below 0."""
    log = curve([0.0, 3.0, 0.0, 5.0], [0] * 4, [0] * 4, [0.0, 1.5, 1.0, 2.0])
    plot_learning_curve(log, tmp_path / "c.png")
    (ax,) = drawn
    bottom, top = ax.get_ylim()
    assert bottom < 0.0 and -bottom >= 0.03 * top
    (dots,) = ax.collections
    assert (dots.get_offsets()[:, 1] == 0.0).sum() == 2


def test_the_curve_is_titled_by_its_run_environments_episodes_and_stop_reason(tmp_path: Path, drawn) -> None:
    log = curve([1.0, 2.0, 3.0], [0] * 3, [0] * 3, [1.0, 1.5, 2.0])
    log["environment"] = np.array(["fr101", "manhattan", "fr101"])
    plot_learning_curve(log, tmp_path / "c.png", "fold-fr101-7a56", "episode budget used up")
    (ax,) = drawn
    assert ax.get_title() == ("Learning curve: fold-fr101-7a56\n"
                              "fr101, manhattan; 3 episodes; stopped: episode budget used up")  # fmt: skip
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "mean E of the actor (no critic became actor)" in labels  # no switch: the starting actor's
    assert learning_title({}) == "Learning curve" and learning_title({}, "r") == "Learning curve: r"
