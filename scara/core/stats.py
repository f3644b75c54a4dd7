"""Statistics of a sample that say what the sample supports: percentiles only where there are
enough values for them (:func:`supported`, :func:`describe`), and a rank correlation with its
sample size and a confidence interval, or none when the sample is too small
(:func:`rank_correlation`).

The rules, stated once:

* the p-th percentile is given only when the sample has at least ``100 / min(p, 100 - p)``
  values (:func:`min_samples`): p5 and p95 need 20, p99 needs 100, the median 2. Below that
  the tail percentile would be an interpolation between the last one or two values, not an
  estimate of the tail; the minimum, median, maximum and the count are given instead;
* Spearman's rank correlation is given only from :data:`MIN_CORRELATION_SAMPLES` pairs on,
  with its 95 % confidence interval from Fisher's z with the standard error
  ``sqrt(1.06 / (n - 3))`` (Fieller, Hartley and Pearson, Biometrika 44, 1957).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

PERCENTILES = (5, 50, 95, 99)
MIN_CORRELATION_SAMPLES = 10
Z95 = 1.959963984540054  # the standard normal's 97.5th percentile


def min_samples(p: float) -> int:
    """The fewest values for which the ``p``-th percentile is given (20 for p5 and p95, 100
    for p99, 2 for the median)."""
    tail = min(float(p), 100.0 - float(p))
    if not tail > 0:
        raise ValueError(f"a percentile must be strictly between 0 and 100, got {p!r}")
    return max(2, math.ceil(100.0 / tail - 1e-9))


def supported(p: float, n: int) -> bool:
    """True when a sample of ``n`` values supports its ``p``-th percentile."""
    return n >= min_samples(p)


def describe(values: np.ndarray, percentiles=PERCENTILES) -> dict[str, float] | None:
    """``{"n", "min", "p50", ..., "max", "worst"}`` of the finite values: the count, the
    smallest, each percentile the sample supports (:func:`supported`), the largest (also as
    ``worst``); None when no value is finite. The median of a single value is that value."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return None
    out: dict[str, float] = {"n": int(v.size), "min": float(v.min())}
    for p in percentiles:
        if supported(p, v.size) or (p == 50 and v.size == 1):
            out[f"p{p}"] = float(np.percentile(v, p))
    out["max"] = out["worst"] = float(v.max())
    return out


class Correlation(NamedTuple):
    """Spearman's rank correlation of ``n`` pairs and its 95 % confidence interval."""

    rho: float
    n: int
    low: float
    high: float


def rank_correlation(x: np.ndarray, y: np.ndarray) -> Correlation | None:
    """Spearman's rho of the pairs where both are finite, with its 95 % interval; None with
    fewer than :data:`MIN_CORRELATION_SAMPLES` pairs, or when either side is constant."""
    from scipy.stats import spearmanr

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    n = int(ok.sum())
    if n < MIN_CORRELATION_SAMPLES or np.ptp(x[ok]) == 0.0 or np.ptp(y[ok]) == 0.0:
        return None
    rho = float(spearmanr(x[ok], y[ok])[0])
    if not math.isfinite(rho):
        return None
    z = math.atanh(min(max(rho, -1.0 + 1e-12), 1.0 - 1e-12))
    half = Z95 * math.sqrt(1.06 / (n - 3))
    return Correlation(rho, n, math.tanh(z - half), math.tanh(z + half))
