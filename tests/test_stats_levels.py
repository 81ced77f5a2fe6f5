"""Each interval of the summary is at the confidence level it is asked for.

The coverage test in ``test_stats.py`` checks one level (0.95), where an interval built at a
wrong level can hide behind Student's t (``mean_interval`` takes the wider of two). Here every
interval is compared at several levels with an independent computation: Student's t with
scipy's own ``t.interval``, the studentized bootstrap recomputed from its definition, Wilson's
score interval from its closed form with the normal quantile, and the level the summary and
the paired comparison use (0.95) read back through their outputs.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats as sps

from formation_env.experiments.benchmark.cells import METRICS
from formation_env.experiments.benchmark.report import summarize
from formation_env.experiments.benchmark.stats import (
    BOOTSTRAP_RESAMPLES,
    CONFIDENCE,
    mean_interval,
    paired_difference,
    stable_seed,
    t_interval,
    wilson_interval,
)

LEVELS = (0.5, 0.8, 0.9, 0.95, 0.99)
SKEWED = np.array([0.02, 0.03, 0.05, 0.07, 0.1, 0.12, 0.2, 0.35, 0.9, 2.4])  # a long right tail


def _bootstrap_t(x: np.ndarray, seed: int, confidence: float) -> tuple[float, float]:
    """The studentized bootstrap from its definition (the resamples drawn as stats.py draws
    them, so the numbers are comparable): t* = (mean* - mean) / se*, interval
    ``[mean - q(1 - a/2) se, mean - q(a/2) se]``."""
    n = x.size
    mean, se = x.mean(), x.std(ddof=1) / math.sqrt(n)
    sample = x[np.random.default_rng(seed).integers(0, n, size=(BOOTSTRAP_RESAMPLES, n))]
    t_star = (sample.mean(axis=1) - mean) / (sample.std(axis=1, ddof=1) / math.sqrt(n))
    t_star = t_star[np.isfinite(t_star)]
    alpha = 1.0 - confidence
    q_low, q_high = np.quantile(t_star, [alpha / 2, 1 - alpha / 2])
    return float(mean - q_high * se), float(mean - q_low * se)


@pytest.mark.parametrize("confidence", LEVELS)
@pytest.mark.parametrize("n", [2, 3, 10, 40])
def test_t_interval_is_scipys_at_every_level_and_size(confidence, n):
    x = np.random.default_rng(n).normal(1.0, 0.5, n)
    mean, low, high = t_interval(x, confidence=confidence)
    expected = sps.t.interval(confidence, n - 1, loc=x.mean(), scale=sps.sem(x))
    assert mean == pytest.approx(x.mean(), abs=1e-12)
    assert (low, high) == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("confidence", LEVELS)
def test_mean_interval_is_the_wider_of_the_bootstrap_t_and_student_t(confidence):
    seed = 123
    mean, low, high = mean_interval(SKEWED, seed, confidence=confidence)
    b_low, b_high = _bootstrap_t(SKEWED, seed, confidence)
    _, t_low, t_high = t_interval(SKEWED, confidence=confidence)
    assert mean == pytest.approx(SKEWED.mean(), abs=1e-15)
    assert low == pytest.approx(min(b_low, t_low), rel=1e-9)
    assert high == pytest.approx(max(b_high, t_high), rel=1e-9)
    # on this right-skewed sample the bootstrap side is the wider one above the mean
    assert high == pytest.approx(b_high, rel=1e-9) and b_high > t_high


def test_intervals_widen_with_the_level():
    for interval in (
        lambda c: mean_interval(SKEWED, 5, confidence=c),
        lambda c: t_interval(SKEWED, confidence=c),
        lambda c: (None, *wilson_interval(7, 10, confidence=c)),
    ):
        bounds = [interval(c)[1:] for c in LEVELS]
        lows, highs = [b[0] for b in bounds], [b[1] for b in bounds]
        assert all(a > b for a, b in itertools.pairwise(lows)), lows
        assert all(a < b for a, b in itertools.pairwise(highs)), highs


def _wilson(k: int, n: int, confidence: float) -> tuple[float, float]:
    """Wilson's score interval from its closed form."""
    z = sps.norm.ppf(0.5 + confidence / 2)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


@pytest.mark.parametrize("confidence", LEVELS)
@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (17, 20), (1, 3)])
def test_wilson_interval_is_the_closed_form_at_every_level(confidence, k, n):
    assert wilson_interval(k, n, confidence=confidence) == pytest.approx(_wilson(k, n, confidence), abs=1e-12)


