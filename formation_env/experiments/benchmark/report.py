"""A sweep's outputs: ``cells.csv``, ``summary.csv``, ``summary.md`` and one figure per metric.

* ``cells.csv``: one row per cell (:data:`~formation_env.experiments.benchmark.cells.ROW_FIELDS`),
  sorted by policy, scenario and seed in sweep order; floats with 10 significant digits,
  undefined values empty.
* ``summary.csv``: one row per (policy, scenario): ``n`` (seeds), ``success_rate`` with its
  95 % Wilson interval (``success_low``, ``success_high``), and for every other metric
  ``<metric>_mean``, ``_low``, ``_high`` (95 % percentile bootstrap of the mean over the seeds
  where it is defined, :mod:`~formation_env.experiments.benchmark.stats`) and ``_n`` (how
  many seeds define it); ``not_applicable``: why a policy was not run on a scenario (empty
  when it was).
* ``summary.md``: the headline metrics as scenario x policy tables.
* ``figures/<metric>.png``: :func:`formation_env.viz.benchmark_plot.metric_figure`.

Every file is written atomically (temporary file, then rename).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from formation_env.experiments.benchmark.cells import METRICS, ROW_FIELDS
from formation_env.experiments.benchmark.stats import bootstrap_mean_ci, stable_seed, wilson_interval
from formation_env.util.atomic import write_text_atomic

__all__ = [
    "FIGURE_METRICS",
    "HEADLINE",
    "comparison_section",
    "csv_text",
    "summarize",
    "summary_fields",
    "summary_markdown",
    "write_figures",
    "write_outputs",
]

#: (title, unit, format) of each metric in tables and figures.
METRIC_INFO: dict[str, tuple[str, str, str]] = {
    "success": ("success rate", "", "{:.0%}"),
    "settling_time": ("settling time", "s", "{:.1f}"),
    "steady_rms_error": ("steady RMS edge error", "m", "{:.4f}"),
    "steady_max_abs_error": ("steady max |e|", "m", "{:.4f}"),
    "final_max_abs_error": ("final max |e|", "m", "{:.4f}"),
    "collisions": ("collisions per episode", "", "{:.2f}"),
    "min_gap": ("closest body gap", "m", "{:.3f}"),
    "drift_speed": ("centroid drift speed", "m/s", "{:.4f}"),
    "effort": ("control effort", "m^2/s", "{:.3f}"),
    "events": ("events executed", "", "{:.1f}"),
    "events_missed": ("events missed", "", "{:.2f}"),
    "events_resettled": ("events re-settled", "", "{:.1f}"),
    "resettling_time": ("re-settling time", "s", "{:.1f}"),
    "peak_displacement": ("peak displacement of the others", "m", "{:.3f}"),
    "peak_edge_error": ("peak edge error of the others", "m", "{:.3f}"),
}
#: The metrics ``summary.md`` tabulates.
HEADLINE = ("success", "steady_rms_error", "settling_time", "collisions", "peak_displacement")
#: The metrics that get a figure: every one.
FIGURE_METRICS = METRICS


def _cell_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if not math.isfinite(value) else format(value, ".10g")
    return str(value)


def csv_text(rows: Sequence[dict[str, Any]], fields: Sequence[str]) -> str:
    """CSV text of ``rows`` with columns ``fields`` (``\\n`` line ends)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(fields)
    for row in rows:
        writer.writerow([_cell_text(row.get(f)) for f in fields])
    return out.getvalue()


def summary_fields() -> list[str]:
    """Columns of ``summary.csv``."""
    fields = ["policy", "scenario", "n", "success_rate", "success_low", "success_high"]
    for metric in METRICS:
        if metric != "success":
            fields += [f"{metric}_{part}" for part in ("mean", "low", "high", "n")]
    return [*fields, "not_applicable"]


