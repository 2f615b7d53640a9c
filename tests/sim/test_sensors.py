import numpy as np
import pytest

from lmslam.errors import ConfigError
from lmslam.sim.config import Detector, Laser
from lmslam.sim.sensors import FeatureIndex, covariance, laser_scan, measure, visible
from lmslam.world.types import OccupancyMap

from .maps import box, two_rooms


def _see(occ: OccupancyMap, det: Detector, pose, points) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    idx = np.arange(len(points))
    return visible(occ, det, np.asarray([pose], dtype=float), points, np.zeros_like(idx), idx)


def test_detector_radius_and_min_range_in_open_space() -> None:
    occ = OccupancyMap(box(10.0, 10.0), 0.05)
    pose = (5.02, 5.01, 0.3)
    points = [(5.02 + 1.9, 5.01), (5.02, 5.01 - 2.1), (5.02 + 0.03, 5.01), (5.02 - 1.99, 5.01)]
    assert _see(occ, Detector(radius=2.0), pose, points).tolist() == [True, False, False, True]
    assert _see(occ, Detector(radius=1.0), pose, points).tolist() == [False, False, False, False]


def test_detector_does_not_see_through_walls() -> None:
    occ = two_rooms()  # one-cell wall at x in [4.0, 4.05), door for y in [1.6, 2.4)
    det = Detector(radius=2.0)
    pose = (3.5, 1.6, 0.0)
    behind_wall = (4.6, 1.0)  # 1.25 m away; the line meets the wall below the door
    through_door = (4.6, 2.2)  # the line passes x = 4 at y ~ 1.87, inside the door
    on_the_wall = (4.02, 1.0)  # a feature in a wall cell, seen from the side it faces
    assert _see(occ, det, pose, [behind_wall, through_door, on_the_wall]).tolist() == [False, True, True]
    assert not _see(occ, det, (4.6, 1.0, 0.0), [(3.5, 1.0)])[0]
    # A one-cell wall has no far side: its feature is seen from both rooms.
    assert _see(occ, det, (4.6, 1.0, 0.0), [on_the_wall])[0]


def test_measurements_are_exact_without_rng_and_noisy_with_it() -> None:
    det = Detector(range_sigma=0.1, bearing_sigma=0.02)
    pose = np.array([1.0, 2.0, np.pi / 2])
    point = np.array([0.0, 2.0])  # 1 m along -x: on the left of a robot heading +y
    z, reported = measure(det, pose[None], point[None], None)
    assert reported.tolist() == [True]
    np.testing.assert_allclose(z, [[1.0, np.pi / 2]], atol=1e-12)
    n = 20000
    noisy, reported = measure(
        det, np.repeat(pose[None], n, 0), np.repeat(point[None], n, 0), np.random.default_rng(0)
    )
    assert reported.all()  # 1 m is 10 sigma beyond min_range
    err = noisy - z
    assert abs(err[:, 0].mean()) < 4 * 0.1 / np.sqrt(n)
    assert abs(err[:, 1].mean()) < 4 * 0.02 / np.sqrt(n)
    np.testing.assert_allclose(err.std(axis=0), [0.1, 0.02], rtol=0.03)
    np.testing.assert_allclose(covariance(det), np.diag([0.01, 0.0004]))


def test_readings_whose_noisy_range_falls_below_min_range_are_not_reported() -> None:
    # 0.2 m away under a range noise of 0.3 m: a third of the readings fall below 0.07 m (or below zero);
    # those have no usable bearing, and a factor built on one is near-singular
    det = Detector(radius=0.9, range_sigma=0.3, min_range=0.07)
    n = 20000
    z, reported = measure(det, np.zeros((n, 3)), np.tile([0.2, 0.0], (n, 1)), np.random.default_rng(2))
    assert reported.tolist() == (z[:, 0] >= 0.07).tolist()
    from scipy.stats import norm

    assert (~reported).mean() == pytest.approx(norm.cdf((0.07 - 0.2) / 0.3), abs=0.01)
    with pytest.raises(ConfigError, match="detector.min_range"):
        Detector(min_range=0.0)


