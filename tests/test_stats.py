"""scara.core.stats: percentiles only where the sample supports them, rank correlations with
their sample size and 95 % interval; checked against NumPy, SciPy and a simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import spearmanr

from scara.core.stats import describe, min_samples, rank_correlation, supported


def test_the_rule_is_100_over_the_tail():
    assert [min_samples(p) for p in (5, 95, 99, 1, 50, 25)] == [20, 20, 100, 100, 2, 4]
    assert supported(99, 100) and not supported(99, 99)
    with pytest.raises(ValueError, match="strictly between 0 and 100"):
        min_samples(100)


@pytest.mark.parametrize("n", [1, 3, 19, 20, 99, 100, 250])
def test_describe_gives_the_supported_percentiles_as_numpy_computes_them(rng, n):
    v = rng.lognormal(size=n)
    d = describe(np.r_[v, np.nan, np.inf])  # not finite: left out
    assert d["n"] == n and d["min"] == v.min() and d["max"] == d["worst"] == v.max()
    for p in (5, 50, 95, 99):
        present = n >= {5: 20, 50: 2, 95: 20, 99: 100}[p] or (p == 50 and n == 1)
        assert (f"p{p}" in d) == present, (n, p)
        if present:
            assert d[f"p{p}"] == pytest.approx(np.percentile(v, p), rel=1e-12)
    assert describe(np.array([np.nan])) is None


def test_rank_correlation_matches_scipy_and_its_interval_covers_the_truth(rng):
    """Bivariate normal with correlation 0.6: Spearman's population value is
    (6/pi) asin(0.3); the 95 % interval covers it in about 95 % of 400 samples of 50."""
    r = 0.6
    truth = 6.0 / math.pi * math.asin(r / 2.0)
    cov = [[1.0, r], [r, 1.0]]
    covered = 0
    for _ in range(400):
        x, y = rng.multivariate_normal([0.0, 0.0], cov, size=50).T
        c = rank_correlation(x, y)
        assert c.n == 50 and abs(c.rho - spearmanr(x, y).statistic) < 1e-12
        assert c.low < c.rho < c.high
        covered += c.low <= truth <= c.high
    assert 0.90 <= covered / 400 <= 0.99, covered


def test_rank_correlation_needs_ten_pairs_and_a_varying_side(rng):
    x = rng.normal(size=12)
    assert rank_correlation(x[:9], x[:9]) is None
    assert rank_correlation(x[:10], x[:10]).rho == pytest.approx(1.0)
    assert rank_correlation(x, np.ones(12)) is None
    y = x.copy()
    y[:3] = np.nan  # 9 finite pairs left
    assert rank_correlation(x, y) is None
