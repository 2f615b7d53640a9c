import numpy as np
import pytest

from lmslam.plots.policy import plot_policies, policy_grid, resolved_grid
from lmslam.policy.state import StateBins
from lmslam.policy.tabular import SoftmaxPolicy
from lmslam.sim.interfaces import DecisionState
from lmslam.world.types import Place

BINS = StateBins(battery_edges=(50.0,), markers_edges=(3.0,), distance_edges=(2.0,))


def idx(battery: float, markers: int, dist: float, place: int) -> int:
    return BINS.index(DecisionState(battery, markers, dist, place, 0))


def test_cells_average_over_battery_and_markers_weighted_by_visits():
    q = np.full((BINS.n_states, 2), np.nan)
    counts = np.zeros((BINS.n_states, 2), dtype=int)
    converged = np.zeros((BINS.n_states, 2), dtype=bool)
    a, b = idx(80, 4, 1.0, Place.CORRIDOR), idx(20, 1, 1.0, Place.CORRIDOR)  # same cell, two states
    q[a], q[b] = [0.0, 5.0], [0.0, -5.0]
    counts[a], counts[b] = [30, 10], [5, 5]
    converged[a] = converged[b] = True
    c, d = idx(80, 4, np.inf, Place.JUNCTION), idx(20, 4, np.inf, Place.JUNCTION)
    q[c], counts[c], converged[c] = [0.0, 0.0], [3, 3], [True, True]
    q[d], counts[d], converged[d] = [0.0, 9.0], [50, 50], [True, False]  # one action not converged
    policy = SoftmaxPolicy(BINS, q, tau=1.0, prior_drop=0.2, counts=counts, converged=converged)
    cell, ok = policy_grid(policy)
    prior = 0.2 / 0.8  # odds of the prior that weights the softmax
    pa, pb = 1 / (1 + np.exp(-5.0) / prior), 1 / (1 + np.exp(5.0) / prior)
    corridor, junction = Place.CORRIDOR + 1, Place.JUNCTION + 1
    assert cell[0, corridor] == pytest.approx((40 * pa + 10 * pb) / 50)
    assert ok[0, corridor]
    assert cell[2, junction] == pytest.approx(0.2)  # "none deployed" row: only the converged state counts
    assert ok[2, junction]
    assert cell[1, corridor] == pytest.approx(0.2) and not ok[1, corridor]  # the prior, hatched


def test_plot_writes_a_png(tmp_path):
    policy = SoftmaxPolicy(BINS)
    out = plot_policies([policy, policy], tmp_path / "fig4.png", ["2 m", "1 m"])
    assert out.stat().st_size > 1000


def test_a_cell_is_resolved_when_one_of_its_states_is():
    q = np.full((BINS.n_states, 2), np.nan)
    se = np.full((BINS.n_states, 2), np.nan)
    a, b = idx(80, 4, 1.0, Place.CORRIDOR), idx(20, 1, 1.0, Place.CORRIDOR)  # same cell
    c = idx(80, 4, np.inf, Place.JUNCTION)
    q[a], se[a] = [0.0, 2.0], [0.5, 0.5]  # 2 > 1.96 * 0.71: resolved
    q[b], se[b] = [0.0, 0.1], [0.5, 0.5]
    q[c], se[c] = [0.0, 1.0], [0.5, 0.5]  # 1 < 1.39: not
    grid = resolved_grid(SoftmaxPolicy(BINS, q, q_se=se))
    assert grid[0, Place.CORRIDOR + 1] and grid.sum() == 1
    assert not resolved_grid(SoftmaxPolicy(BINS, q)).any()  # a file without standard errors: none
