"""Honest small-sample statistics: Wilson score intervals, McNemar's exact test for paired
samples and Fisher's exact test for independent ones."""

from __future__ import annotations

import math

from scipy.stats import binom, fisher_exact, norm


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion; (0, 1) when n is 0."""
    if n == 0:
        return 0.0, 1.0
    z = float(norm.ppf(0.5 + confidence / 2))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # At 0 or n successes one bound is exactly 0 or 1; the subtraction leaves ~1e-17 in the JSON.
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def fisher_p(hits_a: int, n_a: int, hits_b: int, n_b: int) -> float:
    """Two-sided Fisher's exact p-value that two proportions are equal."""
    if n_a == 0 or n_b == 0:
        return 1.0
    _, p = fisher_exact([[hits_a, n_a - hits_a], [hits_b, n_b - hits_b]])
    return float(p)


def mcnemar_p(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value for paired outcomes: of the ``only_a + only_b`` pairs
    where the two differ, ``only_a`` went one way; under equal rates each way has chance 1/2."""
    discordant = only_a + only_b
    if discordant == 0:
        return 1.0
    return float(min(1.0, 2 * binom.cdf(min(only_a, only_b), discordant, 0.5)))
