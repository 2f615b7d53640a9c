"""SE(2) helpers against gtsam.Pose2, algebraic identities and numerical derivatives."""

import gtsam
import numpy as np
import pytest

from lmslam import geometry as g


def _poses(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack([rng.uniform(-20, 20, (n, 2)), rng.uniform(-np.pi, np.pi, n)])


def test_wrap_angle_range_and_values() -> None:
    a = np.array([np.pi, -np.pi, 3 * np.pi, 0.5, -7.0, 2 * np.pi])
    w = g.wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    assert w[0] == pytest.approx(-np.pi) and w[1] == pytest.approx(-np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert w[3] == 0.5 and w[5] == pytest.approx(0.0)


def test_compose_between_inverse_match_gtsam() -> None:
    rng = np.random.default_rng(1)
    a, b = _poses(rng, 50), _poses(rng, 50)
    comp, betw, inv = g.compose(a, b), g.between(a, b), g.inverse(a)
    for k in range(50):
        pa, pb = gtsam.Pose2(*a[k]), gtsam.Pose2(*b[k])
        for mine, ref in ((comp, pa.compose(pb)), (betw, pa.between(pb)), (inv, pa.inverse())):
            np.testing.assert_allclose(mine[k, :2], [ref.x(), ref.y()], atol=1e-9)
            assert g.wrap_angle(mine[k, 2] - ref.theta()) == pytest.approx(0.0, abs=1e-12)


def test_identities_and_broadcasting() -> None:
    rng = np.random.default_rng(2)
    a, b = _poses(rng, 20), _poses(rng, 20)
    np.testing.assert_allclose(g.compose(a, g.inverse(a)), 0.0, atol=1e-9)
    np.testing.assert_allclose(g.compose(a, g.between(a, b)), b, atol=1e-9)
    one = g.compose(a[0], b)  # a single pose broadcasts against a batch
    np.testing.assert_allclose(one, g.compose(np.repeat(a[:1], 20, axis=0), b))


def test_points_round_trip_and_gtsam() -> None:
    rng = np.random.default_rng(3)
    pose, pts = _poses(rng, 1)[0], rng.uniform(-5, 5, (30, 2))
    world = g.transform_points(pose, pts)
    np.testing.assert_allclose(g.inverse_transform_points(pose, world), pts, atol=1e-12)
    ref = gtsam.Pose2(*pose)
    for p, w in zip(pts, world, strict=True):
        np.testing.assert_allclose(ref.transformFrom(p), w, atol=1e-12)


def test_accumulate_equals_sequential_compose() -> None:
    rng = np.random.default_rng(4)
    deltas = np.column_stack([rng.uniform(0, 1, (300, 1)), rng.normal(0, 0.1, 300), rng.normal(0, 0.3, 300)])
    start = np.array([1.0, -2.0, 3.0])
    path = g.accumulate(deltas, start)
    assert path.shape == (301, 3)
    pose = start
    for k, d in enumerate(deltas):
        pose = g.compose(pose, d)
        np.testing.assert_allclose(path[k + 1, :2], pose[:2], atol=1e-9)
        assert g.wrap_angle(path[k + 1, 2] - pose[2]) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(g.accumulate(np.zeros((0, 3)), start), [start])


def test_range_bearing_round_trip_and_jacobian() -> None:
    rng = np.random.default_rng(5)
    pts = rng.uniform(-10, 10, (40, 2))
    rb = g.to_range_bearing(pts)
    np.testing.assert_allclose(g.from_range_bearing(rb), pts, atol=1e-12)
    jac = g.range_bearing_jacobian(pts)
    h = 1e-6
    for axis in (0, 1):
        step = np.zeros(2)
        step[axis] = h
        num = (g.to_range_bearing(pts + step) - g.to_range_bearing(pts - step)) / (2 * h)
        np.testing.assert_allclose(jac[:, :, axis], num, atol=1e-6)


def test_wrap_angle_just_below_minus_pi_is_not_plus_pi() -> None:
    a = np.nextafter(-np.pi, -4.0)  # a + pi is a tiny negative number, whose modulo rounds up to 2 pi
    w = g.wrap_angle(a)
    assert -np.pi <= w < np.pi and np.cos(w) == pytest.approx(-1.0)


def test_adjoint_matches_gtsam_and_moves_a_perturbation_across() -> None:
    rng = np.random.default_rng(6)
    poses = _poses(rng, 10)
    ad = g.adjoint(poses)
    assert ad.shape == (10, 3, 3)
    for k, p in enumerate(poses):
        np.testing.assert_allclose(ad[k], gtsam.Pose2(*p).AdjointMap(), atol=1e-12)
        # Exp(xi) T = T Exp(Ad(T^-1) xi)
        xi = rng.normal(0, 1e-3, 3)
        t = gtsam.Pose2(*p)
        lhs = gtsam.Pose2.Expmap(xi).compose(t)
        rhs = t.compose(gtsam.Pose2.Expmap(g.adjoint(g.inverse(p)) @ xi))
        assert lhs.equals(rhs, 1e-9)


def test_every_heading_comes_back_wrapped() -> None:
    """Inputs beyond [-pi, pi) (dead-reckoned headings, a heading of exactly -pi) come back wrapped."""
    a = np.array([[1.0, 2.0, 4.0], [0.0, 1.0, -np.pi], [3.0, -1.0, -5.0]])
    b = np.array([[0.5, 0.0, 3.0], [1.0, 1.0, 0.0], [0.0, 2.0, 2.5]])
    path = g.accumulate(np.array([[1.0, 0.0, 2.0], [1.0, 0.0, 2.0], [1.0, 0.0, 2.0]]))  # heading 6 at the end
    for out in (g.inverse(a), g.between(a, b), g.compose(a, b), path):
        assert np.all(out[..., 2] >= -np.pi) and np.all(out[..., 2] < np.pi)
    np.testing.assert_allclose(g.inverse(a)[:, 2], g.wrap_angle(-a[:, 2]))
    np.testing.assert_allclose(g.between(a, b)[:, 2], g.wrap_angle(b[:, 2] - a[:, 2]))
    assert path[-1, 2] == pytest.approx(6.0 - 2 * np.pi)
