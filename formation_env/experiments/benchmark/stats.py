"""Intervals and paired tests of a sweep's summary.

Each (policy, scenario) pair has a handful of seeds (10-20), and several metrics are skewed
(collisions, displacement, settling times: many small values, a few large ones). The interval
of a mean must cover at that size, so:

* **means**: :func:`mean_interval`, the wider of two intervals, the studentized
  ("bootstrap-t") bootstrap and Student's t. The bootstrap-t standardises each resample's mean
  by its own standard error and inverts the quantiles of that statistic, which corrects for
  skew; Student's t holds it up where the resamples are too few to show the tails (near-normal
  data). Measured by a seeded simulation (2000 data sets of n = 10 per case, 2000 resamples,
  nominal 0.95; ``tests/test_stats.py`` checks >= 0.93 on 1000): exponential values 0.948
  (bootstrap-t alone 0.940, Student's t 0.897, scipy's BCa 0.89, the percentile bootstrap
  that this module used before 0.87); normal values 0.959; exponential at n = 20 0.957; at a
  width 7 % above the bootstrap-t's. Heavier tails still undercover (lognormal with sigma 1:
  0.91). Resamples with (almost) no spread, below 1/1000 of the data's standard deviation
  (ties, or values equal but for rounding), carry no usable t-statistic and are left out; when
  fewer than half are left (a nearly constant metric, e.g. a collision count that is mostly
  0), Student's t interval alone is used.
* **success rates**: the Wilson score interval, :func:`wilson_interval` (scipy's
  ``binomtest(...).proportion_ci(method="wilson")``), the one home of it in this package.
* **paired comparisons** against a reference policy on the same (scenario, seed) cells:
  :func:`paired_difference` (mean of the per-seed differences ``policy - reference`` with its
  interval, and the Wilcoxon signed-rank p-value, :func:`signed_rank_p`: exact over every sign
  pattern up to 14 nonzero differences, ties included, scipy's normal approximation above)
  and :func:`mcnemar_exact` for
  success (the exact binomial test on the discordant pairs). The pairing removes the
  seed-to-seed spread both policies share (the same episodes, the same noise).

Every number is deterministic: resamples come from a generator seeded by a hash of what is
summarized (:func:`stable_seed` of policy, scenario, metric), so a summary is the same in every
run and process whatever order the cells finished in.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "CONFIDENCE",
    "PairedDifference",
    "mcnemar_exact",
    "mean_interval",
    "paired_difference",
    "signed_rank_p",
    "stable_seed",
    "t_interval",
    "wilson_interval",
]

#: Resamples of every bootstrap interval.
BOOTSTRAP_RESAMPLES = 2000
#: Confidence level of every interval of a summary.
CONFIDENCE = 0.95
#: A resample whose standard deviation is below this fraction of the data's carries no
#: usable t-statistic: values equal but for rounding (settling times on the 0.1 s grid,
#: computed twice) would otherwise give t-statistics of 1e15 and intervals to match.
_MIN_SPREAD = 1e-3


def _scipy_stats():
    """``scipy.stats``, imported on first use (it takes about a second to import, and a sweep
    whose outputs are up to date computes no statistics at all)."""
    from scipy import stats

    return stats


def stable_seed(*parts: str) -> int:
    """A 64-bit seed from ``parts`` (SHA-256; the same in every process)."""
    digest = hashlib.sha256("\0".join(parts).encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "little")


def _finite(values: Sequence[float | None]) -> np.ndarray:
    return np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)


def t_interval(
    values: Sequence[float | None], *, confidence: float = CONFIDENCE
) -> tuple[float, float, float]:
    """(mean, low, high): Student's t interval of the mean of the finite ``values``.

    One value, or values all equal, give a zero-width interval; none give NaNs.
    """
    x = _finite(values)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if x.size == 1 or np.all(x == x[0]):
        return mean, mean, mean
    half = (
        float(_scipy_stats().t.ppf(0.5 + confidence / 2.0, x.size - 1))
        * float(x.std(ddof=1))
        / math.sqrt(x.size)
    )
    return mean, mean - half, mean + half


def mean_interval(
    values: Sequence[float | None],
    seed: int,
    *,
    confidence: float = CONFIDENCE,
    resamples: int = BOOTSTRAP_RESAMPLES,
) -> tuple[float, float, float]:
    """(mean, low, high): the mean of the finite ``values`` and its interval, the wider of the
    studentized bootstrap (resampled with a generator seeded by ``seed``) and Student's t
    (module docstring).

    Undefined values (None, NaN) are left out by the caller's choice of ``values`` or here.
    One value, or values all equal, give a zero-width interval; none give NaNs.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: must lie in (0, 1), got {confidence}")
    x = _finite(values)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if x.size == 1 or np.all(x == x[0]):
        return mean, mean, mean
    n = x.size
    se = float(x.std(ddof=1)) / math.sqrt(n)
    rng = np.random.default_rng(seed)
    sample = x[rng.integers(0, n, size=(resamples, n))]
    spread = sample.std(axis=1, ddof=1)
    usable = spread > _MIN_SPREAD * (se * math.sqrt(n))
    if usable.sum() < resamples / 2:  # nearly constant: the t-statistic is mostly undefined
        return t_interval(x, confidence=confidence)
    t_stat = (sample.mean(axis=1)[usable] - mean) / (spread[usable] / math.sqrt(n))
    tail = (1.0 - confidence) / 2.0
    t_low, t_high = np.quantile(t_stat, [tail, 1.0 - tail])
    _, student_low, student_high = t_interval(x, confidence=confidence)
    return mean, min(mean - float(t_high) * se, student_low), max(mean - float(t_low) * se, student_high)


