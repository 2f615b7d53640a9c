"""Procedural office buildings (``office-<seed>``): main corridors ("spines") along the building with a
row of rooms on each side, cross corridors joining them (T and + junctions), one door per room onto its
corridor, and now and then a large room or a door between neighbouring rooms.

They are the indoor map that needs no data folder (a fresh machine, CI) and a training set of as many
buildings as one wants. The generator also returns the exact place classes it built, which the tests use
to check the general classifier of :mod:`lmslam.world.places`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lmslam.config import check_number
from lmslam.errors import ConfigError
from lmslam.world.types import NO_PLACE, OccupancyMap, Place


@dataclass(frozen=True)
class OfficeConfig:
    """Ranges ``(low, high)`` the layout is drawn from (metres), and fixed construction details."""

    length_m: tuple[float, float] = (24.0, 40.0)
    spines: tuple[int, int] = (1, 2)
    cross_corridors: tuple[int, int] = (1, 2)
    corridor_width_m: tuple[float, float] = (1.8, 2.6)
    room_depth_m: tuple[float, float] = (3.5, 5.5)
    room_width_m: tuple[float, float] = (3.0, 5.5)
    door_width_m: tuple[float, float] = (0.8, 1.1)
    wall_m: float = 0.2
    resolution: float = 0.1
    merge_prob: float = 0.15
    link_prob: float = 0.2
    door_zone_m: float = 0.4

    def __post_init__(self) -> None:
        for key in ("length_m", "spines", "cross_corridors", "corridor_width_m", "room_depth_m",
                    "room_width_m", "door_width_m"):
            lo, hi = getattr(self, key)
            if not 0 <= lo <= hi < math.inf:  # NaN fails it too
                raise ConfigError(f"generator.{key}", f"need 0 <= low <= high < inf, got {[lo, hi]}")
        if not 1 <= self.spines[0] <= self.spines[1] <= 2:
            raise ConfigError("generator.spines", f"1 or 2 main corridors are supported, got "
                              f"{list(self.spines)}")
        if self.room_width_m[0] <= 0 or self.room_depth_m[0] <= 0 or self.corridor_width_m[0] <= 0:
            raise ConfigError("generator.room_width_m", "room and corridor sizes must be > 0")
        check_number("generator.resolution", self.resolution, above=0.0)
        check_number("generator.wall_m", self.wall_m, at_least=self.resolution)  # a wall of a cell at least
        for key in ("merge_prob", "link_prob"):  # probabilities per room
            check_number(f"generator.{key}", getattr(self, key), at_least=0.0, at_most=1.0)
        check_number("generator.door_zone_m", self.door_zone_m, above=0.0)


@dataclass(frozen=True, eq=False)
class OfficeBuilding:
    """A generated building: its map, the exact place classes, door and junction centres (world xy)."""

    map: OccupancyMap
    places: np.ndarray
    doors: np.ndarray  # (d, 2)
    junctions: np.ndarray  # (j, 2)
    n_rooms: int


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _split(rng: np.random.Generator, x0: float, x1: float, widths: tuple[float, float]) -> list[float]:
    """Cut points of [x0, x1] into pieces of random width in ``widths`` (the last piece absorbs the rest
    and merges into its neighbour when too short)."""
    cuts = [x0]
    while x1 - cuts[-1] > widths[1]:
        cuts.append(cuts[-1] + _uniform(rng, widths))
    if x1 - cuts[-1] < widths[0] and len(cuts) > 1:
        cuts.pop()
    return cuts + [x1]


def office_building(seed: int, config: OfficeConfig = OfficeConfig()) -> OfficeBuilding:
    """Generate building number ``seed`` (same seed, same building)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x0FF1CE]))
    res, wall = config.resolution, config.wall_m
    length = _uniform(rng, config.length_m)
    n_spines = int(rng.integers(config.spines[0], config.spines[1] + 1))

    # Bands across the building, bottom to top: (kind, y0, y1, door side for room rows).
    bands: list[tuple[str, float, float, int]] = []
    y = 0.0
    layout = ["rooms+", "spine", "rooms-"] if n_spines == 1 else \
        ["rooms+", "spine", "rooms-", "rooms+", "spine", "rooms-"]
    for kind in layout:
        size = _uniform(rng, config.corridor_width_m if kind == "spine" else config.room_depth_m)
        side = {"rooms+": 1, "rooms-": -1}.get(kind, 0)
        bands.append((kind.rstrip("+-"), y, y + size, side))
        y += size
    height = y
    spines = [(b[1], b[2]) for b in bands if b[0] == "spine"]

    # Cross corridors: x ranges, spaced apart, each spanning from spine to spine and maybe to an edge.
    n_cross = int(rng.integers(config.cross_corridors[0], config.cross_corridors[1] + 1))
    cross: list[tuple[float, float, float, float]] = []  # x0, x1, y0, y1
    for _ in range(50 * max(n_cross, 1)):
        if len(cross) >= n_cross:
            break
        w = _uniform(rng, config.corridor_width_m)
        x0 = float(rng.uniform(4.0, length - 4.0 - w))
        if any(x0 < c[1] + 6.0 and c[0] < x0 + w + 6.0 for c in cross):
            continue
        lo, hi = spines[0][0], spines[-1][1]
        down, up = bool(rng.random() < 0.5), bool(rng.random() < 0.5)
        if n_spines == 1 and not (down or up):  # one spine: the cross corridor must leave it somewhere
            down = bool(rng.random() < 0.5)
            up = not down
        y0 = 0.0 if down else lo
        y1 = height if up else hi
        cross.append((x0, x0 + w, y0, y1))
    cross.sort()

    margin = 0.5
    nx = int(np.ceil((length + 2 * margin) / res))
    ny = int(np.ceil((height + 2 * margin) / res))
    xs = -margin + (np.arange(nx) + 0.5) * res
    ys = -margin + (np.arange(ny) + 0.5) * res
    inside_x = (xs > 0) & (xs < length)
    tiles = np.full((ny, nx), -1, dtype=np.int32)  # -1 outside, 0 corridor, k >= 1 room k
    room_band: list[tuple[float, float, float, float, int]] = []  # x0, x1, y0, y1, door side
    for kind, y0, y1, side in bands:
        rows = (ys > y0) & (ys < y1)
        if kind == "spine":
            tiles[np.ix_(rows, inside_x)] = 0
            continue
        # Room rows are cut by the cross corridors that run through them.
        edges = [0.0]
        for c in cross:
            if c[2] < y1 - 1e-9 and c[3] > y0 + 1e-9:
                edges += [c[0], c[1]]
        edges.append(length)
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if b - a < config.room_width_m[0] / 2:
                continue
            cuts = _split(rng, a, b, config.room_width_m)
            merged = [cuts[0]]
            for cut in cuts[1:-1]:
                if rng.random() >= config.merge_prob:
                    merged.append(cut)
            merged.append(cuts[-1])
            for ra, rb in zip(merged[:-1], merged[1:], strict=True):
                room_band.append((ra, rb, y0, y1, side))
    for k, (x0, x1, y0, y1, _) in enumerate(room_band, start=1):
        tiles[np.ix_((ys > y0) & (ys < y1), (xs > x0) & (xs < x1))] = k
    for x0, x1, y0, y1 in cross:
        tiles[np.ix_((ys > y0) & (ys < y1), (xs > x0) & (xs < x1))] = 0

    # Walls: cells within half a wall of a boundary between different tiles (corridors join freely).
    from scipy import ndimage as ndi

    half = max(int(round(wall / 2 / res)), 1)
    size = 2 * half + 1
    hi = ndi.maximum_filter(tiles, size=size, mode="nearest")
    lo = ndi.minimum_filter(tiles, size=size, mode="nearest")
    free = (tiles >= 0) & (hi == lo)
    places = np.full(tiles.shape, NO_PLACE, dtype=np.int8)
    places[free & (tiles > 0)] = Place.ROOM
    places[free & (tiles == 0)] = Place.CORRIDOR
    junction_xy = []
    for x0, x1, _, _ in cross:
        for s0, s1 in spines:
            sq = ((ys > s0) & (ys < s1))[:, None] & ((xs > x0) & (xs < x1))[None, :]
            places[sq & free] = Place.JUNCTION
            junction_xy.append(((x0 + x1) / 2, (s0 + s1) / 2))

    # Doors: one per room onto its corridor, sometimes one into the next room of the row.
    door_cells = np.zeros(tiles.shape, dtype=bool)
    zone = np.zeros(tiles.shape, dtype=bool)
    door_xy = []

    def carve(x0: float, x1: float, y0: float, y1: float, vertical_wall: bool) -> None:
        """Open a door box through a wall; its doorway zone reaches ``door_zone_m`` either side of the
        wall's centre line."""
        box = ((ys > y0) & (ys < y1))[:, None] & ((xs > x0) & (xs < x1))[None, :]
        door_cells[box] = True
        z = config.door_zone_m
        xc, yc = (x0 + x1) / 2, (y0 + y1) / 2
        if vertical_wall:
            grown = ((ys > y0) & (ys < y1))[:, None] & ((xs > xc - z) & (xs < xc + z))[None, :]
        else:
            grown = ((ys > yc - z) & (ys < yc + z))[:, None] & ((xs > x0) & (xs < x1))[None, :]
        zone[grown] = True
        door_xy.append((xc, yc))

    for k, (x0, x1, y0, y1, side) in enumerate(room_band):
        dw = _uniform(rng, config.door_width_m)
        lo_x, hi_x = x0 + wall + 0.3, x1 - wall - 0.3 - dw
        if hi_x <= lo_x:
            continue
        dx = float(rng.uniform(lo_x, hi_x))
        wall_y = y1 if side > 0 else y0
        carve(dx, dx + dw, wall_y - wall, wall_y + wall, vertical_wall=False)
        nxt = room_band[k + 1] if k + 1 < len(room_band) else None
        if nxt is not None and nxt[2] == y0 and abs(nxt[0] - x1) < 1e-9 and rng.random() < config.link_prob:
            dw = _uniform(rng, config.door_width_m)
            dy = float(rng.uniform(y0 + wall + 0.3, max(y1 - wall - 0.3 - dw, y0 + wall + 0.3)))
            carve(x1 - wall, x1 + wall, dy, dy + dw, vertical_wall=True)
    door_cells &= tiles >= 0
    free |= door_cells
    places[zone & free] = Place.DOORWAY
    places[~free] = NO_PLACE
    source = f"office-{seed}"
    occ = OccupancyMap(free=free, resolution=res, origin_xy=(-margin, -margin), source=source)
    return OfficeBuilding(occ, places, np.array(door_xy).reshape(-1, 2), np.array(junction_xy).reshape(-1, 2),
                          len(room_band))
