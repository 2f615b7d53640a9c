"""Small SE(2) helpers in pure numpy, shared by the data readers, the simulator and the metrics.

A pose is ``[x, y, theta]``; every function broadcasts over leading axes so a whole path or scan is one
call (no Python loop over poses). Angles come back wrapped to ``[-pi, pi)``, the convention of the
association contract.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Wrap angles to ``[-pi, pi)``."""
    a = np.asarray(angle, dtype=np.float64)
    wrapped = (a + np.pi) % (2.0 * np.pi) - np.pi
    # the modulo of a tiny negative number rounds up to 2 pi, which would give +pi
    return np.where(wrapped >= np.pi, wrapped - 2.0 * np.pi, wrapped)


def _rotate(theta: FloatArray, xy: FloatArray) -> FloatArray:
    c, s = np.cos(theta), np.sin(theta)
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def compose(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """``a ∘ b``: the pose ``b`` (given in the frame of ``a``) expressed in the frame ``a`` lives in."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    xy = a[..., :2] + _rotate(a[..., 2], b[..., :2])
    return np.concatenate([xy, wrap_angle(a[..., 2] + b[..., 2])[..., None]], axis=-1)


def inverse(a: ArrayLike) -> FloatArray:
    """``a^-1``, so that ``compose(a, inverse(a))`` is the identity."""
    a = np.asarray(a, dtype=np.float64)
    xy = -_rotate(-a[..., 2], a[..., :2])
    return np.concatenate([xy, wrap_angle(-a[..., 2])[..., None]], axis=-1)


def between(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """``a^-1 ∘ b``: the pose ``b`` seen from ``a`` (the odometry from ``a`` to ``b``)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    xy = _rotate(-a[..., 2], b[..., :2] - a[..., :2])
    return np.concatenate([xy, wrap_angle(b[..., 2] - a[..., 2])[..., None]], axis=-1)


def adjoint(pose: ArrayLike) -> FloatArray:
    """gtsam's ``Pose2.AdjointMap`` ``(..., 3, 3)``: ``Exp(xi) T = T Exp(Ad(T^-1) xi)``. It carries the
    body-frame covariance of a step ``T`` to that of ``T^-1``: ``Ad(T) C Ad(T)^T`` (edges read backwards).
    The front end's per-step ``lmslam.slam.jacobians.adjoint_inverse`` is its scalar ``Ad(T^-1)``."""
    pose = np.asarray(pose, dtype=np.float64)
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    out = np.zeros((*pose.shape[:-1], 3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = c, -s, pose[..., 1]
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = s, c, -pose[..., 0]
    out[..., 2, 2] = 1.0
    return out


def transform_points(pose: ArrayLike, points: ArrayLike) -> FloatArray:
    """Body-frame points ``(..., 2)`` of ``pose`` to the world frame."""
    pose = np.asarray(pose, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    return pose[..., :2] + _rotate(pose[..., 2], points)


def inverse_transform_points(pose: ArrayLike, points: ArrayLike) -> FloatArray:
    """World points ``(..., 2)`` to the body frame of ``pose``."""
    pose = np.asarray(pose, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    return _rotate(-pose[..., 2], points - pose[..., :2])


def accumulate(deltas: ArrayLike, start: ArrayLike = (0.0, 0.0, 0.0)) -> FloatArray:
    """Chain body-frame increments ``(n, 3)`` from ``start``: the ``(n + 1, 3)`` dead-reckoning path.

    Closed form (cumulative heading, then cumulative rotated steps) instead of n sequential compositions,
    so a 7000-step path costs a few cumulative sums.
    """
    d = np.asarray(deltas, dtype=np.float64).reshape(-1, 3)
    s = np.asarray(start, dtype=np.float64).reshape(3)
    heading = s[2] + np.concatenate([[0.0], np.cumsum(d[:, 2])])
    steps = _rotate(heading[:-1], d[:, :2])
    xy = s[:2] + np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    return np.concatenate([xy, wrap_angle(heading)[:, None]], axis=1)


def to_range_bearing(points: ArrayLike) -> FloatArray:
    """Body-frame points ``(..., 2)`` to ``[range, bearing]`` ``(..., 2)``."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([np.hypot(p[..., 0], p[..., 1]), np.arctan2(p[..., 1], p[..., 0])], axis=-1)


def from_range_bearing(rb: ArrayLike) -> FloatArray:
    """``[range, bearing]`` ``(..., 2)`` to body-frame points ``(..., 2)``."""
    rb = np.asarray(rb, dtype=np.float64)
    r, b = rb[..., 0], rb[..., 1]
    return np.stack([r * np.cos(b), r * np.sin(b)], axis=-1)


def range_bearing_jacobian(points: ArrayLike) -> FloatArray:
    """``d[range, bearing] / d[x, y]`` at body-frame points ``(..., 2)``: ``(..., 2, 2)``.

    Used to carry an x-y covariance into range-bearing space (``J S J^T``) and back.
    """
    p = np.asarray(points, dtype=np.float64)
    x, y = p[..., 0], p[..., 1]
    r2 = x * x + y * y
    r = np.sqrt(r2)
    row_r = np.stack([x / r, y / r], axis=-1)
    row_b = np.stack([-y / r2, x / r2], axis=-1)
    return np.stack([row_r, row_b], axis=-2)
