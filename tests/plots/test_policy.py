import numpy as np
import pytest

from lmslam.plots.policy import colour_ceiling, plot_policies, policy_grid, resolved_grid
from lmslam.policy.state import StateBins
from lmslam.policy.tabular import SoftmaxPolicy
from lmslam.sim.interfaces import DecisionState
from lmslam.world.types import Place

BINS = StateBins(battery_edges=(50.0,), markers_edges=(3.0,), distance_edges=(2.0,))


def idx(battery: float, markers: int, dist: float, place: int) -> int:
    return BINS.index(DecisionState(battery, markers, dist, place, 0))


def test_cells_average_over_battery_and_markers_weighted_by_visits():
    q = np.full((BINS.n_states, 2), np.nan)
    counts = np.zeros((BINS.n_states, 2), dtype=int)
    converged = np.zeros((BINS.n_states, 2), dtype=bool)
    a, b = idx(80, 4, 1.0, Place.CORRIDOR), idx(20, 1, 1.0, Place.CORRIDOR)  # same cell, two states
    q[a], q[b] = [0.0, 5.0], [0.0, -5.0]
    counts[a], counts[b] = [30, 10], [5, 5]
    converged[a] = converged[b] = True
    c, d = idx(80, 4, np.inf, Place.JUNCTION), idx(20, 4, np.inf, Place.JUNCTION)
    q[c], counts[c], converged[c] = [0.0, 0.0], [3, 3], [True, True]
    q[d], counts[d], converged[d] = [0.0, 9.0], [50, 50], [True, False]  # one action not converged
    policy = SoftmaxPolicy(BINS, q, tau=1.0, prior_drop=0.2, counts=counts, converged=converged)
    cell, ok = policy_grid(policy)
    prior = 0.2 / 0.8  # odds of the prior that weights the softmax
    pa, pb = 1 / (1 + np.exp(-5.0) / prior), 1 / (1 + np.exp(5.0) / prior)
    corridor, junction = Place.CORRIDOR + 1, Place.JUNCTION + 1
    assert cell[0, corridor] == pytest.approx((40 * pa + 10 * pb) / 50)
    assert ok[0, corridor]
    assert cell[2, junction] == pytest.approx(0.2)  # "none deployed" row: only the converged state counts
    assert ok[2, junction]
    assert cell[1, corridor] == pytest.approx(0.2) and not ok[1, corridor]  # the prior, hatched


def test_plot_writes_a_png(tmp_path):
    policy = SoftmaxPolicy(BINS)
    out = plot_policies([policy, policy], tmp_path / "fig4.png", ["2 m", "1 m"])
    assert out.stat().st_size > 1000


def test_a_cell_is_resolved_when_one_of_its_states_is():
    q = np.full((BINS.n_states, 2), np.nan)
    se = np.full((BINS.n_states, 2), np.nan)
    a, b = idx(80, 4, 1.0, Place.CORRIDOR), idx(20, 1, 1.0, Place.CORRIDOR)  # same cell
    c = idx(80, 4, np.inf, Place.JUNCTION)
    q[a], se[a] = [0.0, 2.0], [0.5, 0.5]  # 2 > 1.96 * 0.71: resolved
    q[b], se[b] = [0.0, 0.1], [0.5, 0.5]
    q[c], se[c] = [0.0, 1.0], [0.5, 0.5]  # 1 < 1.39: not
    grid = resolved_grid(SoftmaxPolicy(BINS, q, q_se=se))
    assert grid[0, Place.CORRIDOR + 1] and grid.sum() == 1
    assert not resolved_grid(SoftmaxPolicy(BINS, q)).any()  # a file without standard errors: none


def test_a_cell_is_resolved_at_the_alpha_of_the_learning_run():
    q, se = np.full((BINS.n_states, 2), np.nan), np.full((BINS.n_states, 2), np.nan)
    c = idx(80, 4, np.inf, Place.JUNCTION)
    q[c], se[c] = [0.0, 1.0], [0.5, 0.5]  # 1 > 0.67 * 0.71: resolved at alpha 0.5, not at 0.05
    loose = SoftmaxPolicy(BINS, q, q_se=se, metadata={"config": {"alpha": 0.5}})
    assert resolved_grid(loose)[2, Place.JUNCTION + 1] and resolved_grid(loose).sum() == 1
    assert not resolved_grid(SoftmaxPolicy(BINS, q, q_se=se)).any()


