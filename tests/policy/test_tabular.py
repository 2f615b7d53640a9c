import json
import pickle

import numpy as np
import pytest

from lmslam.errors import DataFormatError
from lmslam.learn.actor_critic import ActorCritic
from lmslam.learn.executors import SerialExecutor
from lmslam.policy.config import PolicyConfig
from lmslam.policy.state import StateBins
from lmslam.policy.tabular import SoftmaxPolicy, choice_sign, drop_probability
from lmslam.sim.interfaces import DecisionState

from ..learn.helpers import small_config, small_runner

BINS = StateBins(battery_edges=(50.0,), markers_edges=(2.0,), distance_edges=(2.0,))


def make_policy(seed: int = 0) -> SoftmaxPolicy:
    rng = np.random.default_rng(seed)
    q = rng.normal(-5.0, 2.0, (BINS.n_states, 2))
    q[::3] = np.nan
    q[1::7, 0] = np.nan  # one action unknown: the state is undecided
    counts = rng.integers(0, 50, q.shape)
    converged = (counts > 25) & np.isfinite(q)  # a critic tests only what it has estimated
    return SoftmaxPolicy(BINS, q, tau=0.7, prior_drop=0.3, counts=counts, converged=converged,
                         metadata={"environments": ["x"], "episodes": 12})


def with_errors(pol: SoftmaxPolicy) -> SoftmaxPolicy:
    """``pol`` with standard errors where it has estimates, as the learner records them."""
    se = np.where(np.isfinite(pol.q), 0.25, np.nan)
    return SoftmaxPolicy(pol.bins, pol.q, pol.tau, pol.prior_drop, pol.counts, pol.converged, pol.metadata,
                         q_se=se)


def test_drop_probability_is_eq6_with_an_even_prior():
    q = np.array([[-3.0, -1.0], [-1.0, -3.0], [np.nan, -1.0], [-1000.0, 0.0]])
    p = drop_probability(q, tau=2.0, prior_drop=0.5)
    expected = np.exp(-1.0 / 2) / (np.exp(-3.0 / 2) + np.exp(-1.0 / 2))
    assert p[0] == pytest.approx(expected)
    assert p[1] == pytest.approx(1 - expected)
    assert p[2] == 0.5
    assert p[3] == 1.0  # no overflow for a huge difference


def test_drop_probability_weights_the_softmax_by_the_prior():
    q = np.array([[-2.0, -2.0], [-3.0, -1.0], [np.nan, -1.0]])
    p = drop_probability(q, tau=2.0, prior_drop=0.25)
    assert p[0] == pytest.approx(0.25)  # equal Q-hats keep the prior's rate
    w_drop, w_keep = 0.25 * np.exp(-1.0 / 2), 0.75 * np.exp(-3.0 / 2)
    assert p[1] == pytest.approx(w_drop / (w_drop + w_keep))
    assert p[2] == 0.25  # undecided: the prior
    assert np.all(drop_probability(q, tau=2.0, prior_drop=0.0) == 0.0)


def test_act_draws_with_the_table_probability():
    pol = make_policy()
    state = DecisionState(battery=80.0, markers_left=3, nearest_marker_m=5.0, place=2, step=0)
    s = BINS.index(state)
    rng = np.random.default_rng(1)
    freq = np.mean([pol.act(state, rng) for _ in range(20000)])
    assert freq == pytest.approx(pol.p_drop_[s], abs=0.015)


def test_uniform_policy_is_the_prior():
    pol = SoftmaxPolicy.uniform(PolicyConfig(bins=BINS, prior_drop=0.2))
    assert np.all(pol.p_drop_ == 0.2)
    assert np.all(pol.greedy() == -1)


def test_save_load_round_trip_is_exact_and_deterministic(tmp_path):
    pol = make_policy()
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    pol.save(a)
    make_policy().save(b)
    assert a.read_bytes() == b.read_bytes()
    back = SoftmaxPolicy.load(a)
    assert np.array_equal(back.q, pol.q, equal_nan=True)
    assert np.array_equal(back.counts, pol.counts) and np.array_equal(back.converged, pol.converged)
    assert back.tau == pol.tau and back.prior_drop == pol.prior_drop and back.bins == pol.bins
    assert back.metadata == pol.metadata
    assert np.array_equal(back.p_drop_, pol.p_drop_)
    assert json.loads(a.read_text())["format"] == "lmslam.policy"


