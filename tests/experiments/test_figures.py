"""experiments.figures: what each figure shows (its panels, bars, ticks and keys), caught where it is
saved."""

import numpy as np
import pytest

from experiments import figures
from lmslam.plots import style
from lmslam.stats import mean_ci


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> list:
    """The figures the functions would save, not saved."""
    figs: list = []
    monkeypatch.setattr(style, "save", lambda fig, out, **_: figs.append(fig))
    yield figs
    import matplotlib.pyplot as plt

    for fig in figs:
        plt.close(fig)


def ticks(ax) -> list[str]:
    return [t.get_text() for t in ax.get_xticklabels()]


def summary_row(approach: str, metric: str, mean: float, half: float = 0.5) -> dict:
    return {"association": "nn", "approach": approach, "metric": metric, "mean": mean, "half": half}


def test_no_ratio_to_a_reference_that_is_not_positive() -> None:
    assert np.isnan(figures._over([1.0, 2.0], 0.0)).all()
    assert figures._over([1.0, 2.0], 2.0).tolist() == [0.5, 1.0]


def test_error_bars_show_the_approaches_with_runs_and_no_ratios_without_the_reference(drawn: list) -> None:
    summary = [summary_row(a, m, e) for a, e in (("ours", 2.0), ("always", 3.0)) for m in ("E", "trans_err")]
    paper = {"ours": {"E": 1.0}, "never": {"E": 2.0}}
    figures.error_bars(summary, ["ours", "density", "always"], ["E", "trans_err"], "x.png", "t", paper=paper)
    (fig,) = drawn
    assert len(fig.axes) == 2  # one row: Never did not run, so nothing to be relative to
    assert ticks(fig.axes[0]) == ["Our approach", "Always"]  # Density has no runs: no bar


def test_grouped_bars_without_the_reference_have_no_relative_panel(drawn: list) -> None:
    cells = {("A", "ours"): (2.0, 0.5), ("B", "ours"): (3.0, np.nan)}
    figures.grouped_bars(cells, ["A", "B"], ["ours", "always"], "x.png", "t", paper={("A", "ours"): 1.0})
    (fig,) = drawn
    assert len(fig.axes) == 1 and ticks(fig.axes[0]) == ["A", "B"]


def test_gain_curves_mark_the_last_bin_as_that_many_and_more(drawn: list) -> None:
    gains = {1.0: {0: mean_ci([1.0, -1.0]), 6: mean_ci([-4.0, -3.0])}}
    figures.gain_curves(gains, "x.png", "t", cap=6)
    (fig,) = drawn
    assert ticks(fig.axes[0]) == ["0", ">=6"]


@pytest.mark.parametrize(
    ("select_draws", "keys"),
    [(1, ["a schedule", "first draw's best"]), (3, ["a schedule", "best on 3 draws", "first draw's best"])],
)
def test_the_headroom_scatter_shows_the_choice_on_several_draws_only_when_there_are_several(
    drawn: list, select_draws: int, keys: list[str]
) -> None:
    first, test = [[1.0, 3.0], [2.0, 4.0]], [[3.0, 1.0], [5.0, 5.0]]
    picks = {"best": [0, 0], "best_first": [0, 0], "worst": [1, 1]}
    fixed = {"equidistant": [[2.0, 3.0], [4.0, 7.0]], "never": [[6.0, 7.0], [8.0, 9.0]]}
    figures.headroom_scatter(first, test, picks, fixed, select_draws, "x.png", "t")
    (fig,) = drawn
    assert fig.axes[0].get_legend_handles_labels()[1] == keys


def sweep_row(scale: float, approach: str, mean: float, half: float, never: float) -> dict:
    return {"noise_scale": scale, "approach": approach, "metric": "E", "mean": mean, "half": half,
            "ratio_to_reference": mean / never}  # fmt: skip


def test_the_ratio_panel_has_dodged_error_bars_nothing_cut_off_every_paper_line_named(drawn: list) -> None:
    """Six shaded CI bands overlap into one block; a ratio above the old top (max of the ratios) lost its
    bar; only the paper's line of an approach not run was named."""
    from matplotlib.collections import PolyCollection

    nevers = {1.0: 2.0, 2.0: 4.0}
    summary = [sweep_row(s, a, m, h, nevers[s]) for s in nevers
               for a, m, h in (("always", 1.0 * s, 0.5), ("random", 2.3 * s, 3.0), ("never", nevers[s], 1.0))]
    paper = {"ours": 0.18, "always": 0.35, "random": 0.49}
    figures.sweep_curves(summary, ["always", "random", "never"], "noise_scale", [1.0, 2.0], "x.png", "t",
                         "noise", ["x1", "x2"], paper_ratio=paper)  # fmt: skip
    (fig,) = drawn
    right = fig.axes[1]
    assert not [c for c in right.collections if isinstance(c, PolyCollection)]  # no bands
    bars = right.containers
    assert len(bars) == 2  # one error bar series per approach but Never
    xs = [tuple(np.round(b.lines[0].get_xdata(), 3)) for b in bars]
    assert xs[0] != xs[1] and all(abs(x - round(x)) < 0.1 for pair in xs for x in pair)  # side by side
    assert right.get_ylim()[1] >= 2.3 / 2.0 + 3.0 / 2.0  # random's ratio at x1 and the top of its CI
    labels = right.get_legend().get_texts()
    assert [t.get_text() for t in labels] == ["Our approach 0.18", "Always 0.35", "Random 0.49"]
    assert right.get_title().replace("\n", " ") == figures.RATIO_BARS


def test_the_relative_panels_long_titles_are_wrapped_to_the_figure(tmp_path, monkeypatch) -> None:
    """The bars' key ("each approach's CI divided by that mean") is long: wrapped, not cut off; a legend
    as wide as the panel holds."""
    figs: list = []
    save = style.save

    def keep(fig, out, **kwargs):
        save(fig, out, **kwargs)
        figs.append(fig)

    monkeypatch.setattr(style, "save", keep)
    summary = [summary_row(a, "E", e) for a, e in (("ours", 2.0), ("never", 3.0))]
    figures.error_bars(summary, ["ours", "never"], ["E"], str(tmp_path / "a.png"), "t",
                       paper={"ours": {"E": 1.0}, "never": {"E": 2.0}})  # fmt: skip
    six = ["ours", "never", "always", "random", "equidistant", "density"]
    cells = {("A", a): (2.0 + k, 0.5) for k, a in enumerate(six)}
    figures.grouped_bars(cells, ["A"], six, str(tmp_path / "b.png"), "t",
                         paper={("A", "ours"): 1.0, ("A", "never"): 2.0})  # fmt: skip
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    for fig in figs:
        renderer = FigureCanvasAgg(fig).get_renderer()
        titles = [fig._suptitle] if fig._suptitle else [ax.title for ax in fig.axes]
        for title in titles:
            box = title.get_window_extent(renderer)
            assert box.x0 >= 0 and box.x1 <= fig.bbox.x1, title.get_text()
    for ax in figs[1].axes:  # one group of bars: the legend's columns fit the narrow panel
        legend = ax.get_legend().get_window_extent(renderer)
        assert ax.bbox.x0 <= legend.x0 and legend.x1 <= ax.bbox.x1
    assert "divided by that mean" in figs[0].get_suptitle().replace("\n", " ")
    assert "divided by that mean" in figs[1].axes[1].get_title().replace("\n", " ")
