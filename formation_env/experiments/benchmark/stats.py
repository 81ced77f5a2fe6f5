"""Intervals of a sweep's summary: percentile bootstrap of means, Wilson for success rates.

Both are deterministic: the bootstrap's resamples come from a generator seeded by a hash of
what is being summarized (policy, scenario, metric), so a summary is the same in every run
and process, whatever order the cells finished in.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence

import numpy as np

from formation_env.experiments.learner_eval import wilson_interval

__all__ = ["BOOTSTRAP_RESAMPLES", "bootstrap_mean_ci", "stable_seed", "wilson_interval"]

#: Resamples of every bootstrap interval.
BOOTSTRAP_RESAMPLES = 2000


def stable_seed(*parts: str) -> int:
    """A 64-bit seed from ``parts`` (SHA-256; the same in every process)."""
    digest = hashlib.sha256("\0".join(parts).encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "little")


def bootstrap_mean_ci(
    values: Sequence[float],
    seed: int,
    *,
    confidence: float = 0.95,
    resamples: int = BOOTSTRAP_RESAMPLES,
) -> tuple[float, float, float]:
    """(mean, low, high): the mean of ``values`` and its percentile-bootstrap interval.

    ``values`` are the finite numbers to summarize (callers drop undefined ones). One value,
    or values all equal, give a zero-width interval; no values give NaNs.
    """
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if x.size == 1 or np.all(x == x[0]):
        return mean, mean, mean
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(means, [tail, 100.0 - tail])
    return mean, float(low), float(high)
