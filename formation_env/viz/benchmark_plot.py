"""A benchmark metric as a figure: policies side by side per scenario, with their intervals.

:func:`metric_figure` draws one bar per (scenario, policy): the bar is the mean over the
cell's seeds (for ``success``, the success rate), the whisker its 95 % interval (bootstrap
for means, Wilson for rates). Scenarios run along the x axis in sweep order, at most
:data:`PER_PANEL` per panel, panels stacked; one colour per policy, legend on top. A pair
that was not run (absent from ``values``) leaves a gap; a metric undefined on every seed
(NaN) leaves a gap marked ``n/a``. A metric whose means span more than a factor of
:data:`LOG_SPAN` (random commands' errors beside the controllers') is drawn on a log axis, so
that the small differences stay visible; a sweep of few scenarios gets a narrower figure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from matplotlib.figure import Figure

from formation_env.viz.style import FONT_PX, SMALL_FONT_PX

__all__ = ["LOG_SPAN", "PER_PANEL", "metric_figure"]

#: Scenarios per panel.
PER_PANEL = 8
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
        values: ``{(policy, scenario): (value, low, high)}``; NaN: undefined; absent: not run.
        policies, scenarios: the order of bars and groups.
        title: figure title; unit: the axis unit (``"m"``, ``"s"``, ``""``).
    """
    panels = [list(scenarios[k : k + PER_PANEL]) for k in range(0, len(scenarios), PER_PANEL)] or [[]]
    slots = PER_PANEL if len(panels) > 1 else max(len(panels[0]), 1)  # few scenarios: a narrower figure
    width_in = max(7.0, 10.4 * (0.25 + 0.75 * slots / PER_PANEL))
    columns = 3 if width_in >= 9.0 else 2  # legend columns that fit the width
    rows = math.ceil(len(policies) / columns)
    fig = Figure(figsize=(width_in, 0.9 + 0.15 * rows + 2.7 * len(panels)))
    log = _log_scale(values)
    width = 0.8 / max(len(policies), 1)
    small = SMALL_FONT_PX * _PT * 0.75
    axes = fig.subplots(len(panels), 1, squeeze=False)[:, 0]
    for ax, names in zip(axes, panels, strict=True):
        for p, policy in enumerate(policies):
            color = _PALETTE[p % len(_PALETTE)]
            xs, ys, lo, hi = [], [], [], []
            for s, scenario in enumerate(names):
                if (policy, scenario) not in values:
                    continue
                x = s - 0.4 + width * (p + 0.5)
                value, low, high = values[(policy, scenario)]
                if not math.isfinite(value):
                    ax.text(
                        x, 0, "n/a", rotation=90, ha="center", va="bottom", fontsize=small * 0.8, color=color
                    )
                    continue
                xs.append(x)
                ys.append(value)
                if log and math.isfinite(low) and low <= 0:  # a whisker to zero: to the axis' floor
                    low = log
                lo.append(max(0.0, value - low) if math.isfinite(low) else 0.0)
                hi.append(max(0.0, high - value) if math.isfinite(high) else 0.0)
            ax.bar(
                xs,
                ys,
                width=width * 0.9,
                color=color,
                label=policy if ax is axes[0] else None,
                yerr=[lo, hi],
                error_kw={"lw": 0.8, "capsize": 1.5},
            )
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, fontsize=small, rotation=15)
        ax.set_xlim(-0.5, slots - 0.5)
        if log:
            ax.set_yscale("log")
            ax.set_ylim(bottom=log)
        ax.set_ylabel((unit or title) + (", log scale" if log else ""), fontsize=small)
        ax.tick_params(axis="y", labelsize=small)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"{title}: mean over seeds, 95 % interval", fontsize=FONT_PX * _PT * 0.85, y=0.995)
    fig.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, 0.965),
        ncol=min(len(policies), columns),
        fontsize=small,
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95 - 0.03 * rows / len(panels)))
    return fig


#: A metric whose positive means span more than this factor is drawn on a log axis.
LOG_SPAN = 20.0


def _log_scale(values: Mapping[tuple[str, str], tuple[float, float, float]]) -> float | None:
    """The floor of a log y axis when every mean is positive and they span more than
    :data:`LOG_SPAN` (random commands' 0.26 m beside controllers' 0.01 m), else None (a metric
    with zeros, such as collision counts, stays linear). The floor is a third of the smallest
    mean; a whisker reaching zero stops on it."""
    means = [v for v, _, _ in values.values() if math.isfinite(v)]
    if not means or min(means) <= 0 or max(means) / min(means) <= LOG_SPAN:
        return None
    return min(means) / 3.0
