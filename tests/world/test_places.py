"""Place classes on maps with known answers: hand-made shapes, the generators' exact labels, and the
hand-drawn room segmentation ground truth of Bormann et al. (ICRA 2016) when the data folder has it."""

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage as ndi

from lmslam.errors import ConfigError
from lmslam.world.manhattan import manhattan_world
from lmslam.world.office import office_building
from lmslam.world.places import (
    PlaceConfig,
    classify_places,
    place_fractions,
    restrict_places,
    visible_extent,
)
from lmslam.world.types import NO_PLACE, Place

RES = 0.1


def grid(w_m: float, h_m: float) -> np.ndarray:
    return np.zeros((int(round(h_m / RES)), int(round(w_m / RES))), dtype=bool)


def box(free: np.ndarray, x0: float, y0: float, x1: float, y1: float, value: bool = True) -> None:
    free[int(round(y0 / RES)):int(round(y1 / RES)), int(round(x0 / RES)):int(round(x1 / RES))] = value


def at(fit, x: float, y: float) -> int:  # noqa: ANN001
    return int(fit.places_[int(y / RES), int(x / RES)])


def two_rooms(door: float = 0.9) -> np.ndarray:
    """Two 4 x 4 m rooms side by side, a 0.2 m wall between them with a door in the middle."""
    free = grid(9.0, 5.0)
    box(free, 0.3, 0.5, 8.5, 4.5)
    box(free, 4.3, 0.5, 4.5, 4.5, False)
    box(free, 4.3, 2.5 - door / 2, 4.5, 2.5 + door / 2)
    return free


def test_two_rooms_joined_by_a_door() -> None:
    fit = classify_places(two_rooms(), RES)
    assert len(fit.doors_) == 1
    door = fit.doors_[0]
    assert door.xy == pytest.approx((4.4, 2.5), abs=0.15) and door.width_m == pytest.approx(0.9, abs=0.15)
    assert at(fit, 4.4, 2.5) == Place.DOORWAY
    assert at(fit, 4.0, 2.5) == Place.DOORWAY and at(fit, 4.8, 2.5) == Place.DOORWAY
    assert at(fit, 2.0, 2.5) == Place.ROOM and at(fit, 6.5, 2.5) == Place.ROOM
    assert at(fit, 4.0, 1.0) == Place.ROOM  # beside the door, along the wall
    assert fit.regions_.max() == 2
    assert fit.regions_[25, 20] != fit.regions_[25, 65]


def test_wide_opening_is_not_a_door() -> None:
    fit = classify_places(two_rooms(door=2.0), RES)
    assert fit.doors_ == [] and fit.regions_.max() == 1


def test_rotated_rooms_still_have_one_door() -> None:
    free = ndi.rotate(np.pad(two_rooms(), 20), 30.0, order=0, reshape=True)
    fit = classify_places(free, RES)
    assert len(fit.doors_) == 1 and 0.7 <= fit.doors_[0].width_m <= 1.1


def test_long_corridor_is_corridor() -> None:
    free = grid(22.0, 4.0)
    box(free, 1.0, 1.0, 21.0, 3.0)
    fit = classify_places(free, RES)
    frac = place_fractions(fit.places_)
    assert frac["corridor"] > 0.95 and fit.junctions_ == [] and fit.doors_ == []


def test_long_wide_hall_is_corridor_unless_behind_a_door() -> None:
    # A 5 m x 40 m hall (wider than corridor_width_max_m) that three 2 m corridors cross, no doors mapped:
    # the building's circulation space. The same hall reached through a door is a (long) room.
    free = grid(42.0, 30.0)
    box(free, 1.0, 12.5, 41.0, 17.5)
    for x in (8.0, 21.0, 34.0):
        box(free, x - 1.0, 1.0, x + 1.0, 29.0)
    fit = classify_places(free, RES)
    assert all(at(fit, x, 15.0) == Place.CORRIDOR for x in (4.0, 14.0, 28.0, 38.0))
    free = grid(42.0, 10.0)
    box(free, 1.0, 1.0, 41.0, 3.0)
    box(free, 1.0, 3.2, 41.0, 8.2)
    box(free, 20.5, 3.0, 21.5, 3.2)
    fit = classify_places(free, RES)
    assert len(fit.doors_) == 1 and all(at(fit, x, 5.7) == Place.ROOM for x in (4.0, 14.0, 28.0, 38.0))


