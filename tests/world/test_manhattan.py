"""The Manhattan world: its geometry and its exact place classes, counted by hand."""

import numpy as np
import pytest

from lmslam.errors import ConfigError
from lmslam.world.manhattan import ManhattanConfig, manhattan_world
from lmslam.world.types import NO_PLACE, Place


def test_default_geometry() -> None:
    cfg = ManhattanConfig()
    occ, places = manhattan_world(cfg)
    assert cfg.size_m == pytest.approx(6 * 4.0 + 7 * 2.0)
    street_area = cfg.size_m**2 - 36 * 4.0**2
    assert occ.free.sum() * occ.resolution**2 == pytest.approx(street_area)
    # The street area starts at the world origin; a wall of 0.2 m surrounds it.
    assert occ.origin_xy == pytest.approx((-0.2, -0.2))
    assert occ.is_free(np.array([0.05, 0.05])) and not occ.is_free(np.array([-0.05, 0.05]))
    assert not occ.is_free(np.array([4.0, 4.0]))  # the first block spans 2..6 m
    assert occ.is_free(np.array([7.0, 4.0]))  # the street between the first two blocks


def test_exact_places() -> None:
    occ, places = manhattan_world()
    assert np.all((places != NO_PLACE) == occ.free)
    assert set(np.unique(places[occ.free])) == {Place.CORRIDOR, Place.JUNCTION}
    # 7 x 7 crossings of 2 m x 2 m; the 4 outer corners are turns, not junctions.
    assert (places == Place.JUNCTION).sum() * occ.resolution**2 == pytest.approx(45 * 4.0)
    cell = occ.to_cell(np.array([1.0, 1.0]))
    assert places[cell[0], cell[1]] == Place.CORRIDOR
    cell = occ.to_cell(np.array([7.0, 1.0]))
    assert places[cell[0], cell[1]] == Place.JUNCTION


@pytest.mark.parametrize("rows", [1, 3, 24])
def test_rows_scale_the_world(rows: int) -> None:
    occ, places = manhattan_world(ManhattanConfig(rows=rows))
    junctions = (rows + 1) ** 2 - 4
    assert (places == Place.JUNCTION).sum() * occ.resolution**2 == pytest.approx(junctions * 4.0)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"rows": 0}, "generator.rows"), ({"street_m": 0.0}, "generator.street_m"),
     ({"block_m": 4.05}, "generator.block_m")],
)
def test_bad_config(kwargs: dict, key: str) -> None:
    with pytest.raises(ConfigError) as info:
        ManhattanConfig(**kwargs)
    assert info.value.key == key


@pytest.mark.parametrize("key", ["block_m", "street_m", "wall_m", "resolution"])
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_lengths_must_be_finite(key: str, value: float) -> None:
    """inf passed ``> 0`` and ended in a bare OverflowError (round(inf)) naming no key."""
    with pytest.raises(ConfigError) as info:
        ManhattanConfig(**{key: value})
    assert info.value.key == f"generator.{key}"


def test_the_wall_must_be_a_whole_number_of_cells() -> None:
    with pytest.raises(ConfigError) as info:
        ManhattanConfig(wall_m=0.25)
    assert info.value.key == "generator.wall_m"
