"""Collect a finished ``formation`` run (the shared policy) into ``results/train/``.

``python -m benchmarks.training_results runs/formation --out results/train`` copies the run's
``eval.json``, ``config.yaml``, ``learning_curve.csv`` and ``model.zip`` into
``OUT/<run>/``, draws ``learning_curve.png`` (validation steady RMS edge error and collision
steps against rows trained) and writes ``OUT/<run>/summary.md``: the learned policy and the
thesis controller on the held-out churn episodes and on the thesis scenarios. Written
atomically.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

from formation_env.experiments.benchmark.stats import paired_difference
from formation_env.util.atomic import write_bytes_atomic, write_text_atomic

__all__ = ["collect", "method_of", "paired_lines", "summary"]

FILES = ("eval.json", "config.yaml", "learning_curve.csv", "model.zip")


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def method_of(report: dict[str, Any], algorithm: str = "ppo") -> str:
    """How a run's learned policy was made: its algorithm (``report["algorithm"]``, else
    ``algorithm``), ``DAgger`` (a budget of imitation only: its last round may overshoot it by a
    few rows) or ``DAgger + <algorithm>``."""
    label = str(report.get("algorithm") or algorithm).upper().replace("MASKED_", "Masked")
    if report.get("backend") == "rllib":  # RLlib's own PPO, whatever the config's algorithm name
        label = "RLlib PPO"
    imitation = int(report.get("imitation_steps", 0) or 0)
    if not imitation:
        return label
    asked = report.get("requested_timesteps") or report.get("total_timesteps") or report.get("timesteps", 0)
    return "DAgger" if asked <= imitation else f"DAgger + {label}"


def paired_lines(results: dict[str, Any]) -> list[str]:
    """Each driver against the thesis controller on the same churn episodes: the mean per-episode
    difference of the steady RMS (95 % Student-t interval, Wilcoxon signed-rank p) and of the
    events re-settled."""
    reference = results.get("thesis", {}).get("churn", {}).get("episodes")
    lines = []
    for name, per in results.items():
        mine = per["churn"].get("episodes")
        if (
            name == "thesis"
            or not mine
            or not reference
            or [e["seed"] for e in mine] != [e["seed"] for e in reference]
        ):
            continue
        rms = paired_difference([e["steady_rms"] for e in mine], [e["steady_rms"] for e in reference], seed=0)
        settled = paired_difference(
            [e["resettled"] for e in mine], [e["resettled"] for e in reference], seed=0
        )
        lines.append(
            f"Paired with the thesis controller on the same {rms.n} churn episodes, {name}: steady RMS "
            f"{rms.mean:+.4f} m per episode (95 % CI {rms.low:+.4f} to {rms.high:+.4f} m; Wilcoxon p = {rms.p_value:.2g}); "
            f"events re-settled {settled.mean:+.2f} per episode ({settled.low:+.2f} to {settled.high:+.2f}; p = {settled.p_value:.2g})."
        )
        lines.append("")
    return lines


def summary(report: dict[str, Any], run: str) -> str:
    """The Markdown tables of one formation run's ``eval.json``."""
    results = report["results"]
    lo, hi = report["test_seeds"]
    lines = [
        f"### {run}: {method_of(report, 'masked_ppo')}, {report['timesteps']:,} rows; held-out churn seeds {lo}–{hi - 1}",
        "",
        f"`{report['command']}`",
        "",
        "| churn episodes (60 s) | steady RMS edge error, m | settling time, s | episodes with collisions "
        "| collision steps per episode | events re-settled | re-settling time median, s |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, per in results.items():
        s = per["churn"]["summary"]
        lines.append(
            f"| {name} | {_fmt(s['steady_rms_mean'], 4)} | {_fmt(s['settling_time_mean'], 1)} | "
            f"{s['episodes_with_collisions']}/{s['episodes']} | {_fmt(s['collision_steps_mean'], 1)} | "
            f"{s['resettled']}/{s['events']} | {_fmt(s['resettling_time_median'], 1)} |"
        )
    scenarios = [k for k in next(iter(results.values())) if k != "churn"]
    lines += ["", *paired_lines(results)]
    if lines[-1] == "":
        lines.pop()
    lines += [
        "",
        "| thesis scenario | policy | settling time, s | steady RMS, m | final max abs error, m | collision steps "
        "| events re-settled | re-settling times, s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for scenario in scenarios:
        for name, per in results.items():
            r = per[scenario]
            times = ", ".join(_fmt(t, 1) for t in r["resettling_times"]) or "–"
            lines.append(
                f"| {scenario} | {name} | {_fmt(r['settling_time'], 1)} | {_fmt(r['steady_rms'], 4)} | "
                f"{_fmt(r['final_max_abs_error'], 4)} | {_fmt(r['collisions'], 0)} | {r['resettled']}/{r['events']} | {times} |"
            )
    return "\n".join(lines) + "\n"


def _plot(curve_csv: Path, target: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(io.StringIO(curve_csv.read_text(encoding="utf-8"))))
    steps = [int(r["timesteps"]) / 1e6 for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.4, 3.6))
    a.plot(steps, [float(r["steady_rms"]) for r in rows], marker="o")
    a.set_xlabel("rows trained (millions)")
    a.set_ylabel("steady RMS edge error, m")
    a.set_yscale("log")
    b.plot(steps, [float(r["collision_steps"]) for r in rows], marker="o", color="tab:red")
    b.set_xlabel("rows trained (millions)")
    b.set_ylabel("collision steps per episode")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    write_bytes_atomic(target, buffer.getvalue())


def collect(run: Path, out: Path) -> Path:
    """Copy ``run``'s files into ``out/<run name>/`` with the figure and summary; returns it."""
    target = out / run.name
    target.mkdir(parents=True, exist_ok=True)
    for name in FILES:
        write_bytes_atomic(target / name, (run / name).read_bytes())
    report = json.loads((run / "eval.json").read_text(encoding="utf-8"))
    _plot(run / "learning_curve.csv", target / "learning_curve.png", f"{run.name}: validation churn episodes")
    write_text_atomic(target / "summary.md", summary(report, run.name))
    return target
