"""jcbb against exhaustive enumeration of every one-to-one partial assignment, plus hand-made cases."""

from __future__ import annotations

import functools
import itertools
import math
import warnings

import numpy as np
import pytest
from scipy.stats import chi2

from lmslam import association
from lmslam.association import jcbb, nearest_neighbour
from lmslam.association.gating import NotACovariance
from lmslam.association.jcbb import MAX_NODES
from lmslam.errors import LmslamWarning


def random_instance(
    rng: np.random.Generator, max_obs: int = 5, max_cands: int = 6
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A small scan built like the SLAM front end builds one: C = J P J^T + landmark terms.

    A large pose covariance P makes all predicted measurements strongly correlated; half the scans look
    backwards so bearings straddle +-pi; some observations are clutter placed next to a candidate.
    """
    n = int(rng.integers(1, max_cands + 1))
    behind = rng.random() < 0.5
    bearing = np.pi + rng.normal(0.0, 0.35, n) if behind else rng.uniform(-np.pi, np.pi, n)
    ranges = rng.uniform(1.0, 6.0, n)
    c, s = np.cos(bearing), np.sin(bearing)
    J = np.zeros((2 * n, 3))
    J[0::2] = np.stack([-c, -s, np.zeros(n)], axis=1)
    J[1::2] = np.stack([s / ranges, -c / ranges, -np.ones(n)], axis=1)
    A = rng.normal(size=(3, 3)) * np.array([0.3, 0.3, 0.12]) * rng.uniform(0.3, 1.5)
    P = A @ A.T
    C = J @ P @ J.T
    for j in range(n):
        H = np.array([[c[j], s[j]], [-s[j] / ranges[j], c[j] / ranges[j]]])
        L = rng.normal(size=(2, 2)) * 0.05
        C[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] += H @ (L @ L.T + 1e-4 * np.eye(2)) @ H.T
    R = np.diag([rng.uniform(0.02, 0.15) ** 2, rng.uniform(0.01, 0.06) ** 2])
    z_hat = np.stack([ranges, np.mod(bearing + np.pi, 2 * np.pi) - np.pi], axis=1)

    error = np.linalg.cholesky(C + 1e-12 * np.eye(2 * n)) @ rng.normal(size=2 * n)
    seen = rng.permutation(n)[: int(rng.integers(0, min(n, max_obs) + 1))]
    z = [z_hat[j] + error[2 * j : 2 * j + 2] + np.sqrt(np.diag(R)) * rng.normal(size=2) for j in seen]
    for _ in range(int(rng.integers(0, max_obs - len(seen) + 1))):
        j = int(rng.integers(n))
        spread = np.sqrt(np.diag(C[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] + R))
        z.append(z_hat[j] + rng.uniform(-2.5, 2.5, 2) * spread)
    z_arr = np.array(z, dtype=float).reshape(-1, 2)[rng.permutation(len(z))]
    z_arr[:, 1] = np.mod(z_arr[:, 1] + np.pi, 2 * np.pi) - np.pi
    return z_arr, z_hat, C, R


def reference_gate(z, z_hat, C, R, confidence):
    """Innovations and individual NIS by explicit inverses, independent of lmslam's gating."""
    m, n = len(z), len(z_hat)
    nu = np.zeros((m, n, 2))
    nis = np.zeros((m, n))
    for i in range(m):
        for j in range(n):
            d = z[i] - z_hat[j]
            d[1] = math.atan2(math.sin(d[1]), math.cos(d[1]))
            nu[i, j] = d
            nis[i, j] = d @ np.linalg.inv(C[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] + R) @ d
    return nu, nis, nis <= chi2.ppf(confidence, 2)


def joint_nis(nu, C, R, assignment):
    """nu_H^T (C_HH + blockdiag(R)) ^-1 nu_H of one assignment; (k, nis)."""
    obs = [i for i, j in enumerate(assignment) if j >= 0]
    if not obs:
        return 0, 0.0
    rows = np.array([[2 * assignment[i], 2 * assignment[i] + 1] for i in obs]).ravel()
    v = np.concatenate([nu[i, assignment[i]] for i in obs])
    S = C[np.ix_(rows, rows)] + np.kron(np.eye(len(obs)), R)
    return len(obs), float(v @ np.linalg.solve(S, v))


def brute_force(z, z_hat, C, R, confidence):
    """Largest count and its smallest joint NIS over all valid hypotheses (batched by size)."""
    nu, _, compatible = reference_gate(z, z_hat, C, R, confidence)
    options = [[-1] + np.flatnonzero(row).tolist() for row in compatible]
    by_size: dict[int, list[tuple[int, ...]]] = {}
    for a in itertools.product(*options):
        paired = [j for j in a if j >= 0]
        if len(set(paired)) == len(paired):
            by_size.setdefault(len(paired), []).append(a)
    for k in sorted(by_size, reverse=True):
        if k == 0:
            return 0, 0.0
        hyps = np.array(by_size[k])
        obs = np.array([np.flatnonzero(h >= 0) for h in hyps])  # (N, k)
        cands = np.take_along_axis(hyps, obs, axis=1)
        v = nu[obs, cands].reshape(len(hyps), 2 * k)
        rows = np.stack([2 * cands, 2 * cands + 1], axis=2).reshape(len(hyps), 2 * k)
        S = C[rows[:, :, None], rows[:, None, :]] + np.kron(np.eye(k), R)
        nis = np.einsum("hi,hi->h", v, np.linalg.solve(S, v[..., None])[..., 0])
        ok = nis <= chi2.ppf(confidence, 2 * k)
        if ok.any():
            return k, float(nis[ok].min())
    return 0, 0.0


def check_valid(a, z, z_hat, C, R, confidence):
    """a is one-to-one, individually and jointly compatible; returns its (k, nis)."""
    nu, _, compatible = reference_gate(z, z_hat, C, R, confidence)
    assert a.shape == (len(z),) and a.dtype.kind == "i"
    paired = a[a >= 0]
    assert len(set(paired.tolist())) == len(paired)
    assert all(compatible[i, j] for i, j in enumerate(a) if j >= 0)
    k, nis = joint_nis(nu, C, R, a)
    assert nis <= chi2.ppf(confidence, 2 * k) + 1e-9 if k else nis == 0.0
    return k, nis


SEEDS = range(400)


def test_jcbb_matches_exhaustive_enumeration() -> None:
    disagree = beats_valid_nn = 0
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        z, z_hat, C, R = random_instance(rng)
        confidence = float(rng.choice([0.9, 0.95, 0.99]))
        a = jcbb(z, z_hat, C, R, confidence)
        k, nis = check_valid(a, z, z_hat, C, R, confidence)
        best_k, best_nis = brute_force(z, z_hat, C, R, confidence)
        assert k == best_k, f"seed {seed}: {k} pairings, brute force {best_k}"
        assert nis == pytest.approx(best_nis, rel=1e-9, abs=1e-9), f"seed {seed}"

        nn = nearest_neighbour(z, z_hat, C, R, confidence)
        if not np.array_equal(nn, a):
            disagree += 1
            nu, _, _ = reference_gate(z, z_hat, C, R, confidence)
            nn_k, nn_nis = joint_nis(nu, C, R, nn)
            if nn_nis <= chi2.ppf(confidence, 2 * nn_k):  # NN's answer is itself a valid hypothesis
                assert nn_k < k or (nn_k == k and nn_nis >= nis - 1e-9), f"seed {seed}"
                beats_valid_nn += 1
    assert disagree >= 0.1 * len(SEEDS), f"only {disagree} of {len(SEEDS)} instances separate NN from JCBB"
    assert beats_valid_nn > 0, "no instance where JCBB improves on a jointly compatible NN answer"


def shifted_row(shift: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Five landmarks 0.2 rad apart straddling +-pi, heading uncertainty 0.15 rad, true heading error."""
    bearing = np.pi + np.array([-0.4, -0.2, 0.0, 0.2, 0.4])
    z_hat = np.stack([np.full(5, 5.0), np.mod(bearing + np.pi, 2 * np.pi) - np.pi], axis=1)
    J = np.zeros((10, 3))
    J[1::2, 2] = -1.0
    C = J @ np.diag([0.0, 0.0, 0.15**2]) @ J.T + 1e-6 * np.eye(10)
    R = np.diag([0.05**2, 0.005**2])
    z = z_hat.copy()
    z[:, 1] = np.mod(z[:, 1] - shift + np.pi, 2 * np.pi) - np.pi
    return z, z_hat, C, R


def test_shared_heading_error_fools_nn_not_jcbb() -> None:
    z, z_hat, C, R = shifted_row(0.12)
    truth = np.arange(5)
    nn = nearest_neighbour(z, z_hat, C, R)
    assert np.count_nonzero(nn == truth) <= 1  # each observation is nearer to its neighbour's prediction
    np.testing.assert_array_equal(jcbb(z, z_hat, C, R), truth)


def test_equal_counts_go_to_smallest_joint_nis() -> None:
    # one observation between two candidates: both single pairings are valid, the nearer one wins
    z_hat = np.array([[5.0, 0.0], [5.0, 0.1]])
    C = 0.01 * np.eye(4)
    R = 0.01 * np.eye(2)
    np.testing.assert_array_equal(jcbb(np.array([[5.0, 0.04]]), z_hat, C, R), [0])
    np.testing.assert_array_equal(jcbb(np.array([[5.0, 0.06]]), z_hat, C, R), [1])


def test_far_observations_stay_unpaired() -> None:
    z, z_hat, C, R = shifted_row(0.0)
    z = np.vstack([z, [[20.0, 0.0]]])
    a = jcbb(z, z_hat, C, R)
    np.testing.assert_array_equal(a, [0, 1, 2, 3, 4, -1])


@pytest.mark.parametrize(("m", "n"), [(0, 0), (0, 3), (3, 0)])
def test_empty_scans(m: int, n: int) -> None:
    a = jcbb(np.zeros((m, 2)), np.ones((n, 2)), np.eye(2 * n), np.eye(2))
    assert a.shape == (m,) and a.dtype.kind == "i" and np.all(a == -1)


def test_bad_arguments_name_themselves() -> None:
    z, z_hat, C, R = shifted_row(0.0)
    with pytest.raises(ValueError, match="C"):
        jcbb(z, z_hat, C[:8, :8], R)
    with pytest.raises(ValueError, match="z_hat"):
        jcbb(z, z_hat[:, :1], C, R)
    with pytest.raises(ValueError, match="confidence"):
        jcbb(z, z_hat, C, R, confidence=1.0)


def test_indefinite_C_is_reported() -> None:
    # each 2x2 block is fine, but the pair is not a covariance: the joint test must say so
    z_hat = np.array([[5.0, 0.0], [5.0, 1.0]])
    C = np.eye(4)
    C[0, 2] = C[2, 0] = C[1, 3] = C[3, 1] = 3.0
    with pytest.raises(ValueError, match="C"):
        jcbb(z_hat.copy(), z_hat, C, 0.01 * np.eye(2))


def test_indefinite_schur_complement_with_positive_diagonal_is_reported() -> None:
    # blocks C_00, C_11 are fine and the ranges are uncorrelated, but the bearings' correlation 3 > 1 makes
    # the Schur complement of the second pairing diag(1.01, 1.01 - 9 / 1.01): s00 > 0, det < 0
    z_hat = np.array([[5.0, 0.0], [5.0, 1.0]])
    C = np.eye(4)
    C[1, 3] = C[3, 1] = 3.0
    with pytest.raises(NotACovariance, match="^C"):
        jcbb(z_hat.copy(), z_hat, C, 0.01 * np.eye(2))


def dense_instance(n: int, sizes: tuple[int, ...] = (8, 12, 16)) -> tuple[np.ndarray, ...]:
    """n observations and n candidates, all inside each other's gates: JCBB's exponential worst case. The
    instances of a user's trial: drawn one after the other for ``sizes``, the one of size n."""
    rng = np.random.default_rng(1)
    for size in sizes:
        z_hat = np.column_stack([rng.uniform(3.0, 3.5, size), rng.uniform(-0.1, 0.1, size)])
        z = np.column_stack([rng.uniform(3.0, 3.5, size), rng.uniform(-0.1, 0.1, size)])
        if size == n:
            break
    return z, z_hat, 0.05 * np.eye(2 * n), np.diag([0.01, 1e-3])


def test_the_default_node_budget_stops_a_dense_scan_with_the_best_hypothesis_so_far() -> None:
    # these 12 mutually ambiguous observations need 316 871 nodes (3 s); 16 ran for minutes before the budget
    z, z_hat, C, R = dense_instance(12)
    with pytest.warns(LmslamWarning, match=f"node budget \\(max_nodes={MAX_NODES}\\)") as caught:
        a = jcbb(z, z_hat, C, R)
    assert len(caught) == 1  # said once, not once per node
    k, _ = check_valid(a, z, z_hat, C, R, 0.95)
    assert k == 12  # the best so far here is a full one
    z, z_hat, C, R = dense_instance(16)
    with pytest.warns(LmslamWarning, match="max_nodes=500"):
        a = jcbb(z, z_hat, C, R, max_nodes=500)
    check_valid(a, z, z_hat, C, R, 0.95)


def test_more_nodes_never_give_a_worse_hypothesis() -> None:
    z, z_hat, C, R = dense_instance(8)  # the whole search visits 4355 nodes
    found = []
    for budget in (1, 10, 100, 1000, 4354, 4355, None):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            a = jcbb(z, z_hat, C, R, max_nodes=budget)
        k, nis = check_valid(a, z, z_hat, C, R, 0.95)
        found.append((-k, nis))
        assert bool(caught) == (budget is not None and budget < 4355), budget
    assert found == sorted(found, reverse=True)


def test_below_its_node_budget_jcbb_is_exact_and_silent() -> None:
    """The budget changes nothing where the search stays below it: the same answer as without one."""
    for seed in range(100):
        rng = np.random.default_rng(seed)
        z, z_hat, C, R = random_instance(rng)
        with warnings.catch_warnings():
            warnings.simplefilter("error", LmslamWarning)
            a = jcbb(z, z_hat, C, R, max_nodes=MAX_NODES)
        np.testing.assert_array_equal(a, jcbb(z, z_hat, C, R, max_nodes=None))
        np.testing.assert_array_equal(a, jcbb(z, z_hat, C, R))


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "10"])
def test_a_bad_node_budget_is_refused(bad: object) -> None:
    z, z_hat, C, R = shifted_row(0.0)
    with pytest.raises(ValueError, match="max_nodes must be an integer >= 1 or None"):
        jcbb(z, z_hat, C, R, max_nodes=bad)  # type: ignore[arg-type]


def test_another_budget_is_a_method_of_ones_own_with_the_same_contract() -> None:
    method = functools.partial(jcbb, max_nodes=10**7)
    association.register("jcbb-test-budget", method)
    try:
        assert association.method("jcbb-test-budget") is method
        z, z_hat, C, R = shifted_row(0.12)
        np.testing.assert_array_equal(method(z, z_hat, C, R, 0.95), jcbb(z, z_hat, C, R, 0.95))
    finally:
        del association.METHODS["jcbb-test-budget"]
