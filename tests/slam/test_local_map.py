"""The local map (EKF) reproduces what iSAM2 computes from the same factors: moving through odometry, an
update with observations of known landmarks, and a new landmark, starting from an iSAM2 joint marginal; and
it stays honest where a world-frame EKF does not."""

import gtsam
import numpy as np
import pytest

from lmslam.slam.jacobians import adjoint_inverse, invert, predict
from lmslam.slam.local_map import LocalMap

X = lambda i: gtsam.symbol("x", i)  # noqa: E731
L = lambda j: gtsam.symbol("l", j)  # noqa: E731
R = np.diag([0.05**2, 0.02**2])  # [range, bearing]
NOISE_Z = gtsam.noiseModel.Diagonal.Sigmas(np.sqrt(np.diag(R))[::-1].copy())  # gtsam order: bearing, range
ODO_COV = np.diag([0.02, 0.01, 0.01]) ** 2


def _br(pose: int, lm: int, z: np.ndarray) -> gtsam.BearingRangeFactor2D:
    return gtsam.BearingRangeFactor2D(X(pose), L(lm), gtsam.Rot2(z[1]), z[0], NOISE_Z)


def _pose(p: gtsam.Pose2) -> tuple[float, float, float]:
    return (p.x(), p.y(), p.theta())