def test_pickle_round_trip():
    pol = make_policy()
    back = pickle.loads(pickle.dumps(pol))
    assert np.array_equal(back.p_drop_, pol.p_drop_)


@pytest.mark.parametrize(
    ("mutate", "why"),
    [
        (lambda d: d.update(format="something"), "not a policy file"),
        (lambda d: d.update(version=99), "version"),
        (lambda d: d.pop("q"), "missing keys: q"),
        (lambda d: d.update(q=d["q"][:-1]), "'q': expected a table of shape 60 x 2 .*, got 59 rows"),
        (lambda d: d["q"][2].append(-1.0), r"'q': expected a table of shape 60 x 2 \(a row per .* length 3"),
        (lambda d: d["counts"].pop(), "'counts': expected a table of shape 60 x 2"),
        (lambda d: d["converged"].__setitem__(2, True), "'converged': expected a table of .* row 2 is true"),
        (lambda d: d.update(q_se={}), "'q_se': expected a table of shape"),
        (lambda d: d.update(tau=-1.0), "tau"),
        (lambda d: d.update(tau=True), "tau and prior_drop must be numbers"),
        (lambda d: d["q"][0].__setitem__(0, "a"), "'q': expected a finite number or null"),
        (lambda d: d["q"][2].__setitem__(0, "1.5"), "'q': expected a finite number or null .* got \"1.5\""),
        (lambda d: d["q"][2].__setitem__(0, True), "'q': expected a finite number or null .* got true"),
        (lambda d: d["q"][0].__setitem__(0, float("inf")), "'q': expected a finite number .* got Infinity"),
        (lambda d: d["q"][2].__setitem__(0, float("nan")), "'q': expected a finite number .* NaN in row 2"),
        (lambda d: d["q"][2].__setitem__(0, 10**400), "'q': expected a finite number"),
        (lambda d: d["q_se"][2].__setitem__(1, -1.0), "'q_se': expected a finite number >= 0 .* -1.0 in"),
        (lambda d: d["q_se"][0].__setitem__(0, 0.3), "'q_se' gives a standard error for keep in row 0"),
        (lambda d: d["converged"][0].__setitem__(1, True), "'converged' is true for drop in row 0"),
        (lambda d: d["counts"][0].__setitem__(0, -3), "'counts': expected an integer >= 0 .* got -3"),
        (lambda d: d["counts"][2].__setitem__(0, 3.5), "'counts': expected an integer >= 0 .* got 3.5"),
        (lambda d: d["counts"][2].__setitem__(0, True), "'counts': expected an integer >= 0 .* got true"),
        (lambda d: d["counts"][2].__setitem__(0, 2**63), "'counts': expected an integer >= 0"),
        (lambda d: d["converged"][0].__setitem__(0, "yes"), "'converged': expected true or false"),
        (lambda d: d["bins"].update(battery_edges=[3, 1]), "bins.battery_edges"),
        (lambda d: d["bins"].update(nonsense=[1.0]), "unknown key"),
        (lambda d: d["bins"].pop("markers_edges"), "missing keys: bins.markers_edges"),
        (lambda d: d.update(bins=[[50.0], [2.0], [2.0]]), "'bins' must be a JSON object"),
        (lambda d: d.update(metadata=["x"]), "'metadata' must be a JSON object"),
        (lambda d: d.update(actions=["drop", "keep"]), "actions"),
    ],
)
def test_malformed_files_name_the_file_and_the_problem(tmp_path, mutate, why):
    path = tmp_path / "policy.json"
    with_errors(make_policy()).save(path)
    data = json.loads(path.read_text())
    mutate(data)
    path.write_text(json.dumps(data))
    with pytest.raises(DataFormatError, match=why) as err:
        SoftmaxPolicy.load(path)
    assert str(path) in str(err.value)


