"""Confidence intervals of the figures the studies report."""
from __future__ import annotations


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of ``successes`` of ``n`` trials, in % (scipy's)."""
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return 100.0 * float(ci.low), 100.0 * float(ci.high)


def permutation_p_greater(a: list[float], b: list[float]) -> float:
    """One-sided exact permutation p-value that mean(a) > mean(b), the values exchangeable (e.g. one per
    seed): the share of all relabellings of a ∪ b whose difference of means is at least the observed one
    (scipy's, every permutation enumerated). With 3 seeds against 3 it cannot go below 1/20."""
    import numpy as np
    from scipy.stats import permutation_test

    def difference(x: np.ndarray, y: np.ndarray, axis: int) -> np.ndarray:
        return np.mean(x, axis=axis) - np.mean(y, axis=axis)

    result = permutation_test((np.asarray(a, float), np.asarray(b, float)), difference, vectorized=True,
                              permutation_type="independent", alternative="greater", n_resamples=np.inf)
    return float(result.pvalue)


def mcnemar_exact_p(only_first: int, only_second: int) -> float:
    """Two-sided exact McNemar p-value of paired binary outcomes: ``only_first`` pairs succeed under the
    first condition alone, ``only_second`` under the second alone (the concordant pairs do not enter); the
    binomial test of the discordant split against 1/2 (scipy's)."""
    from scipy.stats import binomtest

    n = int(only_first) + int(only_second)
    return 1.0 if n == 0 else float(binomtest(int(only_first), n, 0.5).pvalue)
