"""The iSAM2 back end: key scheme, gtsam's (bearing, range) noise order, and SlamFailure wrapping."""

import gtsam
import numpy as np
import pytest

from lmslam.errors import LmslamError
from lmslam.slam import SlamConfig, SlamFailure
from lmslam.slam.backend import (
    Backend,
    _gaussian,
    feature_key,
    is_feature_key,
    key_index,
    marker_key,
    pose_key,
)


def test_keys_are_gtsam_symbols() -> None:
    assert pose_key(7) == gtsam.symbol("x", 7)
    assert feature_key(123456) == gtsam.symbol("l", 123456)
    assert marker_key(3) == gtsam.symbol("m", 3)
    assert (
        key_index(feature_key(42)) == 42
        and is_feature_key(feature_key(1))
        and not is_feature_key(marker_key(1))
    )


def _backend() -> Backend:
    return Backend(SlamConfig(), (0.0, 0.0, 0.0), (1e-3, 1e-3, 1e-3))


def test_measurement_noise_is_given_to_gtsam_as_bearing_then_range() -> None:
    backend = _backend()
    cov = np.array([[0.4, 0.01], [0.01, 0.04]])  # [range, bearing]
    model = backend._measurement_noise(cov)
    np.testing.assert_allclose(model.covariance(), [[0.04, 0.01], [0.01, 0.4]], atol=1e-12)


