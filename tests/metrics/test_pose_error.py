"""Relative pose error (Burgard et al. 2009 relations) and ATE on hand-made paths, gtsam and brute force."""

import gtsam
import numpy as np
import pytest
from scipy.optimize import minimize

from lmslam.geometry import accumulate, compose
from lmslam.metrics import (
    align,
    ate,
    nees_summary,
    pose_errors,
    pose_nees,
    relation_errors,
    relations,
    relative_pose_error,
)


def _line(n: int) -> np.ndarray:
    return np.column_stack([np.arange(n, dtype=float), np.zeros(n), np.zeros(n)])


def _random_path(rng: np.random.Generator, n: int) -> np.ndarray:
    deltas = np.column_stack(
        [rng.uniform(0.2, 1.0, n - 1), rng.normal(0, 0.1, n - 1), rng.normal(0, 0.4, n - 1)]
    )
    return accumulate(deltas, (1.0, 2.0, 0.3))


def test_relations_consecutive_every_and_distance() -> None:
    path = _line(10)
    assert relations(path).tolist() == [[i, i + 1] for i in range(9)]
    assert relations(path, every=3).tolist() == [[0, 3], [3, 6], [6, 9]]
    both = relations(path, every=2, distance=2.5)  # anchors 0, 2, .., 8; +2.5 m reaches anchor + 3
    assert both.tolist() == [[0, 2], [0, 3], [2, 4], [2, 5], [4, 6], [4, 7], [6, 8], [6, 9]]
    for bad in ({"every": 0}, {"distance": -1.0}):
        with pytest.raises(ValueError):
            relations(path, **bad)


def test_identical_paths_have_no_error() -> None:
    path = _random_path(np.random.default_rng(0), 50)
    assert relative_pose_error(path, path, relations(path, distance=5.0)) == (0.0, 0.0, 0.0, 0.0)
    assert ate(path, path) == pytest.approx(0.0, abs=1e-12)


def test_rigidly_moved_copy_has_no_relative_error_and_no_ate() -> None:
    path = _random_path(np.random.default_rng(1), 80)
    moved = compose(np.array([5.0, -3.0, 2.0]), path)
    err = relative_pose_error(path, moved, relations(path, every=2, distance=10.0))
    np.testing.assert_allclose(err, 0.0, atol=1e-9)
    assert ate(path, moved) == pytest.approx(0.0, abs=1e-9)


def test_known_rotational_and_translational_errors() -> None:
    true = _line(11)
    rel = relations(true)
    turning = accumulate(np.tile([1.0, 0.0, 0.1], (10, 1)))  # every step turns 0.1 rad too much
    err = relative_pose_error(true, turning, rel)
    np.testing.assert_allclose(err, (0.0, 0.0, 0.1, 0.0), atol=1e-12)
    stretch = np.repeat([[1.1, 0.0, 0.0], [1.3, 0.0, 0.0]], 5, axis=0)  # steps 0.1 or 0.3 m too long
    err = relative_pose_error(true, accumulate(stretch), rel)
    np.testing.assert_allclose(err, (0.2, 0.1, 0.0, 0.0), atol=1e-12)


