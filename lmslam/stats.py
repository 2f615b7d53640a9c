"""Statistics for the experiment tables: means with Student-t confidence intervals and two-sided t-tests.

The paper reports means over sample runs and "two-sided t-tests ... on a 95 % confidence level" (Sec. V-B).
``welch_ttest`` is that test without assuming equal variances (the approaches' E have very different
spreads: Never's is several times Ours'). Our episodes use common random numbers (the same seed gives every
policy the same trajectory, odometry and feature measurements), so ``paired_ttest`` on the per-seed
differences is the sharper test; the tables report both.

NaN values (failed runs) are left out everywhere; ``n`` counts what was used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class MeanCI:
    """Mean of ``n`` values with the half-width of its two-sided Student-t confidence interval."""

    mean: float
    half: float  # NaN for n < 2
    n: int
    std: float  # sample standard deviation (ddof 1); NaN for n < 2
    confidence: float = 0.95

    @property
    def low(self) -> float:
        return self.mean - self.half

    @property
    def high(self) -> float:
        return self.mean + self.half


@dataclass(frozen=True)
class TTest:
    """A two-sided t-test of ``mean(a) - mean(b) == 0``."""

    statistic: float
    df: float
    p_value: float
    mean_diff: float  # mean(a) - mean(b) (paired: mean of the differences)
    n_a: int
    n_b: int


def _finite(x: ArrayLike) -> np.ndarray:
    arr = np.asarray(x, dtype=float).ravel()
    return arr[np.isfinite(arr)]


def t_quantile(confidence: float, df: float) -> float:
    """The ``(1 + confidence) / 2`` quantile of Student's t with ``df`` degrees of freedom."""
    from scipy import stats

    return float(stats.t.ppf(0.5 + 0.5 * confidence, df))


def mean_ci(x: ArrayLike, confidence: float = 0.95) -> MeanCI:
    """Mean and Student-t confidence interval (``mean +- t_{n-1} s / sqrt(n)``) of the finite values."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    v = _finite(x)
    n = int(v.size)
    if n == 0:
        return MeanCI(math.nan, math.nan, 0, math.nan, confidence)
    mean = float(v.mean())
    if n < 2:
        return MeanCI(mean, math.nan, 1, math.nan, confidence)
    std = float(v.std(ddof=1))
    return MeanCI(mean, t_quantile(confidence, n - 1) * std / math.sqrt(n), n, std, confidence)


def _two_sided(t: float, df: float) -> float:
    from scipy import stats

    return float(2.0 * stats.t.sf(abs(t), df))


def _degenerate(diff: float, n_a: int, n_b: int, df: float) -> TTest:
    """Both samples without spread: equal means are no evidence of a difference, different means are
    certain evidence of one."""
    if diff == 0.0:
        return TTest(0.0, df, 1.0, 0.0, n_a, n_b)
    return TTest(math.copysign(math.inf, diff), df, 0.0, diff, n_a, n_b)


def welch_ttest(a: ArrayLike, b: ArrayLike) -> TTest:
    """Welch's two-sided t-test (unequal variances, Welch-Satterthwaite degrees of freedom)."""
    x, y = _finite(a), _finite(b)
    na, nb = int(x.size), int(y.size)
    if na < 2 or nb < 2:
        return TTest(math.nan, math.nan, math.nan, math.nan, na, nb)
    diff = float(x.mean() - y.mean())
    va, vb = float(x.var(ddof=1)) / na, float(y.var(ddof=1)) / nb
    if va + vb == 0.0:
        return _degenerate(diff, na, nb, float(na + nb - 2))
    df = (va + vb) ** 2 / (va**2 / (na - 1) + vb**2 / (nb - 1))
    t = diff / math.sqrt(va + vb)
    return TTest(t, df, _two_sided(t, df), diff, na, nb)


