"""Intervals for the numbers bindbot reports: Wilson for rates, a seeded percentile bootstrap
for means. Deterministic: the same data give the same interval."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile


def wilson(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """Wilson's score interval for a rate (Wilson 1927): well behaved at 0 and 1 and for few trials.
    Within [0, 1], and exactly 0 below no successes and 1 above all (the formula's floating error
    gave 5.55e-17 for 0 of 3, printed as such in report.md)."""
    if trials <= 0:
        return (math.nan, math.nan)
    p = successes / trials
    denominator = 1.0 + z * z / trials
    center = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    low = 0.0 if successes <= 0 else min(p, max(0.0, center - half))
    high = 1.0 if successes >= trials else max(p, min(1.0, center + half))
    return (low, high)


def bootstrap_mean(values: Sequence[float], resamples: int = 2000, seed: int = 0, level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high): the mean and its percentile-bootstrap interval; NaNs for no data, the
    mean itself as both ends for one value."""
    data = np.asarray(values, dtype=float)
    if data.size == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(data.mean())
    if data.size == 1:
        return (mean, mean, mean)
    rng = np.random.default_rng(seed)
    means = data[rng.integers(0, data.size, size=(resamples, data.size))].mean(axis=1)
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(means, [tail, 1.0 - tail])
    return (mean, float(low), float(high))


def bootstrap(statistic, samples: Sequence[Sequence[float]], resamples: int = 2000, seed: int = 0, level: float = 0.95) -> tuple[float, float, float]:
    """(value, low, high) of ``statistic(*samples)`` and its percentile-bootstrap interval, the
    samples resampled together (paired: same indices in each) when they have equal lengths."""
    arrays = [np.asarray(s, dtype=float) for s in samples]
    n = arrays[0].size
    if n == 0:
        return (math.nan, math.nan, math.nan)
    value = float(statistic(*arrays))
    if n == 1:
        return (value, value, value)
    rng = np.random.default_rng(seed)
    draws = np.empty(resamples)
    for i in range(resamples):
        index = rng.integers(0, n, n)
        draws[i] = statistic(*(a[index] for a in arrays))
    tail = (1.0 - level) / 2.0
    low, high = np.nanquantile(draws, [tail, 1.0 - tail])
    return (value, float(low), float(high))


def paired_difference(a: Sequence[float], b: Sequence[float], seed: int = 0) -> tuple[float, float, float]:
    """Mean of a - b over pairs (the same seeds in both conditions), with a bootstrap interval."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bootstrap(lambda d: d.mean(), [a - b], seed=seed)


def rate_difference(k1: int, n1: int, k2: int, n2: int, z: float = Z95) -> tuple[float, float, float]:
    """p1 - p2 with Newcombe's hybrid score interval (method 10, from the two Wilson intervals)."""
    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson(k1, n1, z)
    l2, u2 = wilson(k2, n2, z)
    d = p1 - p2
    low = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    high = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return (d, max(-1.0, low), min(1.0, high))


def _ranks(values: np.ndarray) -> np.ndarray:
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values))
    ranks[order] = np.arange(len(values), dtype=float)
    for v in np.unique(values):  # ties share their mean rank
        tied = values == v
        ranks[tied] = ranks[tied].mean()
    return ranks


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation; 0 when either variable is constant (nothing to rank)."""
    rx, ry = _ranks(np.asarray(x, dtype=float)), _ranks(np.asarray(y, dtype=float))
    if rx.std() == 0 or ry.std() == 0:
        return 0.0
    return float(np.corrcoef(rx, ry)[0, 1])


def spearman_bootstrap(x: Sequence[float], y: Sequence[float], seed: int = 0) -> tuple[float, float, float]:
    """Spearman's rho over (x, y) pairs (trials) with a bootstrap interval."""
    return bootstrap(lambda a, b: spearman(a, b), [x, y], seed=seed)


def spearman_permutation_p(x: Sequence[float], y: Sequence[float], permutations: int = 10000, seed: int = 0) -> tuple[float, float]:
    """(rho, one-sided p) for a rising trend: how often a random order of y ranks at least as
    well with x. For a deterministic curve, where no interval over trials exists."""
    rho = spearman(x, y)
    rng = np.random.default_rng(seed)
    y = np.asarray(y, dtype=float)
    beats = sum(spearman(x, rng.permutation(y)) >= rho - 1e-12 for _ in range(permutations))
    return (rho, (beats + 1) / (permutations + 1))


def sign_test_p(differences: Sequence[float]) -> float:
    """One-sided exact sign test that differences are positive (zeros dropped)."""
    d = [v for v in differences if v != 0 and v == v]
    n, k = len(d), sum(v > 0 for v in d)
    if n == 0:
        return 1.0
    return sum(math.comb(n, i) for i in range(k, n + 1)) / 2**n
