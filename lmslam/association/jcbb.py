"""Joint compatibility branch and bound (Neira and Tardos 2001).

NN judges each pairing alone, so a shared pose error can make every observation pick the wrong neighbour.
JCBB instead looks for the largest set of pairings whose stacked innovation is plausible *jointly*, using
the full correlation C of the predicted measurements.

Search. Observations with no individually compatible candidate are left out; the rest are ordered by how
few candidates they have (then by their best NIS), so unambiguous pairings come first and make the
conditional gates of the ambiguous ones tight. Each level tries the observation's free candidates in
ascending joint NIS, then leaving it unpaired. A subtree is cut when it cannot beat the best hypothesis so
far: its pairing bound (current pairings plus the remaining observations that still have a free candidate,
capped by the number of such candidates) is below the best count, or equal with a joint NIS that is already
no smaller (joint NIS never decreases when a pairing is added), or its NIS exceeds chi2_{2u} of the largest
count u it could still reach. The last cut is exact, not the classic "prune when not jointly compatible":
the chi2 gate widens with k, so an incompatible hypothesis can have a compatible extension.

Incremental NIS. For a hypothesis H the node keeps Linv, the inverse of the Cholesky factor of
S_H = C_HH + blockdiag(R, ..., R), and y = Linv nu_H, so NIS(H) = |y|^2. Adding candidate j to observation
i needs W = Linv C_Hj, the Schur complement S_jj + R - W^T W and the conditional innovation nu_ij - W^T y:
one matrix product for all candidates of a node, and a 2-row update of Linv for each child.

Budget. The search is exponential in the worst case: m observations all inside each other's gates have
more than m! hypotheses, and the cuts above help little when every pairing is as plausible as every other (16
such observations ran for minutes). ``max_nodes`` caps the hypotheses visited; a search that reaches it
stops, returns the best hypothesis found so far (jointly compatible, but perhaps not the largest) and says so
with an `LmslamWarning`. The simulated scans are far below the default `MAX_NODES` (see there).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from lmslam.association.gating import (
    FloatArray,
    Gate,
    IntArray,
    NotACovariance,
    check_inputs,
    individual_compatibility,
    joint_thresholds,
)
from lmslam.errors import LmslamWarning

#: The default node budget of `jcbb`: hypotheses visited before the search stops with the best so far (about
#: a second at some 10 us a node). Default episodes with association "jcbb" visit at most 17 nodes in a scan
#: on ``manhattan`` (never, always and equidistant, 20 seeds each: 9525 searches of up to 4 observations) and
#: at most 18 on fr079-a, fr101, intel-a, office-7 and manhattan-24 (5 seeds each), so only a dense data set
#: of one's own reaches it: 12 observations all inside each other's gates needed 316 871 nodes, 16 more than
#: 2 minutes' worth.
MAX_NODES = 100_000


class _OutOfNodes(Exception):
    """The search reached its node budget (caught in `_BranchAndBound.run`)."""


class _BranchAndBound:
    """Depth-first search state of one scan; levels index observations in search order."""

    def __init__(
        self, gate: Gate, C: FloatArray, order: IntArray, thresholds: tuple[float, ...], max_nodes: float
    ) -> None:
        n = C.shape[0] // 2
        levels = len(order)
        self.C = C
        self.S = gate.S
        self.nu = gate.nu[order]
        self.thresholds = thresholds
        self.candidates = [np.flatnonzero(gate.compatible[i]).tolist() for i in order]
        self.bits = [sum(1 << j for j in cands) for cands in self.candidates]
        self.cols = np.arange(2 * n).reshape(n, 2)
        # DFS buffers: rows [0, 2k) hold the current hypothesis; a child only writes rows 2k, 2k + 1
        self.Linv = np.zeros((2 * levels, 2 * levels))
        self.y = np.zeros(2 * levels)
        self.rows = np.zeros(2 * levels, dtype=int)
        self.pairs = [-1] * levels
        self.best_pairs = [-1] * levels
        self.best_k = 0
        self.best_nis = 0.0
        self.max_nodes = max_nodes
        self.nodes = 0  # hypotheses visited
        self.exhausted = False  # the search stopped at max_nodes

    def run(self) -> list[int]:
        try:
            self._visit(0, 0, 0.0, (1 << self.C.shape[0] // 2) - 1)
        except _OutOfNodes:
            self.exhausted = True
        return self.best_pairs

    def _bound(self, level: int, free: int) -> int:
        """Most pairings the levels from `level` on can add with the free candidates (bit set)."""
        count, union = 0, 0
        for bits in self.bits[level:]:
            bits &= free
            if bits:
                count += 1
                union |= bits
        return min(count, union.bit_count())

    def _visit(self, level: int, k: int, nis: float, free: int) -> None:
        self.nodes += 1
        if self.nodes > self.max_nodes:
            raise _OutOfNodes
        thresholds = self.thresholds
        if (k > self.best_k or (k == self.best_k and nis < self.best_nis)) and nis <= thresholds[k]:
            self.best_k, self.best_nis, self.best_pairs = k, nis, self.pairs.copy()
        reach = k + self._bound(level, free)
        if (
            reach == k
            or reach < self.best_k
            or (reach == self.best_k and nis >= self.best_nis)
            or nis > thresholds[reach]
        ):
            return
        while not self.bits[level] & free:  # such levels can only be left unpaired; reach > k: one follows
            level += 1
        self._pair(level, k, nis, free, [j for j in self.candidates[level] if free >> j & 1], reach)
        self._visit(level + 1, k, nis, free)

    def _pair(self, level: int, k: int, nis: float, free: int, cands: list[int], reach: int) -> None:
        """Children that pair observation `level` with each free candidate, in ascending joint NIS."""
        c = np.array(cands)
        k2 = 2 * k
        if k == 0:
            S = self.S[c]
            r = self.nu[level, c]
        else:
            Linv = self.Linv[:k2, :k2]
            cols = self.cols[c].ravel()
            W = Linv @ self.C[self.rows[:k2, None], cols[None, :]]
            Wt = W.T.reshape(len(cands), 2, k2)
            S = self.S[c] - Wt @ Wt.transpose(0, 2, 1)
            r = self.nu[level, c] - Wt @ self.y[:k2]
        # the 2x2 algebra per candidate is cheaper in Python floats than in numpy calls on tiny arrays
        children = []
        for q, (((s00, s01), (s10, s11)), (r0, r1)) in enumerate(zip(S.tolist(), r.tolist(), strict=True)):
            det = s00 * s11 - s01 * s10
            if not (s00 > 0.0 and det > 0.0):
                raise NotACovariance("C must be positive semi-definite (a Schur complement of C + R is not)")
            # Cholesky [[a, 0], [b, d]] of the Schur complement; whitened conditional innovation (e0, e1)
            a = math.sqrt(s00)
            b = s10 / a
            d = math.sqrt(det) / a
            e0 = r0 / a
            e1 = (r1 - b * e0) / d
            children.append((nis + e0 * e0 + e1 * e1, q, a, b, d, e0, e1))
        children.sort()
        threshold = self.thresholds[reach]
        for child_nis, q, a, b, d, e0, e1 in children:
            # children reach at most `reach` pairings; later candidates have larger NIS
            if child_nis > threshold or reach < self.best_k:
                break
            if reach == self.best_k and child_nis >= self.best_nis:
                break
            Minv = np.array([[1.0 / a, 0.0], [-b / (a * d), 1.0 / d]])
            if k:
                self.Linv[k2 : k2 + 2, :k2] = -Minv @ (Wt[q] @ Linv)
            self.Linv[k2 : k2 + 2, k2 : k2 + 2] = Minv
            self.y[k2] = e0
            self.y[k2 + 1] = e1
            j = cands[q]
            self.rows[k2] = 2 * j
            self.rows[k2 + 1] = 2 * j + 1
            self.pairs[level] = j
            self._visit(level + 1, k + 1, child_nis, free & ~(1 << j))
        self.pairs[level] = -1


def jcbb(
    z: object,
    z_hat: object,
    C: object,
    R: object,
    confidence: float = 0.95,
    *,
    max_nodes: int | None = MAX_NODES,
) -> IntArray:
    """Largest jointly compatible one-to-one association; ties go to the smallest joint NIS.

    Arguments as `nearest_neighbour`. A hypothesis pairs k observations, each individually compatible, and
    is jointly compatible when nu_H^T (C_HH + blockdiag(R, ..., R))^-1 nu_H <= chi2_{2k}(confidence).
    Returns a (m,) int array: a[i] = candidate index or -1.

    ``max_nodes`` (keyword only; None: no limit) caps the hypotheses the search visits, as JCBB is
    exponential in the worst case (many observations inside each other's gates). A search that reaches it
    returns the best hypothesis found so far, jointly compatible but perhaps not the largest, with one
    `LmslamWarning` naming the budget; below it the answer is the exact one. For the SLAM front end, another
    budget is a method of one's own: ``register("jcbb-big", functools.partial(jcbb, max_nodes=10**7))``.
    """
    if max_nodes is not None and (
        isinstance(max_nodes, bool) or not isinstance(max_nodes, int | np.integer) or max_nodes < 1
    ):
        raise ValueError(f"max_nodes must be an integer >= 1 or None, got {max_nodes!r}")
    z_arr, z_hat_arr, C_arr, R_arr, conf = check_inputs(z, z_hat, C, R, confidence)
    assignment = np.full(len(z_arr), -1, dtype=int)
    if assignment.size == 0 or len(z_hat_arr) == 0:
        return assignment
    gate = individual_compatibility(z_arr, z_hat_arr, C_arr, R_arr, conf)
    n_compatible = gate.compatible.sum(axis=1)
    observations = np.flatnonzero(n_compatible)
    if observations.size == 0:
        return assignment
    best_nis = np.where(gate.compatible, gate.nis, np.inf).min(axis=1)
    observations = observations[np.lexsort((best_nis[observations], n_compatible[observations]))]
    budget = math.inf if max_nodes is None else int(max_nodes)
    search = _BranchAndBound(gate, C_arr, observations, joint_thresholds(observations.size, conf), budget)
    assignment[observations] = search.run()
    if search.exhausted:
        warnings.warn(f"jcbb stopped at its node budget (max_nodes={max_nodes}) and returns the best "
                      f"association found so far, which may pair fewer observations than the largest jointly "
                      f"compatible one; pass a larger max_nodes, or None for no limit", LmslamWarning,
                      stacklevel=2)  # fmt: skip
    return assignment
