"""nearest_neighbour against a literal implementation of its rule, plus hand-made conflicts."""

from __future__ import annotations

import numpy as np
import pytest

from lmslam.association import METHODS, jcbb, nearest_neighbour, register
from lmslam.association.nearest_neighbour import greedy_assignment
from tests.association.test_jcbb import random_instance, reference_gate


def proposals(nis: np.ndarray, compatible: np.ndarray) -> np.ndarray:
    """The rule as stated: each observation proposes its nearest compatible candidate; a candidate keeps
    the nearer observation and the loser falls back to its next compatible candidate, else -1."""
    m, _ = nis.shape
    prefs = [sorted(np.flatnonzero(compatible[i]).tolist(), key=lambda j, i=i: nis[i, j]) for i in range(m)]
    holder: dict[int, int] = {}
    assignment = [-1] * m
    queue = list(range(m))
    while queue:
        i = queue.pop()
        while prefs[i]:
            j = prefs[i].pop(0)
            other = holder.get(j)
            if other is None or nis[i, j] < nis[other, j]:
                holder[j] = i
                assignment[i] = j
                if other is not None:
                    assignment[other] = -1
                    queue.append(other)
                break
    return np.array(assignment)


def test_nn_matches_the_literal_rule_on_random_scans() -> None:
    conflicts = 0
    for seed in range(300):
        rng = np.random.default_rng(1000 + seed)
        z, z_hat, C, R = random_instance(rng, max_obs=6, max_cands=5)
        confidence = float(rng.choice([0.9, 0.95, 0.99]))
        a = nearest_neighbour(z, z_hat, C, R, confidence)
        _, nis, compatible = reference_gate(z, z_hat, C, R, confidence)
        np.testing.assert_array_equal(a, proposals(nis, compatible), err_msg=f"seed {seed}")
        nearest = np.where(compatible, nis, np.inf).argmin(axis=1)
        conflicts += int(np.any((a >= 0) & (a != nearest)) or np.any((a < 0) & compatible.any(axis=1)))
    assert conflicts > 20, "too few scans exercise the conflict rule"


def test_conflict_goes_to_the_nearer_observation_and_the_loser_falls_back() -> None:
    # candidate 0 at bearing 0, candidate 1 at 0.3; unit-ish covariance in bearing
    z_hat = np.array([[5.0, 0.0], [5.0, 0.3]])
    C = np.diag([0.0, 0.01, 0.0, 0.01])
    R = np.diag([0.01, 0.01])
    z = np.array([[5.0, 0.1], [5.0, 0.05]])  # both nearest to 0; obs 1 is nearer, obs 0 falls back to 1
    np.testing.assert_array_equal(nearest_neighbour(z, z_hat, C, R), [1, 0])
    z = np.array([[5.0, -0.1], [5.0, -0.05]])  # obs 0 has no second compatible candidate
    np.testing.assert_array_equal(nearest_neighbour(z, z_hat, C, R), [-1, 0])


def test_greedy_ties_break_by_index() -> None:
    cost = np.array([[1.0, 1.0], [1.0, 1.0]])
    np.testing.assert_array_equal(greedy_assignment(cost, np.ones((2, 2), bool)), [0, 1])
    np.testing.assert_array_equal(greedy_assignment(cost, np.zeros((2, 2), bool)), [-1, -1])


@pytest.mark.parametrize(("m", "n"), [(0, 0), (0, 3), (3, 0)])
def test_empty_scans(m: int, n: int) -> None:
    a = nearest_neighbour(np.zeros((m, 2)), np.ones((n, 2)), np.eye(2 * n), np.eye(2))
    assert a.shape == (m,) and a.dtype.kind == "i" and np.all(a == -1)


def test_bad_arguments_name_themselves() -> None:
    z_hat = np.ones((3, 2))
    with pytest.raises(ValueError, match="^z "):
        nearest_neighbour(np.ones((2, 3)), z_hat, np.eye(6), np.eye(2))
    with pytest.raises(ValueError, match="^R "):
        nearest_neighbour(np.ones((2, 2)), z_hat, np.eye(6), np.eye(2)[:1])
    for confidence in (0.0, 1.0, -0.5, 2.0):
        with pytest.raises(ValueError, match="^confidence "):
            nearest_neighbour(np.ones((2, 2)), z_hat, np.eye(6), np.eye(2), confidence)


def test_methods_registry() -> None:
    assert METHODS["nn"] is nearest_neighbour and METHODS["jcbb"] is jcbb

    def nothing(z, z_hat, C, R, confidence=0.95):
        return np.full(len(z), -1)

    register("test-nothing", nothing)
    try:
        assert METHODS["test-nothing"] is nothing
        with pytest.raises(ValueError, match="already registered"):
            register("test-nothing", nearest_neighbour)
        register("test-nothing", nearest_neighbour, replace=True)
        assert METHODS["test-nothing"] is nearest_neighbour
        with pytest.raises(ValueError, match="fn"):
            register("other", 3)  # type: ignore[arg-type]
        with pytest.raises(ValueError, match="name"):
            register("", nothing)
    finally:
        METHODS.pop("test-nothing", None)


def test_the_usage_docs_method_with_a_gate_of_its_own_is_nn_at_that_confidence() -> None:
    """docs/usage.md builds NN gated at 0.99 from the public parts; it runs as written and is NN at 0.99
    whatever confidence the front end passes."""
    import re
    from pathlib import Path

    usage = (Path(__file__).parents[2] / "docs" / "usage.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", usage, re.S) if "def nn_gate_99" in b)
    scope: dict = {}
    exec(block, scope)
    rng = np.random.default_rng(7)
    differs = 0
    for _ in range(50):
        z, z_hat, C, R = random_instance(rng)
        mine = scope["nn_gate_99"](z, z_hat, C, R, confidence=0.5)
        assert np.array_equal(mine, nearest_neighbour(z, z_hat, C, R, confidence=0.99))
        differs += not np.array_equal(mine, nearest_neighbour(z, z_hat, C, R, confidence=0.5))
    assert differs > 0  # the gate it was passed is not the one it used