def learned(state: int, q_row: list[float], q_se: bool = True) -> SoftmaxPolicy:
    """A policy whose only converged state is ``state`` (with standard errors of 0.5 when ``q_se``)."""
    q, counts = np.full((BINS.n_states, 2), np.nan), np.zeros((BINS.n_states, 2), dtype=int)
    converged = np.zeros((BINS.n_states, 2), dtype=bool)
    q[state], counts[state], converged[state] = q_row, [10, 10], True
    se = np.where(np.isfinite(q), 0.5, np.nan) if q_se else None
    return SoftmaxPolicy(BINS, q, counts=counts, converged=converged, q_se=se)


@pytest.fixture
def drawn(monkeypatch):
    """The figures plot_policies saves, still drawable after it closed them."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    import lmslam.plots.policy as module

    figures, save = [], module.save

    def keep(fig, path, **kwargs):
        save(fig, path, **kwargs)
        FigureCanvasAgg(fig).draw()
        figures.append(fig)

    monkeypatch.setattr(module, "save", keep)
    return figures


def test_fig4_shows_the_places_learned_cell_by_cell_hatched_where_none_converged(tmp_path, drawn):
    near_corridor = learned(idx(80, 4, 1.0, Place.CORRIDOR), [0.0, 3.0])  # drop: resolved
    none_junction = learned(idx(80, 4, np.inf, Place.JUNCTION), [0.0, -3.0], q_se=False)
    plot_policies([near_corridor, none_junction], tmp_path / "fig4.png", ["2 m", "1 m"], suptitle="ranges")
    (fig,) = drawn
    first, second, colorbar = fig.axes
    for ax, title, cell in ((first, "2 m", (0, 0)), (second, "1 m", (2, 1))):
        assert ax.get_title() == title
        assert [t.get_text() for t in ax.get_xticklabels()] == ["corridor", "junction"]
        assert [t.get_text() for t in ax.get_yticklabels()] == ["<2 m", ">=2 m", "none"]
        (image,) = ax.images
        assert image.get_clim() == (0.0, 1.0) and image.origin == "lower"
        shown = np.asarray(image.get_array())
        assert shown.shape == (3, 2) and np.count_nonzero(shown != 0.5) == 1  # the prior elsewhere
        assert (shown[cell] > 0.9) == (ax is first) and (shown[cell] < 0.1) == (ax is second)
        hatched = {(x + 0.5, y + 0.5) for x, y in (p.get_xy() for p in ax.patches)}  # (column, row)
        assert hatched == {(j, i) for i in range(3) for j in range(2)} - {(cell[1], cell[0])}
        assert all(p.get_hatch() == "///" and not p.get_fill() for p in ax.patches)  # the colour shows
    assert [ln.get_xydata().tolist() for ln in first.get_lines()] == [[[0.0, 0.28]]]  # above its value
    assert not second.get_lines()
    assert first.get_ylabel() == "distance to nearest marker" and second.get_ylabel() == ""
    assert colorbar.get_ylabel() == "p(drop | s) (0-1)"  # a cell near 1: the paper's scale
    assert fig.get_suptitle() == "ranges"
    assert "dot: a choice there rests on a significant Q difference" in fig.texts[0].get_text()


def test_fig4_without_standard_errors_has_no_dot_in_its_key_and_shows_every_place_when_none_learned(
    tmp_path, drawn
):
    plot_policies([SoftmaxPolicy(BINS)], tmp_path / "fig4.png")
    (fig,) = drawn
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["none", "room", "doorway", "corridor", "junction"]
    assert len(ax.patches) == 15 and ax.get_title() == "" and fig.get_suptitle() == ""
    assert fig.texts[0].get_text() == "hatched: no converged state, the prior's p(drop)"


def test_fig4s_key_wraps_to_the_figure_below_the_axes(tmp_path, drawn):
    plot_policies([learned(idx(80, 4, 1.0, Place.CORRIDOR), [0.0, 3.0])], tmp_path / "fig4.png")
    (fig,) = drawn
    (key,) = fig.texts
    renderer = fig.canvas.get_renderer()
    box = key.get_window_extent(renderer)
    assert "\n" in key.get_text() and box.x1 <= fig.bbox.x1  # a one-column figure is narrow
    assert box.y1 <= min(ax.get_tightbbox(renderer).y0 for ax in fig.axes)  # the labels clear it


def test_fig4_draws_every_place_asked_hatched_where_no_policy_learned_it(tmp_path, drawn):
    """The doorway column the paper's claim is about is there even where nothing learned it."""
    corridor = learned(idx(80, 4, 1.0, Place.CORRIDOR), [0.0, -1.0])
    places = ["room", "doorway", "corridor"]
    plot_policies([corridor, SoftmaxPolicy(BINS)], tmp_path / "fig4.png", places=places)
    (fig,) = drawn
    for ax in fig.axes[:2]:
        assert [t.get_text() for t in ax.get_xticklabels()] == ["room", "doorway", "corridor"]
    hatched = {(x + 0.5, y + 0.5) for x, y in (p.get_xy() for p in fig.axes[0].patches)}
    assert hatched == {(j, i) for i in range(3) for j in range(3)} - {(2, 0)}  # all but the learned cell
    assert len(fig.axes[1].patches) == 9
    with pytest.raises(ValueError, match="'hallway'"):
        plot_policies([corridor], tmp_path / "x.png", places=["hallway"])