def test_move_update_and_augment_match_isam2() -> None:
    landmarks = np.array([[3.0, 1.0], [2.0, -2.5], [5.0, 0.5]])
    x0, u = np.array([0.0, 0.0, 0.1]), np.array([1.0, 0.2, 0.15])
    x1 = np.array(_pose(gtsam.Pose2(*x0).compose(gtsam.Pose2(*u))))
    z0, _, _ = predict(x0, landmarks[:2])
    z1, _, _ = predict(x1, landmarks)  # exact measurements: both solvers stay at the truth

    isam = gtsam.ISAM2()
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    graph.add(
        gtsam.PriorFactorPose2(X(0), gtsam.Pose2(*x0), gtsam.noiseModel.Diagonal.Sigmas([0.3, 0.3, 0.1]))
    )
    values.insert(X(0), gtsam.Pose2(*x0))
    for j in range(2):
        graph.add(_br(0, j, z0[j]))
        values.insert(L(j), landmarks[j])
    isam.update(graph, values)
    sigma0 = isam.jointMarginalCovariance(gtsam.KeyVector([X(0), L(0), L(1)])).fullMatrix()

    local = LocalMap(tuple(x0), np.eye(3))
    local.reset(tuple(x0), sigma0, [L(0), L(1)], landmarks[:2].copy())
    local.move(tuple(u), adjoint_inverse(tuple(u)), ODO_COV)
    local.update(np.array([0, 1]), z1[:2], np.stack([R, R]))
    local.augment(L(2), z1[2], R)

    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    graph.add(
        gtsam.BetweenFactorPose2(X(0), X(1), gtsam.Pose2(*u), gtsam.noiseModel.Gaussian.Covariance(ODO_COV))
    )
    values.insert(X(1), gtsam.Pose2(*x1))
    for j in range(3):
        graph.add(_br(1, j, z1[j]))
    values.insert(L(2), landmarks[2])
    isam.update(graph, values)
    sigma1 = isam.jointMarginalCovariance(gtsam.KeyVector([X(1), L(0), L(1), L(2)])).fullMatrix()

    np.testing.assert_allclose(local.pose, x1, atol=1e-9)
    np.testing.assert_allclose(local.xy, landmarks, atol=1e-9)
    # what the front end reads: the world marginals, and the joint innovation covariance of all three
    np.testing.assert_allclose(local.pose_cov, sigma1[:3, :3], rtol=1e-6, atol=1e-10)
    blocks = [sigma1[3 + 2 * j : 5 + 2 * j, 3 + 2 * j : 5 + 2 * j] for j in range(3)]
    np.testing.assert_allclose(local.point_cov(), np.stack(blocks), rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(local.point_cov(np.array([2, 0])), local.point_cov()[[2, 0]], rtol=1e-12)
    _, Hp, Hl = predict(x1, landmarks)
    H = np.zeros((6, 9))
    for j in range(3):
        H[2 * j : 2 * j + 2, :3], H[2 * j : 2 * j + 2, 3 + 2 * j : 5 + 2 * j] = Hp[j], Hl[j]
    _, H_local, C_diag = local.predict_all()
    C = local.innovation_cov(np.arange(3), H_local)
    np.testing.assert_allclose(C, H @ sigma1 @ H.T, rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(C_diag, np.stack([C[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] for j in range(3)]))


def _gauss_newton_gap(offset: float) -> tuple[float, float]:
    """How far one update from a start ``offset`` times (0.05, 0.05, 0.01) off the truth, with ``offset``
    times a draw of the measurement noise, lands from one Gauss-Newton step on the same factors: (pose,
    landmarks), largest component."""
    rng = np.random.default_rng(3)
    landmarks = np.array([[4.0, 1.0], [3.0, -2.0]])
    truth = np.array([0.5, -0.2, 0.05])
    z, _, _ = predict(truth, landmarks)
    z = z + offset * rng.normal(0, np.sqrt(np.diag(R)), z.shape)
    prior_cov = np.diag([0.2, 0.2, 0.05]) ** 2
    start = tuple(truth - offset * np.array([0.05, -0.05, -0.01]))
    sigma = np.zeros((7, 7))
    sigma[:3, :3] = prior_cov
    sigma[3:, 3:] = np.eye(4) * 1e-4
    local = LocalMap(start, np.eye(3))
    local.reset(start, sigma, [L(0), L(1)], landmarks.copy())
    local.update(np.array([0, 1]), z, np.stack([R, R]))

    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    graph.add(
        gtsam.PriorFactorPose2(X(0), gtsam.Pose2(*start), gtsam.noiseModel.Gaussian.Covariance(prior_cov))
    )
    for j in range(2):
        graph.add(gtsam.PriorFactorPoint2(L(j), landmarks[j], gtsam.noiseModel.Isotropic.Sigma(2, 1e-2)))
        graph.add(_br(0, j, z[j]))
        values.insert(L(j), landmarks[j])
    values.insert(X(0), gtsam.Pose2(*start))
    params = gtsam.GaussNewtonParams()
    params.setMaxIterations(1)
    step = gtsam.GaussNewtonOptimizer(graph, values, params).optimize()
    pose_gap = np.abs(np.subtract(local.pose, _pose(step.atPose2(X(0))))).max()
    point_gap = max(np.abs(local.xy[j] - step.atPoint2(L(j))).max() for j in range(2))
    return float(pose_gap), float(point_gap)


def test_update_with_noise_moves_like_one_gauss_newton_step() -> None:
    """The same linear solve: the pose step is Gauss-Newton's. The landmarks, kept in the robot's frame,
    turn with the pose's correction, so they agree to second order: half the correction, a quarter of the
    gap."""
    pose_gap, point_gap = _gauss_newton_gap(1.0)
    assert pose_gap < 1e-6
    assert 1e-5 < point_gap < 5e-3
    _, half = _gauss_newton_gap(0.5)
    assert 3.0 < point_gap / half < 5.0


def test_update_after_predict_all_gives_the_numbers_of_one_without_it() -> None:
    """`update` reuses `predict_all`'s rows; after a move or a new landmark it must predict afresh."""
    rng = np.random.default_rng(5)
    landmarks = rng.uniform(-4.0, 4.0, (5, 2))
    start = (0.3, -0.1, 0.4)
    sigma = np.eye(3 + 2 * len(landmarks)) * 1e-2
    u = (0.8, 0.1, 0.2)

    def run(predict_first: bool) -> LocalMap:
        local = LocalMap(start, np.eye(3))
        local.reset(start, sigma, [L(j) for j in range(len(landmarks))], landmarks.copy())
        for step in range(3):
            if predict_first:
                local.predict_all()
            if step == 1:
                local.move(u, adjoint_inverse(u), ODO_COV)  # the rows predicted above are stale now
            if step == 2:
                local.augment(L(9), np.array([2.0, 0.3]), R)  # a row predict_all did not have
            slots = np.array([0, 2, 5] if step == 2 else [0, 2, 3])  # 5: the new landmark
            z, _, _ = predict(np.array(local.pose), local.xy[slots])
            local.update(slots, z + rng.normal(0, 0.01, z.shape), np.stack([R] * len(slots)))
        return local

    rng_state = rng.bit_generator.state
    plain = run(False)
    rng.bit_generator.state = rng_state
    reused = run(True)
    assert np.array_equal(plain.P, reused.P) and np.array_equal(plain.xy, reused.xy)
    assert plain.pose == reused.pose


def _two_landmark_map(start: tuple[float, float, float]) -> tuple[LocalMap, np.ndarray]:
    landmarks = np.array([[3.0, 1.0], [2.0, -2.5]])
    sigma = np.diag([0.04, 0.04, 0.01, 1e-3, 1e-3, 1e-3, 1e-3])
    local = LocalMap(start, np.eye(3))
    local.reset(start, sigma, [L(0), L(1)], landmarks.copy())
    return local, landmarks


def test_drift_sums_the_largest_pose_correction_of_each_update() -> None:
    start = (0.2, -0.1, 0.3)
    local, landmarks = _two_landmark_map(start)
    z, _, _ = predict(np.array(start), landmarks)
    corrections = []
    for dz in ([0.1, -0.03], [-0.05, 0.04]):
        before = local.pose
        local.update(np.array([0, 1]), z + np.array(dz), np.stack([R, R]))
        corrections.append(gtsam.Pose2(*before).localCoordinates(gtsam.Pose2(*local.pose)))
    # the first correction's largest component is negative: the drift counts magnitudes
    assert corrections[0][np.argmax(np.abs(corrections[0]))] < 0.0
    expected = sum(float(np.abs(c).max()) for c in corrections)
    assert local.drift == pytest.approx(expected, rel=1e-9)
    assert local.drift > float(np.abs(corrections[1]).max())


def test_update_without_observations_changes_nothing() -> None:
    local, _ = _two_landmark_map((0.2, -0.1, 3.0))
    u = (0.5, 0.1, 0.6)
    local.move(u, adjoint_inverse(u), ODO_COV)  # heading 3.6, left unwrapped
    pose, P, drift = local.pose, local.P.copy(), local.drift
    local.update(np.array([], dtype=int), np.empty((0, 2)), np.empty((0, 2, 2)))
    assert local.pose == pose and local.drift == drift
    assert np.array_equal(local.P, P)


def test_second_update_after_predict_all_predicts_afresh() -> None:
    """`predict_all`'s rows serve one `update`: the next one sees the corrected landmarks."""
    start = (0.2, -0.1, 0.3)
    z, _, _ = predict(np.array(start), np.array([[3.0, 1.0], [2.0, -2.5]]))
    z = z + np.array([0.1, -0.03])

    def run(predict_first: bool) -> LocalMap:
        local, _ = _two_landmark_map(start)
        if predict_first:
            local.predict_all()
        for _ in range(2):
            local.update(np.array([0, 1]), z, np.stack([R, R]))
        return local

    plain, reused = run(False), run(True)
    assert np.array_equal(plain.P, reused.P) and np.array_equal(plain.xy, reused.xy)
    assert plain.pose == reused.pose


def test_augment_beyond_the_initial_capacity_keeps_every_landmark() -> None:
    pose = (1.0, -0.5, 0.4)
    local = LocalMap(pose, np.diag([0.01, 0.01, 0.001]))
    zs = np.column_stack([np.linspace(1.0, 6.0, 12), np.linspace(-1.5, 1.5, 12)])  # 12 > the capacity of 8
    for j, z in enumerate(zs):
        local.augment(L(j), z, R)
    points, _, _ = invert(np.array(pose), zs)
    np.testing.assert_allclose(local.xy, points, atol=1e-12)
    local_blocks = np.stack([local.P[3 + 2 * j : 5 + 2 * j, 3 + 2 * j : 5 + 2 * j] for j in range(12)])
    _, _, Jz_body = invert(np.zeros(3), zs)
    np.testing.assert_allclose(local_blocks, Jz_body @ R @ Jz_body.transpose(0, 2, 1), atol=1e-15)
    assert local.keys == [L(j) for j in range(12)] and local.slot[L(11)] == 11
    np.testing.assert_allclose(local.P[:3, :3], np.diag([0.01, 0.01, 0.001]))