def test_bearing_is_wrapped() -> None:
    det = Detector(bearing_sigma=0.3)
    pose = np.zeros((5000, 3))
    point = np.tile([-1.0, 0.0], (5000, 1))  # bearing pi: noise crosses the wrap
    z, _ = measure(det, pose, point, np.random.default_rng(1))
    assert z[:, 1].min() >= -np.pi and z[:, 1].max() < np.pi
    assert (z[:, 1] < 0).mean() == pytest.approx(0.5, abs=0.03)


def test_feature_index_matches_brute_force() -> None:
    rng = np.random.default_rng(3)
    points = rng.uniform(0, 20, (500, 2))
    queries = rng.uniform(0, 20, (50, 2))
    q, lm = FeatureIndex(points).within(queries, 2.0)
    d = np.linalg.norm(queries[:, None] - points[None], axis=2)
    expected = np.argwhere(d <= 2.0)
    np.testing.assert_array_equal(np.stack([q, lm], axis=1), expected)
    empty_q, _ = FeatureIndex(np.zeros((0, 2))).within(queries, 2.0)
    assert empty_q.size == 0


def test_laser_scan_in_a_room() -> None:
    occ = OccupancyMap(box(4.0, 4.0), 0.05)  # free interior [0.05, 3.95]^2
    ranges, angles = laser_scan(
        occ, np.array([2.0, 2.0, np.pi / 2]), Laser(beams=3, fov_deg=180, max_range=8)
    )
    np.testing.assert_allclose(angles, [-np.pi / 2, 0.0, np.pi / 2])
    np.testing.assert_allclose(ranges, [1.95, 1.95, 1.95], atol=1e-9)  # right, ahead (+y), left
    ranges, _ = laser_scan(occ, np.array([2.0, 2.0, 0.0]), Laser(beams=4, fov_deg=360, max_range=1.0))
    np.testing.assert_allclose(ranges, 1.0)


def test_detector_limits_are_inclusive() -> None:
    occ = OccupancyMap(box(10.0, 10.0), 0.05)
    det = Detector(radius=2.0, min_range=0.25)
    # distances of exactly min_range and radius (exact in binary)
    seen = _see(occ, det, (5.0, 5.0, 0.0), [(5.25, 5.0), (5.0, 7.0), (5.0, 5.125)])
    assert seen.tolist() == [True, True, False]
    z, reported = measure(det, np.zeros((2, 3)), np.array([[0.25, 0.0], [0.125, 0.0]]), None)
    assert z[0, 0] == 0.25 and reported.tolist() == [True, False]


def test_laser_beams_turn_with_the_heading_and_a_full_circle_does_not_repeat() -> None:
    occ = OccupancyMap(box(4.0, 4.0), 0.05)  # free interior [0.05, 3.95]^2
    laser = Laser(beams=3, fov_deg=180, max_range=8)
    ranges, _ = laser_scan(occ, np.array([1.0, 2.0, 0.0]), laser)
    np.testing.assert_allclose(ranges, [1.95, 2.95, 1.95], atol=1e-9)  # right (-y), ahead (+x), left
    ranges, _ = laser_scan(occ, np.array([1.0, 2.0, np.pi / 2]), laser)
    np.testing.assert_allclose(ranges, [2.95, 1.95, 0.95], atol=1e-9)  # right (+x), ahead (+y), left (-x)
    _, angles = laser_scan(occ, np.array([2.0, 2.0, 0.0]), Laser(beams=4, fov_deg=360, max_range=1.0))
    np.testing.assert_allclose(angles, [-np.pi, -np.pi / 2, 0.0, np.pi / 2])
    ranges, angles = laser_scan(occ, np.array([1.0, 2.0, 0.0]), Laser(beams=1, fov_deg=90, max_range=8))
    assert angles.tolist() == [0.0] and ranges[0] == pytest.approx(2.95, abs=1e-9)  # one beam: ahead
