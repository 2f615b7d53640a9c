"""ROS map_server semantics, clean-up, coarsening, cropping, and every kind of bad map file."""

import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lmslam.errors import ConfigError, DataFormatError, LmslamWarning, MissingDataError
from lmslam.world.occupancy import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    CleanupConfig,
    RosGrid,
    clean_free,
    coarsen,
    fill_small_holes,
    largest_component,
    load_occupancy_map,
    read_map_yaml,
    read_ros_map,
)

YAML = """image: {image}
mode: {mode}
resolution: {res}
origin: [{ox}, {oy}, 0.0]
negate: {negate}
occupied_thresh: 0.65
free_thresh: 0.196
"""


def good(**changes: object) -> str:
    """A valid map YAML with some fields changed."""
    fields = {"image": "m.png", "mode": "trinary", "res": 0.05, "ox": 0, "oy": 0, "negate": 0}
    fields.update(changes)
    return YAML.format(**fields)


def write_map(tmp: Path, pixels: np.ndarray, mode: str = "trinary", negate: int = 0, res: float = 0.05,
              origin: tuple[float, float] = (0.0, 0.0), name: str = "m", fmt: str = "png") -> Path:
    Image.fromarray(pixels).save(tmp / f"{name}.{fmt}")
    path = tmp / f"{name}.yaml"
    path.write_text(YAML.format(image=f"{name}.{fmt}", mode=mode, res=res, ox=origin[0], oy=origin[1],
                                negate=negate))
    return path


def test_trinary_thresholds_and_row_order(tmp_path: Path) -> None:
    # Top image row = largest y. p = (255 - v) / 255: 254 free, 0 occupied, 205 (p = 0.196..) unknown.
    img = np.array([[254, 0, 205], [200, 250, 50]], dtype=np.uint8)
    grid = read_ros_map(write_map(tmp_path, img))
    assert grid.values.tolist() == [[UNKNOWN, FREE, OCCUPIED], [FREE, OCCUPIED, UNKNOWN]]
    assert grid.free.tolist() == [[False, True, False], [True, False, False]]
    assert grid.resolution == 0.05 and grid.origin_xy == (0.0, 0.0)


def test_threshold_edges_are_strict(tmp_path: Path) -> None:
    # p > occupied_thresh is occupied and p < free_thresh free, so p equal to a threshold is unknown.
    v_free_edge = 255 - 0.196 * 255  # 205.02 -> p just above free_thresh for 205, just below for 206
    img = np.array([[206, 205, 89, 90]], dtype=np.uint8)
    grid = read_ros_map(write_map(tmp_path, img))
    assert v_free_edge > 205
    assert grid.values.tolist() == [[FREE, UNKNOWN, OCCUPIED, UNKNOWN]]


def test_a_pixel_exactly_at_a_threshold_is_unknown(tmp_path: Path) -> None:
    # (255 - 153) / 255 == 0.4 and (255 - 204) / 255 == 0.2 exactly in floating point
    path = write_map(tmp_path, np.array([[152, 153, 204, 205]], dtype=np.uint8))
    path.write_text(path.read_text().replace("0.65", "0.4").replace("0.196", "0.2"))
    assert read_ros_map(path).values.tolist() == [[OCCUPIED, UNKNOWN, UNKNOWN, FREE]]


def test_raw_mode_free_threshold_is_strict(tmp_path: Path) -> None:
    path = write_map(tmp_path, np.array([[19, 20]], dtype=np.uint8), mode="raw")
    path.write_text(path.read_text().replace("0.196", "0.2"))  # 20 / 100 == 0.2: not below it
    assert read_ros_map(path).free.tolist() == [[True, False]]


