"""Procedural office buildings: same seed same building, every room reachable, doors where said."""

import numpy as np
import pytest
from scipy import ndimage as ndi

from lmslam.errors import ConfigError
from lmslam.world.office import OfficeConfig, office_building
from lmslam.world.types import NO_PLACE, Place


@pytest.mark.parametrize("seed", [0, 1, 7, 123])
def test_building_is_one_connected_floor(seed: int) -> None:
    b = office_building(seed)
    free = b.map.free
    _, n = ndi.label(free)
    assert n == 1  # every room has a door
    assert b.n_rooms >= 6 and len(b.doors) >= b.n_rooms and len(b.junctions) >= 1
    assert np.all((b.places != NO_PLACE) == free)
    classes = set(np.unique(b.places[free]).tolist())
    assert classes == {int(p) for p in Place}
    assert not free[0].any() and not free[-1].any() and not free[:, 0].any() and not free[:, -1].any()
    cells = b.map.to_cell(b.doors)
    assert np.all(b.places[cells[:, 0], cells[:, 1]] == Place.DOORWAY)


def test_same_seed_same_building() -> None:
    a, b = office_building(5), office_building(5)
    assert np.array_equal(a.map.free, b.map.free) and np.array_equal(a.places, b.places)
    c = office_building(6)
    assert a.map.free.shape != c.map.free.shape or not np.array_equal(a.map.free, c.map.free)


def test_door_widths_follow_config() -> None:
    b = office_building(2, OfficeConfig(door_width_m=(1.0, 1.0), link_prob=0.0))
    free = b.map.free
    for r, c in b.map.to_cell(b.doors):
        # All doors are in walls along x here: the opening on the wall's centre line is 1 m wide.
        row = free[r]
        lo, hi = c, c
        while row[lo - 1]:
            lo -= 1
        while row[hi + 1]:
            hi += 1
        assert (hi - lo + 1) * b.map.resolution == pytest.approx(1.0, abs=0.15)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"spines": (1, 3)}, "generator.spines"), ({"length_m": (30.0, 20.0)}, "generator.length_m"),
     ({"wall_m": 0.01}, "generator.wall_m")],
)
def test_bad_config(kwargs: dict, key: str) -> None:
    with pytest.raises(ConfigError) as info:
        OfficeConfig(**kwargs)
    assert info.value.key == key


@pytest.mark.parametrize(
    ("key", "value"),
    [("merge_prob", float("nan")), ("merge_prob", -1.0), ("merge_prob", 1e9), ("link_prob", float("nan")),
     ("link_prob", 1.5), ("door_zone_m", float("nan")), ("door_zone_m", float("inf")), ("door_zone_m", -1.0),
     ("wall_m", float("inf")), ("resolution", float("nan")), ("length_m", (24.0, float("inf"))),
     ("room_width_m", (float("nan"), 5.5))],
)
def test_bad_values_name_their_key(key: str, value: object) -> None:
    """merge_prob, link_prob and door_zone_m took any value, NaN included."""
    with pytest.raises(ConfigError) as info:
        OfficeConfig(**{key: value})
    assert info.value.key == f"generator.{key}"


def test_the_probabilities_may_be_zero_or_one() -> None:
    assert OfficeConfig(merge_prob=0.0, link_prob=1.0).link_prob == 1.0


def test_zero_sizes_and_a_wall_of_one_cell() -> None:
    for key in ("room_width_m", "room_depth_m", "corridor_width_m"):
        with pytest.raises(ConfigError, match="must be > 0"):
            OfficeConfig(**{key: (0.0, 5.5)})
    assert OfficeConfig(wall_m=0.1, resolution=0.1).wall_m == 0.1  # one cell thick is enough


@pytest.mark.parametrize("spines", [1, 2])
def test_the_number_of_main_corridors_follows_config(spines: int) -> None:
    b = office_building(3, OfficeConfig(spines=(spines, spines)))
    assert len(set(b.junctions[:, 1].tolist())) == spines  # the junctions lie on that many spines


def test_merging_joins_neighbouring_rooms() -> None:
    """The merge draws do not change the layout, so with merge_prob 1 every row segment is one room."""
    apart = office_building(4, OfficeConfig(merge_prob=0.0)).n_rooms
    merged = office_building(4, OfficeConfig(merge_prob=1.0)).n_rooms
    assert merged < apart


def test_a_stretch_too_short_for_two_rooms_is_one() -> None:
    from lmslam.world.office import _split

    rng = np.random.default_rng(0)
    assert _split(rng, 0.0, 2.0, (3.0, 5.5)) == [0.0, 2.0]  # shorter than a room: still one
    assert _split(rng, 0.0, 5.0, (3.0, 5.5)) == [0.0, 5.0]  # fits one room: not cut
    cuts = _split(rng, 0.0, 30.0, (3.0, 5.5))
    assert cuts[0] == 0.0 and cuts[-1] == 30.0
    assert all(3.0 <= b - a for a, b in zip(cuts[:-1], cuts[1:], strict=True))