def test_corridor_is_corridor_at_any_resolution() -> None:
    for res in (0.05, 0.1, 0.2):
        n = int(round(1 / res))
        free = np.zeros((4 * n, 22 * n), dtype=bool)
        free[n:3 * n, n:21 * n] = True
        assert place_fractions(classify_places(free, res).places_)["corridor"] > 0.95


def plus(arms: tuple[bool, bool, bool, bool] = (True, True, True, True)) -> np.ndarray:
    """Two 2 m wide, 20 m long corridors crossing at (11, 11); ``arms``: east, north, west, south."""
    free = grid(22.0, 22.0)
    box(free, 10.0, 10.0, 12.0, 12.0)
    e, n, w, s = arms
    if e:
        box(free, 12.0, 10.0, 21.0, 12.0)
    if w:
        box(free, 1.0, 10.0, 10.0, 12.0)
    if n:
        box(free, 10.0, 12.0, 12.0, 21.0)
    if s:
        box(free, 10.0, 1.0, 12.0, 10.0)
    return free


@pytest.mark.parametrize(("arms", "degree"), [((True, True, True, True), 4), ((True, True, True, False), 3)])
def test_crossing_has_a_junction_at_the_centre(arms: tuple[bool, bool, bool, bool], degree: int) -> None:
    fit = classify_places(plus(arms), RES)
    assert len(fit.junctions_) == 1
    j = fit.junctions_[0]
    assert j.arms == degree and np.hypot(j.xy[0] - 11.0, j.xy[1] - 11.0) < 0.5
    assert at(fit, 11.0, 11.0) == Place.JUNCTION
    assert at(fit, 10.2, 10.2) == Place.JUNCTION  # corners of the crossing square too
    for x, y in [(16.0, 11.0), (11.0, 16.0), (5.0, 11.0)]:
        assert at(fit, x, y) == Place.CORRIDOR
    # The junction is the crossing square, give or take a cell around it.
    area = (fit.places_ == Place.JUNCTION).sum() * RES**2
    assert 3.0 <= area <= 6.5


def test_turn_is_corridor_not_junction() -> None:
    free = grid(22.0, 22.0)
    box(free, 1.0, 1.0, 21.0, 3.0)
    box(free, 19.0, 1.0, 21.0, 21.0)
    fit = classify_places(free, RES)
    assert fit.junctions_ == [] and at(fit, 20.0, 2.0) == Place.CORRIDOR


def test_long_narrow_passage_is_no_door() -> None:
    """Two rooms joined by a 1 m wide, 4 m long passage: a hallway, not a gap in a wall."""
    free = grid(13.0, 5.0)
    box(free, 0.3, 0.5, 4.3, 4.5)
    box(free, 8.3, 0.5, 12.3, 4.5)
    box(free, 4.3, 2.0, 8.3, 3.0)
    fit = classify_places(free, RES)
    assert fit.doors_ == [] and at(fit, 6.3, 2.5) != Place.DOORWAY


def test_furniture_makes_no_doors() -> None:
    free = grid(8.0, 8.0)
    box(free, 0.5, 0.5, 7.5, 7.5)
    box(free, 3.5, 3.5, 4.3, 4.3, False)  # a 0.8 m table: ignored
    box(free, 1.5, 1.6, 3.0, 2.4, False)  # a 1.5 m desk: kept for the regions, but no neck around it
    fit = classify_places(free, RES)
    assert fit.doors_ == [] and fit.junctions_ == []
    assert place_fractions(fit.places_)["room"] == 1.0