def test_pending_odometry_enters_in_one_update_and_estimates_follow() -> None:
    backend = _backend()
    for _ in range(4):
        backend.add_odometry((1.0, 0.0, 0.0), np.diag([1e-4, 1e-4, 1e-5]))
    backend.add_point(feature_key(0), np.array([2.9, 1.1]))
    backend.add_range_bearing(2, feature_key(0), np.array([np.sqrt(2.0), np.pi / 4]), np.diag([0.01, 0.001]))
    backend.flush()
    assert backend.n_committed == 5
    np.testing.assert_allclose(backend.pose_tuple(4), (4.0, 0.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(backend.point(feature_key(0)), (3.0, 1.0), atol=1e-2)
    sigma = backend.joint_marginal([pose_key(4), feature_key(0)])
    assert sigma.shape == (5, 5) and np.all(np.linalg.eigvalsh(sigma) > 0)


def test_gtsam_errors_become_slam_failure() -> None:
    backend = _backend()
    backend.flush()
    with pytest.raises(SlamFailure, match="jointMarginalCovariance"):
        backend.joint_marginal([pose_key(0), feature_key(9)])  # no such variable
    backend.add_range_bearing(0, feature_key(5), np.array([1.0, 0.0]), np.diag([0.01, 0.001]))  # no value
    with pytest.raises(SlamFailure, match="ISAM2.update") as info:
        backend.flush()
    assert isinstance(info.value, LmslamError) and "\n" not in str(info.value)
    with pytest.raises(SlamFailure, match="positive definite"):
        backend.add_odometry((1.0, 0.0, 0.0), np.diag([1e-4, 0.0, 1e-4]))
        backend.flush()


def test_a_non_finite_marginal_is_a_slam_failure_not_nan_in_the_front_end() -> None:
    """Seen once (a feature read at 8e-6 m, now not reported): the non-finite marginal became NaN gates and an
    E of 25."""

    class Marginal:
        def fullMatrix(self) -> np.ndarray:  # noqa: N802 - gtsam's name
            return np.diag([np.inf, 1.0, 1.0])

    class Diverged:
        def jointMarginalCovariance(self, keys: object) -> Marginal:  # noqa: N802 - gtsam's name
            return Marginal()

    backend = _backend()
    backend._isam = Diverged()
    with pytest.raises(SlamFailure, match="non-finite values: the system is near-singular"):
        backend.joint_marginal([pose_key(0)])


def test_a_robust_kernel_lets_the_consistent_observations_outvote_a_wrong_one() -> None:
    """A feature seen from three poses, once associated wrongly (2 m off): the Gaussian graph moves it,
    Cauchy keeps it where the two consistent observations put it. Markers stay Gaussian."""

    def estimate(kernel: str, key: int) -> np.ndarray:
        config = SlamConfig(robust_kernel=kernel, robust_scale=1.0)
        backend = Backend(config, (0.0, 0.0, 0.0), (1e-3, 1e-3, 1e-3))
        for _ in range(2):
            backend.add_odometry((1.0, 0.0, 0.0), np.diag([1e-6, 1e-6, 1e-7]))
        backend.add_point(key, np.array([1.0, 1.0]))
        cov = np.diag([0.01**2, 0.01**2])
        # the point in each pose's frame (pose i at (i, 0)): (1, 1) from the first two, (3, 3) from the third
        for pose, (dx, dy) in ((0, (1.0, 1.0)), (1, (0.0, 1.0)), (2, (1.0, 3.0))):
            backend.add_range_bearing(pose, key, np.array([np.hypot(dx, dy), np.arctan2(dy, dx)]), cov)
        backend.flush()
        return backend.points([key])[0]

    gaussian, cauchy = estimate("none", feature_key(0)), estimate("cauchy", feature_key(0))
    assert np.linalg.norm(gaussian - [1.0, 1.0]) > 0.3  # averaged in
    assert np.linalg.norm(cauchy - [1.0, 1.0]) < 0.02  # outvoted
    marker = estimate("cauchy", marker_key(0))
    np.testing.assert_allclose(marker, gaussian, atol=1e-6)  # the kernel is for features only
    with pytest.raises(LmslamError, match="robust_kernel"):
        SlamConfig(robust_kernel="tukey")
    with pytest.raises(LmslamError, match="robust_scale"):
        SlamConfig(robust_scale=0.0)


@pytest.mark.parametrize(
    "cov",
    [np.diag([0.01, 0.0, 0.01]), np.diag([0.01, -1e-4, 0.01]), np.diag([0.01, np.nan, 0.01]),
     np.diag([np.inf, 0.01, 0.01]), np.array([[0.01, 0.02, 0.0], [0.02, 0.01, 0.0], [0.0, 0.0, 0.01]]),
     np.array([[0.01, np.nan, 0.0], [np.nan, 0.01, 0.0], [0.0, 0.0, 0.01]])],
)  # fmt: skip
def test_an_odometry_covariance_that_is_not_positive_definite_is_a_slam_failure(cov: np.ndarray) -> None:
    with pytest.raises(SlamFailure, match="not positive definite"):
        _gaussian(cov)


def test_a_diagonal_covariance_becomes_a_diagonal_model_with_its_sigmas() -> None:
    model = _gaussian(np.diag([0.04, 0.01, 0.0025]))
    assert isinstance(model, gtsam.noiseModel.Diagonal)
    np.testing.assert_allclose(model.sigmas(), [0.2, 0.1, 0.05])
    full = _gaussian(np.array([[0.04, 0.01, 0.0], [0.01, 0.04, 0.0], [0.0, 0.0, 0.01]]))
    assert not isinstance(full, gtsam.noiseModel.Diagonal)


def test_residual_variance_per_kind_at_hand_made_values() -> None:
    """Whitened residuals at values chosen by hand: the odometry x0->x1 is 0.2 m (2 sigmas) long, x1->x2
    exact, the closure x0->x2 0.2 m (2 sigmas) off, and the feature's range 0.1 m (1 sigma) short with its
    bearing exact. Components come back in [range, bearing] order, the closure as a kind of its own."""
    backend = _backend()
    for _ in range(2):
        backend.add_odometry((1.0, 0.0, 0.0), np.diag([0.01, 0.01, 0.01]))
    backend.add_loop_closure(0, 2, (2.0, 0.0, 0.0), np.diag([0.01, 0.01, 0.01]))
    backend.add_point(feature_key(0), np.array([1.0, 1.0]))
    z = np.array([np.sqrt(2.0) + 0.1, np.pi / 4])
    backend.add_range_bearing(0, feature_key(0), z, np.diag([0.1**2, 0.01**2]))
    backend.flush()
    values = gtsam.Values()
    for i, x in enumerate((0.0, 1.2, 2.2)):
        values.insert(pose_key(i), gtsam.Pose2(x, 0.0, 0.0))
    values.insert(feature_key(0), np.array([1.0, 1.0]))
    res = backend.residual_variance(values)
    assert set(res) == {"odometry", "measurement", "loop_closure"}
    np.testing.assert_allclose(res["odometry"], [2.0, 0.0, 0.0], atol=1e-9)  # (2^2 + 0) / 2
    np.testing.assert_allclose(res["loop_closure"], [4.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(res["measurement"], [1.0, 0.0], atol=1e-9)


def test_gauss_newton_takes_the_full_newton_step_and_dogleg_a_shorter_one() -> None:
    """One update (no extra iterations) from a point started far from where one precise observation puts
    it: Gauss-Newton lands where the linearised system says, dogleg stays inside its trust region."""
    start, z = np.array([0.1, 3.0]), np.array([1.0, 0.0])  # seen straight ahead at 1 m
    r = float(np.hypot(*start))
    J = np.array([start / r, [-start[1] / r**2, start[0] / r**2]])  # d(range, bearing) / d(x, y)
    newton = start + np.linalg.solve(J, z - [r, np.arctan2(start[1], start[0])])  # (4.65, 0.85)

    def one_update(optimizer: str) -> np.ndarray:
        backend = Backend(SlamConfig(optimizer=optimizer, max_iterations=0), (0.0, 0.0, 0.0), (1e-3,) * 3)
        backend.add_point(marker_key(0), start)
        backend.add_range_bearing(0, marker_key(0), z, np.diag([0.01**2, 0.01**2]))
        backend.flush()
        return backend.point(marker_key(0))

    np.testing.assert_allclose(one_update("gauss-newton"), newton, atol=1e-3)
    dogleg = one_update("dogleg")
    assert np.linalg.norm(dogleg - start) < 0.8 * np.linalg.norm(newton - start)
