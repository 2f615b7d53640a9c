import numpy as np
import pytest
from scipy.sparse import csgraph

from lmslam.errors import ConfigError
from lmslam.sim.config import Battery, Navigation
from lmslam.sim.navigation import build_planner, follow, planner_for, random_route, resample
from lmslam.sim.raycast import line_of_sight, segment_min
from lmslam.world.types import OccupancyMap

from .maps import box, manhattan, two_rooms

NAV = Navigation()


def _length(poly: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(poly, axis=0), axis=1)))


@pytest.mark.parametrize("occ", [two_rooms(), manhattan(rows=2).map], ids=["two_rooms", "manhattan"])
def test_routes_are_collision_free(occ: OccupancyMap) -> None:
    planner = build_planner(occ, NAV)
    for seed in range(3):
        tasks = random_route(planner, 60.0, np.random.default_rng(seed))
        for poly in tasks:
            clear = segment_min(planner.clearance, occ.resolution, occ.origin_xy, poly[:-1], poly[1:])
            assert clear.min() >= NAV.robot_radius
        poses, _ = follow(tasks, 0.0, 0.5, Battery(capacity_m=55.0))
        assert line_of_sight(occ.free, occ.resolution, occ.origin_xy, poses[:-1, :2], poses[1:, :2]).all()
        assert occ.is_free(poses[:, :2]).all()


def test_doorway_is_passable_and_paths_are_near_shortest() -> None:
    occ = two_rooms(door_m=0.8)
    nav = Navigation(clearance_weight=0.0)  # pure path length, to compare with a geodesic reference
    planner = build_planner(occ, nav)
    left = planner.waypoints[:, 0] < 4.0
    assert left.any() and (~left).any()  # one component spans both rooms through the door
    start, goal = (int(np.argmin(np.hypot(*(planner.waypoints - xy).T))) for xy in ((1.0, 0.5), (7.0, 0.6)))
    _, pred = csgraph.dijkstra(planner.graph, indices=start, return_predecessors=True)
    chain = [goal]
    while chain[-1] != start:
        chain.append(int(pred[chain[-1]]))
    poly = planner.path(np.asarray(chain[::-1]))
    # Any collision-free path passes the door (x in [4, 4.05], y in [1.6, 2.4]): a lower bound.
    y = np.linspace(1.6, 2.4, 801)
    bound = np.min(
        np.hypot(4.0 - poly[0, 0], y - poly[0, 1]) + 0.05 + np.hypot(poly[-1, 0] - 4.05, poly[-1, 1] - y)
    )
    assert bound <= _length(poly) <= 1.05 * bound
    assert len(poly) <= 6  # string pulling leaves a few corners, not a staircase


def test_only_the_largest_component_is_used() -> None:
    free = box(8.0, 4.0)
    free[:, 60] = False  # no door: a 3 x 4 m room and a 5 x 4 m room
    planner = build_planner(OccupancyMap(free, 0.05), NAV)
    assert planner.waypoints[:, 0].min() > 3.05


def test_tasks_respect_goal_distances() -> None:
    nav = Navigation(min_goal_distance=3.0, goal_radius_m=8.0)
    planner = build_planner(manhattan(rows=3).map, nav)
    rng = np.random.default_rng(0)
    current = 0
    for _ in range(20):
        nodes = planner.task(current, rng)
        assert nodes[0] == current
        d = np.linalg.norm(planner.waypoints[nodes[-1]] - planner.waypoints[current])
        assert 3.0 <= d <= 8.0
        assert _length(planner.waypoints[nodes]) <= 8.0 * 1.000001  # cost >= length
        current = int(nodes[-1])


def test_resample() -> None:
    poly = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.7]])
    pts = resample(poly, 0.5)
    np.testing.assert_allclose(pts, [[0.5, 0.0], [1.0, 0.0], [1.0, 0.5], [1.0, 0.7]])
    assert resample(poly[:1], 0.5).shape == (0, 2)


