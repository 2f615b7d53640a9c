"""The front end's local map: an EKF over the newest pose and the landmarks near it, between iSAM2 queries.

Why: asking iSAM2 for estimates and a joint marginal at every scan costs milliseconds (the back-substitution
and the Bayes-tree shortcuts of old landmarks), far more than the association itself. The local map is
initialised from one ``jointMarginalCovariance`` call over the newest committed pose and the landmarks near
it; afterwards every odometry step and every scan's pairings update it as the pending factors would update
that marginal (linear-Gaussian conditioning: the factors only involve local variables), until the front
end commits the pending factors and re-initialises it (a *reset*).

Robocentric, because a world-frame EKF is not honest here. Its landmark Jacobians hold the estimated global
heading, which every update moves, so the scans seem to observe the robot's global heading and position,
which no local measurement can: the known inconsistency of EKF SLAM. With the true associations on the
Manhattan world (``lmslam consistency manhattan --runs 10 --association gt``), a world-frame EKF rebuilt
every 50 scans left 31.8 % of the poses beyond chi2_3(0.999), with a median NEES of 6.23 (chi2_3's: 2.37);
this one leaves 4.4 % (2.12). So the state here is the robot's
global pose and the landmarks *in the robot's frame*, re-expressed in the new frame at each move. A
measurement is then a function of one landmark alone, linearised where the robot sees it. The global pose
is only ever changed through what it shares with the landmarks.

Conventions are those of `lmslam.slam.jacobians`: the pose is perturbed in its body frame (right), points
additively. Slots index the landmarks in state order; ``keys[slot]`` is the gtsam key. `pose`, `xy` and
`point_cov` are in the world frame, `pose_cov` in the pose's body frame (as gtsam's Pose2 marginals).
"""

from __future__ import annotations

import math

import gtsam
import numpy as np
from numpy.typing import NDArray

from lmslam.geometry import wrap_angle
from lmslam.slam.jacobians import compose, invert, predict

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]
Pose = tuple[float, float, float]

_ORIGIN = np.zeros(3)


