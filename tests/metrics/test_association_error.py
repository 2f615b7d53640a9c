"""E (Eq. 8-9), its parts and wrong_associations: hand-made cases (split, merge, mixed) and brute force."""

from collections import Counter, defaultdict

import numpy as np
import pytest

from lmslam.metrics import (
    ErrorTally,
    association_error,
    association_error_after,
    association_error_parts,
    association_error_steps,
    wrong_associations,
)


def _brute_e(true_ids: list[int], est_ids: list[int]) -> int:
    """Eq. 8-9 literally: N(m*) = |{m_j : exists t with c*_t = m* and c_t = m_j}|, E = sum (N - 1)."""
    seen: dict[int, set[int]] = defaultdict(set)
    for t, e in zip(true_ids, est_ids, strict=True):
        if e >= 0 and t >= 0:
            seen[t].add(e)
    return sum(len(s) - 1 for s in seen.values())


def _brute_wrong(true_ids: list[int], est_ids: list[int]) -> int:
    members: dict[int, list[int]] = defaultdict(list)
    for t, e in zip(true_ids, est_ids, strict=True):
        if e >= 0 and t >= 0:
            members[e].append(t)
    wrong = 0
    for ts in members.values():
        majority = Counter(ts).most_common(1)[0][0]
        wrong += sum(t != majority for t in ts)
    return wrong


def test_correct_associations_give_zero_whatever_the_labels() -> None:
    true = [1, 1, 2, 2, 3, 1]
    est = [10, 10, 4, 4, 0, 10]
    assert association_error(true, est) == 0
    assert wrong_associations(true, est) == 0


def test_split_counts_extra_estimates() -> None:
    # true feature 1 went to three estimates, feature 2 to one: E = (3 - 1) + (1 - 1)
    true, est = [1, 1, 1, 1, 2], [10, 11, 12, 10, 13]
    assert association_error(true, est) == 2
    assert wrong_associations(true, est) == 0  # every estimate is pure: splits are not 'wrong' here


def test_merge_alone_does_not_raise_e() -> None:
    # Eq. 8 counts estimates per true feature: two true features sharing one estimate keep N = 1 each
    true, est = [1, 1, 2, 2, 2], [10, 10, 10, 10, 10]
    assert association_error(true, est) == 0
    assert wrong_associations(true, est) == 2  # the diagnostic that sees merges


def test_mixed_split_merge_and_unassociated() -> None:
    true = [1, 1, 2, 2, 3, 3]
    est = [10, 11, 11, 11, -1, -1]
    # 1 -> {10, 11}: 1; 2 -> {11}: 0; 3 never associated: 0, not -1
    assert association_error(true, est) == 1
    # estimate 11 holds {1, 2, 2}: majority 2, one wrong
    assert wrong_associations(true, est) == 1


def test_unassociated_clutter_and_empty_inputs() -> None:
    assert association_error([1, 2], [-1, -1]) == 0
    assert association_error([-1, -1, 1], [3, 4, 5]) == 0  # clutter (true id -1) has no N(m*)
    assert association_error([], []) == 0 and wrong_associations(np.array([]), np.array([])) == 0


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="equal length"):
        association_error([1, 2], [1])
    with pytest.raises(ValueError, match="integers"):
        association_error([1.0, 2.0], [1.0, 2.0])


def _brute_parts(true_ids: list[int], est_ids: list[int]) -> tuple[int, int]:
    """Walk the observations in time order: a new estimate for a feature that already has one is
    unrecognised when that very observation created it, mismatched otherwise."""
    creator: dict[int, int] = {}
    seen: dict[int, set[int]] = defaultdict(set)
    unrecognised = mismatched = 0
    for t, e in zip(true_ids, est_ids, strict=True):
        if e < 0:
            continue
        creator.setdefault(e, t)
        if t < 0 or e in seen[t]:
            continue
        if seen[t]:
            if creator[e] == t:
                unrecognised += 1
            else:
                mismatched += 1
        seen[t].add(e)
    return unrecognised, mismatched


def test_parts_of_e_hand_made() -> None:
    # feature 1 seen again and taken for new (estimate 11, created by its own observation): unrecognised;
    # feature 2 then paired with 11, feature 1's duplicate: mismatched; 3 created 12 alone: no error
    true, est = [1, 2, 1, 2, 3], [10, 20, 11, 11, 12]
    assert association_error_parts(true, est) == (1, 1)
    assert association_error(true, est) == 2
    # an estimate clutter created is no feature's own: pairing with it is a mismatch
    assert association_error_parts([-1, 4, 4], [30, 31, 30]) == (0, 1)
    assert association_error_parts([], []) == (0, 0)


def test_against_brute_force_on_random_instances() -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        m = int(rng.integers(0, 40))
        true = rng.integers(-1, 8, m)
        est = rng.integers(-1, 10, m)
        e = association_error(true, est)
        assert e == _brute_e(true.tolist(), est.tolist())
        assert wrong_associations(true, est) == _brute_wrong(true.tolist(), est.tolist())
        parts = association_error_parts(true, est)
        assert parts == _brute_parts(true.tolist(), est.tolist()) and sum(parts) == e
        steps = association_error_steps(true, est)
        assert steps.tolist() == _brute_steps(true.tolist(), est.tolist()) and steps.sum() == e
        seen = rng.integers(0, m + 1, 3)  # E still to come after the first `seen` observations
        after = association_error_after(true, est, seen)
        assert after.tolist() == [e - sum(_brute_steps(true[:k].tolist(), est[:k].tolist())) for k in seen]
        perm = rng.permutation(m)  # order of observations does not matter to E (it does to its parts)
        assert association_error(true[perm], est[perm]) == e


def _brute_steps(true: list[int], est: list[int]) -> list[int]:
    """E as it grows: walk the observations in order; one more estimate for a true feature is one more E."""
    seen: dict[int, set[int]] = defaultdict(set)
    out = []
    for t, e in zip(true, est, strict=True):
        grew = t >= 0 and e >= 0 and e not in seen[t] and bool(seen[t])
        if t >= 0 and e >= 0:
            seen[t].add(e)
        out.append(int(grew))
    return out


def test_steps_of_e_hand_made() -> None:
    # feature 1's second estimate (11) appears at observation 2, feature 2's second (11) at 3; the
    # repeat of a pairing (observation 5) and clutter or unassociated observations add nothing
    true, est = [1, 2, 1, 2, 3, 1, -1, 2], [10, 20, 11, 11, 12, 11, 10, -1]
    assert association_error_steps(true, est).tolist() == [0, 0, 1, 1, 0, 0, 0, 0]
    assert association_error_steps([], []).tolist() == []


def test_tally_follows_e_of_the_prefix_chunk_by_chunk() -> None:
    rng = np.random.default_rng(11)
    for _ in range(100):
        m = int(rng.integers(0, 60))
        true, est = rng.integers(-1, 8, m), rng.integers(-1, 10, m)
        cuts = np.sort(rng.integers(0, m + 1, int(rng.integers(0, 6))))
        tally = ErrorTally()
        for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, m], strict=True):
            assert tally.add(true[lo:hi], est[lo:hi]) == association_error(true[:hi], est[:hi])
        assert tally.E == _brute_e(true.tolist(), est.tolist())
    with pytest.raises(ValueError, match="equal length"):
        ErrorTally().add([1, 2], [1])


def test_two_dimensional_ids_are_rejected() -> None:
    # the ids of one observation sequence are 1-D; a (1, k) array is a caller's mistake, not k observations
    with pytest.raises(ValueError, match="1-D"):
        association_error([[1, 1, 2]], [[10, 11, 12]])
