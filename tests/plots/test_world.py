"""The Fig. 2-style environment picture: class colours where the classes are, walls black."""

import dataclasses
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgb

from lmslam.plots import style
from lmslam.plots.world import place_image, plot_environment
from lmslam.world import load_environment
from lmslam.world.types import NO_PLACE, Environment, OccupancyMap, Place
from tests.sim.maps import manhattan


def test_place_image_colours() -> None:
    env = load_environment("office-1")
    img = place_image(env)
    for cls in Place:
        sel = env.places == cls
        assert sel.any() and np.allclose(img[sel], to_rgb(style.PLACE_COLORS[int(cls)]))
    from scipy import ndimage as ndi

    free = env.map.free
    wall = ~free & ndi.binary_dilation(free, structure=np.ones((3, 3), bool))
    assert wall.any() and np.all(img[wall] == 0.0)  # obstacles next to free space are black
    assert np.all(img[~free & ~wall] == 1.0)  # the rest is white


def test_plot_environment_draws_everything(tmp_path: Path) -> None:
    env = load_environment("manhattan")
    path = np.array([[1.0, 1.0, 0.0], [7.0, 1.0, 0.0], [7.0, 13.0, 1.57]])
    markers = np.array([[7.0, 1.0], [7.0, 13.0]])
    ax = plot_environment(env, path=path, markers=markers)
    assert len(ax.lines) == 1 and np.allclose(ax.lines[0].get_xydata(), path[:, :2])
    offsets = [c.get_offsets() for c in ax.collections]
    assert any(len(o) == 96 for o in offsets) and any(len(o) == 2 for o in offsets)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["corridor", "junction"]
    out = tmp_path / "env.png"
    style.save(ax.figure, str(out))
    assert out.stat().st_size > 10_000
    ax = plot_environment(env, features=np.zeros((0, 2)), legend=False)
    assert all(len(c.get_offsets()) != 96 for c in ax.collections) and ax.get_legend() is None


def test_the_same_figure_saves_the_same_bytes_at_another_time(tmp_path: Path, monkeypatch) -> None:
    """Identical runs give identical files: no creation date in a PDF, SVG or EPS, no random SVG ids."""
    env = load_environment("manhattan")
    for run, date in (("a", "1000000000"), ("b", "2000000000")):
        monkeypatch.setenv("SOURCE_DATE_EPOCH", date)  # the date matplotlib records unless told not to
        (tmp_path / run).mkdir()
        for suffix in (".png", ".svg", ".eps"):  # the same names: PostScript records its file's
            path = str(tmp_path / run / f"map{suffix}")
            style.save(plot_environment(env).figure, path, pdf=suffix == ".png")
    for suffix in (".png", ".pdf", ".svg", ".eps"):
        first, second = (tmp_path / run / f"map{suffix}" for run in "ab")
        assert first.read_bytes() == second.read_bytes()


def test_place_image_greys_free_cells_without_a_place() -> None:
    env = manhattan(rows=2)
    places = env.places.copy()
    places[:, :20] = NO_PLACE  # the free cells of 20 columns lose their class
    unplaced = env.map.free & (places == NO_PLACE)
    img = place_image(dataclasses.replace(env, places=places))
    assert unplaced.any() and np.allclose(img[unplaced], 0.85)
    corridor = places == Place.CORRIDOR
    assert corridor.any() and np.allclose(img[corridor], to_rgb(style.PLACE_COLORS[Place.CORRIDOR]))


def test_plot_environment_lays_the_map_out_in_metres_from_its_origin_and_names_its_classes() -> None:
    env = load_environment("office-1")  # 39.1 x 24.9 m from (-0.5, -0.5): not square
    ax = plot_environment(env, path=np.zeros((0, 3)), markers=np.zeros((0, 2)))
    (image,) = ax.images
    assert image.origin == "lower"  # row 0 of the map at the bottom
    np.testing.assert_allclose(image.get_extent(), (-0.5, 38.6, -0.5, 24.4))
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["room", "doorway", "corridor", "junction"]
    assert not ax.lines and len(ax.collections) == 1  # no path, no markers: only the features
    assert ax.get_title() == "office-1"


def test_plot_environment_titles_the_map_by_its_label_unless_told() -> None:
    env = load_environment("manhattan")
    assert plot_environment(env, legend=False).get_title() == "Manhattan"
    assert plot_environment(env, legend=False, title="streets").get_title() == "streets"


def test_plot_environment_draws_on_the_axes_given_in_equal_aspect() -> None:
    fig, ax = plt.subplots()
    assert plot_environment(manhattan(rows=2), ax=ax, legend=False) is ax
    assert ax.get_aspect() == 1.0 and fig.axes == [ax]
    plt.close(fig)


def transposed(env: Environment) -> Environment:
    """``env`` mirrored about its diagonal: a wide map becomes a tall one, like intel-a and fr101."""
    occ = env.map
    flipped = OccupancyMap(occ.free.T.copy(), occ.resolution, occ.origin_xy[::-1], occ.source)
    return Environment(f"{env.name}-tall", flipped, env.places.T.copy(), env.features[:, ::-1].copy(),
                       env.place_classes)  # fmt: skip


@pytest.mark.parametrize("shape", ["wide", "square", "tall"])
def test_nothing_is_cut_off_a_saved_map_whatever_its_shape(shape: str, tmp_path: Path) -> None:
    """The y label, the tick labels, the title and the legend outside the axes all lie inside the saved
    figure: a tall map's legend read "doorwa", "corrido" and its "y [m]" was clipped."""
    office = load_environment("office-7")  # 37.6 x 20 m, every place class in its legend
    env = {"wide": office, "square": load_environment("manhattan"), "tall": transposed(office)}[shape]
    ax = plot_environment(env)
    fig = ax.figure
    style.save(fig, str(tmp_path / "map.png"))
    assert style.overflow(fig) == 0.0
    legend = ax.get_legend().get_window_extent()
    label = ax.yaxis.label.get_window_extent()
    width = fig.get_size_inches()[0] * fig.dpi
    assert legend.x1 <= width and label.x0 >= 0.0