def wilson_interval(successes: int, n: int, *, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a success rate ``successes / n``; ``(0, 1)`` when ``n == 0``.

    Raises:
        ValueError: ``successes`` outside ``0..n``.
    """
    if n == 0:
        return 0.0, 1.0
    if not 0 <= successes <= n:
        raise ValueError(f"successes: must lie in 0..{n}, got {successes}")
    ci = (
        _scipy_stats()
        .binomtest(int(successes), int(n))
        .proportion_ci(confidence_level=confidence, method="wilson")
    )
    return max(0.0, float(ci.low)), min(1.0, float(ci.high))


@dataclass(frozen=True)
class PairedDifference:
    """``policy - reference`` over the cells both define.

    Attributes:
        n: pairs (seeds where both values are defined).
        mean, low, high: mean per-seed difference and its interval (:func:`mean_interval`).
        p_value: Wilcoxon signed-rank test of a zero median difference (two-sided); 1.0 when
            every difference is zero, NaN with no pair.
    """

    n: int
    mean: float
    low: float
    high: float
    p_value: float


def paired_difference(
    values: Sequence[float | None],
    reference: Sequence[float | None],
    seed: int,
    *,
    confidence: float = CONFIDENCE,
) -> PairedDifference:
    """Paired comparison of ``values`` with ``reference`` (same order: the same seeds)."""
    if len(values) != len(reference):
        raise ValueError(f"values and reference: need the same seeds, got {len(values)} and {len(reference)}")
    diffs = [
        float(a) - float(b)
        for a, b in zip(values, reference, strict=True)
        if a is not None and b is not None and math.isfinite(a) and math.isfinite(b)
    ]
    if not diffs:
        return PairedDifference(0, math.nan, math.nan, math.nan, math.nan)
    mean, low, high = mean_interval(diffs, seed, confidence=confidence)
    return PairedDifference(len(diffs), mean, low, high, signed_rank_p(diffs))


#: Up to this many nonzero differences the signed-rank p-value is exact (every sign pattern).
EXACT_SIGNED_RANK_MAX = 14


@cache
def _sign_patterns(n: int) -> np.ndarray:
    """Every pattern of n signs as a (2**n, n) 0/1 matrix (1: positive)."""
    codes = np.arange(2**n, dtype=np.int64)[:, None]
    return ((codes >> np.arange(n)) & 1).astype(np.float64)


def signed_rank_p(differences: Sequence[float]) -> float:
    """Two-sided Wilcoxon signed-rank p-value of a zero median difference.

    Zero differences are dropped (Wilcoxon's rule); ties among the others get mid-ranks. Up to
    :data:`EXACT_SIGNED_RANK_MAX` nonzero differences the p-value is exact: the share of all
    ``2**n`` sign patterns whose rank sum lies at least as far from its mean as the observed
    one (with ties too, where scipy's exact method does not apply and its permutation test is
    slow; five equal negative differences give ``2 / 32``). Above that, scipy's normal
    approximation with tie correction. 1.0 with no nonzero difference.
    """
    d = np.asarray(differences, dtype=np.float64)
    d = d[d != 0]
    n = d.size
    if n == 0:
        return 1.0
    if n > EXACT_SIGNED_RANK_MAX:
        return float(_scipy_stats().wilcoxon(d, alternative="two-sided", method="approx").pvalue)
    ranks = _scipy_stats().rankdata(np.abs(d))
    observed = float(ranks[d > 0].sum())
    sums = _sign_patterns(n) @ ranks
    centre = float(ranks.sum()) / 2.0
    tol = 1e-9 * max(1.0, centre)
    return float(np.mean(np.abs(sums - centre) >= abs(observed - centre) - tol))


def mcnemar_exact(successes: Sequence[bool], reference: Sequence[bool]) -> tuple[int, int, float]:
    """McNemar's exact test of paired successes: ``(wins, losses, p)``.

    ``wins`` counts seeds where only the policy succeeded, ``losses`` where only the reference
    did; ``p`` is the two-sided exact binomial test of ``wins`` among ``wins + losses`` at 1/2
    (1.0 with no discordant pair).
    """
    if len(successes) != len(reference):
        raise ValueError(
            f"successes and reference: need the same seeds, got {len(successes)} and {len(reference)}"
        )
    wins = sum(1 for a, b in zip(successes, reference, strict=True) if a and not b)
    losses = sum(1 for a, b in zip(successes, reference, strict=True) if b and not a)
    if wins + losses == 0:
        return 0, 0, 1.0
    return wins, losses, float(_scipy_stats().binomtest(wins, wins + losses, 0.5).pvalue)