def summarize(
    rows: Sequence[dict[str, Any]],
    policies: Sequence[str],
    scenarios: Sequence[str],
    skipped: dict[tuple[str, str], str] | None = None,
) -> list[dict[str, Any]]:
    """One ``summary.csv`` row per (policy, scenario) in sweep order (module docstring); a pair
    in ``skipped`` has ``n`` 0, empty figures and its reason in ``not_applicable``."""
    skipped = skipped or {}
    out = []
    for policy in policies:
        for scenario in scenarios:
            cells = [r for r in rows if r["policy"] == policy and r["scenario"] == scenario]
            n = len(cells)
            wins = sum(int(r["success"]) for r in cells)
            low, high = wilson_interval(wins, n)
            summary: dict[str, Any] = {
                "policy": policy,
                "scenario": scenario,
                "n": n,
                "success_rate": wins / n if n else None,
                "success_low": low if n else None,
                "success_high": high if n else None,
                "not_applicable": skipped.get((policy, scenario), ""),
            }
            for metric in METRICS:
                if metric == "success":
                    continue
                values = [float(r[metric]) for r in cells if r.get(metric) is not None]
                mean, lo, hi = bootstrap_mean_ci(values, stable_seed(policy, scenario, metric))
                summary.update(
                    {
                        f"{metric}_mean": mean,
                        f"{metric}_low": lo,
                        f"{metric}_high": hi,
                        f"{metric}_n": len(values),
                    }
                )
            out.append(summary)
    return out


def _interval(summary: dict[str, Any], metric: str) -> tuple[float, float, float]:
    if metric == "success":
        keys = ("success_rate", "success_low", "success_high")
    else:
        keys = (f"{metric}_mean", f"{metric}_low", f"{metric}_high")
    values = [summary.get(k) for k in keys]
    return tuple(math.nan if v is None else float(v) for v in values)  # type: ignore[return-value]


def _formatted(summary: dict[str, Any], metric: str) -> str:
    value, low, high = _interval(summary, metric)
    if not math.isfinite(value):
        return "n/a"
    fmt = METRIC_INFO[metric][2]
    if metric == "success":
        return f"{value:.0%} ({low:.0%}–{high:.0%})"
    text = fmt.format(value)
    if low != high:
        text += f" ({fmt.format(low)}–{fmt.format(high)})"
    return text


def _count(n: int, one: str, many: str | None = None) -> str:
    return f"{n} {one if n == 1 else many or one + 's'}"