def test_fig4s_colour_scale_fits_the_values_says_so_and_every_cell_prints_its_value(tmp_path, drawn):
    """A policy near its prior (a few per cent everywhere) on a 0-1 scale looks white throughout."""
    policy = SoftmaxPolicy(BINS, prior_drop=0.035)
    plot_policies([policy], tmp_path / "fig4.png", ["2 m"], places=["corridor"])
    (fig,) = drawn
    ax, colorbar = fig.axes
    (image,) = ax.images
    assert image.get_clim() == (0.0, 0.05)
    assert colorbar.get_ylabel() == "p(drop | s) (scale 0-0.05, not the paper's 0-1)"
    assert sorted(t.get_text() for t in ax.texts) == ["0.035"] * 3
    assert colour_ceiling([np.array([0.0, 0.011])]) == 0.02 and colour_ceiling([np.array([0.3, 0.95])]) == 1.0
    assert colour_ceiling([np.array([0.02]), np.array([0.06])]) == 0.1  # one scale for all panels


def test_fig4s_long_panel_titles_wrap_to_their_panel_and_do_not_overlap(tmp_path, drawn):
    title = "sensor range 2 m\nnot converged (episode budget used up); every cell the prior"
    plot_policies([SoftmaxPolicy(BINS)] * 3, tmp_path / "fig4.png", [title] * 3, places=["corridor"])
    (fig,) = drawn
    renderer = fig.canvas.get_renderer()
    boxes = [ax.title.get_window_extent(renderer) for ax in fig.axes[:3]]
    assert all(a.x1 < b.x0 for a, b in zip(boxes, boxes[1:], strict=False))
    assert all(box.x0 >= 0 and box.x1 <= fig.bbox.x1 for box in boxes)


def test_policy_plots_help_names_the_colour_scales_tops_the_plot_uses():
    import argparse
    import re

    from lmslam.cli import build_parser
    from lmslam.plots.policy import CEILINGS

    def sub(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
        return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[name]

    plot = sub(sub(build_parser(), "policy"), "plot")
    listed = re.search(r"smallest of ([\d., and]+) \(the paper's\)", plot.description)
    assert listed is not None, plot.description
    assert tuple(float(x) for x in re.findall(r"[\d.]+\d|\d", listed.group(1))) == CEILINGS
