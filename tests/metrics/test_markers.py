"""marker_returns: a marker counts as seen again only after the robot drove a detector diameter without it."""

import numpy as np
import pytest

from lmslam.metrics import marker_returns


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
