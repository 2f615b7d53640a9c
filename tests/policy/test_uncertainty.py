import math

import numpy as np
import pytest

from lmslam.errors import ConfigError
from lmslam.policy.uncertainty import UncertaintyParams, UncertaintyPolicy, position_sigma
from lmslam.sim.interfaces import DecisionState, EpisodeInfo


def rotated_cov(sx: float, sy: float, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    r = np.array([[c, -s], [s, c]])
    cov = np.eye(3) * 0.01
    cov[:2, :2] = r @ np.diag([sx**2, sy**2]) @ r.T
    return cov


def at(sigma: float) -> DecisionState:
    return DecisionState(50.0, 3, math.inf, 2, 0, pose_cov=rotated_cov(sigma, sigma / 3, 0.7))


def test_position_sigma_is_the_worst_axis_whatever_the_frame():
    assert position_sigma(rotated_cov(0.4, 0.1, 0.0)) == pytest.approx(0.4)
    assert position_sigma(rotated_cov(0.4, 0.1, 1.1)) == pytest.approx(0.4)


def test_drops_after_growth_since_the_last_marker_or_the_smallest_since():
    policy = UncertaintyPolicy(UncertaintyParams(growth_m=0.1))
    rng = np.random.default_rng(0)
    policy.reset(EpisodeInfo(markers=5, expected_decisions=10), rng)
    sigmas = [0.01, 0.05, 0.105, 0.12, 0.2, 0.21, 0.08, 0.15, 0.181]
    drops = [policy.act(at(s), rng) for s in sigmas]
    # 0.105 - 0.01 < 0.1; 0.12 - 0.01 >= 0.1 -> drop, reference 0.12; 0.21 - 0.12 < 0.1; a loop closure
    # lowers the reference to 0.08; 0.181 - 0.08 >= 0.1 -> drop
    assert drops == [False, False, False, True, False, False, False, False, True]
    policy.reset(EpisodeInfo(markers=5, expected_decisions=10), rng)
    assert policy.reference_ == math.inf and not policy.act(at(0.5), rng)


def test_needs_the_pose_covariance():
    assert UncertaintyPolicy.needs_pose_cov
    with pytest.raises(ConfigError, match="pose covariance"):
        UncertaintyPolicy().act(DecisionState(50.0, 3, 1.0, 2, 0), np.random.default_rng(0))
    with pytest.raises(ConfigError, match="growth_m"):
        UncertaintyParams(growth_m=0.0)


def test_growth_of_exactly_growth_m_drops():
    policy = UncertaintyPolicy(UncertaintyParams(growth_m=0.125))
    rng = np.random.default_rng(0)
    policy.reset(EpisodeInfo(markers=5, expected_decisions=10), rng)
    # sigmas 0.125 and 0.25 exactly (binary fractions): 0.25 - 0.125 == growth_m
    covs = [np.diag([0.015625, 0.001, 0.01]), np.diag([0.0625, 0.001, 0.01])]
    drops = [policy.act(DecisionState(50.0, 3, math.inf, 2, 0, pose_cov=c), rng) for c in covs]
    assert drops == [False, True]


def test_position_sigma_symmetrises_and_clips_rounding_below_zero():
    asym = np.eye(3) * 0.01
    asym[:2, :2] = [[0.04, 0.03], [0.0, 0.01]]  # as the symmetric part, off-diagonal 0.015
    sym = asym.copy()
    sym[:2, :2] = [[0.04, 0.015], [0.015, 0.01]]
    assert position_sigma(asym) == pytest.approx(position_sigma(sym), rel=1e-12)
    assert position_sigma(sym) == pytest.approx(math.sqrt(0.025 + math.sqrt(0.015**2 + 0.015**2)), rel=1e-12)
    assert position_sigma(np.diag([-1e-18, -2e-18, 0.01])) == 0.0  # a covariance rounded below zero


def test_growth_must_be_finite():
    with pytest.raises(ConfigError, match="growth_m"):
        UncertaintyParams(growth_m=math.inf)
