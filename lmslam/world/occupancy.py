"""ROS ``map_server`` maps: the YAML + PGM/PNG pair read with ROS's own semantics, then cleaned so that
``free`` means floor a robot can actually reach.

ROS semantics (map_server wiki, ``image_loader.cpp``): the image path is relative to the YAML file; a
pixel's value ``x`` is the average of its colour channels (alpha excluded); with ``negate: 1`` it becomes
``255 - x``; its occupancy is ``p = (255 - x) / 255``. In ``trinary`` and ``scale`` modes ``p >
occupied_thresh`` is occupied (100) and ``p < free_thresh`` free (0); in between is unknown (-1) for
``trinary``, and ``1 + 98 (p - free_thresh) / (occupied_thresh - free_thresh)`` for ``scale`` (unknown
where the pixel is not fully opaque). In ``raw`` mode the value is ``x`` itself (0..100 occupancy, more
than 100 unknown); we call a raw cell free when ``x / 100 < free_thresh``. The image's top row is the
largest y; arrays here are flipped so that row 0 is the bottom (see :class:`OccupancyMap`). The origin's
yaw is read and kept but, as in most of ROS, not applied.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lmslam.config import check_number
from lmslam.errors import ConfigError, DataFormatError, LmslamWarning, MissingDataError
from lmslam.world.types import OccupancyMap

MODES = ("trinary", "scale", "raw")
#: The finest map resolution read (1 mm); occupancy maps of buildings have 1 to 10 cm.
MIN_RESOLUTION_M = 1e-3
_REQUIRED = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
#: OccupancyGrid values, as ROS publishes them.
FREE, OCCUPIED, UNKNOWN = 0, 100, -1
#: A decimal number as YAML 1.2 and map_server's yaml-cpp read it: PyYAML (YAML 1.1) reads one with an
#: exponent but no dot (``5e-2``, ``1e3``) as a string.
_DECIMAL = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


@dataclass(frozen=True)
class MapMeta:
    """The fields of a map_server YAML, validated; ``image`` is resolved against the YAML's folder."""

    yaml_path: Path
    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str = "trinary"


@dataclass(frozen=True, eq=False)
class RosGrid:
    """A map as ROS's OccupancyGrid holds it: int16 (H, W), -1 unknown, 0 free, 100 occupied, 1..99
    scaled occupancy; row 0 at the bottom. ``free`` applies the mode's free rule."""

    values: np.ndarray
    free: np.ndarray
    resolution: float
    origin_xy: tuple[float, float]
    origin_yaw: float
    source: str


@dataclass(frozen=True)
class CleanupConfig:
    """How a SLAM map's free cells become reachable floor (all lengths in metres, areas in m^2).

    ``speck_area_m2``: enclosed non-free blobs up to this area are laser speckle and become free.
    ``crack_width_m``: unknown (never occupied) gaps up to this width between free cells are closed;
    occupied cells are walls and are never closed. ``open_radius_m``: free space is opened with a disk
    of this radius, which removes laser streaks and slivers narrower than about twice the radius.
    ``largest_component``: keep only the largest 4-connected free region (the floor one can drive on).
    """

    speck_area_m2: float = 0.02
    crack_width_m: float = 0.1
    open_radius_m: float = 0.15
    largest_component: bool = True

    def __post_init__(self) -> None:
        for key in ("speck_area_m2", "crack_width_m", "open_radius_m"):  # 0 turns that step off
            check_number(f"cleanup.{key}", getattr(self, key), at_least=0.0)


def _yaml_keys(text: str) -> list[tuple[str, int]]:
    """The top-level keys with their 1-based lines, in order, so that a bad value can be reported where it
    is written (and a key written twice, which YAML readers take silently, found)."""
    import yaml

    try:
        node = yaml.compose(text)
    except yaml.YAMLError:
        return []
    if not isinstance(node, yaml.MappingNode):
        return []
    return [(k.value, k.start_mark.line + 1) for k, _ in node.value if isinstance(k, yaml.ScalarNode)]


