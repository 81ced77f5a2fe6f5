"""The summary's statistics: intervals that cover what they claim at the seed counts a sweep
has, and paired tests checked against hand-worked and enumerated values."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from formation_env.experiments.benchmark.stats import (
    mcnemar_exact,
    mean_interval,
    paired_difference,
    signed_rank_p,
    stable_seed,
    t_interval,
    wilson_interval,
)


def _percentile_bootstrap(x: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    """The interval this package used before (for the contrast in the coverage test)."""
    means = x[rng.integers(0, x.size, size=(2000, x.size))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def _coverage(draw, truth: float, interval, datasets: int = 1000, seed: int = 7) -> float:
    rng = np.random.default_rng(seed)
    hits = 0
    for k in range(datasets):
        low, high = interval(draw(rng), k, rng)
        hits += low <= truth <= high
    return hits / datasets


@pytest.mark.parametrize(
    ("name", "draw", "truth"),
    [
        ("exponential", lambda rng: rng.exponential(1.0, 10), 1.0),
        ("normal", lambda rng: rng.normal(0.3, 1.0, 10), 0.3),
        ("uniform", lambda rng: rng.uniform(0.0, 1.0, 10), 0.5),
    ],
)
def test_mean_interval_covers_at_ten_seeds(name, draw, truth):
    """A seeded simulation: 1000 data sets of 10 values each, nominal 0.95. The interval must
    cover at least 0.93 of the time; on the skewed (exponential) data the percentile bootstrap
    used before falls short, which is why it was replaced."""
    coverage = _coverage(draw, truth, lambda x, k, rng: mean_interval(x, k)[1:])
    assert coverage >= 0.93, f"{name}: coverage {coverage:.3f}"
    if name == "exponential":
        assert _coverage(draw, truth, lambda x, k, rng: _percentile_bootstrap(x, rng)) < 0.90


def test_mean_interval_is_deterministic_brackets_the_mean_and_shrinks():
    values = [0.1, 0.4, 0.2, 0.9, 0.3, 0.5, 0.25, 0.6, 0.15, 0.35]
    seed = stable_seed("thesis", "basic_4", "steady_rms_error")
    mean, low, high = mean_interval(values, seed)
    assert mean == pytest.approx(np.mean(values)) and low < mean < high
    assert mean_interval(values, seed) == (mean, low, high)
    _, low4, high4 = mean_interval(values * 4, seed)
    assert 0.35 * (high - low) < high4 - low4 < 0.6 * (high - low)  # about 1/sqrt(4)
    assert mean_interval([0.2, 0.2], seed) == (0.2, 0.2, 0.2)
    assert mean_interval([0.2, None, math.nan], seed) == (0.2, 0.2, 0.2)  # undefined values left out
    assert all(math.isnan(v) for v in mean_interval([], seed))
    with pytest.raises(ValueError, match="confidence"):
        mean_interval(values, seed, confidence=95)


def test_nearly_constant_values_fall_back_to_students_t():
    """Nine zeros and one 1 (a collision count): most resamples have no spread, so the
    interval is Student's t: mean 0.1, half-width t(0.975, 9) * s / sqrt(10) = 2.2622 * 0.3162
    / 3.1623 = 0.2262."""
    values = [0.0] * 9 + [1.0]
    mean, low, high = mean_interval(values, 3)
    assert (mean, low, high) == t_interval(values)
    assert mean_interval(values, 4) == (mean, low, high)  # no resampling involved
    assert mean == pytest.approx(0.1) and high - mean == pytest.approx(0.2262, abs=1e-4)


def test_values_equal_but_for_rounding_give_a_sane_interval():
    """Settling times on the 0.1 s grid that differ in the last bit: no resample may turn the
    rounding into a t-statistic of 1e15."""
    values = [1.7, 2.1, 2.1 + 4.4e-16, 2.3, 2.1 - 4.4e-16]
    mean, low, high = mean_interval(values, 5)
    _, t_low, t_high = t_interval(values)
    assert low <= t_low < mean < t_high <= high  # never narrower than Student's t
    assert high - low < 3 * (t_high - t_low)


def test_wilson_interval_matches_hand_worked_values():
    # 8 of 10: centre (0.8 + 1.96^2/20) / (1 + 1.96^2/10) = 0.7167, half-width 0.2266
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-4) and high == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 20)[0] == 0.0 and wilson_interval(0, 20)[1] == pytest.approx(0.1611, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match=r"successes: must lie in 0\.\.10, got 11"):
        wilson_interval(11, 10)


def test_mcnemar_exact_matches_the_binomial_by_hand():
    # 6 seeds only the policy succeeds, 0 only the reference: p = 2 * 0.5^6 = 0.03125
    assert mcnemar_exact([True] * 6 + [False] * 4, [False] * 10) == (6, 0, pytest.approx(0.03125))
    # 3 against 1: p = 2 * (C(4,0) + C(4,1)) / 16 = 0.625
    policy = [True, True, True, False, True, False]
    reference = [False, False, False, True, True, False]
    assert mcnemar_exact(policy, reference) == (3, 1, pytest.approx(0.625))
    assert mcnemar_exact([True, False], [True, False]) == (0, 0, 1.0)  # no discordant pair
    with pytest.raises(ValueError, match="same seeds"):
        mcnemar_exact([True], [True, False])


def _exact_wilcoxon(d: np.ndarray) -> float:
    """Two-sided exact signed-rank p-value by enumerating every sign pattern (no ties)."""
    ranks = np.argsort(np.argsort(np.abs(d))) + 1
    observed = ranks[d > 0].sum()
    total = ranks.sum()
    stats = [
        sum(r for r, s in zip(ranks, signs, strict=True) if s)
        for signs in itertools.product((0, 1), repeat=d.size)
    ]
    centre = total / 2
    extreme = sum(abs(s - centre) >= abs(observed - centre) for s in stats)
    return extreme / len(stats)


def test_paired_difference_against_enumerated_wilcoxon_and_its_own_interval():
    policy = [0.010, 0.012, 0.011, 0.020, 0.009, 0.015, 0.013, 0.0105]
    reference = [0.015, 0.0145, 0.019, 0.0213, 0.016, 0.0138, 0.0202, 0.018]  # no tied |d|
    result = paired_difference(policy, reference, 11)
    d = np.asarray(policy) - np.asarray(reference)
    assert result.n == 8
    assert result.mean == pytest.approx(d.mean())
    assert result.p_value == pytest.approx(_exact_wilcoxon(d))
    assert (result.low, result.high) == pytest.approx(mean_interval(d, 11)[1:])
    assert result.high < 0  # the policy is lower on every seed but one: the interval says so


def test_signed_rank_p_with_ties_is_exact_and_above_fourteen_approximate():
    """Five equal negative differences (tied |d|): every sign pattern, p = 2 / 32; a tie of
    +1 and -1 among three: the patterns of mid-ranks, by enumeration; 20 differences: scipy's
    normal approximation."""
    assert signed_rank_p([-0.01] * 5) == pytest.approx(2 / 32)
    assert signed_rank_p([1.0, -1.0, 2.0]) == pytest.approx(
        _exact_wilcoxon_midranks(np.array([1.0, -1.0, 2.0]))
    )
    assert signed_rank_p([0.0, 0.0]) == 1.0
    from scipy import stats

    d = np.linspace(-0.5, 2.0, 20)
    assert signed_rank_p(d) == pytest.approx(stats.wilcoxon(d, method="approx").pvalue)


def _exact_wilcoxon_midranks(d: np.ndarray) -> float:
    ranks = np.array([np.mean([k + 1 for k, v in enumerate(sorted(np.abs(d))) if v == a]) for a in np.abs(d)])
    observed = ranks[d > 0].sum()
    centre = ranks.sum() / 2
    sums = [
        sum(r for r, s in zip(ranks, signs, strict=True) if s)
        for signs in itertools.product((0, 1), repeat=d.size)
    ]
    return sum(abs(t - centre) >= abs(observed - centre) - 1e-12 for t in sums) / len(sums)


def test_paired_difference_skips_undefined_pairs_and_equal_runs():
    result = paired_difference([1.0, None, 3.0, math.nan], [1.0, 2.0, 3.0, 4.0], 0)
    assert (result.n, result.mean, result.low, result.high, result.p_value) == (2, 0.0, 0.0, 0.0, 1.0)
    none = paired_difference([None], [1.0], 0)
    assert none.n == 0 and math.isnan(none.mean) and math.isnan(none.p_value)
    with pytest.raises(ValueError, match="same seeds"):
        paired_difference([1.0], [1.0, 2.0], 0)
