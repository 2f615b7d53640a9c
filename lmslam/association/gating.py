"""Shared front half of every association method: input checks, innovations, chi-square gates.

All of it is vectorised over the (observation, candidate) pairs of one scan because the SLAM front end calls
an association method once per scan, thousands of times per learning run.
"""

from __future__ import annotations

from functools import lru_cache
from numbers import Real
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from lmslam.geometry import wrap_angle

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int_]

_SYMMETRY_RTOL = 1e-8


class NotACovariance(ValueError):
    """The joint covariance C is not positive semi-definite: a numerically broken estimate upstream (the SLAM
    front end turns it into a failed episode), not a wrong argument."""


def _float_array(name: str, value: object) -> FloatArray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of numbers ({exc})") from None
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains non-finite values")
    return array


def _measurements(name: str, value: object) -> FloatArray:
    array = _float_array(name, value)
    if array.size == 0:
        return array.reshape(0, 2)
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f"{name} must have shape (k, 2) [range, bearing], got {array.shape}")
    return array


def _is_symmetric(matrix: FloatArray) -> bool:
    scale = 1.0 + float(np.abs(matrix).max(initial=0.0))
    return bool(np.abs(matrix - matrix.T).max(initial=0.0) <= _SYMMETRY_RTOL * scale)


def check_confidence(confidence: object) -> float:
    """The gate's probability as a float in (0, 1); anything else is a ValueError naming `confidence`."""
    if isinstance(confidence, bool) or not isinstance(confidence, Real):
        raise ValueError(f"confidence must be a number in (0, 1), got {confidence!r}")
    value = float(confidence)
    if not 0.0 < value < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {value}")
    return value


def check_inputs(
    z: object, z_hat: object, C: object, R: object, confidence: object
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
    """Validated float copies of the association arguments (the common contract of every method).

    Raises ValueError naming the offending argument: wrong shape, non-finite values, C or R not symmetric,
    R not positive definite. Empty z or z_hat may be given as any size-0 array.
    """
    z_arr = _measurements("z", z)
    z_hat_arr = _measurements("z_hat", z_hat)
    n = len(z_hat_arr)
    C_arr = _float_array("C", C)
    if n == 0 and C_arr.size == 0:
        C_arr = C_arr.reshape(0, 0)
    if C_arr.shape != (2 * n, 2 * n):
        raise ValueError(f"C must have shape (2n, 2n) = {(2 * n, 2 * n)} for n = {n}, got {C_arr.shape}")
    if not _is_symmetric(C_arr):
        raise ValueError("C must be symmetric")
    R_arr = _float_array("R", R)
    if R_arr.shape != (2, 2):
        raise ValueError(f"R must have shape (2, 2), got {R_arr.shape}")
    if not _is_symmetric(R_arr):
        raise ValueError("R must be symmetric")
    if not (R_arr[0, 0] > 0.0 and R_arr[0, 0] * R_arr[1, 1] - R_arr[0, 1] * R_arr[1, 0] > 0.0):
        raise ValueError("R must be positive definite")
    return z_arr, z_hat_arr, C_arr, R_arr, check_confidence(confidence)


@lru_cache(maxsize=256)
def chi2_threshold(dof: int, confidence: float) -> float:
    """chi2_dof quantile at `confidence` (cached: scipy's ppf costs far more than a whole NN scan)."""
    if dof == 0:
        return 0.0
    return float(chi2.ppf(confidence, dof))


@lru_cache(maxsize=64)
def joint_thresholds(max_pairings: int, confidence: float) -> tuple[float, ...]:
    """Gate of a hypothesis with k pairings, chi2_{2k}(confidence), for k = 0..max_pairings."""
    return tuple(chi2_threshold(2 * k, confidence) for k in range(max_pairings + 1))


def innovations(z: FloatArray, z_hat: FloatArray) -> FloatArray:
    """nu[i, j] = z[i] - z_hat[j] with the bearing difference wrapped; shape (m, n, 2)."""
    nu = z[:, None, :] - z_hat[None, :, :]
    nu[..., 1] = wrap_angle(nu[..., 1])
    return nu


def candidate_blocks(C: FloatArray) -> FloatArray:
    """The n diagonal 2x2 blocks C_jj of the joint covariance, shape (n, 2, 2)."""
    n = C.shape[0] // 2
    idx = np.arange(n)
    return C.reshape(n, 2, n, 2)[idx, :, idx, :]


class Gate(NamedTuple):
    """Individual compatibility of every (observation, candidate) pair of one scan."""

    nu: FloatArray  # (m, n, 2) wrapped innovations
    S: FloatArray  # (n, 2, 2) innovation covariances C_jj + R
    nis: FloatArray  # (m, n) nu^T S_j^-1 nu
    compatible: BoolArray  # (m, n) nis <= chi2_2(confidence)


def individual_compatibility(
    z: FloatArray, z_hat: FloatArray, C: FloatArray, R: FloatArray, confidence: float
) -> Gate:
    """NIS of every pair and its chi2_2 gate, on already validated inputs (see `check_inputs`).

    Raises NotACovariance (a ValueError) when a block C_jj + R is not positive definite.
    """
    nu = innovations(z, z_hat)
    S = candidate_blocks(C) + R
    s00, s01, s11 = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    det = s00 * s11 - s01 * s01
    if not (np.all(s00 > 0.0) and np.all(det > 0.0)):
        raise NotACovariance("C must be positive semi-definite (a block C_jj + R is not positive definite)")
    a, b = nu[..., 0], nu[..., 1]
    nis = (s11 * a * a - 2.0 * s01 * a * b + s00 * b * b) / det
    return Gate(nu, S, nis, nis <= chi2_threshold(2, confidence))