def test_equal_thresholds_are_accepted(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(good().replace("0.65", "0.5").replace("0.196", "0.5"))
    meta = read_map_yaml(path)
    assert meta.occupied_thresh == meta.free_thresh == 0.5


def test_the_finest_resolution_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(good(res=0.001))
    assert read_map_yaml(path).resolution == 0.001


def test_negate_flips_colours_not_thresholds(tmp_path: Path) -> None:
    img = np.array([[0, 254, 128]], dtype=np.uint8)
    grid = read_ros_map(write_map(tmp_path, img, negate=1))
    assert grid.values.tolist() == [[FREE, OCCUPIED, UNKNOWN]]


def test_scale_mode_interpolates_between_thresholds(tmp_path: Path) -> None:
    img = np.array([[254, 0, 128, 254]], dtype=np.uint8)  # mostly free: see test_inverted_colours_warn
    grid = read_ros_map(write_map(tmp_path, img, mode="scale"))
    occ = (255 - 128) / 255
    expected = round(1 + 98 * (occ - 0.196) / (0.65 - 0.196))
    assert grid.values.tolist() == [[FREE, OCCUPIED, expected, FREE]]
    assert grid.free.tolist() == [[True, False, False, True]]


def test_scale_mode_transparent_is_unknown(tmp_path: Path) -> None:
    img = np.zeros((1, 3, 2), dtype=np.uint8)
    img[0, 0] = (128, 255)
    img[0, 1] = (128, 100)
    img[0, 2] = (254, 255)
    grid = read_ros_map(write_map(tmp_path, img, mode="scale"))
    assert grid.values[0, 1] == UNKNOWN and grid.values[0, 0] > 0 and grid.values[0, 2] == FREE


def test_raw_mode_reads_values(tmp_path: Path) -> None:
    img = np.array([[0, 100, 255, 10]], dtype=np.uint8)
    grid = read_ros_map(write_map(tmp_path, img, mode="raw"))
    assert grid.values.tolist() == [[0, 100, UNKNOWN, 10]]
    assert grid.free.tolist() == [[True, False, False, True]]  # 10 / 100 < free_thresh


def test_colour_image_averages_channels(tmp_path: Path) -> None:
    img = np.zeros((1, 2, 3), dtype=np.uint8)
    img[0, 0] = (254, 254, 254)
    img[0, 1] = (255, 0, 0)  # average 85 -> p = 0.667 > 0.65: occupied
    grid = read_ros_map(write_map(tmp_path, img))
    assert grid.values.tolist() == [[FREE, OCCUPIED]]


def test_alpha_is_not_averaged_with_the_grey_value(tmp_path: Path) -> None:
    img = np.zeros((1, 2, 2), dtype=np.uint8)
    img[0, 0] = (0, 255)  # black, opaque: the average of its colour (0), not of (0, 255)
    img[0, 1] = (254, 255)
    grid = read_ros_map(write_map(tmp_path, img))
    assert grid.values.tolist() == [[OCCUPIED, FREE]]


@pytest.mark.parametrize(
    ("pixels", "make"),
    [
        (np.array([[False, True]]), lambda a: Image.fromarray(a)),  # mode "1"
        (np.array([[0, 65535]], dtype=np.uint16), lambda a: Image.fromarray(a)),  # mode "I;16"
        (np.array([[0, 254]], dtype=np.uint8), lambda a: Image.fromarray(a).convert("P")),  # palette
    ],
    ids=["1-bit", "16-bit", "palette"],
)
def test_other_image_modes_read_as_grey_values(tmp_path: Path, pixels: np.ndarray, make) -> None:
    make(pixels).save(tmp_path / "m.png")
    path = tmp_path / "m.yaml"
    path.write_text(good())
    assert read_ros_map(path).values.tolist() == [[OCCUPIED, FREE]]


def test_a_16_bit_grey_is_scaled_to_8_bits(tmp_path: Path) -> None:
    Image.fromarray(np.array([[128 * 257]], dtype=np.uint16)).save(tmp_path / "m.png")
    path = tmp_path / "m.yaml"
    path.write_text(good())
    assert read_ros_map(path).values.tolist() == [[UNKNOWN]]  # 128 of 255: p = 0.5


def test_pgm_and_absolute_image_path(tmp_path: Path) -> None:
    img = np.full((3, 4), 254, dtype=np.uint8)
    Image.fromarray(img).save(tmp_path / "a.pgm")
    other = tmp_path / "sub"
    other.mkdir()
    path = other / "m.yaml"
    path.write_text(YAML.format(image=str(tmp_path / "a.pgm"), mode="trinary", res=0.1, ox=1, oy=2, negate=0))
    grid = read_ros_map(path)
    assert grid.free.all() and grid.origin_xy == (1.0, 2.0)


def test_origin_and_world_frame(tmp_path: Path) -> None:
    img = np.full((10, 20), 254, dtype=np.uint8)
    img[0, 19] = 0  # top-right pixel
    occ = load_occupancy_map(write_map(tmp_path, img, res=0.5, origin=(-3.0, 4.0)),
                             cleanup=CleanupConfig(speck_area_m2=0, open_radius_m=0, largest_component=False))
    assert occ.shape == (10, 20) and occ.origin_xy == (-3.0, 4.0)
    assert not occ.is_free(np.array([-3.0 + 19.5 * 0.5, 4.0 + 9.5 * 0.5]))
    assert occ.is_free(np.array([-3.0 + 0.25, 4.0 + 0.25]))


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("image: m.png\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\nfree_thresh: 0.2\n", None,
         "missing key(s) occupied_thresh"),
        (good(mode="fancy"), 2, "unknown mode 'fancy'"),
        (good().replace("0.65", "1.5"), 6, "'occupied_thresh' must lie in [0, 1]"),
        (good().replace("0.196", "-0.1"), 7, "'free_thresh' must lie in [0, 1]"),
        (good().replace("0.196", "0.9"), 7, "must not exceed"),
        (good(res=-1), 3, "'resolution' must be >= 0.001 m per cell"),
        (good(res=0.0001), 3, "'resolution' must be >= 0.001 m per cell"),  # not an out-of-memory
        (good(res="abc"), 3, "must be a number"),
        (good(negate=2), 5, "'negate' must be 0 or 1"),
        (good(negate="1.0"), 5, "'negate' must be 0 or 1, got 1.0"),
        (good().replace("[0, 0, 0.0]", "[0, 0]"), 4, "'origin' must be [x, y, yaw]"),
        ("image: m.png\nresolution: [0.05\n", 3, "invalid YAML"),
        ("- just\n- a list\n", None, "expected a mapping"),
        (good().replace("resolution:", "resolutoin:"), 3,
         "missing key(s) resolution (map_server needs image, resolution, origin, negate, occupied_thresh, "
         "free_thresh); the file has resolutoin, which map_server does not read"),
        (good() + "negate: 1\n", 8, "key 'negate' is given twice"),
    ],
)
def test_bad_yaml_names_file_and_line(tmp_path: Path, text: str, line: int | None, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(DataFormatError) as info:
        read_map_yaml(path)
    err = info.value
    assert err.path == str(path) and message in str(err)
    assert err.line == line


def test_a_yaw_in_the_origin_is_warned_of_not_applied(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(good().replace("[0, 0, 0.0]", "[1.0, 2.0, 0.7]"))
    with pytest.warns(LmslamWarning, match=rf"{path}:4: the origin's yaw \(0.7\) is ignored"):
        meta = read_map_yaml(path)
    assert meta.origin == (1.0, 2.0, 0.7)


def test_yaml_syntax_error_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("image: m.png\nresolution: 0.05\norigin: [0, 0, 0\nnegate: 0\n")
    with pytest.raises(DataFormatError) as info:
        read_map_yaml(path)
    assert info.value.line is not None and info.value.line >= 3 and f"{path}:" in str(info.value)


def test_missing_image(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(good(image="nothere.png"))
    with pytest.raises(DataFormatError, match="image file not found: .*nothere.png") as info:
        read_ros_map(path)
    assert info.value.path == str(path)


def test_missing_yaml() -> None:
    with pytest.raises(MissingDataError, match="nope.yaml"):
        read_map_yaml("/definitely/not/here/nope.yaml")


@pytest.mark.parametrize(
    "content",
    [b"this is not an image\n", b"", b"\x89PNG\r\n\x1a\n garbage",
     b"P5\n100000 100000\n255\n" + bytes(100)],  # a size beyond PIL's limit: DecompressionBombError
)
def test_image_that_is_not_a_map(tmp_path: Path, content: bytes) -> None:
    (tmp_path / "m.png").write_bytes(content)
    path = tmp_path / "m.yaml"
    path.write_text(good())
    with pytest.raises(DataFormatError, match="not a readable map image") as info:
        read_ros_map(path)
    assert info.value.path.endswith("m.png")


def test_yaml_that_is_not_text(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_bytes(b"\xff\xfe\x00\x81binary")
    with pytest.raises(DataFormatError):
        read_map_yaml(path)


def test_map_without_free_floor(tmp_path: Path) -> None:
    path = write_map(tmp_path, np.zeros((5, 5), dtype=np.uint8))
    with pytest.raises(DataFormatError, match="no free cells"), pytest.warns(LmslamWarning, match="inverted"):
        load_occupancy_map(path)


@pytest.mark.parametrize("negate", [0, 1])
def test_inverted_colours_warn(tmp_path: Path, negate: int) -> None:
    """A room of white floor (100 cells) in a black wall one cell thick (44), unknown grey around: read with
    negate 1 the wall is the floor and the grey occupied, 44 of 256 known cells free, and the map warns;
    read as meant, 100 of 144 are free, and it does not."""
    img = np.full((16, 16), 205, dtype=np.uint8)
    img[2:14, 2:14] = 0
    img[3:13, 3:13] = 254
    path = write_map(tmp_path, img, negate=negate)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        grid = read_ros_map(path)
    said = [str(w.message) for w in caught if issubclass(w.category, LmslamWarning)]
    assert int(grid.free.sum()) == (44 if negate else 100)
    if negate:
        assert len(said) == 1 and said[0].startswith(f"{path}: only 17.2 % of the map's known cells are free")
        assert "are its colours inverted? (negate: 1, " in said[0]
    else:
        assert said == []


def test_fill_small_holes_keeps_outside_and_big_blobs() -> None:
    free = np.ones((20, 20), dtype=bool)
    free[0, :] = False  # touches the edge: outside, never filled
    free[5, 5] = False  # speck
    free[10:14, 10:14] = False  # 16 cells
    out = fill_small_holes(free, 4)
    assert out[5, 5] and not out[10:14, 10:14].any() and not out[0].any()
    assert fill_small_holes(free, 16)[10:14, 10:14].all()
    wall = np.ones((20, 20), dtype=bool)
    wall[10, 2:18] = False  # 16 cells but 16 long: not furniture under a 5-cell extent limit
    assert not fill_small_holes(wall, 20, max_extent=5)[10, 2:18].any()


def test_clean_free_removes_speckle_and_streaks_but_keeps_walls() -> None:
    # Two 2 m rooms at 0.05 m joined by a door, a speck in one, a 1-px laser streak out of the other,
    # an unknown 1-px crack across a room, and a disconnected free island.
    vals = np.full((80, 140), UNKNOWN, dtype=np.int16)
    vals[10:50, 10:50] = FREE
    vals[10:50, 52:92] = FREE
    vals[10:50, 50:52] = OCCUPIED  # a 0.1 m wall ...
    vals[25:40, 50:52] = FREE  # ... with a 0.75 m door
    vals[30, 30] = OCCUPIED  # speck
    vals[30, 92:130] = FREE  # streak
    vals[10:50, 70] = UNKNOWN  # crack (never observed, not occupied)
    vals[60:75, 110:130] = FREE  # island
    grid = RosGrid(vals, vals == FREE, 0.05, (0.0, 0.0), 0.0, "test")
    free = clean_free(grid, CleanupConfig(speck_area_m2=0.02, crack_width_m=0.1, open_radius_m=0.1))
    assert free[30, 30] and free[20, 70]  # speck and crack gone
    assert not free[30, 100:130].any()  # streak gone
    assert not free[65, 120]  # island gone
    assert not free[15, 50:52].any() and free[30, 50:52].all()  # wall stays, door stays


def test_a_crack_as_wide_as_the_crack_width_is_closed() -> None:
    vals = np.full((10, 11), FREE, dtype=np.int16)
    vals[:, 5] = UNKNOWN  # one cell: 0.05 m at 0.05 m, the crack width itself
    grid = RosGrid(vals, vals == FREE, 0.05, (0.0, 0.0), 0.0, "test")
    cleanup = CleanupConfig(speck_area_m2=0, crack_width_m=0.05, open_radius_m=0, largest_component=False)
    assert clean_free(grid, cleanup)[2:8, 5].all()


def test_coarsen_never_opens_a_wall() -> None:
    free = np.ones((8, 8), dtype=bool)
    free[:, 3] = False  # 1-cell wall at an odd column
    coarse = coarsen(free, 2)
    assert coarse.shape == (4, 4) and not coarse[:, 1].any() and coarse[:, 0].all()
    diag = np.ones((9, 9), dtype=bool)
    diag[np.arange(9), np.arange(9)] = False  # a diagonal 1-cell wall
    assert largest_component(coarsen(diag, 3)).sum() < coarsen(diag, 3).sum()  # still splits the space


def test_crop_and_coarsen_real_map_shape(tmp_path: Path) -> None:
    img = np.full((40, 60), 254, dtype=np.uint8)
    img[:, 30] = 0
    path = write_map(tmp_path, img, res=0.05)
    occ = load_occupancy_map(path, crop_m=(0.5, 0.5, 1.4, 1.5), resolution=0.1,
                             cleanup=CleanupConfig(open_radius_m=0, largest_component=False))
    assert occ.resolution == pytest.approx(0.1) and occ.origin_xy == pytest.approx((0.5, 0.5))
    assert occ.shape == (10, 9)  # 1.0 m x 0.9 m at 0.1 m
    with pytest.raises(ConfigError, match="crop_m"):
        load_occupancy_map(path, crop_m=(10, 10, 20, 20))
    with pytest.raises(ConfigError, match="resolution"):
        load_occupancy_map(path, resolution=0.12)


def test_a_crop_is_measured_from_the_maps_origin(tmp_path: Path) -> None:
    path = write_map(tmp_path, np.full((40, 60), 254, dtype=np.uint8), origin=(-1.0, 2.0))  # 3 m x 2 m
    off = CleanupConfig(speck_area_m2=0, open_radius_m=0, largest_component=False)
    occ = load_occupancy_map(path, crop_m=(0.0, 2.5, 1.0, 3.5), cleanup=off)
    assert occ.shape == (20, 20) and occ.origin_xy == pytest.approx((0.0, 2.5))


@pytest.mark.parametrize("origin", ["[.nan, 0.0, 0.0]", "[0.0, .inf, 0.0]", "[0.0, 0.0, -.inf]", "[0, 0, x]"])
def test_an_origin_that_is_not_finite_names_file_and_line(tmp_path: Path, origin: str) -> None:
    """NaN and inf passed the origin's type check and failed later in scipy's k-d tree."""
    path = tmp_path / "bad.yaml"
    path.write_text(good().replace("[0, 0, 0.0]", origin))
    with pytest.raises(DataFormatError) as info:
        read_map_yaml(path)
    assert info.value.path == str(path) and info.value.line == 4
    assert "'origin' must be [x, y, yaw]" in str(info.value)


def test_numbers_in_exponent_form_are_read_as_map_server_reads_them(tmp_path: Path) -> None:
    """PyYAML reads 5e-2 (an exponent, no dot) as a string; ROS map_server reads it as 0.05."""
    path = tmp_path / "m.yaml"
    text = good(res="5e-2").replace("[0, 0, 0.0]", "[1e3, -2E1, 0]").replace("0.65", "65e-2")
    path.write_text(text.replace("0.196", "+1.96e-1"))
    meta = read_map_yaml(path)
    assert meta.resolution == 0.05 and meta.origin == (1000.0, -20.0, 0.0)
    assert meta.occupied_thresh == 0.65 and meta.free_thresh == 0.196
    for bad, line in ((good(res="5e-2x"), 3), (good(res="'nan'"), 3), (good(res="1e999"), 3),
                      (good().replace("[0, 0, 0.0]", "[1e3, abc, 0]"), 4)):
        path.write_text(bad)
        with pytest.raises(DataFormatError, match="must be") as info:
            read_map_yaml(path)
        assert info.value.line == line


def test_cleanup_values_must_be_finite() -> None:
    """NaN passed ``value < 0``; inf then overflowed in int(area / cell area)."""
    for key in ("speck_area_m2", "crack_width_m", "open_radius_m"):
        for value in (float("nan"), float("inf"), -1.0):
            with pytest.raises(ConfigError, match=rf"'cleanup\.{key}': must be a finite number >= 0"):
                CleanupConfig(**{key: value})
        assert getattr(CleanupConfig(**{key: 0.0}), key) == 0.0  # 0 turns the step off


@pytest.mark.parametrize("resolution", [-0.1, 0.0, 0.01, 0.049, float("nan"), float("inf")])
def test_a_resolution_finer_than_the_map_or_below_0_is_refused(tmp_path: Path, resolution: float) -> None:
    """It was ignored: the map was used at its own 0.05 m."""
    path = write_map(tmp_path, np.full((20, 20), 254, dtype=np.uint8))
    with pytest.raises(ConfigError) as info:
        load_occupancy_map(path, resolution=resolution)
    assert info.value.key == "resolution"
    assert load_occupancy_map(path, resolution=0.05).resolution == 0.05  # its own stays valid


@pytest.mark.parametrize("crop", [(0.0, 0.0, float("inf"), 1.0), (float("-inf"), 0.0, 1.0, 1.0),
                                  (0.0, float("nan"), 1.0, 1.0)])
def test_a_crop_must_be_finite(tmp_path: Path, crop: tuple[float, float, float, float]) -> None:
    path = write_map(tmp_path, np.full((20, 20), 254, dtype=np.uint8))
    with pytest.raises(ConfigError, match="crop_m"):
        load_occupancy_map(path, crop_m=crop)


def test_a_map_whose_largest_region_leaves_much_floor_out_is_warned_about(tmp_path: Path) -> None:
    """Two 2 x 2 m rooms, the door between them drawn closed: the second would vanish without a word."""
    img = np.zeros((60, 100), dtype=np.uint8)
    img[10:50, 10:50] = img[10:50, 52:92] = 254  # a 0.1 m wall between them
    path = write_map(tmp_path, img)
    with pytest.warns(LmslamWarning, match=rf"^{path}: only the largest connected free region is kept, "
                      r"4\.0 of 8\.0 m\^2 of floor: is a doorway closed"):  # fmt: skip
        assert load_occupancy_map(path).free.sum() * 0.05**2 == pytest.approx(4.0)
    img[20:40, 50:52] = 254  # a 1 m door open
    with warnings.catch_warnings():
        warnings.simplefilter("error", LmslamWarning)
        assert load_occupancy_map(write_map(tmp_path, img)).free.sum() > 3000
