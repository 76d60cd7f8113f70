"""Statistics of the benchmark's repeated measurements (no ROS, no numpy)."""

from __future__ import annotations

import math


def median_ci(values: list[float], level: float = 0.95) -> tuple[float, float, float]:
    """A distribution-free confidence interval of the median, as (low, high, coverage): the
    order statistics x(k) and x(n + 1 - k) with the largest k for which
    P(Binomial(n, 1/2) < k) <= (1 - level) / 2 (and k <= n / 2), whose coverage is
    1 - 2 P(Binomial(n, 1/2) < k).
    When n is too small for the level, the whole range, with its (lower) coverage."""
    xs, n = sorted(values), len(values)
    if n == 0:
        raise ValueError("a confidence interval needs at least one value")
    k, tail = 0, 0.0  # tail = P(Binomial(n, 1/2) < k)
    while k < n // 2:
        tail_next = tail + math.comb(n, k) / 2 ** n
        if tail_next > (1 - level) / 2:
            break
        tail, k = tail_next, k + 1
    if k == 0:
        k, tail = 1, 1 / 2 ** n
    return xs[k - 1], xs[n - k], max(0.0, 1 - 2 * tail)