def test_battery_drains_with_travel_and_turning() -> None:
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [0.0, 0.0]])
    battery = Battery(capacity_m=5.3, turn_cost_m_per_rad=0.5)
    poses, drain = follow([square, square], np.pi / 2, 0.5, battery)
    assert drain[0] == 0.0 and np.all(np.diff(drain) > 0)
    step = np.diff(drain)
    turn = np.abs(np.angle(np.exp(1j * np.diff(poses[:, 2]))))
    np.testing.assert_allclose(step, 0.5 + 0.5 * turn)
    # First step turns from +y to +x (pi/2), then straight; a corner every 4 steps.
    np.testing.assert_allclose(turn[:5], [np.pi / 2, 0, 0, 0, np.pi / 2])
    assert drain[-1] <= battery.capacity_m < drain[-1] + 0.5 + 0.5 * np.pi / 2
    full, _ = follow([square, square], 0.0, 0.5, Battery(capacity_m=1e9))
    assert len(full) == 33  # 16 steps per lap, two laps, plus the start pose


def test_planner_is_cached_per_map_and_config() -> None:
    occ = two_rooms()
    assert planner_for(occ, NAV) is planner_for(occ, NAV)
    assert planner_for(occ, Navigation(robot_radius=0.25)) is not planner_for(occ, NAV)


def test_open_space_nodes_have_all_eight_neighbours() -> None:
    planner = build_planner(OccupancyMap(box(6.0, 6.0), 0.05), NAV)
    degree = planner.graph.getnnz(axis=1)
    assert degree.max() == 8 and (degree == 8).sum() > planner.n_nodes // 2
    assert (planner.graph != planner.graph.T).nnz == 0  # symmetric


def test_a_passage_exactly_one_robot_radius_wide_each_side_is_planned() -> None:
    # 7 free cells across (0.35 m): the middle cell is 4 cells = 0.2 m = robot_radius from the walls
    free = np.zeros((9, 80), dtype=bool)
    free[1:8, 1:79] = True
    planner = build_planner(OccupancyMap(free, 0.05), Navigation(robot_radius=0.2, plan_resolution=0.25))
    assert planner.n_nodes > 10 and np.allclose(planner.node_clearance, 0.2)


def test_plan_resolution_of_the_whole_map_is_refused() -> None:
    occ = OccupancyMap(box(1.0, 1.0), 0.05)  # 20 x 20 cells, plan cells of 20
    with pytest.raises(ConfigError) as info:
        build_planner(occ, Navigation(plan_resolution=1.0, robot_radius=0.1, min_goal_distance=0.1))
    assert info.value.key == "sim.navigation.plan_resolution"


def test_a_pose_whose_drain_equals_the_capacity_is_reached() -> None:
    line = np.array([[0.0, 0.0], [4.0, 0.0]])
    poses, drain = follow([line], 0.0, 0.5, Battery(capacity_m=2.0, turn_cost_m_per_rad=0.0))
    assert drain.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    np.testing.assert_allclose(poses[-1], [2.0, 0.0, 0.0])


def test_a_zero_length_step_keeps_the_previous_heading() -> None:
    # The second task moves 8e-10 m (one resampled point, below the 1e-9 m of a step with a direction):
    # the robot keeps heading north, and the non-turn costs nothing.
    north = np.array([[0.0, 0.0], [0.0, 1.0]])
    nudge = np.array([[0.0, 1.0], [8e-10, 1.0]])
    poses, drain = follow([north, nudge], np.pi / 2, 0.5, Battery(capacity_m=10.0, turn_cost_m_per_rad=1.0))
    assert len(poses) == 4
    np.testing.assert_allclose(poses[:, 2], np.pi / 2)
    np.testing.assert_allclose(drain, [0.0, 0.5, 1.0, 1.0 + 8e-10], atol=1e-12)


@pytest.mark.parametrize("min_goal", [0.0, 20.0], ids=["no_minimum", "minimum_beyond_the_map"])
def test_a_task_never_ends_where_it_starts(min_goal: float) -> None:
    # A goal at the start is a task that goes nowhere (a route of them never ends), also when no node is
    # min_goal_distance away and any other reachable node will do
    planner = build_planner(OccupancyMap(box(3.0, 2.0), 0.05), Navigation(min_goal_distance=min_goal))
    rng = np.random.default_rng(0)
    for start in range(planner.n_nodes):
        for _ in range(10):
            nodes = planner.task(start, rng)
            assert nodes[0] == start and nodes[-1] != start
