import numpy as np

from lmslam.geometry import accumulate, between
from lmslam.sim.config import MotionNoise
from lmslam.sim.motion import noisy_odometry, odometry_covariance, true_steps


def test_true_steps_chain_back_to_the_path() -> None:
    rng = np.random.default_rng(0)
    path = np.column_stack([np.cumsum(rng.normal(0, 0.5, (50, 2)), axis=0), rng.uniform(-np.pi, np.pi, 50)])
    np.testing.assert_allclose(accumulate(true_steps(path), path[0]), path, atol=1e-12)


def test_covariance_grows_linearly_with_translation_and_rotation() -> None:
    noise = MotionNoise(along=0.1, across=0.05, along_per_rad=0.02, rot_per_m=0.03, rot_per_rad=0.2)
    steps = np.array([[0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.4], [0.0, 0.0, -0.8]])
    var = np.diagonal(odometry_covariance(steps, noise), axis1=1, axis2=2) - [1e-6, 1e-6, 1e-6]
    np.testing.assert_allclose(var[1], 2 * var[0], rtol=1e-9)
    np.testing.assert_allclose(var[3], 2 * var[2], rtol=1e-9)
    np.testing.assert_allclose(var[1], [0.01, 0.0025, 0.0009], rtol=1e-9)
    np.testing.assert_allclose(var[3], [0.0004 * 0.8, 0.0, 0.04 * 0.8], atol=1e-15)
    np.testing.assert_allclose(odometry_covariance(np.zeros((1, 3)), noise)[0], np.eye(3) * 1e-6)


def test_odometry_noise_statistics_match_the_config() -> None:
    noise = MotionNoise(along=0.1, across=0.05, rot_per_m=0.04, rot_per_rad=0.1)
    step = np.array([0.5, 0.1, 0.3])
    n = 40000
    odo, cov = noisy_odometry(np.tile(step, (n, 1)), noise, np.random.default_rng(7))
    err = between(odo, step)  # the noise, in the frame of the step's end
    sigma = np.sqrt(np.diag(cov[0]))
    assert np.all(np.abs(err.mean(axis=0)) < 4 * sigma / np.sqrt(n))
    np.testing.assert_allclose(err.var(axis=0), sigma**2, rtol=0.03)
    assert abs(np.corrcoef(err.T)[0, 1]) < 0.02  # independent components
    again, _ = noisy_odometry(np.tile(step, (n, 1)), noise, np.random.default_rng(7))
    np.testing.assert_array_equal(odo, again)


def test_the_back_end_reads_the_noise_it_was_drawn_with_whatever_the_turn() -> None:
    """gtsam's odometry factor whitens ``reading^-1 (+) step``: its mean chi^2 over draws is the 3 of
    three degrees of freedom, at a quarter turn too (adding the noise to the components gave 4.2)."""
    import gtsam

    noise = MotionNoise(along=0.1, across=0.06, rot_per_m=0.08, rot_per_rad=0.05)
    step = np.array([0.5, 0.0, np.pi / 2])
    odo, cov = noisy_odometry(np.tile(step, (3000, 1)), noise, np.random.default_rng(3))
    model = gtsam.noiseModel.Gaussian.Covariance(cov[0])
    values = gtsam.Values()
    values.insert(0, gtsam.Pose2())
    values.insert(1, gtsam.Pose2(*step))
    chi2 = [2 * gtsam.BetweenFactorPose2(0, 1, gtsam.Pose2(*u), model).error(values) for u in odo]
    assert abs(np.mean(chi2) - 3.0) < 0.25  # standard error about 0.05


def test_translation_counts_the_sideways_part_and_each_floor_its_own_components() -> None:
    """``d`` is the length of the step, sideways part included; floor_xy pads x and y, floor_theta the
    heading."""
    noise = MotionNoise(along=0.1, across=0.05, along_per_rad=0.0, rot_per_m=0.03, rot_per_rad=0.0,
                        floor_xy=0.01, floor_theta=0.002)  # fmt: skip
    steps = np.array([[0.3, 0.4, 0.0], [0.0, 0.0, 0.0]])
    var = np.diagonal(odometry_covariance(steps, noise), axis1=1, axis2=2)
    # d = 0.5 m: 0.01 * 0.5, 0.0025 * 0.5, 0.0009 * 0.5, plus the floors 1e-4, 1e-4, 4e-6
    np.testing.assert_allclose(var[0], [0.005 + 1e-4, 0.00125 + 1e-4, 0.00045 + 4e-6], rtol=1e-12)
    np.testing.assert_allclose(var[1], [1e-4, 1e-4, 4e-6], rtol=1e-12)


def test_the_reading_inverted_onto_the_step_is_exactly_the_drawn_noise() -> None:
    """``reading^-1 (+) step = n``, n the draws of the generator scaled by the sigmas (not ``n^-1``, which
    has nearly the same distribution)."""
    noise = MotionNoise(along=0.2, across=0.2, rot_per_m=0.3, rot_per_rad=0.3)
    steps = np.array([[0.5, 0.1, 0.3], [1.0, 0.0, -1.2], [0.2, -0.3, 2.0]])
    odo, cov = noisy_odometry(steps, noise, np.random.default_rng(11))
    sigma = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
    n = np.random.default_rng(11).standard_normal((3, 3)) * sigma
    np.testing.assert_allclose(between(odo, steps), n, atol=1e-12)
