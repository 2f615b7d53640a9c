"""Input checks, wrapped innovations, chi-square thresholds and the individual compatibility table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmslam.association.gating import (
    NotACovariance,
    candidate_blocks,
    check_inputs,
    chi2_threshold,
    individual_compatibility,
    innovations,
    joint_thresholds,
    wrap_angle,
)


def good_args(m: int = 3, n: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7)
    A = rng.normal(size=(2 * n, 2 * n))
    return rng.normal(size=(m, 2)), rng.normal(size=(n, 2)), A @ A.T, np.diag([0.1, 0.01])


def test_wrap_angle_is_half_open() -> None:
    values = np.array([0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 2 * math.pi, -1e-17, 1e-17, 7.0])
    wrapped = wrap_angle(values)
    assert np.all(wrapped >= -math.pi) and np.all(wrapped < math.pi)
    # just below -pi: a plain (a + pi) % 2 pi - pi rounds this to +pi
    assert wrap_angle(np.nextafter(-math.pi, -4.0)) == pytest.approx(-math.pi)
    np.testing.assert_allclose(wrapped[:6], [0.0, -math.pi, -math.pi, -math.pi, -math.pi, 0.0], atol=1e-12)
    np.testing.assert_allclose(wrapped[6:], [0.0, 0.0, 7.0 - 2 * math.pi], atol=1e-15)
    # same angle modulo 2 pi
    np.testing.assert_allclose(np.cos(wrapped), np.cos(values), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(values), atol=1e-12)


def test_innovations_wrap_the_bearing_only() -> None:
    z = np.array([[5.0, math.pi - 0.05], [2.0, -math.pi + 0.01]])
    z_hat = np.array([[4.0, -math.pi + 0.05], [2.5, math.pi - 0.02]])
    nu = innovations(z, z_hat)
    assert nu.shape == (2, 2, 2)
    np.testing.assert_allclose(nu[..., 0], [[1.0, 2.5], [-2.0, -0.5]])
    np.testing.assert_allclose(nu[..., 1], [[-0.1, -0.03], [-0.04, 0.03]], atol=1e-12)


def test_chi2_thresholds_are_known_quantiles_and_cached() -> None:
    assert chi2_threshold(2, 0.95) == pytest.approx(5.991464547107979)
    assert chi2_threshold(4, 0.99) == pytest.approx(13.276704135987622)
    assert chi2_threshold(0, 0.95) == 0.0
    before = chi2_threshold.cache_info().hits
    chi2_threshold(2, 0.95)
    assert chi2_threshold.cache_info().hits == before + 1
    thresholds = joint_thresholds(3, 0.95)
    assert thresholds[0] == 0.0 and thresholds[1] == chi2_threshold(2, 0.95) and len(thresholds) == 4
    assert all(a < b for a, b in zip(thresholds, thresholds[1:], strict=False))


def test_individual_nis_matches_explicit_inverse() -> None:
    z, z_hat, C, R = good_args()
    z[0, 1], z_hat[1, 1] = math.pi - 0.1, -math.pi + 0.1  # a pair across the wrap
    gate = individual_compatibility(z, z_hat, C, R, 0.95)
    np.testing.assert_allclose(candidate_blocks(C)[2], C[4:6, 4:6])
    for i in range(len(z)):
        for j in range(len(z_hat)):
            d = z[i] - z_hat[j]
            d[1] = math.atan2(math.sin(d[1]), math.cos(d[1]))
            S = C[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] + R
            assert gate.nis[i, j] == pytest.approx(d @ np.linalg.solve(S, d), rel=1e-10)
    np.testing.assert_array_equal(gate.compatible, gate.nis <= chi2_threshold(2, 0.95))
    assert gate.nu[0, 1, 1] == pytest.approx(-0.2, abs=1e-12)


def test_check_inputs_accepts_empty_scans() -> None:
    z, z_hat, C, R, conf = check_inputs(np.empty(0), np.empty((0, 2)), np.empty((0, 0)), np.eye(2), 0.9)
    assert z.shape == (0, 2) and z_hat.shape == (0, 2) and C.shape == (0, 0) and conf == 0.9
    z, z_hat, C, R, conf = check_inputs([[1.0, 0.0]], [], [], np.eye(2), 0.5)
    assert z.shape == (1, 2) and z_hat.shape == (0, 2) and C.shape == (0, 0)


@pytest.mark.parametrize(
    ("name", "change"),
    [
        ("z", lambda a: {**a, "z": np.ones((3, 3))}),
        ("z", lambda a: {**a, "z": np.ones(4)}),
        ("z", lambda a: {**a, "z": [["a", "b"]]}),
        ("z", lambda a: {**a, "z": np.array([[1.0, np.nan]])}),
        ("z_hat", lambda a: {**a, "z_hat": np.ones((4, 1))}),
        ("z_hat", lambda a: {**a, "z_hat": np.full((4, 2), np.inf)}),
        ("C", lambda a: {**a, "C": np.eye(6)}),
        ("C", lambda a: {**a, "C": np.triu(a["C"])}),
        ("C", lambda a: {**a, "C": np.where(np.eye(8) > 0, np.nan, a["C"])}),
        ("C", lambda a: {**a, "C": -np.eye(8)}),
        ("R", lambda a: {**a, "R": np.eye(3)}),
        ("R", lambda a: {**a, "R": np.array([[1.0, 0.5], [0.0, 1.0]])}),
        ("R", lambda a: {**a, "R": np.diag([1.0, -1.0])}),
        ("R", lambda a: {**a, "R": np.diag([1.0, np.inf])}),
        ("confidence", lambda a: {**a, "confidence": 0.0}),
        ("confidence", lambda a: {**a, "confidence": 1.0}),
        ("confidence", lambda a: {**a, "confidence": 1.5}),
        ("confidence", lambda a: {**a, "confidence": float("nan")}),
        ("confidence", lambda a: {**a, "confidence": True}),
        ("confidence", lambda a: {**a, "confidence": "0.95"}),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(name: str, change) -> None:
    z, z_hat, C, R = good_args()
    args = change({"z": z, "z_hat": z_hat, "C": C, "R": R, "confidence": 0.95})
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        gate_of(**args)


def gate_of(z, z_hat, C, R, confidence):
    return individual_compatibility(*check_inputs(z, z_hat, C, R, confidence))


def test_negative_definite_R_is_rejected() -> None:
    # -I has a positive determinant: only the sign of R[0, 0] tells it is not positive definite
    z, z_hat = np.zeros((1, 2)), np.zeros((1, 2))
    with pytest.raises(ValueError, match=r"^R must be positive definite"):
        check_inputs(z, z_hat, np.eye(2), -np.eye(2), 0.95)


def test_indefinite_block_with_positive_diagonal_is_not_a_covariance() -> None:
    # C_00 + R = [[1.01, 2], [2, 1.01]]: positive diagonal, determinant 1.0201 - 4 < 0
    C = np.array([[1.0, 2.0], [2.0, 1.0]])
    args = check_inputs(np.zeros((1, 2)), np.zeros((1, 2)), C, 0.01 * np.eye(2), 0.95)
    with pytest.raises(NotACovariance, match="^C"):
        individual_compatibility(*args)