def test_loose_tables_make_no_aisles_or_junctions() -> None:
    """Two tables with their chairs (1.7 and 2.1 m across) in a 6 x 10 m room: between them and the walls
    a scan looks like a corridor's and the axis branches (56 % corridor and 2 junctions when they counted
    as structure). They stand loose, so the room is room."""
    free = grid(8.0, 12.0)
    box(free, 1.0, 1.0, 7.0, 11.0)
    box(free, 2.2, 2.4, 3.9, 4.3, False)
    box(free, 2.9, 5.6, 5.0, 7.7, False)
    fit = classify_places(free, RES)
    assert fit.doors_ == [] and fit.junctions_ == []
    assert place_fractions(fit.places_)["room"] == 1.0


def test_crack_in_a_wall_is_no_door() -> None:
    """Two 4 x 8 m rooms joined by a 0.9 m door; a 0.4 m crack further along the wall is no door."""
    free = grid(9.0, 9.0)
    box(free, 0.3, 0.5, 8.5, 8.5)
    box(free, 4.3, 0.5, 4.5, 8.5, False)
    box(free, 4.3, 2.05, 4.5, 2.95)
    box(free, 4.3, 6.5, 4.5, 6.9)
    fit = classify_places(free, RES)
    assert len(fit.doors_) == 1 and fit.doors_[0].xy[1] == pytest.approx(2.5, abs=0.15)
    assert at(fit, 4.4, 6.7) != Place.DOORWAY


def test_place_array_covers_free_cells_only() -> None:
    free = two_rooms()
    fit = classify_places(free, RES)
    assert fit.places_.shape == free.shape and fit.places_.dtype == np.int8
    assert np.all((fit.places_ != NO_PLACE) == free)
    assert set(np.unique(fit.places_[free])) <= {int(p) for p in Place}


def test_manhattan_grid_matches_its_exact_classes() -> None:
    occ, exact = manhattan_world()
    fit = classify_places(occ.free, occ.resolution, origin_xy=occ.origin_xy)
    agree = (fit.places_[occ.free] == exact[occ.free]).mean()
    assert agree > 0.92
    assert len(fit.junctions_) == 45  # 7 x 7 crossings less the 4 corners, which are turns
    assert fit.doors_ == [] and place_fractions(fit.places_)["room"] < 0.01


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_office_buildings_match_their_exact_classes(seed: int) -> None:
    b = office_building(seed)
    fit = classify_places(b.map.free, b.map.resolution, origin_xy=b.map.origin_xy)
    free = b.map.free
    assert (fit.places_[free] == b.places[free]).mean() > 0.93
    found = np.array([d.xy for d in fit.doors_])
    d = np.hypot(*(b.doors[:, None, :] - found[None, :, :]).transpose(2, 0, 1))
    assert (d.min(axis=1) < 0.5).mean() >= 0.9  # recall of the generator's doors
    assert (d.min(axis=0) < 0.5).mean() >= 0.9  # precision
    cells = b.map.to_cell(b.junctions)
    assert np.all(fit.places_[cells[:, 0], cells[:, 1]] == Place.JUNCTION)


def test_visible_extent_of_corridor_and_room() -> None:
    free = np.zeros((60, 300), dtype=bool)
    free[20:40, 10:290] = True  # 2 m x 28 m
    length, width = visible_extent(free, np.array([[30.0, 150.0]]), 0.1, max_range=8.0)
    assert length[0] > 10.0 and width[0] == pytest.approx(2.0, abs=0.15)
    room = np.zeros((80, 80), dtype=bool)
    room[10:60, 10:70] = True  # 6 m x 5 m
    length, width = visible_extent(room, np.array([[35.0, 40.0]]), 0.1)
    assert length[0] == pytest.approx(6.0, abs=0.3) and width[0] == pytest.approx(5.0, abs=0.3)