def test_rotational_error_is_wrapped() -> None:
    true = np.array([[0.0, 0.0, np.pi - 0.01], [1.0, 0.0, -np.pi + 0.01]])  # turn of +0.02 across +-pi
    est = np.array([[0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])  # turn of 0
    _, rot = relation_errors(true, est, [[0, 1]])
    assert rot[0] == pytest.approx(0.02)


def test_relation_errors_match_gtsam() -> None:
    rng = np.random.default_rng(2)
    true, est = _random_path(rng, 40), _random_path(rng, 40)
    rel = relations(true, distance=4.0)
    trans, rot = relation_errors(true, est, rel)
    for k, (i, j) in enumerate(rel):
        dt = gtsam.Pose2(*true[i]).between(gtsam.Pose2(*true[j]))
        de = gtsam.Pose2(*est[i]).between(gtsam.Pose2(*est[j]))
        e = dt.between(de)  # delta_est ⊖ delta_true
        assert trans[k] == pytest.approx(np.hypot(e.x(), e.y()), abs=1e-9)
        assert rot[k] == pytest.approx(abs(e.theta()), abs=1e-9)


def test_relative_error_input_checks() -> None:
    path = _line(5)
    with pytest.raises(ValueError, match="at least one"):
        relative_pose_error(path, path, np.zeros((0, 2), dtype=int))
    with pytest.raises(ValueError, match="outside"):
        relative_pose_error(path, path, [[0, 5]])
    with pytest.raises(ValueError, match="differ"):
        relative_pose_error(path, path[:4], [[0, 1]])


def test_ate_with_known_noise() -> None:
    # radial noise of 0.3 m on a square's corners: zero mean and no torque, so the best alignment is the
    # identity and the RMSE is exactly 0.3, also after moving the estimate rigidly
    corners = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    noisy = corners * (1 + 0.3 / np.sqrt(2))
    c, s = np.cos(0.7), np.sin(0.7)
    moved = noisy @ np.array([[c, s], [-s, c]]) + [4.0, -2.0]
    assert ate(corners, moved) == pytest.approx(0.3, abs=1e-12)
    angle, shift = align(corners, moved)
    assert angle == pytest.approx(-0.7) and ate(corners, noisy) == pytest.approx(0.3)


def test_ate_matches_numerical_minimum() -> None:
    rng = np.random.default_rng(3)
    true = _random_path(rng, 60)
    est = compose(np.array([2.0, 1.0, -1.0]), true) + np.column_stack(
        [rng.normal(0, 0.2, (60, 2)), np.zeros(60)]
    )

    def rmse(p: np.ndarray) -> float:
        c, s = np.cos(p[0]), np.sin(p[0])
        moved = est[:, :2] @ np.array([[c, s], [-s, c]]) + p[1:]
        return float(np.sqrt(np.mean(np.sum((moved - true[:, :2]) ** 2, axis=1))))

    best = min(
        (
            minimize(
                rmse,
                [a, 0.0, 0.0],
                method="Nelder-Mead",
                options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 20000},
            )
            for a in np.linspace(-np.pi, np.pi, 8, endpoint=False)
        ),
        key=lambda r: r.fun,
    )
    assert ate(true, est) == pytest.approx(best.fun, rel=1e-6)
    assert ate(true, est) <= best.fun + 1e-12


def test_pose_errors_bundle_the_relative_errors_and_the_ate() -> None:
    rng = np.random.default_rng(3)
    truth = np.cumsum(rng.normal(size=(60, 3)) * [0.5, 0.5, 0.1], axis=0)
    est = truth + rng.normal(size=truth.shape) * 0.05
    rel = relations(truth, 2, distance=5.0)
    rpe = relative_pose_error(truth, est, rel)
    assert pose_errors(truth, est, 2, 5.0) == (rpe.trans_mean, rpe.rot_mean, ate(truth, est))


def test_distance_relations_reach_the_first_pose_at_least_that_far() -> None:
    # 1 m steps, 2.0 m exactly: pose i + 2 is at distance 2, so it is the partner (not i + 3)
    expected = [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3], [2, 4], [3, 4]]
    assert relations(_line(5), distance=2.0).tolist() == expected


def test_zero_distance_is_rejected() -> None:
    # a zero stretch would pair every anchor with itself
    with pytest.raises(ValueError, match="distance"):
        relations(_line(5), distance=0.0)


def test_ate_of_empty_paths_is_an_error() -> None:
    with pytest.raises(ValueError, match="non-empty"):
        ate(np.zeros((0, 3)), np.zeros((0, 3)))


def test_pose_nees_uses_the_error_in_the_estimate_body_frame() -> None:
    # true = est o (1, 0, pi/2): e = (1, 0, pi/2), NEES 1 / 1 + 0 / 4 + (pi/2)^2; the inverse error
    # (0, 1, -pi/2) would give 1 / 4 + (pi/2)^2 under this anisotropic covariance
    nees = pose_nees([[1.0, 0.0, np.pi / 2]], [[0.0, 0.0, 0.0]], np.diag([1.0, 4.0, 1.0])[None])
    assert nees[0] == pytest.approx(1.0 + np.pi**2 / 4)


def test_nees_summary_counts_only_beyond_the_999_quantile() -> None:
    # chi2_3: 0.99 quantile 11.34, 0.999 quantile 16.27; 12 lies between them
    assert nees_summary([12.0, 1.0, 17.0, 2.0]) == {"beyond_999": 0.25, "median": 7.0, "poses": 4}
