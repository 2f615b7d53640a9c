"""Data-association errors: the paper's E (Eq. 8-9) and a merge-sensitive companion.

E counts, for every true feature, how many distinct estimated features its observations went to, minus
one. It measures *splits* (one true feature mapped to several estimates). A *merge* (several true features
mapped to one estimate) leaves every N(m*) = 1 and so adds nothing to E unless it also splits a feature;
:func:`wrong_associations` is the diagnostic that sees merges; :func:`association_error_parts` says
where E came from (a revisit not recognised, or a match to another feature's estimate).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _pairs(true_ids: ArrayLike, est_ids: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Validated (true, est) id pairs of the observations that were associated (est >= 0) and that stem
    from a known feature (true >= 0; negative true ids mark clutter, which Eq. 8 does not count)."""
    t = np.asarray(true_ids)
    e = np.asarray(est_ids)
    if t.shape != e.shape or t.ndim != 1:
        raise ValueError(f"true_ids and est_ids must be 1-D of equal length, got {t.shape} and {e.shape}")
    if t.size and not (np.issubdtype(t.dtype, np.integer) and np.issubdtype(e.dtype, np.integer)):
        raise ValueError(f"ids must be integers, got {t.dtype} and {e.dtype}")
    keep = (e >= 0) & (t >= 0)
    return t[keep].astype(np.int64), e[keep].astype(np.int64)


def association_error(true_ids: ArrayLike, est_ids: ArrayLike) -> int:
    """E of Eq. 9: sum over true features of (number of distinct estimates it was associated with - 1).

    ``true_ids[k]`` / ``est_ids[k]`` are the true and estimated feature of observation k; ``est_ids == -1``
    (not associated) is ignored, so a true feature never associated contributes 0, not -1.
    """
    t, e = _pairs(true_ids, est_ids)
    if t.size == 0:
        return 0
    distinct = np.unique(np.stack([t, e], axis=1), axis=0)
    return int(len(distinct) - len(np.unique(distinct[:, 0])))


def wrong_associations(true_ids: ArrayLike, est_ids: ArrayLike) -> int:
    """Associated observations whose estimated feature's majority true id is not their own.

    Each estimate is credited to the true feature most of its observations stem from; the rest of its
    observations count as wrong. Ties do not change the count, so it is well defined. Unlike E it grows
    with merges.
    """
    t, e = _pairs(true_ids, est_ids)
    if t.size == 0:
        return 0
    pairs, counts = np.unique(np.stack([e, t], axis=1), axis=0, return_counts=True)
    # pairs are sorted by estimate: the largest count within each estimate's run is its majority
    starts = np.flatnonzero(np.r_[True, pairs[1:, 0] != pairs[:-1, 0]])
    return int(t.size - np.maximum.reduceat(counts, starts).sum())


def association_error_parts(true_ids: ArrayLike, est_ids: ArrayLike) -> tuple[int, int]:
    """E split by cause, ``(unrecognised, mismatched)``, summing to E; the observations in time order.

    Every estimate a true feature's observations went to after the first one counts once, as in E. It is
    *unrecognised* when that feature's own observation created it (the feature was seen again and taken for
    a new one: the prediction had drifted out of the gate) and *mismatched* when another feature created it
    (the observation was paired with the wrong feature). Markers can cure the first kind only by keeping the
    pose from drifting between visits, so the split says what a deployment can fix.
    """
    t, e = _pairs(true_ids, est_ids)
    if t.size == 0:
        return 0, 0
    all_t, all_e = np.asarray(true_ids), np.asarray(est_ids)
    associated = all_e >= 0  # clutter included: an estimate clutter created is no feature's own
    estimates, created_at = np.unique(all_e[associated], return_index=True)
    creator = all_t[associated][created_at]  # the true id of each estimate's first observation
    pairs, first = np.unique(np.stack([t, e], axis=1), axis=0, return_index=True)
    order = np.lexsort((first, pairs[:, 0]))  # by true feature, then by when the pairing first occurred
    pairs = pairs[order]
    later = np.r_[False, pairs[1:, 0] == pairs[:-1, 0]]  # not the first estimate of its true feature
    own = creator[np.searchsorted(estimates, pairs[:, 1])] == pairs[:, 0]
    return int(np.sum(later & own)), int(np.sum(later & ~own))


def association_error_steps(true_ids: ArrayLike, est_ids: ArrayLike) -> NDArray[np.int64]:
    """E made observation by observation, in time order: (n,) with 1 where the observation first paired its
    true feature with an estimate other than that feature's first one (the moment E grows), 0 elsewhere;
    the sum is E. What a decision at some instant can change is the part of E after it: the return a
    learner may credit it with without the noise of what came before (``LearnConfig.returns``)."""
    t = np.asarray(true_ids)
    e = np.asarray(est_ids)
    steps = np.zeros(t.shape, dtype=np.int64)
    kept_t, kept_e = _pairs(t, e)  # validates
    if kept_t.size == 0:
        return steps
    where = np.flatnonzero((e >= 0) & (t >= 0))
    pairs, first = np.unique(np.stack([kept_t, kept_e], axis=1), axis=0, return_index=True)
    order = np.lexsort((first, pairs[:, 0]))  # by true feature, then by when the pairing first occurred
    later = np.r_[False, pairs[order][1:, 0] == pairs[order][:-1, 0]]
    steps[where[first[order][later]]] = 1
    return steps


def association_error_after(true_ids: ArrayLike, est_ids: ArrayLike, seen: ArrayLike) -> NDArray[np.float64]:
    """The part of E made after each instant, an instant given by how many observations (in time order)
    had been seen by then: what a decision at that instant can still change (`association_error_steps`)."""
    made = np.r_[0, np.cumsum(association_error_steps(true_ids, est_ids))]
    return (made[-1] - made[np.asarray(seen, dtype=np.int64)]).astype(float)


class ErrorTally:
    """E of everything added so far, kept up to date as observations arrive (O(1) per observation): what a
    reward during an episode needs, where ``association_error`` would recount the whole history each time.
    After any sequence of ``add`` calls, ``E`` equals ``association_error`` of their concatenation."""

    def __init__(self) -> None:
        self.E = 0
        self._pairs: set[tuple[int, int]] = set()
        self._features: set[int] = set()

    def add(self, true_ids: ArrayLike, est_ids: ArrayLike) -> int:
        """Count the next observations in (their true and estimated ids); returns E so far."""
        t, e = _pairs(true_ids, est_ids)
        for pair in zip(t.tolist(), e.tolist(), strict=True):
            if pair not in self._pairs:
                self._pairs.add(pair)
                if pair[0] in self._features:  # a further estimate of a feature already mapped: E grows
                    self.E += 1
                else:
                    self._features.add(pair[0])
        return self.E