def test_restrict_places_merges_indiscernible_classes() -> None:
    places = np.array([[0, 1, 2, 3, -1]], dtype=np.int8)
    out = restrict_places(places, (Place.CORRIDOR, Place.JUNCTION))
    assert out.tolist() == [[2, 2, 2, 3, -1]]
    assert restrict_places(places, tuple(Place)).tolist() == places.tolist()
    with pytest.raises(ConfigError):
        restrict_places(places, ())


def test_place_fractions_sum_to_one() -> None:
    places = np.array([[0, 0, 1, 2], [3, -1, -1, 2]], dtype=np.int8)
    frac = place_fractions(places)
    assert frac == {"room": 2 / 6, "doorway": 1 / 6, "corridor": 2 / 6, "junction": 1 / 6}


def test_bad_config() -> None:
    with pytest.raises(ConfigError, match="classifier.door_width_max_m"):
        PlaceConfig(door_width_max_m=0.0)
    with pytest.raises(ConfigError, match="classifier.door_width_min_m"):
        PlaceConfig(door_width_min_m=1.5)


@pytest.mark.parametrize("key", [f.name for f in fields(PlaceConfig)])
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_every_classifier_value_must_be_finite(key: str, value: float) -> None:
    """inf passed ``value > 0`` and failed deep inside numpy (a laser range of inf, say)."""
    with pytest.raises(ConfigError) as info:
        PlaceConfig(**{key: value})
    assert info.value.key == f"classifier.{key}"


def test_equal_door_widths_are_refused() -> None:
    with pytest.raises(ConfigError, match="classifier.door_width_min_m"):
        PlaceConfig(door_width_min_m=1.0, door_width_max_m=1.0)


def test_restrict_places_takes_the_first_discernible_fallback() -> None:
    places = np.array([[0, 1, 2, 3, -1]], dtype=np.int8)
    # a doorway falls back to corridor before room; a junction to corridor
    assert restrict_places(places, (Place.ROOM, Place.CORRIDOR)).tolist() == [[0, 2, 2, 2, -1]]
    # room before junction for a doorway, and a corridor becomes room
    assert restrict_places(places, (Place.ROOM, Place.JUNCTION)).tolist() == [[0, 0, 0, 3, -1]]


def passage(length: float) -> np.ndarray:
    """Two 4 x 4 m rooms joined by a 1 m wide passage ``length`` long."""
    free = grid(8.6 + length, 5.0)
    box(free, 0.3, 0.5, 4.3, 4.5)
    box(free, 4.3 + length, 0.5, 8.3 + length, 4.5)
    box(free, 4.3, 2.0, 4.3 + length, 3.0)
    return free


def test_a_neck_deeper_than_door_depth_max_is_no_door() -> None:
    # a neck 1 m deep is a (thick) door: its border lies within door_depth_max_m of the rooms' cores;
    # 1.5 m deep it is a short hallway
    assert len(classify_places(passage(1.0), RES).doors_) == 1
    assert classify_places(passage(1.5), RES).doors_ == []


def test_a_side_room_off_a_corridor_makes_no_junction() -> None:
    # the axis branches into the room, but only two of the arms are corridor
    free = grid(22.0, 9.0)
    box(free, 1.0, 1.0, 21.0, 3.0)
    box(free, 9.0, 3.0, 13.0, 8.0)  # a 4 x 5 m room open to the corridor over its whole width
    fit = classify_places(free, RES)
    assert fit.junctions_ == [] and at(fit, 11.0, 6.0) == Place.ROOM and at(fit, 4.0, 2.0) == Place.CORRIDOR


def test_a_room_where_three_corridors_meet_is_no_junction() -> None:
    # a 6 x 6 m room, clearance 3 m at its centre: wider than two crossing corridors
    free = grid(30.0, 20.0)
    box(free, 12.0, 7.0, 18.0, 13.0)
    box(free, 1.0, 9.0, 12.0, 11.0)
    box(free, 18.0, 9.0, 29.0, 11.0)
    box(free, 14.0, 13.0, 16.0, 19.0)
    fit = classify_places(free, RES)
    assert fit.junctions_ == [] and at(fit, 15.0, 10.0) == Place.ROOM
    assert at(fit, 5.0, 10.0) == at(fit, 25.0, 10.0) == at(fit, 15.0, 17.0) == Place.CORRIDOR


