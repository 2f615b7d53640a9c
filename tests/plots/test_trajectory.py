"""plot_estimate draws the path, features, markers and a reference path with the shared style."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from lmslam.plots import style
from lmslam.plots.trajectory import draw_loop_closures, plot_estimate


def test_plot_estimate_draws_every_layer() -> None:
    fig, (ax,) = style.new_figure()
    path = np.c_[np.linspace(0, 10, 50), np.sin(np.linspace(0, 3, 50)), np.zeros(50)]
    plot_estimate(
        ax,
        path,
        np.array([[1.0, 2.0], [3.0, 4.0]]),
        {1: np.array([5.0, 5.0])},
        true_path=path + 0.1,
        title="demo",
    )
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["true path", "estimated path", "features", "markers"]
    assert ax.get_title() == "demo"
    np.testing.assert_allclose(ax.collections[0].get_offsets(), [[1.0, 2.0], [3.0, 4.0]])
    with pytest.raises(ValueError, match="path"):
        plot_estimate(ax, np.zeros(5), np.zeros((0, 2)))


def test_loop_closures_are_one_line_whose_segments_join_their_poses() -> None:
    """Two loop closures on the path: one artist, each segment from pose i to pose j, NaN between them."""
    fig, (ax,) = style.new_figure()
    path = np.c_[np.arange(6.0), np.arange(6.0) ** 2, np.zeros(6)]
    plot_estimate(ax, path, np.zeros((0, 2)), loops=np.array([[0, 4], [1, 5]]))
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == "loop closures"]
    xy = np.asarray(line.get_xydata())
    np.testing.assert_array_equal(xy[[0, 1, 3, 4]], path[[0, 4, 1, 5], :2])
    assert np.isnan(xy[[2, 5]]).all()
    fig, (ax,) = style.new_figure()
    plot_estimate(ax, path, np.zeros((0, 2)), loops=np.zeros((0, 2)))  # none: no line, no legend entry
    assert "loop closures" not in [ln.get_label() for ln in ax.get_lines()]
    fig, (ax,) = style.new_figure()  # perceptual aliasing's apart, in red
    draw_loop_closures(ax, path, np.array([[0, 4], [1, 5]]), np.array([False, True]))
    lines = {ln.get_label(): np.asarray(ln.get_xydata()) for ln in ax.get_lines()}
    np.testing.assert_array_equal(lines["loop closures"][:2], path[[0, 4], :2])
    np.testing.assert_array_equal(lines["false loop closures"][:2], path[[1, 5], :2])


def test_plot_estimate_draws_the_paths_where_they_lie_in_x_and_y() -> None:
    fig, (ax,) = style.new_figure()
    path = np.c_[np.arange(4.0), [0.0, 1.0, 4.0, 9.0], [3.0, 2.0, 1.0, 0.0]]  # x, y, heading
    true_path = np.c_[np.arange(4.0), np.zeros(4), np.ones(4)]
    plot_estimate(ax, path, np.zeros((0, 2)), true_path=true_path)
    lines = {ln.get_label(): np.asarray(ln.get_xydata()) for ln in ax.get_lines()}
    np.testing.assert_array_equal(lines["estimated path"], path[:, :2])
    np.testing.assert_array_equal(lines["true path"], true_path[:, :2])
    plt.close(fig)


def test_plot_estimate_takes_a_path_of_x_and_y_alone() -> None:
    fig, (ax,) = style.new_figure()
    path = np.c_[np.arange(3.0), np.arange(3.0) ** 2]
    plot_estimate(ax, path, np.array([[1.0, 1.0]]))
    np.testing.assert_array_equal(ax.get_lines()[0].get_xydata(), path)
    plt.close(fig)


def test_no_features_and_no_markers_get_no_legend_entry() -> None:
    fig, (ax,) = style.new_figure()
    plot_estimate(ax, np.zeros((3, 3)), np.zeros((0, 2)), markers={})
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["estimated path"]
    assert not ax.collections
    plt.close(fig)


def test_plot_estimate_makes_the_axes_it_is_given_equal_aspect_in_metres() -> None:
    fig, ax = plt.subplots()  # not a style.new_figure: its aspect is "auto"
    assert plot_estimate(ax, np.c_[np.arange(3.0), np.arange(3.0)], np.zeros((0, 2))) is ax
    assert ax.get_aspect() == 1.0 and (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "y [m]")
    plt.close(fig)
