"""What ``write_figures`` asks the figure module to draw (``experiments.benchmark.report``).

The drawing and the PNG encoding are stood in for (they are matplotlib's, tested in
``test_benchmark_plot.py``); pinned here is what reaches them: one figure per metric of
:data:`METRICS` in that order, saved as ``<metric>.png`` in the folder given, titled and
labelled with the metric's title and unit, its values ``(mean, low, high)`` per (policy,
scenario) with NaNs where no seed defines the metric, and no entry for a pair that does not
apply.
"""

from __future__ import annotations

import math

import pytest

from formation_env.experiments.benchmark import report
from formation_env.experiments.benchmark.cells import METRICS


def _rows() -> list[dict]:
    base = {m: None for m in METRICS}
    return [
        dict(base, policy="a", scenario="s", seed=0, success=1, steady_rms_error=0.02),
        dict(base, policy="a", scenario="s", seed=1, success=0, steady_rms_error=0.04),
        dict(base, policy="b", scenario="s", seed=0, success=1, steady_rms_error=0.01),
        dict(base, policy="b", scenario="s", seed=1, success=1, steady_rms_error=0.01),
    ]


@pytest.fixture
def drawn(tmp_path, monkeypatch):
    import formation_env.viz.benchmark_plot as plot
    import formation_env.viz.figure_io as figure_io

    calls = []

    def metric_figure(values, policies, scenarios, *, title, unit):
        calls.append(
            {"values": values, "policies": policies, "scenarios": scenarios, "title": title, "unit": unit}
        )
        return ("figure", title)

    def save_figure(fig, path):
        path.write_text(repr(fig))
        return path

    monkeypatch.setattr(plot, "metric_figure", metric_figure)
    monkeypatch.setattr(figure_io, "save_figure", save_figure)
    policies, scenarios = ["a", "b"], ["s", "t"]
    summary = report.summarize(_rows(), policies, scenarios, {("b", "t"): "no learner"})
    written = report.write_figures(summary, policies, scenarios, tmp_path)
    return tmp_path, written, {c["title"]: c for c in calls}, calls


def test_one_figure_per_metric_in_order_named_after_it(drawn):
    folder, written, _, calls = drawn
    assert written == [folder / f"{m}.png" for m in METRICS]
    assert len(calls) == len(METRICS)
    assert all(c["policies"] == ["a", "b"] and c["scenarios"] == ["s", "t"] for c in calls)
    assert (folder / "success.png").read_text() == repr(("figure", "success rate"))


@pytest.mark.parametrize(
    ("metric", "title", "unit"),
    [
        ("success", "success rate", ""),
        ("steady_rms_error", "steady RMS edge error", "m"),
        ("settling_time", "settling time", "s"),
        ("drift_speed", "centroid drift speed", "m/s"),
        ("effort", "control effort", "m^2/s"),
        ("collisions", "collisions per episode", ""),
    ],
)
def test_each_figure_has_its_metrics_title_and_unit(drawn, metric, title, unit):
    _, _, by_title, calls = drawn
    assert by_title[title]["unit"] == unit
    assert calls[list(METRICS).index(metric)]["title"] == title


def test_the_values_are_each_pairs_interval_without_the_pairs_not_run(drawn):
    _, _, by_title, _ = drawn
    success = by_title["success rate"]["values"]
    assert set(success) == {("a", "s"), ("b", "s"), ("a", "t")}  # (b, t) does not apply
    # Wilson, 1 of 2 at 95 %: 0.5 -+ 1.96 sqrt(0.125 + 1.96^2/16) / (1 + 1.96^2/2) = 0.5 -+ 0.4055
    assert success[("a", "s")] == pytest.approx((0.5, 0.0945, 0.9055), abs=1e-3)
    # 2 of 2: (1 + 1.96^2/4) / (1 + 1.96^2/2) - 1.96^2/4 / (1 + 1.96^2/2) = 1 / 2.9208
    assert success[("b", "s")] == pytest.approx((1.0, 0.3424, 1.0), abs=1e-3)
    assert all(math.isnan(v) for v in success[("a", "t")])  # no seed ran there
    rms = by_title["steady RMS edge error"]["values"]
    mean, low, high = rms[("a", "s")]
    assert mean == pytest.approx(0.03) and low < 0.03 < high
    assert rms[("b", "s")] == pytest.approx((0.01, 0.01, 0.01))  # equal values: no width
    settling = by_title["settling time"]["values"]
    assert all(math.isnan(v) for v in settling[("a", "s")])  # no seed defines it
