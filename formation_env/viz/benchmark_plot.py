"""A benchmark metric as a figure: policies side by side per scenario, with their intervals.

:func:`metric_figure` draws one horizontal bar per (scenario, policy): the bar is the mean
over the cell's seeds (for ``success``, the success rate), the whisker its 95 % interval
(bootstrap for means, Wilson for rates), grouped by scenario (top to bottom in sweep order)
with one colour per policy. Missing values (a metric undefined on every seed) leave a gap and
an ``n/a`` label.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from matplotlib.figure import Figure

from formation_env.viz.style import FONT_PX, SMALL_FONT_PX

__all__ = ["metric_figure"]

_PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#7f7f7f", "#17becf")
_PT = 72 / 100  # points per pixel at the figures' 100 dpi


def metric_figure(
    values: Mapping[tuple[str, str], tuple[float, float, float]],
    policies: Sequence[str],
    scenarios: Sequence[str],
    *,
    title: str,
    unit: str,
) -> Figure:
    """The figure of one metric.

    Args:
        values: ``{(policy, scenario): (value, low, high)}``; NaN or absent: undefined.
        policies, scenarios: the order of bars and groups.
        title: figure title; unit: the axis unit (``"m"``, ``"s"``, ``""``).
    """
    group = len(policies) + 1
    height = max(3.0, 0.22 * group * len(scenarios) + 1.5)
    fig = Figure(figsize=(10.4, height))
    ax = fig.add_subplot(1, 1, 1)
    for p, policy in enumerate(policies):
        ys, xs, lo, hi, gaps = [], [], [], [], []
        for s, scenario in enumerate(scenarios):
            y = s * group + p
            value, low, high = values.get((policy, scenario), (math.nan,) * 3)
            if not math.isfinite(value):
                gaps.append(y)
                continue
            ys.append(y)
            xs.append(value)
            lo.append(max(0.0, value - low) if math.isfinite(low) else 0.0)
            hi.append(max(0.0, high - value) if math.isfinite(high) else 0.0)
        color = _PALETTE[p % len(_PALETTE)]
        ax.barh(
            ys, xs, height=0.8, color=color, label=policy, xerr=[lo, hi], error_kw={"lw": 1, "capsize": 2}
        )
        for y in gaps:
            ax.text(0, y, " n/a", va="center", fontsize=SMALL_FONT_PX * _PT * 0.7, color=color)
    ax.set_yticks([s * group + (len(policies) - 1) / 2 for s in range(len(scenarios))])
    ax.set_yticklabels(list(scenarios), fontsize=SMALL_FONT_PX * _PT * 0.8)
    ax.invert_yaxis()
    ax.set_xlabel(f"{title} ({unit})" if unit else title, fontsize=FONT_PX * _PT * 0.8)
    ax.set_title(f"{title}: mean over seeds, 95 % interval", fontsize=FONT_PX * _PT * 0.9)
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize=SMALL_FONT_PX * _PT * 0.7, loc="best")
    fig.tight_layout()
    return fig