class LocalMap:
    """Mean and covariance of (global pose, landmarks in the robot's frame); grows by augmentation, never
    shrinks."""

    def __init__(self, pose: Pose, cov: FloatArray) -> None:
        self.reset(pose, cov, [], np.empty((0, 2)))

    def reset(self, pose: Pose, cov: FloatArray, keys: list[int], xy: FloatArray) -> None:
        """Start from a joint marginal ``cov`` over [pose, keys...] (3 + 2n square), means pose, xy."""
        n = len(keys)
        self._predicted: tuple[FloatArray, FloatArray] | None = None  # see `predict_all`
        self.pose = pose
        self.drift = 0.0  # the pose corrections of the updates since the reset, summed (largest component)
        self.keys = list(keys)
        self.slot = {k: s for s, k in enumerate(self.keys)}
        cap = max(8, 2 * n)
        self._l = np.empty((cap, 2))
        self._P = np.empty((3 + 2 * cap, 3 + 2 * cap))
        world = np.asarray(xy, dtype=float).reshape(n, 2)
        local = self._l[:n] = _to_body(pose, world)
        # the state as a linear function of [pose, world points], J = [[I, 0], [B, K]]: l = R^T (w - t) moves
        # with the pose (B, two rows per point) and with its own point (K: R^T on each)
        cov = np.asarray(cov, dtype=float)
        B = _body_point_jacobian(local).reshape(2 * n, 3)
        KSwp = _rotate_rows(cov[3:, :3], pose[2], n)  # K Sigma_wp
        Plp = B @ cov[:3, :3] + KSwp
        KSww = _rotate_rows(cov[3:, 3:], pose[2], n)
        KSwwK = _rotate_rows(KSww.T, pose[2], n)  # K Sigma_ww K^T (symmetric)
        BSpwK = B @ KSwp.T
        P = self._P
        P[:3, :3] = cov[:3, :3]
        P[3 : 3 + 2 * n, :3] = Plp
        P[:3, 3 : 3 + 2 * n] = Plp.T
        P[3 : 3 + 2 * n, 3 : 3 + 2 * n] = B @ cov[:3, :3] @ B.T + BSpwK + BSpwK.T + KSwwK

    @property
    def n(self) -> int:
        return len(self.keys)

    @property
    def P(self) -> FloatArray:
        """The (3 + 2n) square covariance of the state (a view)."""
        d = 3 + 2 * self.n
        return self._P[:d, :d]

    @property
    def pose_cov(self) -> FloatArray:
        """(3, 3) covariance of `pose` in its body frame (a view)."""
        return self._P[:3, :3]

    @property
    def xy(self) -> FloatArray:
        """(n, 2) landmark means in the world frame (a new array)."""
        p = self.pose
        rot = _rotation(p[2])
        out: FloatArray = self._l[: self.n] @ rot.T + np.array(p[:2])
        return out

    def point_cov(self, slots: IntArray | None = None) -> FloatArray:
        """(k, 2, 2) world-frame marginal covariance blocks of the landmarks ``slots`` (default: all)."""
        if slots is None:
            slots = np.arange(self.n)
        rot = _rotation(self.pose[2])
        local = self._l[slots]
        # w = t + R l: d w = R [I | (-ly, lx)] d pose + R d l
        Jp = np.zeros((len(slots), 2, 3))
        Jp[:, :, :2] = rot
        Jp[:, :, 2] = np.column_stack([-local[:, 1], local[:, 0]]) @ rot.T
        P = self.P
        rows = _rows(slots)
        Ppl = P[:3, rows].reshape(3, -1, 2).transpose(1, 0, 2)  # (k, 3, 2)
        cross = Jp @ Ppl @ rot.T
        out: FloatArray = Jp @ P[:3, :3] @ Jp.transpose(0, 2, 1) + cross + cross.transpose(0, 2, 1)
        out += rot @ _diagonal_blocks(P[np.ix_(rows, rows)], len(slots)) @ rot.T
        return out

    # --- motion -------------------------------------------------------------------------------------------
    def move(self, U: Pose, A: FloatArray, Q: FloatArray) -> None:
        """Apply composed odometry ``U`` with ``A = Ad(U^-1)`` and noise ``Q`` (in the new body frame):
        T' = T U Exp(n) carries the pose error through A and every landmark into the new frame, l' =
        Exp(-n) U^-1 l, so the noise enters pose and landmarks alike."""
        n, d = self.n, 3 + 2 * self.n
        self.pose = compose(self.pose, U)
        self._predicted = None
        local = _to_body(U, self._l[:n])
        self._l[:n] = local
        P = self.P
        # F = diag(A, R_U^T, ..., R_U^T), rows then columns; then G Q G^T with G = [I; d l'/d n ...]
        P[:3, :] = A @ P[:3, :]
        P[:, :3] = P[:, :3] @ A.T
        P[3:, :] = _rotate_rows(P[3:, :], U[2], n)
        P[:, 3:] = _rotate_rows(P[:, 3:].T, U[2], n).T
        G = np.empty((d, 3))
        G[:3] = np.eye(3)
        G[3:] = _body_point_jacobian(local).reshape(2 * n, 3)
        P += G @ Q @ G.T

    # --- measurements -------------------------------------------------------------------------------------
    def predict_all(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """For every landmark: predicted ``z_hat`` (n, 2), the Jacobian (n, 2, 2) of its measurement w.r.t.
        the landmark (the whole state dependence: the robot is at the origin of the landmarks' frame) and
        the diagonal blocks C_jj (n, 2, 2) of H P H^T (no measurement noise)."""
        n = self.n
        z_hat, _, H = predict(_ORIGIN, self._l[:n])
        # kept for `update`, which follows with the same means (predict is elementwise per landmark)
        self._predicted = (z_hat, H)
        C = H @ _diagonal_blocks(self.P[3:, 3:], n) @ H.transpose(0, 2, 1)
        return z_hat, H, C

    def innovation_cov(self, slots: IntArray, H: FloatArray) -> FloatArray:
        """The joint (2k, 2k) H P H^T of measurements of ``slots`` with Jacobians ``H`` (k, 2, 2)."""
        Hb = block_diag(H)
        rows = _rows(slots)
        out: FloatArray = Hb @ self.P[np.ix_(rows, rows)] @ Hb.T
        return out

    def update(self, slots: IntArray, z: FloatArray, R: FloatArray) -> None:
        """EKF update with observations ``z`` (k, 2) of ``slots`` (k,), noise ``R`` (k, 2, 2)."""
        k = len(slots)
        if k == 0:
            return
        if self._predicted is not None:  # nothing moved since `predict_all`: the same numbers, rows slots
            z_hat, H = (a[slots] for a in self._predicted)
        else:
            z_hat, _, H = predict(_ORIGIN, self._l[slots])
        self._predicted = None
        Hb = block_diag(H)
        rows = _rows(slots)
        nu = (z - z_hat).reshape(-1)
        nu[1::2] = wrap_angle(nu[1::2])
        P = self.P
        PHt = P[:, rows] @ Hb.T
        S = Hb @ PHt[rows]
        S += block_diag(R)
        K = PHt @ np.linalg.inv(S)
        delta = K @ nu
        self.drift += float(np.abs(delta[:3]).max())
        # the pose in the chart its covariance lives in; the landmarks follow the corrected pose's frame
        moved = gtsam.Pose2(*self.pose).retract(delta[:3])
        self.pose = (moved.x(), moved.y(), moved.theta())
        self._l[: self.n] += delta[3:].reshape(-1, 2)
        P -= K @ PHt.T
        P += P.T
        P *= 0.5

    def augment(self, key: int, z: FloatArray, R: FloatArray) -> FloatArray:
        """Add landmark ``key`` first seen as ``z`` (2,) with noise ``R`` (2, 2); returns its world position.
        In the robot's frame it depends on the measurement alone."""
        self._predicted = None
        n, d = self.n, 3 + 2 * self.n
        if n == len(self._l):
            self._grow()
        point, _, Jz = invert(_ORIGIN, z[None])  # seen from the robot, at the origin of its own frame
        P = self._P
        P[d : d + 2, :d] = 0.0
        P[:d, d : d + 2] = 0.0
        P[d : d + 2, d : d + 2] = Jz[0] @ R @ Jz[0].T
        self._l[n] = point[0]
        self.slot[key] = n
        self.keys.append(key)
        return self.xy[n]

    def _grow(self) -> None:
        n, d = self.n, 3 + 2 * self.n
        cap = 2 * len(self._l)
        local = np.empty((cap, 2))
        local[:n] = self._l[:n]
        P = np.empty((3 + 2 * cap, 3 + 2 * cap))
        P[:d, :d] = self._P[:d, :d]
        self._l, self._P = local, P


def _rotation(theta: float) -> FloatArray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _to_body(pose: Pose, points: FloatArray) -> FloatArray:
    """``points`` (n, 2) seen from ``pose``: R^T (p - t). `lmslam.geometry.inverse_transform_points` in one
    matrix product, per move on the hot path; the two differ in the last bits, and revision 3's numbers are
    this one's."""
    out: FloatArray = (points - np.array(pose[:2])) @ _rotation(pose[2])
    return out


def _rotate_rows(M: FloatArray, theta: float, n: int) -> FloatArray:
    """R(theta)^T applied to each pair of rows of ``M`` (2n, m): points re-expressed in a frame turned by
    theta."""
    out: FloatArray = (_rotation(theta).T @ M.reshape(n, 2, M.shape[1])).reshape(M.shape)
    return out


def _body_point_jacobian(local: FloatArray) -> FloatArray:
    """(n, 2, 3): how points seen from a pose move with its body-frame perturbation [v, omega]: [-I | (ly,
    -lx)]."""
    n = len(local)
    J = np.zeros((n, 2, 3))
    J[:, 0, 0] = J[:, 1, 1] = -1.0
    J[:, 0, 2] = local[:, 1]
    J[:, 1, 2] = -local[:, 0]
    return J


def _rows(slots: IntArray) -> IntArray:
    """State rows of the landmarks ``slots``, two each."""
    return (3 + 2 * np.asarray(slots)[:, None] + np.arange(2)).reshape(-1)


def _diagonal_blocks(P: FloatArray, n: int) -> FloatArray:
    """(n, 2, 2) diagonal blocks of a (2n, 2n) matrix."""
    return P.reshape(n, 2, n, 2)[np.arange(n), :, np.arange(n), :]


def block_diag(blocks: FloatArray) -> FloatArray:
    """(2k, 2k) block-diagonal matrix of ``blocks`` (k, 2, 2)."""
    k = len(blocks)
    out = np.zeros((k, 2, k, 2))
    out[np.arange(k), :, np.arange(k), :] = blocks
    return out.reshape(2 * k, 2 * k)
