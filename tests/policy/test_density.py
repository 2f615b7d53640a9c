import math

import numpy as np
import pytest

from lmslam.errors import ConfigError
from lmslam.policy.density import (
    DensityParams,
    DensityPolicy,
    is_tuned,
    load_tuned,
    marker_density,
    obstacle_density,
    tuned_revision,
)
from lmslam.sim.interfaces import DecisionState

ANGLES = np.radians(np.linspace(-135, 135, 90))  # no beam on a sector edge
MAX_RANGE = 8.0


def corridor_scan(left_m: float | None, right_m: float | None) -> np.ndarray:
    """Ranges in a straight corridor with walls ``left_m``/``right_m`` beside the robot (None: no wall)."""
    ranges = np.full(ANGLES.shape, MAX_RANGE)
    s = np.sin(ANGLES)
    for wall, side in ((left_m, s > 0), (right_m, s < 0)):
        if wall is not None:
            ranges[side] = np.minimum(wall / np.abs(s[side]), MAX_RANGE)
    return ranges


def state(ranges, offsets=None) -> DecisionState:
    return DecisionState(battery=50.0, markers_left=3, nearest_marker_m=math.inf, place=2, step=0,
                         scan_ranges=ranges, scan_angles=ANGLES, marker_offsets=offsets)


def test_obstacle_density_is_the_side_mean_of_the_kernel():
    p = DensityParams(obstacle_bandwidth=0.8)
    ranges = corridor_scan(1.0, 2.0)
    left, right = obstacle_density(ranges, ANGLES, p)
    deg = np.degrees(ANGLES)
    k = np.exp(-0.5 * (ranges / 0.8) ** 2)
    assert left == pytest.approx(k[(deg >= 30) & (deg <= 150)].mean())
    assert right == pytest.approx(k[(deg <= -30) & (deg >= -150)].mean())
    assert left > right > 0
    assert obstacle_density(np.full(90, MAX_RANGE), ANGLES, p) == pytest.approx((0, 0), abs=1e-12)


def test_marker_density_counts_nearby_markers():
    p = DensityParams(marker_bandwidth=2.0)
    assert marker_density(None, p) == 0.0 and marker_density(np.zeros((0, 2)), p) == 0.0
    offsets = np.array([[0.0, 0.0], [2.0, 0.0], [30.0, 0.0]])
    assert marker_density(offsets, p) == pytest.approx(1 + math.exp(-0.5))


def test_drops_in_narrow_passages_without_markers_nearby():
    policy = DensityPolicy(DensityParams(obstacle_threshold=0.2, marker_threshold=0.5))
    rng = np.random.default_rng(0)
    assert policy.needs_scan
    assert policy.act(state(corridor_scan(0.8, 0.8)), rng)  # narrow corridor, no marker yet
    assert not policy.act(state(corridor_scan(0.8, None)), rng)  # wall on one side only
    assert not policy.act(state(corridor_scan(4.0, 4.0)), rng)  # open hall
    assert not policy.act(state(corridor_scan(0.8, 0.8), np.array([[-1.0, 0.0]])), rng)  # marker close
    assert policy.act(state(corridor_scan(0.8, 0.8), np.array([[-20.0, 0.0]])), rng)  # marker far


def test_needs_a_scan():
    with pytest.raises(ConfigError, match="laser scan"):
        DensityPolicy().act(state(None), np.random.default_rng(0))


def test_tuned_values_by_scenario_with_fallback(tmp_path):
    path = tmp_path / "tuned.toml"
    path.write_text("[default]\nmarker_threshold = 0.9\n\n[office]\nobstacle_threshold = 0.1\n")
    assert load_tuned("office", path) == DensityParams(obstacle_threshold=0.1)
    assert load_tuned("elsewhere", path) == DensityParams(marker_threshold=0.9)
    assert load_tuned("office", tmp_path / "missing.toml") == DensityParams()
    path.write_text("[office]\nbandwidth = 1.0\n")
    with pytest.raises(ConfigError, match="office.bandwidth"):
        load_tuned("office", path)
    with pytest.raises(ConfigError, match="obstacle_threshold"):
        DensityParams(obstacle_threshold=2.0)


def test_shipped_tuned_file_parses():
    from lmslam.paths import repo_data

    tuned = repo_data() / "density_tuned.toml"
    if not tuned.is_file():
        pytest.skip("no tuned values shipped yet")
    from lmslam.config import read_toml
    from lmslam.policy.density import scenario_tables

    for scenario in scenario_tables(read_toml(tuned)):
        assert isinstance(load_tuned(scenario, tuned), DensityParams)


def test_the_tuned_file_records_its_revision(tmp_path):
    path = tmp_path / "tuned.toml"
    path.write_text("numbers_revision = 2\n\n[office]\nobstacle_threshold = 0.1\n")
    assert tuned_revision(path) == 2 and is_tuned("office", path) and not is_tuned("numbers_revision", path)
    assert load_tuned("office", path) == DensityParams(obstacle_threshold=0.1)
    assert tuned_revision(tmp_path / "missing.toml") is None
    path.write_text('numbers_revision = "3"\n')
    with pytest.raises(ConfigError, match="numbers_revision"):
        tuned_revision(path)


def test_thresholds_are_inclusive():
    ranges = corridor_scan(0.8, 1.0)
    edge = min(obstacle_density(ranges, ANGLES, DensityParams()))
    at_edge = DensityParams(obstacle_threshold=edge, marker_threshold=1.0)
    rng = np.random.default_rng(0)
    # one marker on the robot: a marker density of exactly 1.0
    assert DensityPolicy(at_edge).act(state(ranges, np.zeros((1, 2))), rng)
    assert not DensityPolicy(DensityParams(obstacle_threshold=edge + 1e-9)).act(state(ranges), rng)
    below = DensityParams(obstacle_threshold=edge, marker_threshold=1.0 - 1e-9)
    assert not DensityPolicy(below).act(state(ranges, np.zeros((1, 2))), rng)


def test_beams_on_the_sector_edges_count_and_an_empty_side_is_zero():
    p = DensityParams()  # sides at [30, 150] degrees and mirrored
    angles = np.array([math.radians(d) for d in (30.0, 90.0, 150.0, -30.0, -90.0, -150.0)])
    ranges = np.array([0.0, MAX_RANGE, 0.0, 0.0, MAX_RANGE, MAX_RANGE])
    left, right = obstacle_density(ranges, angles, p)
    assert left == pytest.approx(2 / 3, abs=1e-12) and right == pytest.approx(1 / 3, abs=1e-12)
    assert obstacle_density(np.zeros(3), np.array([-0.1, 0.0, 0.1]), p) == (0.0, 0.0)  # no side beams


def test_parameter_bounds():
    DensityParams(obstacle_threshold=0.0, marker_threshold=0.0)  # both bounds are allowed
    with pytest.raises(ConfigError, match="side_min_deg"):
        DensityParams(side_min_deg=60.0, side_max_deg=60.0)


def test_a_boolean_revision_is_no_revision(tmp_path):
    path = tmp_path / "tuned.toml"
    path.write_text("numbers_revision = true\n")
    with pytest.raises(ConfigError, match="numbers_revision"):
        tuned_revision(path)
