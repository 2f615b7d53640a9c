"""episode_figure: a simulated episode on its map, place recognition's loop closures drawn on its path."""

from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pytest

from lmslam.config import replace
from lmslam.plots.episode import episode_figure, figure_pixels
from lmslam.policy.baselines import AlwaysPolicy, NeverPolicy
from lmslam.sim.episode import EpisodeConfig, run_episode
from lmslam.world import load_environment
from lmslam.world.types import NO_PLACE, Environment, OccupancyMap, Place
from tests.sim.maps import box, manhattan

ENV = manhattan(rows=3, n_features=40, seed=1)


def test_an_episode_with_place_recognition_shows_its_loop_closures() -> None:
    every_step = {"sim.battery.capacity_m": 60.0, "sim.loop_closures.probability": 1.0}
    config = replace(EpisodeConfig(), **every_step)
    result = run_episode(ENV, NeverPolicy(), config, 3)
    assert result.loop_closures > 0
    fig = episode_figure(ENV, result)
    (ax,) = fig.axes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:3] == ["true path", "estimated path", "loop closures"]
    plt.close(fig)


def test_an_episode_with_markers_and_aliasing_shows_every_layer_where_it_lies() -> None:
    aliased = {"sim.battery.capacity_m": 30.0, "sim.loop_closures.probability": 1.0,
               "sim.loop_closures.false_probability": 0.5}  # fmt: skip
    result = run_episode(ENV, AlwaysPolicy(), replace(EpisodeConfig(), **aliased), 3)
    assert result.loop_false.any() and len(result.markers_true)
    fig = episode_figure(ENV, result)
    (ax,) = fig.axes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["true path", "estimated path", "loop closures", "false loop closures", "true features",
                      "estimated features", "true markers", "estimated markers"]  # fmt: skip
    drawn = {c.get_label(): np.asarray(c.get_offsets()) for c in ax.collections}
    np.testing.assert_allclose(drawn["true features"], result.features_true)
    np.testing.assert_allclose(drawn["estimated features"], result.features_est)
    np.testing.assert_allclose(drawn["true markers"], result.markers_true)
    np.testing.assert_allclose(drawn["estimated markers"], result.markers_est)
    assert ax.get_title() == f"manhattan-test, always: E = {result.E:g}, seed 3"
    plt.close(fig)


def test_an_episode_without_markers_has_no_marker_entries() -> None:
    result = run_episode(ENV, NeverPolicy(), replace(EpisodeConfig(), **{"sim.battery.capacity_m": 20.0}), 3)
    fig = episode_figure(ENV, result)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["true path", "estimated path", "true features", "estimated features"]
    plt.close(fig)


def test_the_view_takes_in_estimates_that_drifted_beyond_the_map() -> None:
    """The 17 x 17 m map, an estimate 8 m beyond its right edge: the view widens to x = 25, not in y."""
    est = np.array([[1.0, 1.0, 0.0], [25.0, 2.0, 0.0]])
    none = np.zeros((0, 2))
    result = SimpleNamespace(environment="manhattan-test", policy="never", E=0.0, seed=1, true_path=est,
                             est_path=est, loop_pose=none.astype(int), loop_false=np.zeros(0, bool),
                             features_true=none, features_est=none, markers_true=none,
                             markers_est=none)  # fmt: skip
    fig = episode_figure(ENV, result)
    (ax,) = fig.axes
    assert ax.get_xlim() == pytest.approx((0.0, 25.0)) and ax.get_ylim() == pytest.approx((0.0, 17.0))
    plt.close(fig)


def test_a_result_without_a_policy_name_is_titled_without_one() -> None:
    """The Gymnasium env's episodes have no policy name (an agent decided): no ', :' in the title."""
    result = run_episode(ENV, NeverPolicy(), replace(EpisodeConfig(), **{"sim.battery.capacity_m": 20.0}), 3)
    result.policy = ""
    fig = episode_figure(ENV, result)
    assert fig.axes[0].get_title() == f"manhattan-test: E = {result.E:g}, seed 3"
    plt.close(fig)


def test_the_map_alone_is_free_space_light_walls_grey_at_its_place_and_titled_by_its_label() -> None:
    free = box(8.0, 4.0)  # a room of 8 x 4 m from (-1, 2): not square
    places = np.where(free, int(Place.ROOM), NO_PLACE).astype(np.int8)
    room = Environment("room", OccupancyMap(free, 0.05, (-1.0, 2.0), "room"), places, np.zeros((0, 2)))
    fig = episode_figure(room)
    (ax,) = fig.axes
    (image,) = ax.images
    assert image.origin == "lower"
    np.testing.assert_allclose(image.get_extent(), (-1.0, 7.0, 2.0, 6.0))
    np.testing.assert_array_equal(image.get_array(), np.where(free, 1.0, 0.75))
    assert ax.get_xlim() == pytest.approx((-1.0, 7.0)) and ax.get_ylim() == pytest.approx((2.0, 6.0))
    assert fig.get_size_inches()[1] == pytest.approx(3.0)  # the map's proportions: 6 wide, 3 high
    plt.close(fig)
    fig = episode_figure(load_environment("manhattan"))
    assert fig.axes[0].get_title() == "Manhattan"  # the registry's label, not the name "manhattan"
    plt.close(fig)


def test_figure_pixels_are_the_figures_rgb_and_close_it() -> None:
    fig = plt.figure(figsize=(2.0, 1.0), dpi=50, facecolor="red")
    rgb = figure_pixels(fig)
    assert rgb.shape == (50, 100, 3) and rgb.dtype == np.uint8
    assert (rgb == [255, 0, 0]).all()
    assert fig.number not in plt.get_fignums()