def test_a_hall_that_hall_doors_doors_open_onto_is_corridor() -> None:
    # a 4 m wide (wider than a corridor), 20 m long hall with exactly hall_doors = 4 rooms off it
    free = grid(22.0, 11.0)
    box(free, 1.0, 1.0, 21.0, 5.0)
    for k in range(4):
        x0 = 1.0 + k * 5.0
        box(free, x0, 5.2, x0 + 4.8, 10.0)
        box(free, x0 + 2.0, 5.0, x0 + 2.9, 5.2)
    fit = classify_places(free, RES)
    assert len(fit.doors_) == 4
    assert all(at(fit, x, 3.0) == Place.CORRIDOR for x in (3.0, 8.0, 13.0, 18.0))


def test_a_wide_space_shorter_than_twice_the_corridor_length_stays_room() -> None:
    # a 12 x 5 m space that a corridor leaves without a door: too short for a long hall (16 m)
    free = grid(30.0, 8.0)
    box(free, 1.0, 1.0, 13.0, 6.0)
    box(free, 13.0, 2.5, 29.0, 4.5)
    fit = classify_places(free, RES)
    assert all(at(fit, x, 3.5) == Place.ROOM for x in (3.0, 7.0, 11.0))
    assert at(fit, 20.0, 3.5) == Place.CORRIDOR


def test_junction_centre_is_the_centre_cells_world_position() -> None:
    # 2.1 m wide corridors (21 cells, 100..120) cross at cell (110, 110), whose centre is 11.05 m from the
    # grid's corner; the world origin is at (-3, 5)
    free = grid(22.1, 22.1)
    box(free, 10.0, 1.0, 12.1, 21.1)
    box(free, 1.0, 10.0, 21.1, 12.1)
    fit = classify_places(free, RES, origin_xy=(-3.0, 5.0))
    assert len(fit.junctions_) == 1
    assert fit.junctions_[0].xy == pytest.approx((8.05, 16.05), abs=1e-9)


def test_an_elongated_table_stands_loose_too() -> None:
    # 1.2 x 2.6 m: sides' ratio 2.2, under hall_elongation (3), so not a piece of wall
    free = grid(8.0, 12.0)
    box(free, 1.0, 1.0, 7.0, 11.0)
    box(free, 3.4, 3.5, 4.6, 6.1, False)
    fit = classify_places(free, RES)
    assert fit.junctions_ == [] and place_fractions(fit.places_)["room"] == 1.0


def test_wall_roughness_leaves_no_spurs_on_the_axis() -> None:
    # 0.4 x 0.3 m notches every 1.5 m along one wall of a 2 x 20 m corridor: the axis stays one line
    free = grid(22.0, 5.0)
    box(free, 1.0, 1.0, 21.0, 3.0)
    for x in np.arange(2.0, 20.0, 1.5):
        box(free, x, 3.0, x + 0.4, 3.3)
    fit = classify_places(free, RES)
    assert fit.skeleton_.sum() <= 1.05 * 20.0 / RES  # a spur into every notch would add about 60 %
    assert place_fractions(fit.places_)["corridor"] == 1.0


def test_a_room_keeps_no_specks_of_the_corridor_that_leaves_it() -> None:
    # a 6 x 6 m room and a 2 m wide, 12 m long corridor from its side: one corridor patch, nothing of it
    # left inside the room (islands under min_patch_m2 join the class around them)
    free = grid(20.0, 8.0)
    box(free, 1.0, 1.0, 7.0, 7.0)
    box(free, 7.0, 3.0, 19.0, 5.0)
    fit = classify_places(free, RES)
    assert ndi.label(fit.places_ == Place.CORRIDOR)[1] == 1
    assert at(fit, 4.0, 4.0) == Place.ROOM and at(fit, 13.0, 4.0) == Place.CORRIDOR


