"""marker_returns: a marker counts as seen again only after the robot drove a detector diameter without it;
passes_around: the same rule splits a place's sightings into passes before and after a pose."""

import numpy as np
import pytest

from lmslam.metrics import marker_returns, passes_around


def test_returns_count_gaps_of_at_least_the_given_distance_per_marker() -> None:
    travelled = np.arange(20, dtype=float)  # one metre per pose
    # marker 0: seen at 1-3 (after the drop), lost for a step at 4 (no return), back at 5, away, back at 12;
    # marker 1: seen at 6-7 only; a 4 m gap between different markers is no return
    poses = [1, 2, 3, 5, 12, 6, 7]
    ids = [0, 0, 0, 0, 0, 1, 1]
    assert marker_returns(poses, ids, travelled, 4.0) == 1  # 5 -> 12
    assert marker_returns(poses, ids, travelled, 2.0) == 2  # 3 -> 5 too
    assert marker_returns(poses[::-1], ids[::-1], travelled, 2.0) == 2  # order of the sightings is irrelevant


def test_no_sightings_and_bad_input() -> None:
    assert marker_returns([], [], np.zeros(3), 4.0) == 0
    assert marker_returns([2], [0], np.arange(3.0), 4.0) == 0
    with pytest.raises(ValueError, match="equal length"):
        marker_returns([1, 2], [0], np.arange(3.0), 4.0)


def test_passes_around_split_by_the_same_gap() -> None:
    travelled = np.arange(20, dtype=float)  # one metre per pose
    seen = [1, 2, 3, 8, 9, 15]  # passes 1-3, 8-9, 15 with a 4 m gap
    assert passes_around(seen, travelled, 8, 4.0) == (1, 1)
    assert passes_around(seen, travelled, 2, 4.0) == (0, 2)
    assert passes_around(seen, travelled, 15, 4.0) == (2, 0)
    # the robot at pose 5, where it does not see the place (under it): 3 -> 5 -> 8 is one pass then
    assert passes_around(seen, travelled, 5, 4.0) == (0, 1)
    assert passes_around(seen, travelled, 5, 2.0) == (1, 2)  # 3 -> 5 and 9 -> 15 are gaps now, 5 -> 8 too
    assert passes_around([], travelled, 4, 4.0) == (0, 0)


def test_passes_after_a_drop_are_its_marker_returns() -> None:
    rng = np.random.default_rng(3)
    travelled = np.cumsum(rng.uniform(0.2, 1.0, 200))
    for _ in range(20):
        at = int(rng.integers(0, 150))
        seen = np.unique(rng.integers(at + 1, 200, 30))
        after = passes_around(seen, travelled, at, 4.0)[1]
        assert after == marker_returns(np.append(seen, at), np.zeros(len(seen) + 1), travelled, 4.0)
