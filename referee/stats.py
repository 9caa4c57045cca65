"""The few statistics the scoreboard needs: proportions with their interval, mean and spread,
and the z tests that compare two approaches."""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

# The two-sided 95% quantile of the standard normal distribution (1.959963984540054).
Z95: Final = statistics.NormalDist().inv_cdf(0.975)


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion, as fractions in [0, 1].

    Unlike p ± z·sqrt(p(1-p)/n) it stays inside [0, 1] and is not empty at 0 or n successes,
    which matters for the rare outcomes of a few hundred trials. The bounds are clamped to
    contain the point estimate exactly, whatever the rounding at 0 and n.
    """
    if trials <= 0:
        raise ValueError(f"a proportion needs at least one trial, got {trials}")
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must be between 0 and {trials}, got {successes}")
    p = successes / trials
    z2 = z * z
    scale = 1.0 + z2 / trials
    centre = (p + z2 / (2.0 * trials)) / scale
    half = z / scale * math.sqrt(p * (1.0 - p) / trials + z2 / (4.0 * trials * trials))
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def mean_and_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (n - 1); the deviation of one value is 0."""
    if not values:
        raise ValueError("the mean of no values is undefined")
    mean = statistics.fmean(values)
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return mean, std


def percent(part: float, whole: float) -> float:
    """100·part/whole, and 0 when the whole is 0 (no back-ups at all is 0% each, not NaN)."""
    return 100.0 * part / whole if whole else 0.0


@dataclass(frozen=True)
class Comparison:
    """Two groups' values, the z statistic of their difference and its two-sided p-value."""

    first: float
    second: float
    z: float
    p_value: float


def p_text(p: float) -> str:
    """A p-value as a reader wants it: three significant digits, tiny ones as < 0.0001."""
    return "< 0.0001" if p < 1e-4 else f"{p:.3g}"


def two_sided_p(z: float) -> float:
    """P(|Z| >= |z|) for a standard normal Z (erfc keeps small values exact)."""
    return math.erfc(abs(z) / math.sqrt(2.0))


def two_proportion_test(
    successes_a: int, trials_a: int, successes_b: int, trials_b: int
) -> Comparison:
    """The pooled two-proportion z test of p_a = p_b, two-sided (the same p-value as a chi²
    test of the 2×2 table without continuity correction). With no variance at all (both
    groups all successes or all failures) z is 0 and p is 1."""
    for successes, trials in ((successes_a, trials_a), (successes_b, trials_b)):
        if trials <= 0:
            raise ValueError(f"a proportion needs at least one trial, got {trials}")
        if not 0 <= successes <= trials:
            raise ValueError(f"successes must be between 0 and {trials}, got {successes}")
    p_a, p_b = successes_a / trials_a, successes_b / trials_b
    pooled = (successes_a + successes_b) / (trials_a + trials_b)
    spread = math.sqrt(pooled * (1.0 - pooled) * (1.0 / trials_a + 1.0 / trials_b))
    if spread == 0.0:
        return Comparison(p_a, p_b, 0.0, 1.0)
    z = (p_a - p_b) / spread
    return Comparison(p_a, p_b, z, two_sided_p(z))


def mean_difference_test(a: Sequence[float], b: Sequence[float]) -> Comparison:
    """The large-sample z test of equal means (unpooled variances), two-sided."""
    mean_a, std_a = mean_and_std(a)
    mean_b, std_b = mean_and_std(b)
    spread = math.sqrt(std_a * std_a / len(a) + std_b * std_b / len(b))
    if spread == 0.0:
        return Comparison(mean_a, mean_b, 0.0, 1.0 if mean_a == mean_b else 0.0)
    z = (mean_a - mean_b) / spread
    return Comparison(mean_a, mean_b, z, two_sided_p(z))
