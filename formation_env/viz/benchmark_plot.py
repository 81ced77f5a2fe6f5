"""A benchmark metric as a figure: policies side by side per scenario, with their intervals.

:func:`metric_figure` draws one bar per (scenario, policy): the bar is the mean over the
cell's seeds (for ``success``, the success rate), the whisker its 95 % interval (bootstrap
for means, Wilson for rates). Scenarios run along the x axis in sweep order, at most
:data:`PER_PANEL` per panel, panels stacked; one colour per policy, legend on top. A pair
that was not run (absent from ``values``) leaves a gap; a metric undefined on every seed
(NaN) leaves a gap marked ``n/a``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from matplotlib.figure import Figure

from formation_env.viz.style import FONT_PX, SMALL_FONT_PX

__all__ = ["PER_PANEL", "metric_figure"]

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
    fig = Figure(figsize=(10.4, 0.9 + 2.7 * len(panels)))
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
        ax.set_xlim(-0.5, PER_PANEL - 0.5)
        ax.set_ylabel(unit or title, fontsize=small)
        ax.tick_params(axis="y", labelsize=small)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"{title}: mean over seeds, 95 % interval", fontsize=FONT_PX * _PT * 0.85)
    fig.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, 0.97),
        ncol=min(len(policies), 3),
        fontsize=small,
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95 - 0.025 * math.ceil(len(policies) / 3)))
    return fig
