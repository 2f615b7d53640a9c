"""lmslam.stats against scipy and hand-made cases."""

import math

import numpy as np
import pytest
from scipy import stats as sps

from lmslam import stats


def test_mean_ci_matches_the_t_interval_by_hand() -> None:
    x = [1.0, 2.0, 3.0, 4.0]
    ci = stats.mean_ci(x)
    # mean 2.5, s = sqrt(5/3), t_{3, 0.975} = 3.182446305...
    half = 3.182446305284263 * math.sqrt(5.0 / 3.0) / 2.0
    assert ci.mean == pytest.approx(2.5)
    assert ci.half == pytest.approx(half, rel=1e-9)
    assert (ci.low, ci.high) == pytest.approx((2.5 - half, 2.5 + half))
    assert ci.n == 4


def test_mean_ci_matches_scipy_interval_and_leaves_out_nan() -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(5.0, 2.0, 37)
    lo, hi = sps.t.interval(0.9, len(x) - 1, loc=x.mean(), scale=sps.sem(x))
    ci = stats.mean_ci(np.concatenate([x, [np.nan, np.inf]]), confidence=0.9)
    assert ci.n == 37
    assert (ci.low, ci.high) == pytest.approx((lo, hi), rel=1e-12)


def test_mean_ci_small_samples() -> None:
    assert stats.mean_ci([]).n == 0 and math.isnan(stats.mean_ci([]).mean)
    one = stats.mean_ci([4.0])
    assert one.mean == 4.0 and math.isnan(one.half)
    with pytest.raises(ValueError):
        stats.mean_ci([1.0, 2.0], confidence=1.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_welch_matches_scipy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = rng.normal(3.0, 1.0, 20), rng.normal(3.8, 3.0, 45)
    ours = stats.welch_ttest(a, b)
    ref = sps.ttest_ind(a, b, equal_var=False)
    assert ours.statistic == pytest.approx(ref.statistic, rel=1e-12)
    assert ours.p_value == pytest.approx(ref.pvalue, rel=1e-9)
    assert ours.mean_diff == pytest.approx(a.mean() - b.mean())


def test_welch_degrees_of_freedom_by_hand() -> None:
    a, b = np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0, 6.0, 8.0])
    va, vb = 1.0 / 3, (20.0 / 3) / 4
    df = (va + vb) ** 2 / (va**2 / 2 + vb**2 / 3)
    assert stats.welch_ttest(a, b).df == pytest.approx(df)


def test_paired_matches_scipy_and_drops_incomplete_pairs() -> None:
    rng = np.random.default_rng(7)
    base = rng.normal(10, 4, 30)
    a, b = base + rng.normal(0, 0.5, 30), base + 0.4 + rng.normal(0, 0.5, 30)
    ref = sps.ttest_rel(a, b)
    res = stats.paired_ttest(a, b)
    assert res.p_value == pytest.approx(ref.pvalue, rel=1e-9)
    # the paired test sees the small shift the unpaired one cannot separate from the spread of base
    assert res.p_value < stats.welch_ttest(a, b).p_value
    a2, b2 = np.append(a, np.nan), np.append(b, 1.0)
    assert stats.paired_ttest(a2, b2).n_a == 30
    with pytest.raises(ValueError):
        stats.paired_ttest([1.0, 2.0], [1.0])


def test_degenerate_samples() -> None:
    same = stats.welch_ttest([2.0, 2.0, 2.0], [2.0, 2.0])
    assert same.p_value == 1.0 and same.statistic == 0.0
    diff = stats.welch_ttest([1.0, 1.0], [3.0, 3.0, 3.0])
    assert diff.p_value == 0.0 and diff.statistic == -math.inf
    assert math.isnan(stats.welch_ttest([1.0], [1.0, 2.0]).p_value)
    assert stats.paired_ttest([1.0, 2.0, 3.0], [0.0, 1.0, 2.0]).p_value == 0.0


def test_ratio_and_formatting() -> None:
    assert stats.ratio(3.01, 16.29) == pytest.approx(0.18477, rel=1e-4)
    assert math.isnan(stats.ratio(1.0, 0.0)) and math.isnan(stats.ratio(math.nan, 1.0))
    assert stats.format_ci(stats.mean_ci([1.0, 2.0, 3.0, 4.0])) == "2.50 ± 2.05"
    assert stats.format_ci(stats.mean_ci([])) == "–"
    assert stats.format_ci(stats.mean_ci([5.0]), 1) == "5.0"
    assert [stats.format_p(p) for p in (1e-5, 0.0123, 0.43, math.nan)] == ["<0.001", "0.012", "0.43", "–"]


@pytest.mark.parametrize("n", [5, 10, 100])
def test_a_sample_at_the_significance_threshold_has_p_alpha(n: int) -> None:
    rng = np.random.default_rng(n)
    a = rng.normal(3.0, 2.0, n)
    edge = stats.significance_threshold(float(a.mean()), float(a.std(ddof=1)), n)
    b = a - (a.mean() - edge)  # same size and spread, mean at the threshold
    assert stats.welch_ttest(b, a).p_value == pytest.approx(0.05, rel=1e-6)
    assert stats.welch_ttest(b - 1e-3, a).p_value < 0.05 < stats.welch_ttest(b + 1e-3, a).p_value
    assert math.isnan(stats.significance_threshold(1.0, 1.0, 1))


