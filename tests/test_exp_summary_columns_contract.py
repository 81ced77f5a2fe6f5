"""``summary.csv``'s columns in the documented order and the edges of the summary's statistics
(``experiments.benchmark.report`` and ``.stats``):

* the columns, written out from ``report``'s docstring: ``policy, scenario, n``, the success
  rate and its interval, ``<metric>_mean/_low/_high/_n`` for every metric but success in
  :data:`METRICS` order, then the paired ``reference, success_wins, success_losses,
  success_p`` and ``<metric>_diff/_diff_low/_diff_high/_diff_p``, then ``not_applicable``;
  the header of a written ``summary.csv`` is that list;
* :func:`mean_interval` takes a confidence level strictly inside (0, 1), and
  :func:`paired_difference` with no defined pair is all NaN.
"""

from __future__ import annotations

import csv
import io
import math

import pytest

from formation_env.experiments.benchmark import report
from formation_env.experiments.benchmark.cells import METRICS
from formation_env.experiments.benchmark.stats import mean_interval, paired_difference

OTHERS = [
    "settling_time",
    "steady_rms_error",
    "steady_max_abs_error",
    "final_max_abs_error",
    "collisions",
    "min_gap",
    "drift_speed",
    "effort",
    "events",
    "events_missed",
    "events_resettled",
    "resettling_time",
    "peak_displacement",
    "peak_edge_error",
]


def test_summary_columns_in_the_documented_order():
    assert [m for m in METRICS if m != "success"] == OTHERS
    expected = ["policy", "scenario", "n", "success_rate", "success_low", "success_high"]
    for metric in OTHERS:
        expected += [f"{metric}_mean", f"{metric}_low", f"{metric}_high", f"{metric}_n"]
    expected += ["reference", "success_wins", "success_losses", "success_p"]
    for metric in OTHERS:
        expected += [f"{metric}_diff", f"{metric}_diff_low", f"{metric}_diff_high", f"{metric}_diff_p"]
    expected.append("not_applicable")
    assert report.summary_fields() == expected


def _rows():
    base = {m: None for m in METRICS}
    return [
        dict(base, policy="a", scenario="s", seed=0, key="k", success=0, effort=1.0),
        dict(base, policy="a", scenario="s", seed=1, key="k", success=0, effort=2.0),
        dict(base, policy="b", scenario="s", seed=0, key="k", success=1, effort=1.5),
        dict(base, policy="b", scenario="s", seed=1, key="k", success=1, effort=2.5),
    ]


def test_a_written_summary_csv_has_those_columns_and_the_paired_counts(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "write_figures", lambda *args: [])
    report.write_outputs(tmp_path, _rows(), ["a", "b"], ["s"], [0, 1], figures=False)
    text = (tmp_path / "summary.csv").read_text()
    reader = csv.DictReader(io.StringIO(text))
    assert reader.fieldnames == report.summary_fields()
    a, b = list(reader)
    assert (a["policy"], a["scenario"], a["n"], a["reference"], a["success_wins"]) == ("a", "s", "2", "", "")
    assert (b["policy"], b["reference"], b["success_wins"], b["success_losses"]) == ("b", "a", "2", "0")
    assert float(b["success_p"]) == pytest.approx(0.5)  # McNemar exact: 2 * 0.5^2
    # both seeds 0.5 apart: Wilcoxon, 2 of the 4 sign patterns as extreme
    assert float(b["effort_diff"]) == pytest.approx(0.5) and float(b["effort_diff_p"]) == pytest.approx(0.5)
    assert b["settling_time_diff"] == "" and b["settling_time_diff_p"] == ""  # undefined: not paired
    assert (a["effort_mean"], a["effort_n"], b["not_applicable"]) == ("1.5", "2", "")


@pytest.mark.parametrize("confidence", [0.0, 1.0, 1.5, -0.5])
def test_a_confidence_level_outside_zero_one_is_refused(confidence):
    with pytest.raises(ValueError, match=r"confidence: must lie in \(0, 1\)"):
        mean_interval([0.1, 0.2, 0.4], 0, confidence=confidence)


def test_a_confidence_level_just_inside_is_taken():
    mean, low, high = mean_interval([0.1, 0.2, 0.4], 0, confidence=0.999)
    assert low < mean < high


def test_no_defined_pair_is_nan_throughout():
    result = paired_difference([None, math.nan], [1.0, None], 0)
    assert result.n == 0
    assert all(math.isnan(v) for v in (result.mean, result.low, result.high, result.p_value))