def test_a_folder_is_not_a_policy_file_but_one_holding_it_says_where_it_is(tmp_path):
    with pytest.raises(DataFormatError, match="a folder, not a policy file$"):
        SoftmaxPolicy.load(tmp_path)
    make_policy().save(tmp_path / "policy.json")
    with pytest.raises(DataFormatError, match=f"the learned policy in it is {tmp_path / 'policy.json'}"):
        SoftmaxPolicy.load(tmp_path)


def test_truncated_file_reports_the_line(tmp_path):
    path = tmp_path / "policy.json"
    make_policy().save(path)
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(DataFormatError, match="not valid JSON") as err:
        SoftmaxPolicy.load(path)
    assert err.value.line is not None
    with pytest.raises(DataFormatError, match="not found"):
        SoftmaxPolicy.load(tmp_path / "missing.json")
    path.write_text(text.replace('"tau": 0.7', '"tau": ' + "7" * 5000))
    with pytest.raises(DataFormatError, match="not valid JSON: Exceeds the limit"):
        SoftmaxPolicy.load(path)


def test_with_params_changes_the_temperature_and_keeps_the_table():
    from lmslam.errors import ConfigError
    from lmslam.policy import with_params

    pol = make_policy()
    cold = with_params(pol, {"tau": 0.01})
    assert isinstance(cold, SoftmaxPolicy) and cold.tau == 0.01 and cold.prior_drop == pol.prior_drop
    assert np.array_equal(cold.q, pol.q, equal_nan=True) and cold.metadata == pol.metadata
    decided = cold.greedy() >= 0
    assert np.array_equal(cold.p_drop_[decided] > 0.5, cold.greedy()[decided] == 1)  # nearly greedy
    assert np.allclose(cold.p_drop_[~decided], pol.prior_drop)
    assert pol.tau == 0.7  # a new policy, the old one unchanged
    bad = (({"beta": 1}, "policy.beta"), ({"tau": 0}, "policy.tau"), ({"tau": "hot"}, "policy"))
    for changes, key in bad:
        with pytest.raises(ConfigError, match=key):
            with_params(pol, changes)


def test_resolved_is_the_two_sided_test_of_the_q_difference():
    q = np.array([[-2.0, -1.0], [-2.0, -1.9], [np.nan, -1.0], [-1.0, -3.0]])
    se = np.array([[0.3, 0.4], [0.3, 0.4], [np.nan, 0.1], [np.nan, 0.1]])
    bins = StateBins(battery_edges=(), markers_edges=(), distance_edges=())  # 5 places x 4 distances
    full_q, full_se = np.full((bins.n_states, 2), np.nan), np.full((bins.n_states, 2), np.nan)
    full_q[:4], full_se[:4] = q, se
    pol = SoftmaxPolicy(bins, full_q, q_se=full_se)
    # 1.0 > 1.96 * 0.5 = 0.98: resolved; 0.1 is not; one Q or one error unknown: not
    assert pol.resolved(0.05)[:4].tolist() == [True, False, False, False]
    assert not pol.resolved(0.01)[0]  # 2.576 * 0.5 > 1.0
    rows = pol.rows(0.05)
    assert [r["resolved"] for r in rows] == [True, False, False, False]
    assert rows[0]["se_drop"] == 0.4 and rows[2]["q_keep"] is None and rows[2]["se_keep"] is None
    assert not any(r["resolved"] for r in SoftmaxPolicy(bins, full_q).rows())  # no errors: unknown
    assert all(r["resolved"] is None for r in SoftmaxPolicy(bins, full_q).rows())
    assert pol.evidence(0.05) == (1, 3)  # states 0, 1 and 3 have both Q-hats; state 0 is resolved
    assert SoftmaxPolicy(bins, full_q).evidence() == (None, 3)


def test_standard_errors_round_trip_and_old_files_load_without_them(tmp_path):
    pol = make_policy()
    se = np.where(np.isfinite(pol.q), 0.25, np.nan)
    with_errors(pol).save(tmp_path / "a.json")
    back = SoftmaxPolicy.load(tmp_path / "a.json")
    assert np.array_equal(back.q_se, se, equal_nan=True)
    assert np.array_equal(back.with_params({"tau": 0.1}).q_se, se, equal_nan=True)
    pol.save(tmp_path / "old.json")  # a file without them, as written before they were recorded
    assert "q_se" not in json.loads((tmp_path / "old.json").read_text())
    assert SoftmaxPolicy.load(tmp_path / "old.json").q_se is None
    assert "q_se" not in pol.to_json()  # so such a file's identity (and its runs' fingerprints) is unchanged


