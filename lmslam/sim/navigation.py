"""Random navigation tasks (paper Sec. IV-B, V): from a random start, repeatedly a random reachable goal
and a shortest collision-free path to it, followed in fixed-length steps until the battery is empty.

Planning runs on a coarse grid of about ``Navigation.plan_resolution`` metres built once per map and
cached (``planner_for``): each coarse cell keeps the point of largest wall clearance inside it (from a
Euclidean distance transform of the fine map) as its waypoint, and is a node when that clearance is at
least the robot radius. Neighbouring nodes (8-connected) are joined when the straight segment between
their waypoints stays ``robot_radius`` from walls on the fine map, so every planned edge is collision-free
by construction and narrow doorways stay passable. Edge costs are length times a clearance penalty, so
paths keep to the middle of corridors. A shortest path (Dijkstra, scipy.sparse.csgraph) is then shortened
by string pulling: waypoints are skipped while the straight shortcut keeps at least the clearance of the
path it replaces (capped at ``preferred_clearance``), which removes the grid's zigzag without cutting
corners closer to walls than the planned path did.

Only nodes of the largest connected component are used as starts and goals, so every goal is reachable.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from lmslam.errors import ConfigError
from lmslam.sim.config import Battery, Navigation
from lmslam.sim.raycast import segment_min
from lmslam.world.types import OccupancyMap

#: Shortcuts tried at once when string pulling (one vectorised clearance query per batch).
_PULL_BATCH = 24


@dataclass(frozen=True, eq=False)
class Planner:
    """The cached planning structures of one map (build with ``planner_for``)."""

    map: OccupancyMap
    config: Navigation
    clearance: np.ndarray  # (H, W) fine distance to the nearest wall, metres
    waypoints: np.ndarray  # (n, 2) world xy of the graph nodes (largest component only)
    node_clearance: np.ndarray  # (n,) metres
    graph: sparse.csr_matrix  # (n, n) symmetric edge costs

    @property
    def n_nodes(self) -> int:
        return int(self.waypoints.shape[0])

    def task(self, start: int, rng: np.random.Generator) -> np.ndarray:
        """A random navigation task from node ``start``: the node indices of a least-cost path to a goal
        drawn uniformly among the nodes reachable within ``goal_radius_m`` of path cost and at least
        ``min_goal_distance`` away in a straight line (both ends included)."""
        cfg = self.config
        cost, pred = csgraph.dijkstra(
            self.graph, directed=True, indices=start, return_predecessors=True, limit=cfg.goal_radius_m
        )
        reach = np.flatnonzero(np.isfinite(cost))
        offset = self.waypoints[reach] - self.waypoints[start]
        d2 = offset[:, 0] ** 2 + offset[:, 1] ** 2
        goals = reach[(d2 >= cfg.min_goal_distance**2) & (reach != start)]  # a goal at the start goes nowhere
        if goals.size == 0:  # a map smaller than min_goal_distance: any other reachable node will do
            goals = reach[d2 > 0]
        if goals.size == 0:
            raise ConfigError(
                "sim.navigation.goal_radius_m", f"no goal within {cfg.goal_radius_m} m of path cost"
            )
        nodes = [int(goals[rng.integers(goals.size)])]
        while nodes[-1] != start:
            nodes.append(int(pred[nodes[-1]]))
        return np.asarray(nodes[::-1], dtype=np.int64)

    def path(self, nodes: np.ndarray) -> np.ndarray:
        """(p, 2) world polyline of the string-pulled path through ``nodes``."""
        return self._pull(self.waypoints[nodes], self.node_clearance[nodes])

    def _pull(self, pts: np.ndarray, clear: np.ndarray) -> np.ndarray:
        """Greedy string pulling: from each kept point jump to the farthest later point whose straight
        segment keeps the clearance of the stretch it replaces (capped at ``preferred_clearance``, less
        one map cell of slack, never below the robot radius)."""
        occ, cfg = self.map, self.config
        floor = cfg.robot_radius
        keep = [0]
        i, n = 0, len(pts)
        while i < n - 1:
            best = i + 1
            while best < n - 1:
                cand = np.arange(best + 1, min(n, best + 1 + _PULL_BATCH))
                stretch = np.minimum.accumulate(clear[i : cand[-1] + 1])[cand - i]
                need = np.maximum(np.minimum(stretch, cfg.preferred_clearance) - occ.resolution, floor)
                starts = np.repeat(pts[i : i + 1], cand.size, axis=0)
                ok = segment_min(self.clearance, occ.resolution, occ.origin_xy, starts, pts[cand]) >= need
                good = int(np.argmin(ok)) if not ok.all() else cand.size
                best = int(cand[good - 1]) if good else best
                if good < cand.size:
                    break
            keep.append(best)
            i = best
        return pts[keep]


def build_planner(occupancy: OccupancyMap, config: Navigation) -> Planner:
    """Build the planning graph of ``occupancy`` (see the module docstring)."""
    res = occupancy.resolution
    padded = np.pad(occupancy.free, 1, constant_values=False)  # off the map is wall
    clearance = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * res
    f = max(1, int(round(config.plan_resolution / res)))
    h, w = occupancy.shape
    if f >= max(h, w):
        why = (f"{config.plan_resolution:g} m cells leave one cell for the whole map ({w * res:.1f} x "
               f"{h * res:.1f} m): nothing to plan between")
        raise ConfigError("sim.navigation.plan_resolution", why)
    hc, wc = -(-h // f), -(-w // f)
    padded_clearance = np.zeros((hc * f, wc * f))
    padded_clearance[:h, :w] = clearance
    blocks = padded_clearance.reshape(hc, f, wc, f).transpose(0, 2, 1, 3).reshape(hc, wc, f * f)
    arg = blocks.argmax(axis=2)
    best = np.take_along_axis(blocks, arg[..., None], axis=2)[..., 0]
    node_mask = best >= config.robot_radius
    rc, cc = np.nonzero(node_mask)
    fine_rc = np.stack([rc * f + arg[rc, cc] // f, cc * f + arg[rc, cc] % f], axis=1)
    xy = occupancy.to_world(fine_rc)
    node_clear = best[rc, cc]
    index = -np.ones((hc, wc), dtype=np.int64)
    index[rc, cc] = np.arange(rc.size)

    cost = 1.0 + config.clearance_weight * np.clip(1.0 - node_clear / config.preferred_clearance, 0.0, 1.0)
    src, dst = [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r2, c2 = rc + dr, cc + dc
        ok = (r2 >= 0) & (r2 < hc) & (c2 >= 0) & (c2 < wc)
        ok[ok] = node_mask[r2[ok], c2[ok]]
        src.append(np.flatnonzero(ok))
        dst.append(index[r2[ok], c2[ok]])
    s, d = np.concatenate(src), np.concatenate(dst)
    seg_clear = segment_min(clearance, res, occupancy.origin_xy, xy[s], xy[d])
    good = seg_clear >= config.robot_radius
    s, d = s[good], d[good]
    weight = np.linalg.norm(xy[s] - xy[d], axis=1) * 0.5 * (cost[s] + cost[d])
    n = rc.size
    if n == 0:
        raise ConfigError("sim.navigation.robot_radius", f"{occupancy.source or 'the map'} has no free space "
                          f"{config.robot_radius} m from walls")  # fmt: skip
    graph = sparse.coo_matrix((weight, (s, d)), shape=(n, n)).tocsr()
    graph = (graph + graph.T).tocsr()
    _, labels = csgraph.connected_components(graph, directed=False)
    largest = np.flatnonzero(labels == np.bincount(labels).argmax())
    graph = graph[largest][:, largest].tocsr()
    return Planner(occupancy, config, clearance, xy[largest], node_clear[largest], graph)


_CACHE: weakref.WeakKeyDictionary[OccupancyMap, dict[Navigation, Planner]] = weakref.WeakKeyDictionary()


def planner_for(occupancy: OccupancyMap, config: Navigation) -> Planner:
    """The planner of ``occupancy`` under ``config``, built once per process and map."""
    per_map = _CACHE.setdefault(occupancy, {})
    if config not in per_map:
        per_map[config] = build_planner(occupancy, config)
    return per_map[config]


def random_route(planner: Planner, length_m: float, rng: np.random.Generator) -> list[np.ndarray]:
    """Navigation tasks from a uniformly random start node until their paths total at least ``length_m``:
    a list of polylines, each from the previous goal (or the start) to the next goal."""
    current = int(rng.integers(planner.n_nodes))
    tasks: list[np.ndarray] = []
    total = 0.0
    while total < length_m:
        nodes = planner.task(current, rng)
        poly = planner.path(nodes)
        tasks.append(poly)
        total += float(np.sum(np.linalg.norm(np.diff(poly, axis=0), axis=1)))
        current = int(nodes[-1])
    return tasks


def resample(poly: np.ndarray, step: float) -> np.ndarray:
    """Points along polyline ``poly`` every ``step`` metres of arc length, ending exactly at its last point
    (the last step may be shorter), without the first point."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    n = int(np.ceil(total / step - 1e-9))
    if n == 0:
        return np.zeros((0, 2))
    at = np.minimum(np.arange(1, n + 1) * step, total)
    return np.stack([np.interp(at, s, poly[:, 0]), np.interp(at, s, poly[:, 1])], axis=1)


