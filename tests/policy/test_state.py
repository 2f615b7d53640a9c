import math

import numpy as np
import pytest

from lmslam.errors import ConfigError
from lmslam.policy.state import PLACE_VALUES, StateBins, place_counts
from lmslam.sim.interfaces import DECISION_COLUMNS, DecisionState


def brute_bin(x: float, edges: tuple[float, ...]) -> int:
    """Bin i holds edges[i-1] <= x < edges[i]: count the edges at or below x."""
    return sum(1 for e in edges if e <= x)


def test_shape_counts_the_none_deployed_bin_and_places():
    bins = StateBins(battery_edges=(50.0,), markers_edges=(2.0, 4.0), distance_edges=(1.0, 3.0))
    assert bins.shape == (2, 3, 4, len(PLACE_VALUES))
    assert bins.n_states == 2 * 3 * 4 * 5


def test_index_rows_matches_brute_force_and_single_states():
    bins = StateBins()
    rng = np.random.default_rng(3)
    n = 400
    battery = rng.uniform(0, 100, n)
    markers = rng.integers(1, 7, n)
    dist = np.where(rng.random(n) < 0.2, np.inf, rng.uniform(0, 12, n))
    place = rng.integers(-1, 4, n)
    rows = np.stack([battery, markers, dist, place, rng.integers(0, 2, n)], axis=1)
    assert rows.shape[1] == len(DECISION_COLUMNS)
    got = bins.index_rows(rows)
    for i in range(n):
        d = len(bins.distance_edges) + 1 if np.isinf(dist[i]) else brute_bin(dist[i], bins.distance_edges)
        b, m = brute_bin(battery[i], bins.battery_edges), brute_bin(markers[i], bins.markers_edges)
        f = (b, m, d, place[i] + 1)
        assert got[i] == np.ravel_multi_index(f, bins.shape)
        state = DecisionState(battery[i], int(markers[i]), float(dist[i]), int(place[i]), i)
        assert bins.index(state) == got[i]
    assert np.array_equal(bins.unravel(got)[:, 3], place + 1)
    assert got.min() >= 0 and got.max() < bins.n_states


def test_edges_are_half_open():
    bins = StateBins(battery_edges=(50.0,), markers_edges=(2.0,), distance_edges=(1.0,))
    f = bins.features(np.array([49.999, 50.0]), np.array([1, 2]), np.array([1.0, np.inf]), np.array([0, 3]))
    assert f.tolist() == [[0, 0, 1, 1], [1, 1, 2, 4]]


def test_bad_edges_and_places_are_rejected():
    with pytest.raises(ConfigError, match="bins.distance_edges"):
        StateBins(distance_edges=(2.0, 1.0))
    with pytest.raises(ValueError, match="place"):
        StateBins().index_features(np.array([50.0]), np.array([1]), np.array([1.0]), np.array([7]))
    with pytest.raises(ValueError, match="NaN"):
        StateBins().index_features(np.array([np.nan]), np.array([1]), np.array([1.0]), np.array([0]))


def test_labels_cover_every_bin():
    bins = StateBins()
    labels = bins.labels()
    assert [len(v) for v in labels.values()] == list(bins.shape)
    assert labels["distance"][-1] == "none"


def test_single_states_on_the_edges_fall_in_the_upper_bin() -> None:
    bins = StateBins()  # shape (2, 2, 4, 5)
    # battery 50 -> 1, markers 3 -> 1, distance 2 m -> 1, place 0 -> 1: ((1 * 2 + 1) * 4 + 1) * 5 + 1
    assert bins.index(DecisionState(50.0, 3, 2.0, 0, 0)) == 66
    assert bins.index(DecisionState(50.0, 3, 4.0, 0, 0)) == 71  # distance 4 m -> bin 2
    f = bins.index_features(np.array([50.0, 50.0]), np.array([3, 3]), np.array([2.0, 4.0]), np.array([0, 0]))
    assert f.tolist() == [66, 71]


def test_repeated_or_non_finite_edges_are_rejected() -> None:
    with pytest.raises(ConfigError, match="increase strictly"):
        StateBins(distance_edges=(1.0, 1.0))
    with pytest.raises(ConfigError, match="finite"):
        StateBins(battery_edges=(math.inf,))


def test_places_outside_the_place_values_are_rejected() -> None:
    bins = StateBins()
    one = (np.array([50.0]), np.array([1]), np.array([1.0]))
    for place in (4, 0.5):  # one past the last Place value; not a whole number
        with pytest.raises(ValueError, match="place"):
            bins.features(*one, np.array([place]))
    with pytest.raises(ValueError, match="place"):
        bins.index(DecisionState(50.0, 1, 1.0, 4, 0))


def test_nan_battery_or_markers_are_rejected() -> None:
    bins = StateBins()
    with pytest.raises(ValueError, match="NaN"):
        bins.index(DecisionState(math.nan, 1, 1.0, 0, 0))
    with pytest.raises(ValueError, match="NaN"):
        bins.features(np.array([50.0]), np.array([np.nan]), np.array([1.0]), np.array([0]))


def test_labels_by_hand() -> None:
    labels = StateBins(battery_edges=(50.0,), markers_edges=(2.0, 4.0), distance_edges=(2.0, 4.0)).labels()
    assert labels["battery"] == ["<50%", ">=50%"]
    assert labels["markers"] == ["<2", "2-3", ">=4"]
    assert labels["distance"] == ["<2 m", "2-4 m", ">=4 m", "none"]


def test_place_counts_count_drops_and_decisions_per_place_class():
    #                     battery markers nearest place drop
    decisions = np.array([[90.0, 5, np.inf, 2, 1],    # corridor, dropped
                          [80.0, 4, 1.0, 2, 0],        # corridor, kept
                          [70.0, 4, 3.0, 3, 1],        # junction, dropped
                          [60.0, 3, 2.0, -1, 0]])      # no place
    counts = place_counts(decisions)
    assert counts["drops_corridor"] == 1 and counts["decisions_corridor"] == 2
    assert counts["drops_junction"] == counts["decisions_junction"] == 1
    assert counts["decisions_none"] == 1 and counts["drops_none"] == 0
    assert counts["drops_room"] == counts["decisions_room"] == counts["drops_doorway"] == 0
    assert place_counts(np.zeros((0, len(DECISION_COLUMNS))))["decisions_corridor"] == 0
