"""The front end's local map: an EKF over the newest pose and the landmarks near it, between iSAM2 queries.

Why: asking iSAM2 for estimates and a joint marginal at every scan costs milliseconds (the back-substitution
and the Bayes-tree shortcuts of old landmarks), far more than the association itself. The local map is
initialised from one ``jointMarginalCovariance`` call over the newest committed pose and the landmarks near
it; afterwards every odometry step and every scan's pairings update it exactly as the pending factors would
update that marginal (linear-Gaussian conditioning: the factors only involve local variables), until the
front end commits the pending factors and re-initialises it (a *reset*). Exact only for linear models: the
EKF keeps each scan's linearisation while its estimates move, and grows over-confident with the number of
scans since the reset (`SlamConfig.local_map_scans` says by how much).

Conventions are those of `lmslam.slam.jacobians`: the pose block is a body-frame (right) perturbation, point
blocks are world-frame. Slots index the landmarks in state order; ``keys[slot]`` is the gtsam key.
"""

from __future__ import annotations

import gtsam
import numpy as np
from numpy.typing import NDArray

from lmslam.geometry import wrap_angle
from lmslam.slam.jacobians import compose, invert, predict

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]
Pose = tuple[float, float, float]


class LocalMap:
    """Mean and covariance of (newest pose, local landmarks); grows by augmentation, never shrinks."""

    def __init__(self, pose: Pose, cov: FloatArray) -> None:
        self.reset(pose, cov, [], np.empty((0, 2)))

    def reset(self, pose: Pose, cov: FloatArray, keys: list[int], xy: FloatArray) -> None:
        """Start from a joint marginal ``cov`` over [pose, keys...] (3 + 2n square) , means pose, xy."""
        n = len(keys)
        self._predicted: tuple[FloatArray, FloatArray, FloatArray] | None = None  # see `predict_all`
        self.pose = pose
        self.drift = 0.0  # the pose corrections of the updates since the reset, summed (largest component)
        self.keys = list(keys)
        self.slot = {k: s for s, k in enumerate(self.keys)}
        cap = max(8, 2 * n)
        self._xy = np.empty((cap, 2))
        self._xy[:n] = xy
        self._P = np.empty((3 + 2 * cap, 3 + 2 * cap))
        self._P[: 3 + 2 * n, : 3 + 2 * n] = cov

    @property
    def n(self) -> int:
        return len(self.keys)

    @property
    def xy(self) -> FloatArray:
        """(n, 2) landmark means (a view)."""
        return self._xy[: self.n]

    @property
    def P(self) -> FloatArray:
        """The (3 + 2n) square covariance (a view)."""
        d = 3 + 2 * self.n
        return self._P[:d, :d]

    def point_cov(self) -> FloatArray:
        """(n, 2, 2) marginal covariance blocks of the landmarks."""
        n = self.n
        return self.P[3:, 3:].reshape(n, 2, n, 2)[np.arange(n), :, np.arange(n), :]

    # --- motion -------------------------------------------------------------------------------------------
    def move(self, U: Pose, A: FloatArray, Q: FloatArray) -> None:
        """Apply composed odometry ``U`` with ``A = Ad(U^-1)`` and noise ``Q`` (in the new body frame)."""
        self.pose = compose(self.pose, U)
        self._predicted = None
        P = self.P
        P[:3, :] = A @ P[:3, :]
        P[:, :3] = P[:, :3] @ A.T
        P[:3, :3] += Q

    # --- measurements -------------------------------------------------------------------------------------
    def predict_all(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """For every landmark: predicted ``z_hat`` (n, 2), Jacobians (n, 2, 3), (n, 2, 2) and the diagonal
        blocks C_jj (n, 2, 2) of H P H^T (no measurement noise)."""
        n = self.n
        z_hat, Hp, Hl = predict(np.array(self.pose), self.xy)
        # kept for `update`, which follows with the same pose and means (predict is elementwise per landmark)
        self._predicted = (z_hat, Hp, Hl)
        P = self.P
        Ppp = P[:3, :3]
        Ppl = P[:3, 3:].reshape(3, n, 2).transpose(1, 0, 2)  # (n, 3, 2)
        cross = Hp @ Ppl @ Hl.transpose(0, 2, 1)
        C = Hp @ Ppp @ Hp.transpose(0, 2, 1) + cross + cross.transpose(0, 2, 1)
        C += Hl @ self.point_cov() @ Hl.transpose(0, 2, 1)
        return z_hat, Hp, Hl, C

    def jacobian(self, slots: IntArray, Hp: FloatArray, Hl: FloatArray) -> FloatArray:
        """The stacked (2k, 3 + 2n) Jacobian of measurements of ``slots`` (Hp, Hl for those slots)."""
        k = len(slots)
        H = np.zeros((2 * k, 3 + 2 * self.n))
        H[:, :3] = Hp.reshape(2 * k, 3)
        for r, s in enumerate(slots.tolist()):
            H[2 * r : 2 * r + 2, 3 + 2 * s : 5 + 2 * s] = Hl[r]
        return H

    def update(self, slots: IntArray, z: FloatArray, R: FloatArray) -> None:
        """EKF update with observations ``z`` (k, 2) of ``slots`` (k,), noise ``R`` (k, 2, 2)."""
        k = len(slots)
        if k == 0:
            return
        if self._predicted is not None:  # nothing moved since `predict_all`: the same numbers, rows slots
            z_hat, Hp, Hl = (a[slots] for a in self._predicted)
        else:
            z_hat, Hp, Hl = predict(np.array(self.pose), self.xy[slots])
        self._predicted = None
        H = self.jacobian(slots, Hp, Hl)
        nu = (z - z_hat).reshape(-1)
        nu[1::2] = wrap_angle(nu[1::2])
        P = self.P
        PHt = P @ H.T
        S = H @ PHt
        S += block_diag(R)
        K = PHt @ np.linalg.inv(S)
        delta = K @ nu
        self.drift += float(np.abs(delta[:3]).max())
        moved = gtsam.Pose2(*self.pose).retract(delta[:3])  # the chart the covariance lives in
        self.pose = (moved.x(), moved.y(), moved.theta())
        self._xy[: self.n] += delta[3:].reshape(-1, 2)
        P -= K @ PHt.T
        P += P.T
        P *= 0.5

    def augment(self, key: int, z: FloatArray, R: FloatArray) -> FloatArray:
        """Add landmark ``key`` first seen as ``z`` (2,) with noise ``R`` (2, 2); returns its position."""
        pts, Jp, Jz = invert(np.array(self.pose), z[None])
        self._predicted = None
        n, d = self.n, 3 + 2 * self.n
        if n == len(self._xy):
            self._grow()
        P = self._P
        row = Jp[0] @ P[:3, :d]  # (2, d)
        P[d : d + 2, :d] = row
        P[:d, d : d + 2] = row.T
        P[d : d + 2, d : d + 2] = Jp[0] @ P[:3, :3] @ Jp[0].T + Jz[0] @ R @ Jz[0].T
        self._xy[n] = pts[0]
        self.slot[key] = n
        self.keys.append(key)
        return pts[0]

    def _grow(self) -> None:
        n, d = self.n, 3 + 2 * self.n
        cap = 2 * len(self._xy)
        xy = np.empty((cap, 2))
        xy[:n] = self._xy[:n]
        P = np.empty((3 + 2 * cap, 3 + 2 * cap))
        P[:d, :d] = self._P[:d, :d]
        self._xy, self._P = xy, P


def block_diag(blocks: FloatArray) -> FloatArray:
    """(2k, 2k) block-diagonal matrix of ``blocks`` (k, 2, 2)."""
    k = len(blocks)
    out = np.zeros((k, 2, k, 2))
    out[np.arange(k), :, np.arange(k), :] = blocks
    return out.reshape(2 * k, 2 * k)
