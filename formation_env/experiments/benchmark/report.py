"""A sweep's outputs: ``cells.csv``, ``summary.csv``, ``summary.md`` and one figure per metric.

* ``cells.csv``: one row per cell (:data:`~formation_env.experiments.benchmark.cells.ROW_FIELDS`),
  sorted by policy, scenario and seed in sweep order; floats with 10 significant digits,
  undefined values empty.
* ``summary.csv``: one row per (policy, scenario): ``n`` (seeds), ``success_rate`` with its
  95 % Wilson interval (``success_low``, ``success_high``), and for every other metric
  ``<metric>_mean``, ``_low``, ``_high`` (95 % interval of the mean over the seeds where it
  is defined: the wider of the studentized bootstrap and Student's t,
  :func:`~formation_env.experiments.benchmark.stats.mean_interval`) and ``_n`` (how
  many seeds define it); ``not_applicable``: why a policy was not run on a scenario (empty
  when it was). **Paired with the reference policy** (the first of the sweep's policies) on
  the same (scenario, seed) cells, in every other policy's rows: ``reference`` (its label),
  ``success_wins`` / ``success_losses`` (seeds where only this policy / only the reference
  succeeded) and ``success_p`` (McNemar's exact test), and per metric ``<metric>_diff``,
  ``_diff_low``, ``_diff_high`` (mean of ``policy - reference`` over the seeds where both are
  defined, with its 95 % interval) and ``_diff_p`` (Wilcoxon signed-rank); the p-values are
  empty where both policies' cells are the same on every seed (one episode repeated).
* ``summary.md``: the headline metrics as scenario x policy tables, then the same metrics
  paired with the reference.
* ``figures/<metric>.png``: :func:`formation_env.viz.benchmark_plot.metric_figure`.

``outputs.json`` records a digest of what the outputs were made from; a rerun whose cells,
plan and code are unchanged writes nothing. Every file is written atomically (temporary
file, then rename); ``figures/`` is written as a
whole (a new folder renamed into place after its last figure, before ``summary.md``), so a
sweep killed while drawing leaves the previous sweep's figures and summary together.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from formation_env.experiments.benchmark.cells import METRICS, ROW_FIELDS
from formation_env.experiments.benchmark.stats import (
    mcnemar_exact,
    mean_interval,
    paired_difference,
    stable_seed,
    wilson_interval,
)
from formation_env.experiments.runner import atomic_directory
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


#: Paired columns of each metric but success in ``summary.csv``.
PAIRED_PARTS = ("diff", "diff_low", "diff_high", "diff_p")


def summary_fields() -> list[str]:
    """Columns of ``summary.csv``."""
    fields = ["policy", "scenario", "n", "success_rate", "success_low", "success_high"]
    for metric in METRICS:
        if metric != "success":
            fields += [f"{metric}_{part}" for part in ("mean", "low", "high", "n")]
    fields += ["reference", "success_wins", "success_losses", "success_p"]
    for metric in METRICS:
        if metric != "success":
            fields += [f"{metric}_{part}" for part in PAIRED_PARTS]
    return [*fields, "not_applicable"]


def _paired(
    cells: Sequence[dict[str, Any]], reference: Sequence[dict[str, Any]], policy: str, scenario: str
) -> dict[str, Any]:
    """The paired columns of ``policy``'s row on ``scenario`` against the reference's cells."""
    theirs = {int(r["seed"]): r for r in reference}
    pairs = [
        (r, theirs[int(r["seed"])])
        for r in sorted(cells, key=lambda r: int(r["seed"]))
        if int(r["seed"]) in theirs
    ]
    if not pairs:
        return {}
    # Both policies' cells the same on every seed: one episode counted n times (no noise, a
    # deterministic policy), which no test can take as n observations: no p-value.
    repeated = all(_same_cells([a for a, _ in pairs])) and all(_same_cells([b for _, b in pairs]))
    wins, losses, p = mcnemar_exact(
        [bool(int(a["success"])) for a, _ in pairs], [bool(int(b["success"])) for _, b in pairs]
    )
    out: dict[str, Any] = {
        "success_wins": wins,
        "success_losses": losses,
        "success_p": math.nan if repeated else p,
    }
    for metric in METRICS:
        if metric == "success":
            continue
        mine = [None if a.get(metric) is None else float(a[metric]) for a, _ in pairs]
        ref = [None if b.get(metric) is None else float(b[metric]) for _, b in pairs]
        result = paired_difference(mine, ref, stable_seed(policy, scenario, metric, "paired"))
        if result.n:
            out.update(
                {
                    f"{metric}_diff": result.mean,
                    f"{metric}_diff_low": result.low,
                    f"{metric}_diff_high": result.high,
                    f"{metric}_diff_p": math.nan if repeated else result.p_value,
                }
            )
    return out


def _same_cells(cells: Sequence[dict[str, Any]]) -> list[bool]:
    """Per metric, whether every cell holds the same value."""
    return [len({c.get(m) for c in cells}) == 1 for m in METRICS]


def summarize(
    rows: Sequence[dict[str, Any]],
    policies: Sequence[str],
    scenarios: Sequence[str],
    skipped: dict[tuple[str, str], str] | None = None,
) -> list[dict[str, Any]]:
    """One ``summary.csv`` row per (policy, scenario) in sweep order (module docstring); a pair
    in ``skipped`` has ``n`` 0, empty figures and its reason in ``not_applicable``. The first
    of ``policies`` is the reference of the paired columns."""
    skipped = skipped or {}
    reference = policies[0] if policies else None
    by_pair: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        by_pair.setdefault((r["policy"], r["scenario"]), []).append(r)
    out = []
    for policy in policies:
        for scenario in scenarios:
            cells = by_pair.get((policy, scenario), [])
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
                mean, lo, hi = mean_interval(values, stable_seed(policy, scenario, metric))
                summary.update(
                    {
                        f"{metric}_mean": mean,
                        f"{metric}_low": lo,
                        f"{metric}_high": hi,
                        f"{metric}_n": len(values),
                    }
                )
            if policy != reference and cells:
                summary["reference"] = reference
                summary.update(_paired(cells, by_pair.get((reference, scenario), []), policy, scenario))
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
        "Each entry: the mean over the seeds and its 95 % interval (studentized bootstrap widened to "
        "Student's t where that is wider; Wilson for the success rate); metrics are defined in "
        'docs/metrics.md ("Benchmark cells").'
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
    lines += _paired_markdown(by_key, policies, scenarios)
    return "\n".join(lines) + "\n"


#: A paired comparison below this p-value is marked in ``summary.md``.
SIGNIFICANT = 0.05


def _paired_text(summary: dict[str, Any], metric: str) -> str:
    """One ``summary.md`` entry of the paired tables (``–`` where nothing was paired)."""
    if summary.get("not_applicable") or summary.get("reference") is None:
        return "–"
    if metric == "success":
        wins, losses, p = summary.get("success_wins"), summary.get("success_losses"), summary.get("success_p")
        if wins is None:
            return "–"
        text = f"+{wins} / −{losses}"
        if not math.isfinite(p):
            return f"{text} (one episode)"
        return f"**{text}** (p {p:.3f})" if p < SIGNIFICANT else f"{text} (p {p:.2f})"
    mean = summary.get(f"{metric}_diff")
    if mean is None:
        return "–"
    fmt = METRIC_INFO[metric][2]
    signed = lambda v: ("+" if v > 0 else "") + fmt.format(v)  # noqa: E731
    low, high, p = (summary[f"{metric}_diff_{part}"] for part in ("low", "high", "p"))
    text = signed(mean)
    if signed(low) != text or signed(high) != text:  # an interval that shows at this precision
        text += f" ({signed(low)} to {signed(high)})"
    if not math.isfinite(p):
        return f"{text} (one episode)"
    return f"**{text}** p {p:.3f}" if p < SIGNIFICANT else f"{text} p {p:.2f}"


def _paired_markdown(
    by_key: dict[tuple[str, str], dict[str, Any]], policies: Sequence[str], scenarios: Sequence[str]
) -> list[str]:
    """The paired section of ``summary.md``: each headline metric, policy minus reference."""
    if len(policies) < 2:
        return []
    reference, others = policies[0], policies[1:]
    lines = [
        "",
        f"## Paired with `{reference}`",
        "",
        f"Each policy against `{reference}` on the same (scenario, seed) episodes. Success: seeds "
        f"where only the policy succeeded / only `{reference}` did, and McNemar's exact p. Other "
        "metrics: mean per-seed difference (policy minus reference) with its 95 % interval and the "
        f"Wilcoxon signed-rank p. **Bold**: p < {SIGNIFICANT}. *One episode*: both policies' cells "
        "are the same on every seed (no noise, deterministic policies), so the seeds are one "
        "episode repeated and no test applies.",
    ]
    for metric in HEADLINE:
        title, unit, _ = METRIC_INFO[metric]
        lines += ["", f"### {title}" + (f" ({unit})" if unit else ""), ""]
        lines.append("| scenario | " + " | ".join(f"`{p}`" for p in others) + " |")
        lines.append("|---|" + "---|" * len(others))
        for scenario in scenarios:
            lines.append(
                f"| {scenario} | "
                + " | ".join(_paired_text(by_key[(p, scenario)], metric) for p in others)
                + " |"
            )
    return lines


def comparison_section(summary_csv: Path, command: str) -> str:
    """The ``index.md`` section of the reproduction's learned-vs-controller sweep: per scenario
    and policy, success, steady RMS, settling time and the others' peak displacement.
    ``command`` is the sweep's full command line, ``--out`` included."""
    with open(summary_csv, newline="") as fh:
        summary = list(csv.DictReader(fh))
    folder = summary_csv.parent.name
    lines = [
        "## Learned policies vs the thesis controller",
        "",
        f"The shipped models beside the thesis controller on the same episodes (`{folder}/`:",
        f"`summary.md`, `cells.csv`, `figures/`; regenerate: `{command}`).",
        "`learned:join_near@learner+thesis`: the trained joiner drives the scenario's learner",
        "(nexus_2) and the thesis controller the rest; `learned:formation`: every robot runs the",
        "shared policy. Means over the seeds (95 % interval where the seeds differ).",
        "",
        "| scenario | policy | success | steady RMS (m) | settling time (s) | others' peak displacement (m) |",
        "|---|---|---|---|---|---|",
    ]
    for row in sorted(summary, key=lambda r: r["scenario"]):
        text_fields = ("policy", "scenario", "reference", "not_applicable")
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
    """Write every output of a finished sweep into ``out``; returns ``{name: path}``.

    Outputs that are up to date are not written again: ``outputs.json`` keeps a digest of what
    they were made from (the cells, the plan, the command and this module's code); when it
    matches and every file is there, nothing is computed or drawn.
    """
    order = {(p, s): k for k, (p, s) in enumerate((p, s) for p in policies for s in scenarios)}
    rows = sorted(rows, key=lambda r: (order[(r["policy"], r["scenario"])], int(r["seed"])))
    cells_text = csv_text(rows, ROW_FIELDS)
    names = ["cells.csv", "summary.csv", "summary.md"]
    if figures:
        names += [f"figures/{metric}.png" for metric in FIGURE_METRICS]
    digest = _outputs_digest(cells_text, policies, scenarios, seeds, command, skipped, names)
    if _outputs_up_to_date(out, digest, names):
        return {name: out / name for name in names}
    summary = summarize(rows, policies, scenarios, skipped)
    paths = {"cells.csv": write_text_atomic(out / "cells.csv", cells_text)}
    if figures:  # the whole folder replaces the old one, then the summary that goes with it
        with atomic_directory(out / "figures", force=True) as tmp:
            written = write_figures(summary, policies, scenarios, tmp)
        for path in written:
            paths[f"figures/{path.name}"] = out / "figures" / path.name
    paths["summary.csv"] = write_text_atomic(out / "summary.csv", csv_text(summary, summary_fields()))
    paths["summary.md"] = write_text_atomic(
        out / "summary.md", summary_markdown(summary, policies, scenarios, seeds, command)
    )
    write_text_atomic(
        out / OUTPUTS_RECORD, json.dumps({"inputs_sha256": digest, "files": names}, indent=1) + "\n"
    )
    return dict(sorted(paths.items(), key=lambda kv: (kv[0].startswith("figures/"), kv[0])))