@pytest.mark.parametrize("confidence", [0.8, 0.99])
def test_coverage_follows_the_level_on_normal_data(confidence):
    """A seeded simulation (400 data sets of n = 10) at levels other than 0.95: the coverage
    is near the level asked for, not near 0.95 (binomial sd at 400 is at most 0.025)."""
    rng = np.random.default_rng(2026)
    hits = 0
    datasets = 400
    for k in range(datasets):
        x = rng.normal(0.0, 1.0, 10)
        _, low, high = mean_interval(x, k, confidence=confidence, resamples=500)
        hits += low <= 0.0 <= high
    coverage = hits / datasets
    assert confidence - 0.05 <= coverage <= min(1.0, confidence + 0.06), coverage


def test_paired_difference_uses_the_level_it_is_given():
    values = [1.0, 1.4, 0.9, 2.0, 1.1, 1.7, 0.8, 1.3]
    reference = [0.9, 1.0, 1.0, 1.2, 1.0, 1.1, 0.9, 1.0]
    diffs = [a - b for a, b in zip(values, reference, strict=True)]
    for confidence in (0.8, 0.95, 0.99):
        result = paired_difference(values, reference, 9, confidence=confidence)
        assert (result.mean, result.low, result.high) == mean_interval(diffs, 9, confidence=confidence)
    default = paired_difference(values, reference, 9)
    assert (default.low, default.high) == mean_interval(diffs, 9, confidence=0.95)[1:]


def test_the_summary_reports_95_percent_intervals():
    """summary.csv's intervals are at 0.95: the success rate's is Wilson's closed form at
    0.95, each metric's is ``mean_interval`` at 0.95 (which contains scipy's t interval at
    0.95 and is narrower than its t interval at 0.999), the paired one likewise."""
    assert CONFIDENCE == 0.95
    rng = np.random.default_rng(4)
    rows = []
    for policy in ("ref", "other"):
        for seed in range(10):
            row = {"policy": policy, "scenario": "s", "seed": seed, "key": "k"}
            for metric in METRICS:
                row[metric] = float(rng.normal(1.0 if policy == "ref" else 1.3, 0.2))
            row["success"] = int(seed % 3 != 0) if policy == "ref" else int(seed % 4 != 0)
            rows.append(row)
    ref, other = summarize(rows, ["ref", "other"], ["s"])
    assert (other["success_low"], other["success_high"]) == pytest.approx(_wilson(7, 10, 0.95), abs=1e-12)
    values = [r["effort"] for r in rows if r["policy"] == "other"]
    expected = mean_interval(values, stable_seed("other", "s", "effort"), confidence=0.95)
    assert (other["effort_mean"], other["effort_low"], other["effort_high"]) == expected
    t95 = sps.t.interval(0.95, 9, loc=np.mean(values), scale=sps.sem(values))
    t999 = sps.t.interval(0.999, 9, loc=np.mean(values), scale=sps.sem(values))
    assert other["effort_low"] <= t95[0] + 1e-12 and other["effort_high"] >= t95[1] - 1e-12
    assert other["effort_low"] > t999[0] and other["effort_high"] < t999[1]
    diffs = [a - b for a, b in zip(values, [r["effort"] for r in rows if r["policy"] == "ref"], strict=True)]
    paired = mean_interval(diffs, stable_seed("other", "s", "effort", "paired"), confidence=0.95)
    assert (other["effort_diff"], other["effort_diff_low"], other["effort_diff_high"]) == pytest.approx(
        paired
    )
    assert "effort_diff" not in ref


@pytest.mark.parametrize("confidence", LEVELS)
def test_two_values_give_students_t_at_the_level_on_either_branch(confidence):
    """Two values: half the resamples have no spread, so whether ``mean_interval`` falls back
    to Student's t (fewer than half usable) depends on the seed; the bootstrap-t of the rest
    is a point (every usable t* is 0), so either way the interval is Student's t with one
    degree of freedom, at the level asked for."""
    values = [0.0, 1.0]
    expected = sps.t.interval(confidence, 1, loc=0.5, scale=sps.sem(values))
    for seed in range(16):
        assert mean_interval(values, seed, confidence=confidence)[1:] == pytest.approx(expected, rel=1e-12)