LEARNED = [{}, {"improvement": "accumulate"}, {"critic": "paired"}, {"episodes": 250}]


@pytest.mark.parametrize("changes", LEARNED)
def test_every_learned_policy_loads_back_as_it_was(tmp_path, changes):
    """What the learner writes passes the checks: NaN rows, a paired critic's zero keep column and error, a
    run stopped before its critic converged."""
    policy = ActorCritic(small_config(**changes), small_runner()).run(SerialExecutor(), batch=32)
    path = policy.save(tmp_path / "policy.json")
    back = SoftmaxPolicy.load(path)
    assert back.q_se is not None and np.isnan(back.q).any() and (back.greedy() >= 0).any()
    assert np.array_equal(back.q, policy.q, equal_nan=True) and np.array_equal(back.counts, policy.counts)
    assert np.array_equal(back.q_se, policy.q_se, equal_nan=True)
    assert back.save(tmp_path / "again.json").read_bytes() == path.read_bytes()


def test_make_policy_loads_a_policy_file(tmp_path):
    from lmslam.policy import make_policy as by_name

    path = tmp_path / "policy.json"
    learned = make_policy()  # this module's helper: a learned table
    learned.save(path)
    loaded = by_name(str(path))
    assert isinstance(loaded, SoftmaxPolicy) and np.array_equal(loaded.q, learned.q, equal_nan=True)
    with pytest.raises(DataFormatError, match="policy file not found"):
        by_name(str(tmp_path / "other.json"))


def test_choice_sign_is_two_sided_and_signed():
    # edges at alpha = 0.05: 1.96 * 0.5 = 0.98 (one-sided it would be 1.645 * 0.5 = 0.82)
    q = np.array([[-2.0, -1.0], [-1.0, -2.0], [-2.0, -1.1], [-1.1, -2.0], [-1.0, -1.0]])
    se = np.full(q.shape, np.sqrt(0.125))  # sqrt(0.125 + 0.125) = 0.5
    assert choice_sign(q, se, 0.05).tolist() == [1, -1, 0, 0, 0]
    bins = StateBins(battery_edges=(), markers_edges=(), distance_edges=())
    full_q, full_se = np.full((bins.n_states, 2), np.nan), np.full((bins.n_states, 2), np.nan)
    full_q[:5], full_se[:5] = q, se
    pol = SoftmaxPolicy(bins, full_q, q_se=full_se)
    assert pol.resolved(0.05)[:5].tolist() == [True, True, False, False, False]  # keep, significantly, too
    assert pol.evidence(0.05) == (2, 5)


def test_greedy_keeps_on_equal_q_hats():
    bins = StateBins(battery_edges=(), markers_edges=(), distance_edges=())
    q = np.full((bins.n_states, 2), np.nan)
    q[:3] = [[-1.0, -1.0], [-2.0, -1.0], [-1.0, -2.0]]
    assert SoftmaxPolicy(bins, q).greedy()[:4].tolist() == [0, 1, 0, -1]


def test_drop_probability_of_a_certain_prior_and_of_undecided_states_is_the_prior_exactly():
    q = np.array([[-3.0, -1.0], [np.nan, -1.0], [-1.0, np.nan]])
    assert np.all(drop_probability(q, tau=2.0, prior_drop=1.0) == 1.0)
    p = drop_probability(q, tau=2.0, prior_drop=0.035)  # the default prior, which the logistic does not
    assert p[1] == 0.035 and p[2] == 0.035  # give back to the last bit


def test_rows_call_a_state_converged_only_when_both_actions_are():
    bins = StateBins(battery_edges=(), markers_edges=(), distance_edges=())
    q = np.full((bins.n_states, 2), np.nan)
    q[:2] = [[-1.0, -2.0], [-1.0, -2.0]]
    converged = np.zeros(q.shape, dtype=bool)
    converged[0] = [True, False]
    converged[1] = [True, True]
    rows = SoftmaxPolicy(bins, q, converged=converged).rows()
    assert [r["converged"] for r in rows] == [False, True]