#: The record of what a sweep's outputs were made from (:func:`write_outputs`).
OUTPUTS_RECORD = "outputs.json"


def _outputs_digest(
    cells_text: str,
    policies: Sequence[str],
    scenarios: Sequence[str],
    seeds: Sequence[int],
    command: str | None,
    skipped: dict[tuple[str, str], str] | None,
    names: Sequence[str],
) -> str:
    """SHA-256 of everything the outputs depend on, the code that draws them included."""
    h = hashlib.sha256()
    plan = {
        "policies": list(policies),
        "scenarios": list(scenarios),
        "seeds": [int(s) for s in seeds],
        "command": command,
        "skipped": sorted([p, s, r] for (p, s), r in (skipped or {}).items()),
        "files": list(names),
    }
    h.update(json.dumps(plan, sort_keys=True).encode("utf-8") + b"\0" + cells_text.encode("utf-8"))
    here = Path(__file__).resolve().parent
    for code in (here / "report.py", here / "stats.py", here.parents[1] / "viz" / "benchmark_plot.py"):
        h.update(b"\0" + code.read_bytes())
    return h.hexdigest()


def _outputs_up_to_date(out: Path, digest: str, names: Sequence[str]) -> bool:
    try:
        record = json.loads((out / OUTPUTS_RECORD).read_text())
    except (OSError, ValueError):
        return False
    return (
        isinstance(record, dict)
        and record.get("inputs_sha256") == digest
        and all((out / name).is_file() for name in names)
    )