def summary_markdown(
    summary: Sequence[dict[str, Any]],
    policies: Sequence[str],
    scenarios: Sequence[str],
    seeds: Sequence[int],
    command: str | None = None,
) -> str:
    """``summary.md``: one scenario x policy table per :data:`HEADLINE` metric."""
    by_key = {(s["policy"], s["scenario"]): s for s in summary}
    lines = ["# Benchmark summary", ""]
    seed_text = (
        f"{seeds[0]}–{seeds[-1]}"
        if list(seeds) == list(range(seeds[0], seeds[-1] + 1))
        else ", ".join(map(str, seeds))
    )
    lines.append(
        f"{len(policies)} policies x {len(scenarios)} scenarios x {len(seeds)} seeds ({seed_text}). "
        "Each entry: the mean over the seeds and its 95 % interval (bootstrap; Wilson for the "
        'success rate); metrics are defined in docs/metrics.md ("Benchmark cells").'
    )
    if command:
        lines += ["", f"Regenerate: `{command}`"]
    skipped = [s for s in summary if s.get("not_applicable")]
    if skipped:
        lines += ["", "Not applicable (not run, `–` below):"]
        lines += [f"- `{s['policy']}` on {s['scenario']}: {s['not_applicable']}" for s in skipped]
    for metric in HEADLINE:
        title, unit, _ = METRIC_INFO[metric]
        lines += ["", f"## {title}" + (f" ({unit})" if unit else ""), ""]
        lines.append("| scenario | " + " | ".join(f"`{p}`" for p in policies) + " |")
        lines.append("|---|" + "---|" * len(policies))
        for scenario in scenarios:
            cells = [
                "–"
                if by_key[(p, scenario)].get("not_applicable")
                else _formatted(by_key[(p, scenario)], metric)
                for p in policies
            ]
            lines.append(f"| {scenario} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def comparison_section(summary_csv: Path, command: str) -> str:
    """The ``index.md`` section of the reproduction's learned-vs-controller sweep: per scenario
    and policy, success, steady RMS, settling time and the others' peak displacement."""
    with open(summary_csv, newline="") as fh:
        summary = list(csv.DictReader(fh))
    folder = summary_csv.parent.name
    lines = [
        "## Learned policies vs the thesis controller",
        "",
        f"The shipped models beside the thesis controller on the same episodes (`{folder}/`:",
        f"`summary.md`, `cells.csv`, `figures/`; regenerate: `{command} --out {folder}`).",
        "`learned:join_near@learner+thesis`: the trained joiner drives the scenario's learner",
        "(nexus_2) and the thesis controller the rest; `learned:formation`: every robot runs the",
        "shared policy. Means over the seeds (95 % interval where the seeds differ).",
        "",
        "| scenario | policy | success | steady RMS (m) | settling time (s) | others' peak displacement (m) |",
        "|---|---|---|---|---|---|",
    ]
    for row in sorted(summary, key=lambda r: r["scenario"]):
        text_fields = ("policy", "scenario", "not_applicable")
        parsed = {k: v if k in text_fields else (float(v) if v else None) for k, v in row.items()}
        if parsed.get("not_applicable"):
            continue
        cells = [
            _formatted(parsed, m)
            for m in ("success", "steady_rms_error", "settling_time", "peak_displacement")
        ]
        lines.append(f"| {row['scenario']} | `{row['policy']}` | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_figures(
    summary: Sequence[dict[str, Any]], policies: Sequence[str], scenarios: Sequence[str], folder: Path
) -> list[Path]:
    """``folder/<metric>.png`` for each of :data:`FIGURE_METRICS` (needs matplotlib)."""
    from formation_env.viz.benchmark_plot import metric_figure  # matplotlib: the 'render' extra
    from formation_env.viz.figure_io import save_figure

    by_key = {(s["policy"], s["scenario"]): s for s in summary}
    written = []
    for metric in FIGURE_METRICS:
        title, unit, _ = METRIC_INFO[metric]
        values = {key: _interval(s, metric) for key, s in by_key.items() if not s.get("not_applicable")}
        fig = metric_figure(values, policies, scenarios, title=title, unit=unit)
        written.append(save_figure(fig, folder / f"{metric}.png"))
    return written


def write_outputs(
    out: Path,
    rows: Sequence[dict[str, Any]],
    policies: Sequence[str],
    scenarios: Sequence[str],
    seeds: Sequence[int],
    *,
    command: str | None = None,
    figures: bool = True,
    skipped: dict[tuple[str, str], str] | None = None,
) -> dict[str, Path]:
    """Write every output of a finished sweep into ``out``; returns ``{name: path}``."""
    order = {(p, s): k for k, (p, s) in enumerate((p, s) for p in policies for s in scenarios)}
    rows = sorted(rows, key=lambda r: (order[(r["policy"], r["scenario"])], int(r["seed"])))
    summary = summarize(rows, policies, scenarios, skipped)
    paths = {
        "cells.csv": write_text_atomic(out / "cells.csv", csv_text(rows, ROW_FIELDS)),
        "summary.csv": write_text_atomic(out / "summary.csv", csv_text(summary, summary_fields())),
        "summary.md": write_text_atomic(
            out / "summary.md", summary_markdown(summary, policies, scenarios, seeds, command)
        ),
    }
    if figures:
        for path in write_figures(summary, policies, scenarios, out / "figures"):
            paths[f"figures/{path.name}"] = path
    return paths