# --- Ground truth of room segmentation (Bormann et al. 2016), when the data folder has it -----------------

def segmentation_agreement(data: Path, name: str) -> dict[str, float]:
    """Door recall (ground-truth door lines with a doorway cell within 0.3 m), door precision (found doors
    within 0.6 m of a ground-truth door line) and region recall/precision (area-weighted best overlap)."""
    from PIL import Image

    from lmslam.world.occupancy import CleanupConfig, RosGrid, clean_free, coarsen_factor

    scan = np.asarray(Image.open(data / f"{name}_scan.png").convert("L"))[::-1]
    seg = np.asarray(Image.open(data / f"{name}_scan_gt_segmentation.png").convert("L"))[::-1]
    values = np.where(scan > 250, 0, np.where(scan < 90, 100, -1)).astype(np.int16)
    grid_ = RosGrid(values, values == 0, 0.05, (0.0, 0.0), 0.0, name)
    k = coarsen_factor(0.05, 0.1, name)
    free = clean_free(grid_, CleanupConfig(), k)
    fit = classify_places(free, 0.1)
    h, w = free.shape

    def cells(mask: np.ndarray) -> np.ndarray:
        rc = np.argwhere(mask) // k
        return rc[(rc[:, 0] < h) & (rc[:, 1] < w)]

    gt_free = scan > 250
    lines, n_lines = ndi.label(gt_free & (seg < 250), structure=np.ones((3, 3)))
    near = ndi.distance_transform_edt(fit.places_ != Place.DOORWAY) * 0.1 <= 0.3
    hit = [near[tuple(cells(lines == i).T)].any() for i in range(1, n_lines + 1)]
    line_xy = (np.argwhere(lines > 0)[:, ::-1] + 0.5) * 0.05
    found = [np.hypot(*(line_xy - np.array(d.xy)).T).min() <= 0.6 for d in fit.doors_]
    rooms, n_rooms = ndi.label(gt_free & (seg >= 250))
    gt = np.zeros((h, w), dtype=np.int64)
    for i in range(1, n_rooms + 1):
        rc = cells(rooms == i)
        if len(rc) * 0.01 >= 1.0:
            gt[tuple(rc.T)] = i
    both = (gt > 0) & (fit.regions_ > 0)
    pair = gt[both] * (fit.regions_.max() + 1) + fit.regions_[both]
    ids, counts = np.unique(pair, return_counts=True)
    g, m = np.divmod(ids, fit.regions_.max() + 1)
    best_g = np.zeros(gt.max() + 1)
    best_m = np.zeros(fit.regions_.max() + 1)
    np.maximum.at(best_g, g, counts)
    np.maximum.at(best_m, m, counts)
    return {"door_recall": float(np.mean(hit)), "door_precision": float(np.mean(found)),
            "region_recall": float(best_g.sum() / both.sum()),
            "region_precision": float(best_m.sum() / both.sum())}


def _segmentation_dir() -> Path | None:
    from lmslam.paths import data_dir

    root = data_dir()
    path = root / "segmentation" if root is not None else None
    return path if path is not None and (path / "Freiburg79_scan.png").is_file() else None


@pytest.mark.skipif(_segmentation_dir() is None, reason="no segmentation ground truth in the data folder")
def test_agrees_with_segmentation_ground_truth() -> None:
    # Measured when written (0.1 m grid): Freiburg79 doors 1.00 / 1.00, regions 1.00 / 1.00;
    # Freiburg101 doors 0.73 / 0.83, regions 1.00 / 0.96. The bounds leave room, they are not a tuning.
    data = _segmentation_dir()
    assert data is not None
    fr79 = segmentation_agreement(data, "Freiburg79")
    assert fr79["door_recall"] >= 0.85 and fr79["door_precision"] >= 0.85
    assert fr79["region_recall"] >= 0.9 and fr79["region_precision"] >= 0.9
    fr101 = segmentation_agreement(data, "Freiburg101")
    assert fr101["door_recall"] >= 0.6 and fr101["region_recall"] >= 0.9
