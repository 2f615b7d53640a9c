"""Range-bearing measurement model and its Jacobians, vectorised over all candidates of a scan.

Conventions are gtsam's, because the covariances these Jacobians multiply come from gtsam marginals:
a pose ``[x, y, theta]`` is perturbed on the right in its body frame, ``T' = T * Exp(xi)`` with
``xi = [vx, vy, omega]`` (what ``Pose2.retract`` does), so a Pose2 marginal covariance is in that body
frame; a point is perturbed additively in the world frame. Measurements are ``[range, bearing]``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def predict(pose: FloatArray, points: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Predicted ``[range, bearing]`` of world ``points`` (n, 2) from ``pose`` (3,) with Jacobians.

    Returns ``z_hat`` (n, 2), ``H_pose`` (n, 2, 3) w.r.t. the body-frame pose perturbation and
    ``H_point`` (n, 2, 2) w.r.t. the world-frame point.
    """
    x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = math.cos(theta), math.sin(theta)
    wx = points[:, 0] - x
    wy = points[:, 1] - y
    dx = c * wx + s * wy  # the point in the body frame
    dy = -s * wx + c * wy
    r2 = dx * dx + dy * dy
    r = np.sqrt(r2)
    n = len(points)
    z_hat = np.empty((n, 2))
    z_hat[:, 0] = r
    z_hat[:, 1] = np.arctan2(dy, dx)
    # d(range, bearing)/d(body point): rows [dx/r, dy/r] and [-dy/r2, dx/r2]
    # d(body point)/d(vx, vy, omega) = [-I | (dy, -dx)];  d(body point)/d(world point) = R^T
    # Four quotients serve both Jacobians: (-a) / b is exactly -(a / b) in IEEE arithmetic.
    ar, br = dx / r, dy / r
    q, bb = dy / r2, dx / r2
    ab = -q
    H_pose = np.zeros((n, 2, 3))
    H_pose[:, 0, 0] = -ar
    H_pose[:, 0, 1] = -br
    H_pose[:, 1, 0] = q
    H_pose[:, 1, 1] = -bb
    H_pose[:, 1, 2] = -1.0
    H_point = np.empty((n, 2, 2))
    H_point[:, 0, 0] = ar * c - br * s
    H_point[:, 0, 1] = ar * s + br * c
    H_point[:, 1, 0] = ab * c - bb * s
    H_point[:, 1, 1] = ab * s + bb * c
    return z_hat, H_pose, H_point


def invert(pose: FloatArray, z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """World points of range-bearing observations ``z`` (m, 2) from ``pose`` (3,), with Jacobians.

    Returns ``points`` (m, 2), ``J_pose`` (m, 2, 3) w.r.t. the body-frame pose perturbation and ``J_z``
    (m, 2, 2) w.r.t. ``[range, bearing]``: what a new feature's initial value and covariance come from.
    """
    c, s = math.cos(pose[2]), math.sin(pose[2])
    cb, sb = np.cos(z[:, 1]), np.sin(z[:, 1])
    bx = z[:, 0] * cb  # body-frame point
    by = z[:, 0] * sb
    m = len(z)
    points = np.empty((m, 2))
    points[:, 0] = pose[0] + c * bx - s * by
    points[:, 1] = pose[1] + s * bx + c * by
    J_pose = np.empty((m, 2, 3))
    J_pose[:, 0, 0] = c
    J_pose[:, 0, 1] = -s
    J_pose[:, 1, 0] = s
    J_pose[:, 1, 1] = c
    J_pose[:, 0, 2] = -s * bx - c * by  # R @ (-by, bx)
    J_pose[:, 1, 2] = c * bx - s * by
    J_z = np.empty((m, 2, 2))
    J_z[:, 0, 0] = c * cb - s * sb
    J_z[:, 1, 0] = s * cb + c * sb
    J_z[:, 0, 1] = -(c * by + s * bx)  # R @ (-r sin b, r cos b)
    J_z[:, 1, 1] = -s * by + c * bx
    return points, J_pose, J_z


def compose(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    """``a * b`` of two poses as plain floats (the per-step hot path, where numpy's call overhead dominates);
    the heading is left unwrapped, as gtsam's Rot2 does not care."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def adjoint_inverse(pose: tuple[float, float, float]) -> FloatArray:
    """``Ad(pose^-1)`` (3, 3): carries a body-frame perturbation of ``T`` to one of ``T * pose``.

    ``T Exp(xi) P = (T P) Exp(Ad(P^-1) xi)``; with gtsam's ``Ad(T) = [[R, (y, -x)^T], [0, 0, 1]]``.
    """
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    ix, iy = -(c * x + s * y), s * x - c * y  # translation of pose^-1, whose rotation is -th
    return np.array([[c, s, iy], [-s, c, -ix], [0.0, 0.0, 1.0]])
