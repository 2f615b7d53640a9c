"""FeatureIndex against brute force, through additions, moves and rebuilds."""

import numpy as np

from lmslam.slam.index import FeatureIndex


def _brute(xy: np.ndarray, points: np.ndarray, radii: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(xy[None] - points[:, None], axis=2)
    return np.flatnonzero((d <= radii[:, None]).any(axis=0))


def test_query_equals_brute_force_while_the_map_changes() -> None:
    rng = np.random.default_rng(0)
    index = FeatureIndex()
    assert index.query(np.zeros((1, 2)), np.ones(1)).size == 0
    truth = np.empty((0, 2))
    for step in range(60):
        new = rng.uniform(-50, 50, (rng.integers(0, 6), 2))
        ids = index.add(new)
        assert list(ids) == list(range(len(truth), len(truth) + len(new)))
        truth = np.concatenate([truth, new])
        if len(truth) and step % 3 == 0:  # the back end moves some estimates
            moved = rng.choice(len(truth), size=min(5, len(truth)), replace=False)
            truth[moved] += rng.normal(0, 2.0, (len(moved), 2))
            index.move(moved, truth[moved])
        if step == 40:
            index.reset(truth)
        points = rng.uniform(-50, 50, (3, 2))
        radii = rng.uniform(1, 15, 3)
        found = index.query(points, radii)
        expected = _brute(truth, points, radii)
        # a query may return more (drift-widened radius) but never miss, and never return a duplicate
        assert set(expected) <= set(found)
        assert len(set(found)) == len(found)
        widened = _brute(truth, points, radii + 4 * 2.0 * 3)
        assert set(found) <= set(widened)


def test_a_small_move_widens_the_query_by_the_largest_drift_so_far() -> None:
    # Moves below a tenth of the radius keep the tree: the query must widen by the largest move since it
    # was built (0.5 m), not by the last one (0.01 m), or it misses feature 1, now 9.8 m from the point.
    index = FeatureIndex()
    index.add(np.array([[0.0, 0.0], [10.3, 0.0]]))
    index.reset(index.xy)
    index.move(np.array([1]), np.array([[9.8, 0.0]]))
    index.move(np.array([0]), np.array([[0.01, 0.0]]))
    assert index.query(np.zeros((1, 2)), np.array([10.0])).tolist() == [0, 1]


def test_a_large_move_rebuilds_the_tree_and_the_query_is_exact_again() -> None:
    # Feature 2 moves 5 m, far beyond a tenth of the 1 m radius: the tree is rebuilt and the
    # drift forgotten, so the features 3 and 4 m from the point are not returned.
    index = FeatureIndex()
    index.add(np.array([[0.0, 0.0], [4.0, 0.0], [3.0, 0.0]]))
    index.reset(index.xy)
    index.move(np.array([2]), np.array([[8.0, 0.0]]))
    assert index.query(np.zeros((1, 2)), np.array([1.0])).tolist() == [0]
    assert index.query(np.zeros((1, 2)), np.array([1.0])).tolist() == [0]


def test_a_feature_exactly_at_the_radius_is_found_built_or_not() -> None:
    index = FeatureIndex()
    index.add(np.array([[3.0, 4.0]]))  # 5 m from the origin, exactly
    assert index.query(np.zeros((1, 2)), np.array([5.0])).tolist() == [0]  # not yet in the tree
    index.reset(index.xy)
    assert index.query(np.zeros((1, 2)), np.array([5.0])).tolist() == [0]