def paired_ttest(a: ArrayLike, b: ArrayLike) -> TTest:
    """Two-sided t-test on the differences ``a[i] - b[i]`` of paired runs (same seed); pairs with a NaN
    on either side are left out."""
    x, y = np.asarray(a, dtype=float).ravel(), np.asarray(b, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired samples need equal lengths, got {x.size} and {y.size}")
    d = (x - y)[np.isfinite(x) & np.isfinite(y)]
    n = int(d.size)
    if n < 2:
        return TTest(math.nan, math.nan, math.nan, math.nan, n, n)
    mean = float(d.mean())
    sd = float(d.std(ddof=1))
    if sd == 0.0:
        return _degenerate(mean, n, n, float(n - 1))
    t = mean / (sd / math.sqrt(n))
    return TTest(t, float(n - 1), _two_sided(t, n - 1), mean, n, n)


def share_above(k: int, n: int, p0: float) -> float:
    """One-sided exact binomial p-value that ``k`` of ``n`` events exceed the share ``p0`` a blind
    choice gives (e.g. a policy's drops in doorways against the doorways' share of its decision points):
    a share of a handful of drops is noise, and a percentage alone hides how few they were."""
    from scipy import stats

    if n < 1 or not 0.0 <= p0 <= 1.0:
        return math.nan
    return float(stats.binomtest(k, n, p0, alternative="greater").pvalue)


def share_larger(k1: int, n1: int, k2: int, n2: int) -> float:
    """One-sided Fisher exact p-value that the share ``k1 / n1`` is larger than ``k2 / n2``."""
    from scipy import stats

    if n1 < 1 or n2 < 1:
        return math.nan
    return float(stats.fisher_exact([[k1, n1 - k1], [k2, n2 - k2]], alternative="greater").pvalue)


def significance_threshold(mean: float, std: float, n: int, alpha: float = 0.05) -> float:
    """The highest mean a second sample of ``n`` runs with the same spread could have and still be
    significantly below this one (two-sided Welch test at ``alpha``): whether a comparison can be won at
    all with this many runs. NaN for fewer than two runs or an unknown spread."""
    if n < 2 or not (math.isfinite(mean) and math.isfinite(std)):
        return math.nan
    return mean - t_quantile(1.0 - alpha, 2 * (n - 1)) * std * math.sqrt(2.0 / n)


def paired_power(effect: float, n: int, alpha: float = 0.05) -> float:
    """Power of the two-sided paired t-test at ``alpha`` with ``n`` pairs when the true mean difference is
    ``effect`` standard deviations of the differences (noncentral t); NaN for fewer than two pairs."""
    from scipy import stats

    if n < 2 or not math.isfinite(effect):
        return math.nan
    df = n - 1
    crit = float(stats.t.ppf(1.0 - alpha / 2.0, df))
    shift = abs(effect) * math.sqrt(n)
    # the far tail as the upper tail of -T: scipy's nct.cdf returns NaN there for large shifts
    return float(stats.nct.sf(crit, df, shift) + stats.nct.sf(crit, df, -shift))


def paired_runs_needed(mean_diff: float, sd_diff: float, alpha: float = 0.05, power: float = 0.8) -> float:
    """Fewest pairs (seeds) with which the two-sided paired t-test at ``alpha`` finds a true mean difference
    ``mean_diff`` with probability ``power``, when the differences have standard deviation ``sd_diff``:
    what it would take to settle a comparison. inf for no difference, 2 for a difference without spread
    (as ``paired_ttest`` treats it), NaN for an unknown spread."""
    from scipy import stats

    if not (math.isfinite(mean_diff) and math.isfinite(sd_diff)) or sd_diff < 0.0:
        return math.nan
    if abs(mean_diff) <= 1e-12 * sd_diff:  # no difference, up to the rounding of a mean of differences
        return math.inf
    if sd_diff == 0.0:
        return 2.0
    effect = abs(mean_diff) / sd_diff
    z = float(stats.norm.ppf(1.0 - alpha / 2.0) + stats.norm.ppf(power))
    approx = (z / effect) ** 2  # the normal approximation never overshoots the t-test's n ...
    if approx > 1e7:  # ... and is within a few pairs of it when n is large
        return float(math.ceil(approx))
    n = max(2, math.ceil(approx))
    while paired_power(effect, n, alpha) < power:
        n += 1
    return float(n)


def paired_detectable(sd_diff: float, n: int, alpha: float = 0.05, power: float = 0.8) -> float:
    """Smallest true mean difference the two-sided paired t-test at ``alpha`` finds with probability
    ``power`` from ``n`` pairs whose differences have standard deviation ``sd_diff``; NaN for fewer than
    two pairs or an unknown spread."""
    from scipy import optimize

    if n < 2 or not math.isfinite(sd_diff) or sd_diff < 0.0:
        return math.nan
    if sd_diff == 0.0:
        return 0.0
    hi = 1.0
    while paired_power(hi, n, alpha) < power:
        hi *= 2.0
    effect = optimize.brentq(lambda e: paired_power(e, n, alpha) - power, 0.0, hi, xtol=1e-10)
    return float(effect) * sd_diff


def ratio(a: float, b: float) -> float:
    """``a / b``, NaN when ``b`` is zero or either is not finite (e.g. "ours / never")."""
    if not (math.isfinite(a) and math.isfinite(b)) or b == 0.0:
        return math.nan
    return a / b


def format_ci(ci: MeanCI, digits: int = 2) -> str:
    """``"3.01 ± 0.42"`` (just the mean when there is no interval, ``"–"`` when there is no value)."""
    if ci.n == 0 or not math.isfinite(ci.mean):
        return "–"
    if not math.isfinite(ci.half):
        return f"{ci.mean:.{digits}f}"
    return f"{ci.mean:.{digits}f} ± {ci.half:.{digits}f}"


def format_p(p: float) -> str:
    """A p-value as a table shows it: ``"<0.001"``, ``"0.012"``, ``"0.43"``, ``"–"`` when undefined."""
    if not math.isfinite(p):
        return "–"
    if p < 0.001:
        return "<0.001"
    if p < 0.1:
        return f"{p:.3f}"
    return f"{p:.2f}"