def follow(
    tasks: list[np.ndarray], heading: float, step: float, battery: Battery
) -> tuple[np.ndarray, np.ndarray]:
    """True poses (T+1, 3) driving the task polylines in steps of ``step`` metres from the first task's
    start with initial ``heading``, until the battery is empty, and the battery drained after each pose
    (T+1,), metres. The heading of each pose is the direction of the step that reached it."""
    pts = [tasks[0][:1]] + [resample(p, step) for p in tasks]
    xy = np.concatenate(pts, axis=0)
    delta = np.diff(xy, axis=0)
    dist = np.linalg.norm(delta, axis=1)
    direction = np.where(dist > 1e-9, np.arctan2(delta[:, 1], delta[:, 0]), np.nan)
    theta = np.concatenate([[heading], direction])
    # A (rare) zero-length step keeps the previous heading.
    filled = np.where(np.isnan(theta), 0, np.arange(theta.size))
    theta = theta[np.maximum.accumulate(filled)]
    turn = np.abs(np.angle(np.exp(1j * np.diff(theta))))
    drain = np.concatenate([[0.0], np.cumsum(dist + battery.turn_cost_m_per_rad * turn)])
    last = int(np.searchsorted(drain, battery.capacity_m, side="right"))  # poses affordable
    return np.column_stack([xy, theta])[:last], drain[:last]