@pytest.mark.parametrize(("effect", "pairs"), [(0.2, 199), (0.5, 34), (0.8, 15)])
def test_paired_runs_needed_matches_the_power_tables(effect: float, pairs: int) -> None:
    # the two-sided paired t-test at 0.05 and 80 % power needs these pairs for these effect sizes (G*Power)
    assert stats.paired_runs_needed(effect * 2.5, 2.5) == pairs
    assert stats.paired_runs_needed(-effect, 1.0) == pairs  # the sign does not matter
    assert stats.paired_power(effect, pairs) >= 0.8 > stats.paired_power(effect, pairs - 1)


def test_paired_power_matches_simulated_t_tests() -> None:
    rng = np.random.default_rng(3)
    n, effect, trials = 34, 0.5, 20000
    d = rng.normal(effect, 1.0, size=(trials, n))
    t = d.mean(axis=1) / (d.std(axis=1, ddof=1) / math.sqrt(n))
    rejected = float(np.mean(np.abs(t) > sps.t.ppf(0.975, n - 1)))
    expected = stats.paired_power(effect, n)
    assert abs(rejected - expected) < 4 * math.sqrt(expected * (1 - expected) / trials)
    assert stats.paired_power(0.0, n) == pytest.approx(0.05)  # no difference: the test's level
    assert stats.paired_power(10.0, 200) == 1.0  # far in the tail, where scipy's cdf gives NaN


def test_paired_detectable_inverts_the_power() -> None:
    for sd, n in ((1.0, 34), (2.6, 200), (0.1, 5)):
        d = stats.paired_detectable(sd, n)
        assert stats.paired_power(d / sd, n) == pytest.approx(0.8, abs=1e-6)
        assert stats.paired_runs_needed(d * 1.001, sd) <= n < stats.paired_runs_needed(d * 0.999, sd)
    assert stats.paired_detectable(1.0, 34) < 0.5 < stats.paired_detectable(1.0, 33)
    assert stats.paired_detectable(0.0, 10) == 0.0


def test_paired_power_without_a_difference_or_a_spread() -> None:
    assert stats.paired_runs_needed(0.0, 1.0) == math.inf
    assert stats.paired_runs_needed(1.0, 0.0) == 2.0  # certain, as paired_ttest's degenerate case
    assert stats.paired_runs_needed(0.0, 0.0) == math.inf
    assert math.isnan(stats.paired_runs_needed(1.0, math.nan))
    assert math.isnan(stats.paired_detectable(1.0, 1))
    assert math.isnan(stats.paired_power(0.5, 1))


def test_paired_runs_needed_for_tiny_differences() -> None:
    # a mean of differences that cancel is zero only up to rounding: no difference, not 10^34 seeds
    d = np.mean([1.0, -1.0, 0.1, -0.1, 0.7, -0.7]) - 1e-17
    assert stats.paired_runs_needed(d, 1.0) == math.inf
    # a real but tiny difference: the normal approximation's (z / effect)^2, without overflowing scipy
    z = 1.959963984540054 + 0.8416212335729143
    assert stats.paired_runs_needed(1e-4, 1.0) == pytest.approx((z / 1e-4) ** 2, rel=1e-6)
    # just below the switch to it, the exact t-test count is within a few pairs of it
    effect = z / math.sqrt(0.9e7)
    assert 0 <= stats.paired_runs_needed(effect, 1.0) - 0.9e7 <= 5


def test_degenerate_tests_report_their_degrees_of_freedom() -> None:
    assert stats.welch_ttest([2.0, 2.0, 2.0], [2.0, 2.0]).df == 3.0  # na + nb - 2
    assert stats.paired_ttest([1.0, 2.0, 3.0], [0.0, 1.0, 2.0]).df == 2.0  # n - 1


def test_paired_drops_pairs_with_a_nan_on_the_second_side() -> None:
    res = stats.paired_ttest([1.0, 2.0, 4.0, 7.0], [0.0, 1.0, math.nan, 5.0])
    # differences 1, 1, 2: mean 4 / 3
    assert res.n_a == res.n_b == 3 and res.mean_diff == pytest.approx(4.0 / 3.0)


def test_tests_need_two_values_on_each_side() -> None:
    one_b = stats.welch_ttest([1.0, 2.0, 3.0], [5.0])
    assert math.isnan(one_b.mean_diff) and math.isnan(one_b.p_value) and one_b.n_b == 1
    one_pair = stats.paired_ttest([1.0], [0.0])
    assert math.isnan(one_pair.mean_diff) and math.isnan(one_pair.df) and one_pair.n_a == 1


def test_negative_or_infinite_spreads_give_nan() -> None:
    assert math.isnan(stats.paired_runs_needed(1.0, -1.0))
    assert math.isnan(stats.paired_detectable(-1.0, 10))
    assert math.isnan(stats.significance_threshold(1.0, math.inf, 5))
    assert math.isnan(stats.ratio(math.inf, 2.0))


def test_format_p_at_the_cut_points() -> None:
    assert [stats.format_p(p) for p in (0.001, 0.1)] == ["0.001", "0.10"]


def test_shares_against_a_blind_share_and_against_each_other_by_hand() -> None:
    from lmslam.stats import share_above, share_larger

    # P(X >= k) for X ~ Binomial(n, p0): 2 of 2 at 0.5 is 1/4; 0 of n is certain
    assert share_above(2, 2, 0.5) == pytest.approx(0.25) and share_above(0, 5, 0.3) == pytest.approx(1.0)
    # Fisher: 3 of 3 against 0 of 3 has the hypergeometric tail 1 / C(6, 3) = 0.05
    assert share_larger(3, 3, 0, 3) == pytest.approx(0.05) and share_larger(0, 3, 3, 3) == pytest.approx(1.0)
    assert math.isnan(share_above(0, 0, 0.5)) and math.isnan(share_larger(1, 2, 0, 0))
