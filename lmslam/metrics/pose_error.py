"""Pose errors: relative errors over pose-pair relations (Burgard et al. 2009) and the absolute
trajectory error after a least-squares SE(2) alignment.

Burgard et al., "A comparison of SLAM algorithms based on a graph of relations" (IROS 2009): the error of
a relation (i, j) is ``delta_est ⊖ delta_true`` with ``delta = x_i^-1 x_j``; its translational part is the
norm of the translation, its rotational part the absolute wrapped angle. Relative errors do not depend on
the (arbitrary) global frame of the estimate, so no alignment is needed.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lmslam.geometry import between


class RelativeError(NamedTuple):
    """Mean and standard deviation (population, ddof=0) of the per-relation errors (m and rad)."""

    trans_mean: float
    trans_std: float
    rot_mean: float
    rot_std: float


def _path(path: ArrayLike, name: str, columns: int = 3) -> NDArray[np.float64]:
    p = np.asarray(path, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < columns:
        raise ValueError(f"{name} must have shape (n, {columns}), got {p.shape}")
    return p


def relations(
    true_path: ArrayLike, every: int = 1, *, distance: float | None = None
) -> NDArray[np.int64]:
    """Pose-index pairs ``(r, 2)`` to evaluate, chosen on the reference path.

    Anchors are every ``every``-th pose. Each anchor is paired with the next anchor (consecutive relations:
    local accuracy). With ``distance`` (metres), each anchor is also paired with the first pose at least
    that far along the *travelled* reference path (relations over a loop-sized stretch: these expose drift
    and wrong associations that consecutive pairs hide). Pairs are unique and sorted.
    """
    p = _path(true_path, "true_path")
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    n = len(p)
    anchors = np.arange(0, n, every)
    pairs = [np.stack([anchors[:-1], anchors[1:]], axis=1)]
    if distance is not None:
        if distance <= 0:
            raise ValueError(f"distance must be > 0, got {distance}")
        travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p[:, :2], axis=0).T))])
        target = np.searchsorted(travelled, travelled[anchors] + distance, side="left")
        reach = target < n
        pairs.append(np.stack([anchors[reach], target[reach]], axis=1))
    return np.unique(np.concatenate(pairs).astype(np.int64), axis=0).reshape(-1, 2)


def relation_errors(
    true_path: ArrayLike, est_path: ArrayLike, relations: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-relation translational (m) and absolute rotational (rad) errors."""
    t = _path(true_path, "true_path")
    e = _path(est_path, "est_path")
    if t.shape != e.shape:
        raise ValueError(f"true_path {t.shape} and est_path {e.shape} differ in shape")
    r = np.asarray(relations, dtype=np.int64).reshape(-1, 2)
    if r.size and (r.min() < 0 or r.max() >= len(t)):
        raise ValueError(f"relations index poses outside 0..{len(t) - 1}")
    err = between(between(t[r[:, 0]], t[r[:, 1]]), between(e[r[:, 0]], e[r[:, 1]]))
    return np.hypot(err[:, 0], err[:, 1]), np.abs(err[:, 2])


def relative_pose_error(true_path: ArrayLike, est_path: ArrayLike, relations: ArrayLike) -> RelativeError:
    """Mean and std of the translational and rotational relation errors (Burgard et al. 2009)."""
    trans, rot = relation_errors(true_path, est_path, relations)
    if trans.size == 0:
        raise ValueError("relative_pose_error needs at least one relation")
    return RelativeError(float(trans.mean()), float(trans.std()), float(rot.mean()), float(rot.std()))


def align(true_xy: ArrayLike, est_xy: ArrayLike) -> tuple[float, NDArray[np.float64]]:
    """Angle and translation minimising ``sum |R(angle) est + t - true|^2`` (2-D Kabsch, no scale)."""
    a = _path(true_xy, "true_path", 2)[:, :2]
    b = _path(est_xy, "est_path", 2)[:, :2]
    if a.shape != b.shape or len(a) == 0:
        raise ValueError(f"paths must be non-empty and equal in length, got {len(a)} and {len(b)}")
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    da, db = a - ca, b - cb
    angle = float(np.arctan2(np.sum(db[:, 0] * da[:, 1] - db[:, 1] * da[:, 0]), np.sum(db * da)))
    c, s = np.cos(angle), np.sin(angle)
    return angle, ca - np.array([c * cb[0] - s * cb[1], s * cb[0] + c * cb[1]])


def ate(true_path: ArrayLike, est_path: ArrayLike) -> float:
    """Absolute trajectory error: RMSE of the positions after the best rigid SE(2) alignment.

    Accepts ``(n, 2)`` positions or ``(n, 3)`` poses (headings are not used).
    """
    angle, shift = align(true_path, est_path)
    a = np.asarray(true_path, dtype=np.float64)[:, :2]
    b = np.asarray(est_path, dtype=np.float64)[:, :2]
    c, s = np.cos(angle), np.sin(angle)
    moved = b @ np.array([[c, s], [-s, c]]) + shift
    return float(np.sqrt(np.mean(np.sum((moved - a) ** 2, axis=1))))


def pose_errors(
    true_path: ArrayLike, est_path: ArrayLike, every: int = 1, distance: float | None = None
) -> tuple[float, float, float]:
    """The three pose errors an episode reports: mean relative translational and rotational error over
    ``relations(true_path, every, distance=distance)``, and the ATE."""
    rpe = relative_pose_error(true_path, est_path, relations(true_path, every, distance=distance))
    return rpe.trans_mean, rpe.rot_mean, ate(true_path, est_path)


def pose_nees(true_poses: ArrayLike, est_poses: ArrayLike, body_covs: ArrayLike) -> NDArray[np.float64]:
    """Normalised estimation error squared per pose: ``e^T P^-1 e`` with ``e = est^-1 ∘ true`` (gtsam's body
    frame, where a Pose2 marginal lives) and ``P`` (n, 3, 3). A consistent estimator gives chi2_3 values; too
    many in its upper tail mean an over-confident covariance, which shrinks every association gate."""
    est = _path(est_poses, "est_poses")
    err = between(est, _path(true_poses, "true_poses"))
    covs = np.asarray(body_covs, dtype=np.float64)
    if covs.shape != (len(est), 3, 3):
        raise ValueError(f"body_covs must have shape ({len(est)}, 3, 3), got {covs.shape}")
    return np.einsum("ni,ni->n", err, np.linalg.solve(covs, err[..., None])[..., 0])


def nees_summary(nees: ArrayLike) -> dict[str, float | int]:
    """The consistency verdict of pooled pose NEES values: ``beyond_999``, the share above chi2_3(0.999)
    (0.001 if consistent), ``median`` (chi2_3's: 2.37) and the number of ``poses``."""
    from scipy import stats

    values = np.asarray(nees, dtype=np.float64).reshape(-1)
    return {
        "beyond_999": float(np.mean(values > stats.chi2.ppf(0.999, 3))),
        "median": float(np.median(values)),
        "poses": int(values.size),
    }
