"""Place classes (room, doorway, corridor, junction) computed from any occupancy grid.

The method (lengths in metres, so nothing depends on the grid's resolution):

1. *Structure.* Enclosed obstacles at most ``furniture_m`` across (chairs, pillars, clutter) are
   ignored: the classes describe the building. Longer ones stay, since a wall between two doors is an
   enclosed obstacle too. But one that stands loose in one space (a table with its chairs, a pillar in a
   hall) is ignored from step 4 on, else it makes aisles and junctions around it: no border between the
   regions of step 2 touches it, it is not elongated like a piece of wall (its sides' ratio is under
   ``hall_elongation``), and a free disk as wide as itself fits beside it (a block between streets
   narrower than itself is structure).
2. *Regions.* ``D`` is the clearance (distance to the nearest obstacle). Space wider than a door
   (``D > door_width_max_m / 2``) falls into connected *cores*; cores smaller than ``min_room_area_m2``
   are not regions of their own. A watershed of ``-D`` from the cores splits free space into regions
   whose borders run through the narrowest necks between them.
3. *Doorways.* A border between two regions is a door when the neck is short, its cells within
   ``door_depth_max_m`` of a core (a gap in a wall, not a narrow hallway), and at least
   ``door_width_min_m`` wide (a narrower gap is a crack in a wall or a gap in clutter). Cells within
   ``door_zone_m`` of the door line, on either side, are doorway.
4. *Corridors.* Points of the (spur-pruned) medial axis are classified by what a simulated laser scan
   (``rays`` beams up to ``laser_range_m``, detected doors closed) sees there: a corridor looks long
   (the rectangle with the second moments of the visible area is at least ``corridor_length_min_m``
   long) and narrow (the median distances to the walls across that axis add up to at most
   ``corridor_width_max_m``), however cluttered the rooms beside it. Along the axis, gaps at crossings
   and turns are closed, runs shorter than half the minimum length dropped, and narrow side branches
   at least ``arm_length_m`` long kept. An elongated *hall* that ``hall_doors`` or more doors open onto
   is corridor wherever its scan looks oblong, whatever its width: the building's circulation space.
   So is, whatever its doors (a map often shows few), a piece of axis whose scans all look oblong but
   wider than a corridor, when it stretches at least twice ``corridor_length_min_m`` end to end (the long
   side of the rectangle with its points' second moments) and goes on into a corridor without a door: a
   long wide hall off which the corridors branch. A long room behind a door stays a room.
   Each cell takes the class of the axis point it belongs to (the nearest one whose clearance disk
   holds it, else the nearest one reachable within its region); patches under ``min_patch_m2``
   surrounded by the other class join it.
5. *Junctions.* A branching node of the axis with three or more corridor arms (each at least
   ``arm_length_m / 2`` of corridor axis) and no wider than two crossing corridors is a junction; the
   cells that belong to axis points within the arms' half-width of it, and lie within 1.5 clearances
   of it, are junction: the square where the corridors cross.

Everything else is room. The robot of the paper's Sec. V-B "applied a deterministic spatial feature
detection"; this is one, general enough for any map (see tests/world/test_places.py for the known cases).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from lmslam.config import check_number
from lmslam.errors import ConfigError
from lmslam.world.types import NO_PLACE, Place

_N8 = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
_EIGHT = np.ones((3, 3), bool)


@dataclass(frozen=True)
class PlaceConfig:
    """Hyperparameters of the place classifier (metres, square metres); defaults fit office buildings."""

    door_width_max_m: float = 1.3
    door_width_min_m: float = 0.5
    door_depth_max_m: float = 1.0
    door_zone_m: float = 0.4
    min_room_area_m2: float = 1.5
    furniture_m: float = 1.0
    corridor_length_min_m: float = 8.0
    corridor_width_max_m: float = 3.2
    laser_range_m: float = 10.0
    rays: int = 64
    sample_spacing_m: float = 0.3
    hall_elongation: float = 3.0
    hall_doors: int = 4
    min_patch_m2: float = 2.0
    arm_length_m: float = 2.0
    spur_factor: float = 1.5
    spur_min_m: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):  # named as the environment table nests it: [NAME.classifier]
            check_number(f"classifier.{f.name}", getattr(self, f.name), above=0.0)
        if self.door_width_min_m >= self.door_width_max_m:
            raise ConfigError("classifier.door_width_min_m", f"must be < door_width_max_m "
                              f"({self.door_width_max_m}), got {self.door_width_min_m}")


@dataclass(frozen=True, eq=False)
class Door:
    """A doorway found between regions ``regions``: its centre (world xy) and opening width."""

    xy: tuple[float, float]
    width_m: float
    regions: tuple[int, int]


@dataclass(frozen=True, eq=False)
class Junction:
    """A corridor junction: its centre (world xy), number of corridor arms, clearance there."""

    xy: tuple[float, float]
    arms: int
    clearance_m: float


def _neighbours(mask: np.ndarray) -> np.ndarray:
    from scipy import ndimage as ndi

    return ndi.convolve(mask.astype(np.int16), _EIGHT.astype(np.int16), mode="constant") - mask


def prune_skeleton(skel: np.ndarray, clearance: np.ndarray, res: float, spur_factor: float,
                   spur_min_m: float) -> np.ndarray:
    """Remove spurs from a pixel skeleton: a branch from a branching node to a free end that is shorter
    than ``max(spur_min_m, spur_factor * clearance at the node)`` comes from wall roughness or a corner,
    not from a passage. Repeats until no such branch is left (a spur of a spur goes too)."""
    import networkx as nx
    from scipy import ndimage as ndi

    count = _neighbours(skel)
    hub = skel & (count >= 3)
    hub_l, n_hub = ndi.label(hub, structure=_EIGHT)
    chain_l, n_chain = ndi.label(skel & ~hub, structure=_EIGHT)
    if n_hub == 0 or n_chain == 0:
        return skel.copy()
    length = np.bincount(chain_l.ravel(), minlength=n_chain + 1) * res
    hub_clear = ndi.maximum(clearance, hub_l, index=np.arange(1, n_hub + 1))
    # Which hubs each chain touches: look at the 8 neighbours of every hub pixel.
    pad = np.pad(chain_l, 1)
    hr, hc = np.nonzero(hub)
    pairs: set[tuple[int, int]] = set()
    for dr, dc in _N8:
        nb = pad[hr + 1 + dr, hc + 1 + dc]
        ok = nb > 0
        pairs.update(zip(nb[ok].tolist(), hub_l[hr[ok], hc[ok]].tolist(), strict=True))
    graph = nx.MultiGraph()
    graph.add_nodes_from(-h for h in range(1, n_hub + 1))
    touch: dict[int, list[int]] = {}
    for chain, h in pairs:
        touch.setdefault(chain, []).append(-h)
    for chain in range(1, n_chain + 1):
        ends = touch.get(chain, [])
        while len(ends) < 2:
            ends = ends + [chain]  # a free end: a node of its own, numbered by the chain
        graph.add_edge(ends[0], ends[1], key=chain, length=float(length[chain]))
    removed = np.zeros(n_chain + 1, dtype=bool)
    changed = True
    while changed:
        changed = False
        for leaf in [n for n in graph.nodes if n > 0 and graph.degree(n) == 1]:
            (_, node, key, data), = graph.edges(leaf, keys=True, data=True)
            if node < 0 and graph.degree(node) >= 3 and \
                    data["length"] < max(spur_min_m, spur_factor * hub_clear[-node - 1]):
                graph.remove_node(leaf)
                removed[key] = True
                changed = True
    out = skel & ~removed[chain_l]
    alive = np.zeros(n_hub + 1, dtype=bool)
    alive[[-n for n in graph.nodes if n < 0 and graph.degree(n) > 0]] = True
    out[hub] = alive[hub_l[hub]]
    return out


def visible_extent(free: np.ndarray, points: np.ndarray, res: float, rays: int = 64,
                   max_range: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    """Length and width (metres) of the region visible from each point, as a simulated laser scan sees
    it: ``rays`` beams up to ``max_range`` are cast on ``free`` from ``points`` (k, 2) (row, col cell
    centres), and the second moments of the visible polygon give the sides of the rectangle with the
    same moments (``sqrt(12 * eigenvalue)``) for the length; the width is measured across that axis
    with medians over beams. A corridor looks long and thin, a room compact, whatever the clutter."""
    h, w = free.shape
    ang = 2 * np.pi * np.arange(rays) / rays
    dirs = np.stack([np.sin(ang), np.cos(ang)], axis=1)  # (row, col) steps
    step = 0.5
    n_steps = int(np.ceil(max_range / res / step))
    t = step * np.arange(1, n_steps + 1)
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    ranges = np.empty((pts.shape[0], rays))
    for lo in range(0, pts.shape[0], 64):
        p = pts[lo:lo + 64]
        rc = np.rint(p[:, None, None, :] + t[None, None, :, None] * dirs[None, :, None, :]).astype(np.int64)
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < h) & (rc[..., 1] >= 0) & (rc[..., 1] < w)
        ok = np.zeros(inside.shape, dtype=bool)
        ok[inside] = free[rc[..., 0][inside], rc[..., 1][inside]]
        blocked = ~ok
        first = np.where(blocked.any(axis=2), blocked.argmax(axis=2), n_steps)
        ranges[lo:lo + 64] = first * step * res
    x = ranges * np.cos(ang)
    y = ranges * np.sin(ang)
    x1, y1 = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    cross = x * y1 - x1 * y
    area = 0.5 * cross.sum(axis=1)
    safe = np.maximum(area, 1e-12)
    cx = (cross * (x + x1)).sum(axis=1) / (6 * safe)
    cy = (cross * (y + y1)).sum(axis=1) / (6 * safe)
    sxx = (cross * (x * x + x * x1 + x1 * x1)).sum(axis=1) / (12 * safe) - cx * cx
    syy = (cross * (y * y + y * y1 + y1 * y1)).sum(axis=1) / (12 * safe) - cy * cy
    sxy = (cross * (2 * x * y + x * y1 + x1 * y + 2 * x1 * y1)).sum(axis=1) / (24 * safe) - cx * cy
    mean = (sxx + syy) / 2
    dev = np.sqrt(((sxx - syy) / 2) ** 2 + sxy**2)
    length = np.sqrt(12 * np.maximum(mean + dev, 0))
    # Width across the main axis: on each side, the median distance from the axis to where the beams
    # within 45 degrees of the perpendicular end. Medians ignore the few beams that leave through a door.
    phi = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    rel = (ang[None, :] - phi[:, None]) % (2 * np.pi)
    across = ranges * np.abs(np.sin(rel))
    width = np.zeros(pts.shape[0])
    for side in (np.pi / 2, 3 * np.pi / 2):
        near = np.abs((rel - side + np.pi) % (2 * np.pi) - np.pi) <= np.pi / 4
        width += np.nanmedian(np.where(near, across, np.nan), axis=1)
    return length, width


def _geodesic_distance(sources: np.ndarray, mask: np.ndarray, res: float, limit: float) -> np.ndarray:
    """Distance (metres, octagonal metric) from ``sources`` within ``mask``, exact up to ``limit``;
    farther or unreachable cells get ``inf``. Bounded dilation: cheap for a short limit."""
    from scipy import ndimage as ndi

    out = np.full(mask.shape, np.inf)
    front = sources & mask
    out[front] = 0.0
    cross = ndi.generate_binary_structure(2, 1)
    for i in range(1, int(np.ceil(limit / res)) + 1):
        grown = ndi.binary_dilation(front, structure=_EIGHT if i % 2 else cross) & mask
        new = grown & ~np.isfinite(out)
        if not new.any():
            break
        out[new] = i * res
        front = grown
    return out


def _grow(sl: tuple[slice, slice], k: int) -> tuple[slice, slice]:
    """A bounding box from ``ndimage.find_objects`` grown by ``k`` cells (numpy clips the far ends)."""
    return (slice(max(sl[0].start - k, 0), sl[0].stop + k), slice(max(sl[1].start - k, 0), sl[1].stop + k))


def _small_patches(mask: np.ndarray, other: np.ndarray, within: np.ndarray, max_cells: int) -> np.ndarray:
    """Cells of the connected components of ``mask`` of at most ``max_cells`` cells whose every free
    neighbour (in ``within``) is in ``other``: islands of one class inside another."""
    from scipy import ndimage as ndi

    lab, n = ndi.label(mask)
    out = np.zeros(mask.shape, dtype=bool)
    if n == 0:
        return out
    size = np.bincount(lab.ravel())
    for i, sl in enumerate(ndi.find_objects(lab), start=1):
        if sl is None or size[i] > max_cells:
            continue
        win = _grow(sl, 1)
        comp = lab[win] == i
        ring = ndi.binary_dilation(comp, structure=_EIGHT) & ~comp & within[win]
        if ring.any() and other[win][ring].all():
            out[win] |= comp
    return out


class PlaceClassifier:
    """Label every free cell of a grid with a :class:`Place` (scikit-learn style: ``fit``, then read the
    attributes ending in ``_``).

    ``places_`` int8 (H, W): Place per free cell, NO_PLACE elsewhere. ``regions_`` int32 (H, W): region
    id, 0 outside free space. ``doors_``, ``junctions_``: lists of :class:`Door`, :class:`Junction`.
    ``clearance_`` (H, W) metres to the nearest structural obstacle. ``skeleton_`` bool (H, W): pruned
    medial axis of the regions.
    """

    def __init__(self, config: PlaceConfig = PlaceConfig()) -> None:
        self.config = config

    def fit(self, free: np.ndarray, resolution: float,
            origin_xy: tuple[float, float] = (0.0, 0.0)) -> PlaceClassifier:
        from scipy import ndimage as ndi
        from skimage.morphology import skeletonize
        from skimage.segmentation import watershed

        from lmslam.world.occupancy import coarsen, fill_small_holes

        cfg, res = self.config, float(resolution)
        free = np.asarray(free, dtype=bool)
        self._pad, self._res, self._origin = 1, res, origin_xy
        free_p = np.pad(free, self._pad)
        size = int(round(cfg.furniture_m / res))
        struct = fill_small_holes(free_p, size * size, size)
        clearance = ndi.distance_transform_edt(struct) * res

        # 2. Regions grown from the cores.
        core_l, n_core = ndi.label(struct & (clearance > cfg.door_width_max_m / 2), structure=_EIGHT)
        big = np.bincount(core_l.ravel(), minlength=n_core + 1) * res * res >= cfg.min_room_area_m2
        big[0] = False
        if not big.any():  # nothing wider than a door: the widest cells seed a single region
            core_l = (struct & (clearance >= clearance.max() - 1e-9)).astype(np.int64)
            big = np.array([False, True])
        relabel = np.zeros(core_l.max() + 1, dtype=np.int32)
        relabel[np.flatnonzero(big)] = np.arange(1, int(big.sum()) + 1)
        markers = relabel[core_l]
        regions = watershed(-clearance, markers, mask=struct, connectivity=2)
        depth = _geodesic_distance(markers > 0, struct, res, cfg.door_depth_max_m + 2 * res)
        none = np.iinfo(np.int32).max
        lo = ndi.minimum_filter(np.where(regions > 0, regions, none), size=3, mode="constant", cval=none)
        hi = ndi.maximum_filter(regions, size=3, mode="constant", cval=0)
        border = (regions > 0) & (lo != none) & ((lo != regions) | (hi != regions))

        # 3. Doors.
        doors, door_line = self._doors(regions, border, lo, hi, clearance, depth)
        loose = self._loose(struct, border, clearance)
        if loose.any():  # tables and pillars: no part of the building, and the axis goes through them
            struct = struct | loose
            clearance = ndi.distance_transform_edt(struct) * res
        cut = struct & ~border

        # 4. Corridors: classify points of the medial axis by what a laser scan sees there.
        skel = prune_skeleton(skeletonize(cut), clearance, res, cfg.spur_factor, cfg.spur_min_m)
        sr, sc = np.nonzero(skel)
        stride = max(int(round(cfg.sample_spacing_m / res)), 1)
        _, first = np.unique((sr // stride) * (skel.shape[1] // stride + 1) + sc // stride, return_index=True)
        # The scan needs no finer grid than 0.1 m: coarser grids cast rays 4x cheaper, walls only thicken.
        k = max(int(0.1 / res + 1e-9), 1)
        origins = np.stack([sr[first], sc[first]], axis=1) // k
        length, width = visible_extent(coarsen(cut, k), origins, res * k, cfg.rays, cfg.laser_range_m)
        sample = np.zeros(skel.shape, dtype=bool)
        sample[sr[first], sc[first]] = True
        long_ = length >= cfg.corridor_length_min_m
        narrow = width <= cfg.corridor_width_max_m
        oblong = long_ & (length >= cfg.hall_elongation / 2 * width)
        # The sample nearest to each axis point speaks for it.
        _, (jr, jc) = ndi.distance_transform_edt(~sample, return_indices=True)
        which = np.full(skel.shape, -1, dtype=np.int64)
        which[sr[first], sc[first]] = np.arange(first.size)
        near = which[jr, jc]
        hall = self._halls(regions, doors)[regions]
        axis_corr = skel & ((long_ & narrow)[near] | (hall & oblong[near]))
        axis_corr |= self._long_halls(skel & (oblong & ~narrow)[near], axis_corr)
        axis_corr = self._smooth_axis(skel, axis_corr, skel & narrow[near], clearance)

        owner = self._owners(skel, clearance, struct, cut)
        reached = owner >= 0
        places = np.full(struct.shape, int(Place.ROOM), dtype=np.int8)
        places[reached] = np.where(axis_corr[sr, sc][owner[reached]], int(Place.CORRIDOR), int(Place.ROOM))
        patch = int(cfg.min_patch_m2 / res**2)
        for cls, other in ((Place.CORRIDOR, Place.ROOM), (Place.ROOM, Place.CORRIDOR)):
            places[_small_patches(places == cls, places == other, struct, patch)] = other

        # 5. Junctions: branching points of the axis with three or more corridor arms.
        junctions, junction_zone = self._junctions(skel, clearance, axis_corr, owner)
        places[junction_zone & struct] = Place.JUNCTION

        # 6. Doorways on top.
        if door_line.any():
            zone = ndi.distance_transform_edt(~door_line) * res <= cfg.door_zone_m
            touched = np.zeros(int(regions.max()) + 1, dtype=bool)
            for d in doors:
                touched[list(d.regions)] = True
            places[zone & struct & touched[regions]] = Place.DOORWAY
        places[~free_p] = NO_PLACE

        crop = (slice(self._pad, -self._pad), slice(self._pad, -self._pad))
        self.places_ = places[crop].copy()
        self.regions_ = np.where(free, regions[crop], 0).astype(np.int32)
        self.doors_ = doors
        self.junctions_ = junctions
        self.clearance_ = clearance[crop].copy()
        self.skeleton_ = skel[crop].copy()
        return self

    def _xy(self, r: int, c: int) -> tuple[float, float]:
        """World xy of padded cell (r, c)."""
        return (self._origin[0] + (c - self._pad + 0.5) * self._res,
                self._origin[1] + (r - self._pad + 0.5) * self._res)

    def _doors(self, regions: np.ndarray, border: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               clearance: np.ndarray, depth: np.ndarray) -> tuple[list[Door], np.ndarray]:
        """Split region borders into connected pieces per pair of regions; the short necks are doors."""
        from scipy import ndimage as ndi

        cfg, res = self.config, self._res
        door_line = np.zeros(regions.shape, dtype=bool)
        doors: list[Door] = []
        rows, cols = np.nonzero(border)
        if rows.size == 0:
            return doors, door_line
        own = regions[rows, cols]
        other = np.where(lo[rows, cols] != own, lo[rows, cols], hi[rows, cols])
        n = int(regions.max()) + 1
        pair = np.minimum(own, other).astype(np.int64) * n + np.maximum(own, other)
        # Pieces: border cells of the same pair that touch. Label once on a pair-id image.
        pair_img = np.zeros(regions.shape, dtype=np.int64)
        pair_img[rows, cols] = pair + 1
        pieces = np.zeros(regions.shape, dtype=np.int64)
        next_id = 0
        for pid in np.unique(pair):
            lab, k = ndi.label(pair_img == pid + 1, structure=_EIGHT)
            pieces[lab > 0] = lab[lab > 0] + next_id
            next_id += k
        idx = np.arange(1, next_id + 1)
        med_depth = ndi.median(np.where(np.isfinite(depth), depth, 1e9), pieces, idx)
        max_clear = ndi.maximum(clearance, pieces, idx)
        where = ndi.maximum_position(clearance, pieces, idx)
        for i, (dep, cl, (r, c)) in enumerate(zip(med_depth, max_clear, where, strict=True), start=1):
            wide = cfg.door_width_min_m <= 2 * cl <= cfg.door_width_max_m + 2 * res
            if dep > cfg.door_depth_max_m or not wide:
                continue
            p = int(pair_img[r, c]) - 1
            doors.append(Door(self._xy(r, c), float(2 * cl), (p // n, p % n)))
            door_line |= pieces == i
        return doors, door_line

    def _loose(self, struct: np.ndarray, border: np.ndarray, clearance: np.ndarray) -> np.ndarray:
        """Enclosed obstacles that stand loose in one space, like a table with its chairs or a pillar in a
        hall: no region border touches them (they make no neck), they are not elongated like a piece of
        wall (sides' ratio under ``hall_elongation``), and a free disk as wide as they are fits beside
        them (a block between streets narrower than itself is structure)."""
        from scipy import ndimage as ndi

        res = self._res
        lab, _ = ndi.label(~struct)
        out = np.zeros(struct.shape, dtype=bool)
        for i, sl in enumerate(ndi.find_objects(lab), start=1):
            if sl is None or i == lab[0, 0]:  # the padded corner lies outside the building
                continue
            ext = max(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start)
            win = _grow(sl, ext + 1)
            comp = lab[win] == i
            if (ndi.binary_dilation(comp, structure=_EIGHT) & border[win]).any():
                continue
            rc = np.argwhere(comp).astype(float)
            ev = np.linalg.eigvalsh(np.cov(rc.T)) if len(rc) > 2 else np.zeros(2)
            if not ev[0] > 0 or ev[1] >= self.config.hall_elongation**2 * ev[0]:
                continue
            half = ext * res / 2
            beside = (ndi.distance_transform_edt(~comp) * res <= half + res) & struct[win]
            if clearance[win][beside].max() >= half:
                out[win] |= comp
        return out

    def _halls(self, regions: np.ndarray, doors: list[Door]) -> np.ndarray:
        """Per region: is it an elongated space that ``hall_doors`` or more doors open onto?"""
        cfg = self.config
        n = int(regions.max()) + 1
        hall = np.zeros(n, dtype=bool)
        count = np.zeros(n, dtype=int)
        for d in doors:
            count[list(d.regions)] += 1
        for r in np.flatnonzero(count >= cfg.hall_doors):
            cov = np.cov(np.argwhere(regions == r).T.astype(float))
            ev = np.linalg.eigvalsh(cov)
            hall[r] = ev[0] > 0 and np.sqrt(ev[1] / ev[0]) >= cfg.hall_elongation
        return hall

    def _long_halls(self, wide: np.ndarray, corridor: np.ndarray) -> np.ndarray:
        """Pieces of the axis ``wide`` (scans oblong but wider than a corridor) that reach at least twice
        ``corridor_length_min_m`` end to end (the long side of the rectangle with their second moments)
        and go on into ``corridor`` without a door: halls, however few of their doors the map shows. A
        long room behind a door stays a room."""
        from scipy import ndimage as ndi

        lab, _ = ndi.label(wide, structure=_EIGHT)
        out = np.zeros(wide.shape, dtype=bool)
        for i, sl in enumerate(ndi.find_objects(lab), start=1):
            win = _grow(sl, 1)
            comp = lab[win] == i
            rc = np.argwhere(comp).astype(float)
            if len(rc) <= 2:
                continue
            span = np.sqrt(12 * np.linalg.eigvalsh(np.cov(rc.T))[1]) * self._res  # a uniform segment's length
            joins = (ndi.binary_dilation(comp, structure=_EIGHT) & corridor[win]).any()
            if span >= 2 * self.config.corridor_length_min_m and joins:
                out[win] |= comp
        return out

    def _owners(self, skel: np.ndarray, clearance: np.ndarray, struct: np.ndarray,
                cut: np.ndarray) -> np.ndarray:
        """Index (into ``np.nonzero(skel)``) of the axis point each cell belongs to, -1 if none: the
        nearest one when the cell lies inside its clearance disk (so no wall is in between), else the
        nearest one reachable within the cell's own region (a flood from the axis)."""
        from scipy import ndimage as ndi
        from skimage.segmentation import watershed

        res = self._res
        sr, sc = np.nonzero(skel)
        ids = np.full(skel.shape, -1, dtype=np.int64)
        ids[sr, sc] = np.arange(sr.size)
        dist, (ir, ic) = ndi.distance_transform_edt(~skel, return_indices=True)
        owner = ids[ir, ic]
        inside = struct & (dist * res <= clearance[ir, ic] + 1.5 * res)
        flat = np.zeros(skel.shape)
        flood = watershed(flat, ids + 1, mask=cut, connectivity=2) - 1
        rest = struct & (flood < 0)
        if rest.any():  # region borders: from either side
            flood = np.where(rest, watershed(flat, ids + 1, mask=struct, connectivity=2) - 1, flood)
        return np.where(inside, owner, np.where(struct, flood, -1))

    def _smooth_axis(self, skel: np.ndarray, corr: np.ndarray, narrow: np.ndarray,
                     clearance: np.ndarray) -> np.ndarray:
        """Close short gaps in corridors along the axis, add side corridors, drop short corridor bits.

        Near a crossing or a turn a scan sees two corridors at once and does not look like one. Such a
        stretch has corridor on two or more sides, spans at most two widths ``w`` of those corridors and
        is no wider than two of them crossing (clearance at most ``w / sqrt(2)``): it becomes corridor
        (and, at a crossing, a junction below). Corridor runs shorter than half
        ``corridor_length_min_m`` are aisles, not corridors. Last, a ``narrow`` stretch at least
        ``arm_length_m`` long that leaves a corridor is a side corridor, however short."""
        from scipy import ndimage as ndi

        cfg, res = self.config, self._res
        out = corr.copy()
        lab, _ = ndi.label(skel & ~corr, structure=_EIGHT)
        reach = 3
        for i, sl in enumerate(ndi.find_objects(lab), start=1):
            if sl is None:
                continue
            win = _grow(sl, reach)
            comp = lab[win] == i
            near = ndi.binary_dilation(comp, structure=_EIGHT, iterations=reach) & corr[win]
            if ndi.label(near, structure=_EIGHT)[1] < 2:
                continue
            half = float(np.median(clearance[win][near]))
            span = max(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start) * res
            if span <= 4 * half + 2 * res and clearance[win][comp].max() <= np.sqrt(2) * half + 2 * res:
                out[win] |= comp
        lab, n = ndi.label(out, structure=_EIGHT)
        short = np.bincount(lab.ravel(), minlength=n + 1) * res < cfg.corridor_length_min_m / 2
        short[0] = False
        out[short[lab]] = False
        # Side corridors: narrow stretches, with the crossing-like bits between them and the corridor.
        lab, n = ndi.label(skel & ~out, structure=_EIGHT)
        for i, sl in enumerate(ndi.find_objects(lab), start=1):
            if sl is None:
                continue
            win = _grow(sl, 1)
            comp = lab[win] == i
            thin = comp & narrow[win]
            if thin.sum() * res < cfg.arm_length_m or not (ndi.binary_dilation(comp, structure=_EIGHT)
                                                           & out[win]).any():
                continue
            half = float(np.median(clearance[win][thin]))
            part = comp & (thin | (clearance[win] <= np.sqrt(2) * half + 2 * res))
            # Keep the piece of it that touches the corridor.
            plab, _ = ndi.label(part, structure=_EIGHT)
            touching = np.unique(plab[ndi.binary_dilation(out[win], structure=_EIGHT) & part])
            piece = np.isin(plab, touching[touching > 0])
            if (piece & thin).sum() * res >= cfg.arm_length_m:
                out[win] |= piece
        return out

    def _junctions(self, skel: np.ndarray, clearance: np.ndarray, corridor: np.ndarray,
                   owner: np.ndarray) -> tuple[list[Junction], np.ndarray]:
        """Branching nodes of the axis from which >= 3 corridor arms leave, and the cells they own: the
        cells whose axis point lies within the arms' half-width of the node (along the axis) and that
        are within 1.5 clearances of it. That is the square where corridors cross.

        An arm is a run of corridor axis points at least ``arm_length_m / 2`` long, counted between
        the node's clearance and that plus ``arm_length_m`` away along the axis."""
        from scipy import ndimage as ndi
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        cfg, res = self.config, self._res
        zone = np.zeros(skel.shape, dtype=bool)
        hubs_l, n_hubs = ndi.label(skel & (_neighbours(skel) >= 3), structure=_EIGHT)
        if n_hubs == 0:
            return [], zone
        idx = np.full(skel.shape, -1, dtype=np.int64)
        sr, sc = np.nonzero(skel)
        idx[sr, sc] = np.arange(sr.size)
        pad = np.pad(idx, 1, constant_values=-1)
        src, dst, wgt = [], [], []
        for dr, dc in _N8:
            nb = pad[sr + 1 + dr, sc + 1 + dc]
            ok = nb >= 0
            src.append(idx[sr[ok], sc[ok]])
            dst.append(nb[ok])
            wgt.append(np.full(int(ok.sum()), np.hypot(dr, dc) * res))
        graph = coo_matrix((np.concatenate(wgt), (np.concatenate(src), np.concatenate(dst))),
                           shape=(sr.size, sr.size)).tocsr()
        arm_corr = corridor[sr, sc]
        min_arm = max(int(cfg.arm_length_m / 2 / res), 1)
        junctions: list[Junction] = []
        ring_img = np.zeros(skel.shape, dtype=bool)
        hub_r, hub_c = np.nonzero(hubs_l)
        order = np.argsort(hubs_l[hub_r, hub_c], kind="stable")
        groups = np.split(order, np.cumsum(np.bincount(hubs_l[hub_r, hub_c], minlength=n_hubs + 1)[1:])[:-1])
        for members in groups:
            hr, hc = hub_r[members], hub_c[members]
            d0 = float(clearance[hr, hc].max())
            if d0 > cfg.corridor_width_max_m / np.sqrt(2) + res:
                continue  # wider than two crossing corridors: an open area
            dist = dijkstra(graph, indices=idx[hr, hc], min_only=True, limit=d0 + cfg.arm_length_m)
            ring = np.isfinite(dist) & (dist > d0 + res) & arm_corr
            if ring.sum() < 3 * min_arm:
                continue
            ring_img[:] = False
            ring_img[sr[ring], sc[ring]] = True
            lab, n = ndi.label(ring_img, structure=_EIGHT)
            arms = int((np.bincount(lab.ravel())[1:] >= min_arm).sum()) if n else 0
            if arms < 3:
                continue
            half = float(np.median(clearance[sr[ring], sc[ring]]))
            mine = np.isfinite(dist) & (dist <= half)
            k = int(np.argmax(clearance[hr, hc]))
            r0, c0 = int(hr[k]), int(hc[k])
            rad = int(np.ceil(1.5 * d0 / res)) + 1
            win = (slice(max(r0 - rad, 0), min(r0 + rad + 1, skel.shape[0])),
                   slice(max(c0 - rad, 0), min(c0 + rad + 1, skel.shape[1])))
            rr, cc = np.mgrid[win]
            near = (rr - r0) ** 2 + (cc - c0) ** 2 <= (1.5 * d0 / res) ** 2
            own = owner[win]
            zone[win] |= near & (own >= 0) & mine[np.maximum(own, 0)]
            junctions.append(Junction(self._xy(r0, c0), arms, d0))
        return junctions, zone


def classify_places(free: np.ndarray, resolution: float, config: PlaceConfig = PlaceConfig(),
                    origin_xy: tuple[float, float] = (0.0, 0.0)) -> PlaceClassifier:
    """``PlaceClassifier(config).fit(free, resolution, origin_xy)``."""
    return PlaceClassifier(config).fit(free, resolution, origin_xy)


#: A class the robot of an environment cannot discern takes the first discernible class in its list.
FALLBACK: dict[Place, tuple[Place, ...]] = {
    Place.ROOM: (Place.CORRIDOR, Place.JUNCTION, Place.DOORWAY),
    Place.DOORWAY: (Place.CORRIDOR, Place.ROOM, Place.JUNCTION),
    Place.CORRIDOR: (Place.ROOM, Place.JUNCTION, Place.DOORWAY),
    Place.JUNCTION: (Place.CORRIDOR, Place.ROOM, Place.DOORWAY),
}


def restrict_places(places: np.ndarray, classes: tuple[Place, ...]) -> np.ndarray:
    """Map the classes a robot cannot discern onto ones it can (see FALLBACK): the Manhattan robot of
    the paper discerns only corridor and junction."""
    if not classes:
        raise ConfigError("place_classes", "at least one place class is needed")
    out = places.copy()
    for cls in Place:
        if cls not in classes:
            out[places == cls] = next(c for c in FALLBACK[cls] if c in classes)
    return out


def place_fractions(places: np.ndarray) -> dict[str, float]:
    """Fraction of the free area in each class, keys room/doorway/corridor/junction."""
    total = max(int((places != NO_PLACE).sum()), 1)
    return {p.name.lower(): float((places == p).sum()) / total for p in Place}