def _finite(value: Any) -> float | None:
    """A YAML value as a finite float (a number, or a string map_server reads as one), else None."""
    if isinstance(value, str) and _DECIMAL.fullmatch(value):
        value = float(value)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        number = float(value)
    except OverflowError:  # an integer beyond a float
        return None
    return number if math.isfinite(number) else None


def _number(raw: dict[str, Any], key: str, path: Path, lines: dict[str, int]) -> float:
    value = _finite(raw[key])
    if value is None:
        raise DataFormatError(path, lines.get(key), f"'{key}' must be a number, got {raw[key]!r}")
    return value


def read_map_yaml(path: str | Path) -> MapMeta:
    """Parse and validate a map_server YAML; every problem is a DataFormatError naming file (and line)."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise MissingDataError(f"map YAML not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise DataFormatError(path, None, f"cannot read as text: {err}") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise DataFormatError(path, line, f"invalid YAML: {problem}") from None
    if not isinstance(raw, dict):
        raise DataFormatError(path, None, "not a map_server YAML (expected a mapping of keys)")
    keys = _yaml_keys(text)
    lines = dict(keys)
    names = [k for k, _ in keys]
    twice = [(k, line) for i, (k, line) in enumerate(keys) if k in names[:i]]
    if twice:
        raise DataFormatError(path, twice[0][1], f"key '{twice[0][0]}' is given twice")
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        others = [str(k) for k in raw if k not in (*_REQUIRED, "mode")]
        spelt = f"; the file has {', '.join(others)}, which map_server does not read" if others else ""
        raise DataFormatError(path, lines.get(others[0]) if others else None,
                              f"missing key(s) {', '.join(missing)} (map_server needs "
                              f"{', '.join(_REQUIRED)}){spelt}")  # fmt: skip
    image = raw["image"]
    if not isinstance(image, str) or not image:
        raise DataFormatError(path, lines.get("image"), f"'image' must be a file name, got {image!r}")
    resolution = _number(raw, "resolution", path, lines)
    if resolution < MIN_RESOLUTION_M:  # finer cells make the clean-up's disks thousands of cells wide
        raise DataFormatError(path, lines.get("resolution"),
                              f"'resolution' must be >= {MIN_RESOLUTION_M} m per cell, got {resolution}")
    given = raw["origin"]
    origin = [v for v in map(_finite, given) if v is not None] if isinstance(given, list) else []
    if len(origin) != 3 or len(given) != 3:  # NaN and inf too: they break the features' k-d tree
        raise DataFormatError(path, lines.get("origin"),
                              f"'origin' must be [x, y, yaw] of finite numbers, got {given!r}")
    negate = raw["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise DataFormatError(path, lines.get("negate"), f"'negate' must be 0 or 1, got {negate!r}")
    occ = _number(raw, "occupied_thresh", path, lines)
    free = _number(raw, "free_thresh", path, lines)
    for key, val in (("occupied_thresh", occ), ("free_thresh", free)):
        if not 0.0 <= val <= 1.0:
            raise DataFormatError(path, lines.get(key), f"'{key}' must lie in [0, 1], got {val}")
    if free > occ:
        raise DataFormatError(path, lines.get("free_thresh"),
                              f"'free_thresh' ({free}) must not exceed 'occupied_thresh' ({occ})")
    mode = raw.get("mode", "trinary")
    if mode not in MODES:
        raise DataFormatError(path, lines.get("mode"), f"unknown mode {mode!r} (known: {', '.join(MODES)})")
    if origin[2] != 0:
        warnings.warn(f"{path}:{lines.get('origin')}: the origin's yaw ({origin[2]}) is ignored, as most of "
                      "ROS does: the map is used unrotated", LmslamWarning, stacklevel=2)
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    return MapMeta(path, image_path, resolution, (float(origin[0]), float(origin[1]), float(origin[2])),
                   bool(negate), occ, free, mode)


def _read_image(meta: MapMeta) -> tuple[np.ndarray, np.ndarray]:
    """Channel average (float, 0..255) and alpha (float, 0..1) of the map image, top row first."""
    from PIL import Image, UnidentifiedImageError

    path = meta.image
    if not path.is_file():
        raise DataFormatError(meta.yaml_path, None, f"image file not found: {path}")
    try:
        with Image.open(path) as raw:
            raw.load()
            im: Image.Image = raw
            if im.mode == "P":
                im = im.convert("RGBA" if "transparency" in im.info else "RGB")
            mode = im.mode
            arr = np.asarray(im)
    # a header claiming more pixels than PIL will decode (a damaged size field) is a DecompressionBombError
    except (UnidentifiedImageError, Image.DecompressionBombError, OSError, ValueError, SyntaxError) as err:
        raise DataFormatError(path, None, f"not a readable map image: {err}") from None
    if arr.ndim not in (2, 3) or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise DataFormatError(path, None, f"not a 2-D map image (shape {arr.shape})")
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        arr = arr.astype(float) / 257.0
    elif mode == "1":
        arr = arr.astype(float) * 255.0
    elif mode not in ("L", "LA", "RGB", "RGBA"):
        raise DataFormatError(path, None, f"unsupported image mode {mode!r} for a map")
    arr = arr.astype(float)
    if arr.ndim == 2:
        return arr, np.ones_like(arr)
    has_alpha = mode in ("LA", "RGBA")
    colour = arr[..., :-1] if has_alpha else arr
    alpha = arr[..., -1] / 255.0 if has_alpha else np.ones(arr.shape[:2])
    return colour.mean(axis=-1), alpha


def read_ros_map(yaml_path: str | Path) -> RosGrid:
    """Read a map_server YAML and its image into ROS OccupancyGrid values (row 0 at the bottom)."""
    meta = read_map_yaml(yaml_path)
    avg, alpha = _read_image(meta)
    if meta.negate:
        avg = 255.0 - avg
    if meta.mode == "raw":
        raw = np.rint(avg).astype(np.int16)
        values = np.where(raw > 100, UNKNOWN, raw).astype(np.int16)
        free = (values >= 0) & (values / 100.0 < meta.free_thresh)
    else:
        occ = (255.0 - avg) / 255.0
        values = np.full(avg.shape, UNKNOWN, dtype=np.int16)
        if meta.mode == "scale":
            span = max(meta.occupied_thresh - meta.free_thresh, 1e-12)
            scaled = 1 + 98 * (occ - meta.free_thresh) / span
            values = np.where(alpha >= 1.0, np.rint(scaled), UNKNOWN).astype(np.int16)
        values[occ > meta.occupied_thresh] = OCCUPIED
        values[occ < meta.free_thresh] = FREE
        free = values == FREE
    _check_colours(meta, values, free)
    return RosGrid(values=values[::-1].copy(), free=free[::-1].copy(), resolution=meta.resolution,
                   origin_xy=(meta.origin[0], meta.origin[1]), origin_yaw=meta.origin[2],
                   source=str(meta.yaml_path))


#: Below this share of free cells among the known ones a map is most likely read with inverted colours: the
#: maps of a SLAM run are mostly floor where they are known (81 to 97 % in the data folder's maps), their
#: walls a thin line; inverted, 0.1 to 19 %.
MIN_FREE_OF_KNOWN = 0.5


def _check_colours(meta: MapMeta, values: np.ndarray, free: np.ndarray) -> None:
    """Warn when few known cells are free: a wrong ``negate`` (or thresholds) makes the walls the floor, and
    the clean-up then leaves a few square metres, which would run without a word."""
    known = int((values != UNKNOWN).sum())
    share = float(free.sum()) / known if known else 1.0
    if share < MIN_FREE_OF_KNOWN:
        warnings.warn(f"{meta.yaml_path}: only {100 * share:.1f} % of the map's known cells are free, where "
                      f"a SLAM map is mostly floor: are its colours inverted? (negate: {int(meta.negate)}, "
                      f"free_thresh: {meta.free_thresh}, occupied_thresh: {meta.occupied_thresh})",
                      LmslamWarning, stacklevel=3)


def _disk(radius_cells: float) -> np.ndarray:
    r = int(np.floor(radius_cells))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    return (xx * xx + yy * yy) <= radius_cells * radius_cells + 1e-9


def fill_small_holes(free: np.ndarray, max_cells: int, max_extent: int | None = None) -> np.ndarray:
    """``free`` with every enclosed non-free blob of at most ``max_cells`` cells (and, when given, at
    most ``max_extent`` cells across in rows and in columns) made free. A blob touching the grid's edge
    is never enclosed."""
    from scipy import ndimage as ndi

    if max_cells <= 0:
        return free.copy()
    padded = np.pad(~free, 1, constant_values=True)
    labels, n = ndi.label(padded)
    if n == 0:
        return free.copy()
    small = np.bincount(labels.ravel()) <= max_cells
    small[0] = False
    small[labels[0, 0]] = False  # the outside
    if max_extent is not None:
        for i, sl in enumerate(ndi.find_objects(labels), start=1):
            if small[i] and (sl[0].stop - sl[0].start > max_extent or sl[1].stop - sl[1].start > max_extent):
                small[i] = False
    return free | small[labels[1:-1, 1:-1]]


def coarsen(free: np.ndarray, factor: int) -> np.ndarray:
    """Blocks of ``factor`` x ``factor`` cells -> one cell, free only when every cell in it is free, so
    that walls can only get thicker (a thin wall never opens). A partial last block counts as blocked."""
    if factor <= 1:
        return free.copy()
    h, w = free.shape
    hh, ww = -(-h // factor), -(-w // factor)
    padded = np.zeros((hh * factor, ww * factor), dtype=bool)
    padded[:h, :w] = free
    return np.asarray(padded.reshape(hh, factor, ww, factor).all(axis=(1, 3)))


def largest_component(free: np.ndarray) -> np.ndarray:
    """The largest 4-connected free region (ties: the first in scan order)."""
    from scipy import ndimage as ndi

    labels, n = ndi.label(free)
    if n <= 1:
        return free.copy()
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(np.argmax(sizes))


def clean_free(grid: RosGrid, config: CleanupConfig = CleanupConfig(), factor: int = 1) -> np.ndarray:
    """Reachable floor from a ROS grid: drop speckle, close unknown cracks (at the native resolution),
    coarsen by ``factor``, open away streaks and keep the largest region (at the coarse resolution)."""
    from scipy import ndimage as ndi

    res = grid.resolution
    free = fill_small_holes(grid.free, int(config.speck_area_m2 / (res * res)))
    crack = config.crack_width_m / res
    if crack >= 1.0:
        closed = ndi.binary_closing(np.pad(free, int(crack) + 1), structure=_disk(crack / 2 + 0.5))
        closed = closed[int(crack) + 1:-int(crack) - 1, int(crack) + 1:-int(crack) - 1]
        free = free | (closed & (grid.values == UNKNOWN))
    free = coarsen(free, factor)
    radius = config.open_radius_m / (res * factor)
    if radius >= 1.0:
        free = ndi.binary_opening(free, structure=_disk(radius))
    if config.largest_component:
        kept = largest_component(free)
        _check_left_out(grid.source, free, kept, (res * factor) ** 2)
        free = kept
    return free


#: The share of the free floor outside the largest region above which the map is warned about: the data
#: folder's maps leave 0.01 to 1.7 % out (specks, the space behind a window), a closed door half a building.
MAX_LEFT_OUT = 0.1


def _check_left_out(source: str, free: np.ndarray, kept: np.ndarray, cell_m2: float) -> None:
    """Warn when the largest region leaves much floor out, which is then gone from the world without a
    word: a doorway drawn closed or too narrow cuts the rooms behind it off."""
    total, held = int(free.sum()), int(kept.sum())
    if total and (total - held) / total > MAX_LEFT_OUT:
        warnings.warn(f"{source}: only the largest connected free region is kept, {held * cell_m2:.1f} "
                      f"of {total * cell_m2:.1f} m^2 of floor: is a doorway closed or drawn too narrow? "
                      "(cleanup.largest_component = false keeps the rest, unreachable)",
                      LmslamWarning, stacklevel=4)


def coarsen_factor(native: float, target: float | None, source: str) -> int:
    """The integer block size that brings ``native`` m/cell to about ``target`` (never finer: a finer
    ``target`` is an error, not the native resolution used silently)."""
    if target is None:
        return 1
    check_number("resolution", target, above=0.0)
    if target < native * (1 - 1e-9):
        raise ConfigError("resolution", f"{target} m is finer than {source}'s own {native} m per cell (a map "
                          "is only coarsened, by a whole factor)")
    if target <= native * (1 + 1e-9):
        return 1
    factor = int(round(target / native))
    if abs(factor * native - target) > 0.01 * target:
        raise ConfigError("resolution", f"{target} m is not a whole multiple of {source}'s {native} m")
    return factor


def crop_grid(grid: RosGrid, crop_m: tuple[float, float, float, float] | None) -> RosGrid:
    """The part of ``grid`` inside world box ``(x_min, y_min, x_max, y_max)``, origin moved to match."""
    if crop_m is None:
        return grid
    x0, y0, x1, y1 = crop_m
    if not (x1 > x0 and y1 > y0) or not np.all(np.isfinite(crop_m)):
        raise ConfigError("crop_m", f"need finite x_min < x_max and y_min < y_max, got {list(crop_m)}")
    res = grid.resolution
    h, w = grid.values.shape
    c0 = max(0, int(np.floor((x0 - grid.origin_xy[0]) / res + 1e-9)))
    r0 = max(0, int(np.floor((y0 - grid.origin_xy[1]) / res + 1e-9)))
    c1 = min(w, int(np.ceil((x1 - grid.origin_xy[0]) / res - 1e-9)))
    r1 = min(h, int(np.ceil((y1 - grid.origin_xy[1]) / res - 1e-9)))
    if c1 <= c0 or r1 <= r0:
        raise ConfigError("crop_m", f"{list(crop_m)} lies outside the map {grid.source} "
                          f"({w * res:.1f} x {h * res:.1f} m from {grid.origin_xy})")
    origin = (grid.origin_xy[0] + c0 * res, grid.origin_xy[1] + r0 * res)
    return RosGrid(grid.values[r0:r1, c0:c1].copy(), grid.free[r0:r1, c0:c1].copy(), res, origin,
                   grid.origin_yaw, grid.source)


def load_occupancy_map(yaml_path: str | Path, crop_m: tuple[float, float, float, float] | None = None,
                       resolution: float | None = None,
                       cleanup: CleanupConfig = CleanupConfig()) -> OccupancyMap:
    """A ROS map as reachable floor: read, crop (metres, world frame), clean, optionally coarsen to
    ``resolution`` (an integer multiple of the native one). Raises DataFormatError when no free floor
    is left, since a map without floor is not a map one can run in."""
    grid = crop_grid(read_ros_map(yaml_path), crop_m)
    factor = coarsen_factor(grid.resolution, resolution, grid.source)
    free = clean_free(grid, cleanup, factor)
    if not free.any():
        raise DataFormatError(grid.source, None, "the map has no free cells (after crop and clean-up)")
    return OccupancyMap(free=free, resolution=grid.resolution * factor, origin_xy=grid.origin_xy,
                        source=grid.source)
