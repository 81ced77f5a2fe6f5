"""Benchmark figures: a log axis where the means span decades, a narrow figure for few scenarios."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("matplotlib")

from formation_env.viz.benchmark_plot import LOG_SPAN, PER_PANEL, metric_figure


def _values(means: dict[str, float]) -> dict:
    return {(p, "s"): (m, 0.0 if m == 0 else 0.9 * m, 1.1 * m) for p, m in means.items()}


def test_means_spanning_decades_get_a_log_axis_with_zero_whiskers_on_its_floor():
    values = _values({"thesis": 0.012, "zero": 0.08, "random": 0.26})  # 21.7x > LOG_SPAN
    fig = metric_figure(values, ["thesis", "zero", "random"], ["s"], title="steady RMS", unit="m")
    ax = fig.axes[0]
    assert 0.26 / 0.012 > LOG_SPAN and ax.get_yscale() == "log"
    assert ax.get_ylim()[0] == pytest.approx(0.012 / 3)
    assert "log scale" in ax.get_ylabel()


def test_close_means_or_zeros_keep_a_linear_axis():
    close = metric_figure(_values({"a": 0.012, "b": 0.05}), ["a", "b"], ["s"], title="t", unit="m")
    assert close.axes[0].get_yscale() == "linear"
    with_zero = metric_figure(
        _values({"a": 0.0, "b": 12.0, "c": 0.1}), ["a", "b", "c"], ["s"], title="t", unit=""
    )
    assert with_zero.axes[0].get_yscale() == "linear"  # collisions: zeros beside counts


def test_few_scenarios_make_a_narrower_figure_without_empty_slots():
    few = metric_figure(_values({"a": 1.0}), ["a"], ["s"], title="t", unit="")
    many = {("a", f"s{k}"): (1.0, 0.9, 1.1) for k in range(2 * PER_PANEL)}
    wide = metric_figure(many, ["a"], [f"s{k}" for k in range(2 * PER_PANEL)], title="t", unit="")
    assert few.get_figwidth() < wide.get_figwidth()
    assert few.axes[0].get_xlim() == (-0.5, 0.5)
    assert wide.axes[0].get_xlim() == (-0.5, PER_PANEL - 0.5)
    assert not math.isnan(few.get_figheight())
