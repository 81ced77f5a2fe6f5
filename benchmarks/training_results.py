"""Collect finished training runs into ``results/train/``: the files the README cites.

``python -m benchmarks.training_results runs/join_near runs/leave ... --out results/train``
(a run of task ``formation`` is collected by :mod:`benchmarks.formation_results` instead)
copies, per run, ``eval.json``, ``config.yaml``, ``learning_curve.csv``,
``learning_curve.png`` and ``model.zip`` (the inference archive, loadable as
``--policy results/train/<run>/model.zip``) into ``OUT/<run>/`` (``<run>`` the run
directory's name) and writes
``OUT/summary.md``: for every run, the test-seed table (learned vs the thesis controller vs,
for leave tasks, the scripted exit, and for a run cloned from it the privileged slot or gap teacher),
the learned policy paired with the thesis controller on the same episodes (the mean
per-episode difference of the peak incumbent displacement with its 95 % Student-t interval
and Wilcoxon's signed-rank p; success won / lost with McNemar's exact p), and where the
training time went. Checkpoints and
tensorboard logs stay in the run directory. Files are written atomically.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from benchmarks import formation_results
from benchmarks.formation_results import method_of
from formation_env.experiments.benchmark.stats import mcnemar_exact, paired_difference
from formation_env.util.atomic import write_bytes_atomic, write_text_atomic

__all__ = ["collect", "method_of", "paired_lines", "summary_table"]

#: Files of a run directory that are copied.
FILES = ("eval.json", "config.yaml", "learning_curve.csv", "learning_curve.png", "model.zip")
#: Display names of the evaluated drivers.
LABELS = {
    "thesis": "thesis controller",
    "scripted-exit": "scripted exit",
    "slot-teacher": "slot teacher (privileged, not a scan policy)",
    "gap-teacher": "gap teacher (privileged, not a scan policy)",
}


def paired_lines(report: dict[str, Any]) -> list[str]:
    """The learned policy against each scripted comparison (the thesis controller, the scripted
    exit), episode by episode (module docstring); none without both drivers' episodes."""
    episodes = report.get("episodes", {})
    mine = episodes.get("learned")
    lines = []
    for name in ("thesis", "scripted-exit"):
        theirs = episodes.get(name)
        if not mine or not theirs or [e["seed"] for e in mine] != [e["seed"] for e in theirs]:
            continue
        d = paired_difference(
            [e["peak_displacement"] for e in mine], [e["peak_displacement"] for e in theirs], seed=0
        )
        wins, losses, p = mcnemar_exact([e["success"] for e in mine], [e["success"] for e in theirs])
        lines += [
            f"Paired with the {LABELS[name]} on the same {d.n} episodes: peak incumbent displacement "
            f"{d.mean:+.4f} m per episode (95 % CI {d.low:+.4f} to {d.high:+.4f} m; Wilcoxon p = {d.p_value:.2g}); "
            f"success won {wins}, lost {losses} (McNemar p = {p:.2g}).",
            "",
        ]
    return lines


def _copy_atomic(source: Path, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(target, source.read_bytes())


def _fmt(value: Any, digits: int = 3, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}f}{unit}"


def summary_table(report: dict[str, Any], run: str | None = None) -> str:
    """The markdown table and time split of one ``eval.json`` (``run``: its directory name)."""
    seeds = report["test_seeds"]
    title = report["task"] if run in (None, report["task"]) else f"{run} (task {report['task']})"
    lines = [
        f"### {title}: {method_of(report)}, {report['total_timesteps']:,} steps; "
        f"test seeds {seeds[0]}–{seeds[1] - 1}",
        "",
        f"`{report.get('command', '')}`",
        "",
        "| driver | success (95 % CI) | time to success, median | peak incumbent displacement, mean / median | peak incumbent edge error, mean | episodes with a collision |",
        "|---|---|---|---|---|---|",
    ]
    for name, s in report["summaries"].items():
        low, high = s["success_ci95"]
        lines.append(
            f"| {LABELS.get(name, f'learned ({method_of(report)})' if name == 'learned' else name)} | {100 * s['success_rate']:.0f} % ({100 * low:.0f}–{100 * high:.0f} %) "
            f"| {_fmt(s['time_to_success_median'], 1, ' s')} "
            f"| {_fmt(s['peak_displacement_mean'])} / {_fmt(s['peak_displacement_median'])} m "
            f"| {_fmt(s['peak_edge_error_mean'])} m | {100 * s['collision_rate']:.0f} % |"
        )
    lines += ["", *paired_lines(report)]
    if lines[-1] == "":
        lines.pop()
    split = report["time_split"]
    wall = split["wall"] or 1.0
    parts = ", ".join(
        f"{part} {100 * split[part] / wall:.0f} %"
        for part in ("env", "policy", "update", "evaluation", "checkpoint", "other")
    )
    lines += [
        "",
        f"Training: {report['wall_seconds'] / 60:.1f} min wall, {report['samples_per_second']:.0f} samples/s "
        f"(env alone {report['env_steps_per_second']:.0f} steps/s); time split: {parts}.",
        "",
    ]
    return "\n".join(lines)


def collect(runs: list[Path], out: Path) -> str:
    """Copy each run's files to ``out/<run directory name>/`` and write ``out/summary.md``;
    returns it."""
    sections = []
    for run in runs:
        report = json.loads((run / "eval.json").read_text(encoding="utf-8"))
        for name in FILES:
            if (run / name).is_file():
                _copy_atomic(run / name, out / run.name / name)
        sections.append(summary_table(report, run.name))
    text = "# Training results\n\n" + "\n".join(sections)
    write_text_atomic(out / "summary.md", text)
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="finished run directories (with eval.json)")
    parser.add_argument("--out", type=Path, default=Path("results/train"), help="where to copy them")
    args = parser.parse_args(argv)
    missing = [str(r) for r in args.runs if not (r / "eval.json").is_file()]
    if missing:
        parser.exit(2, f"error: no eval.json in {', '.join(missing)} (is the run finished?)\n")
    shared = [
        r
        for r in args.runs
        if json.loads((r / "eval.json").read_text(encoding="utf-8")).get("task") == "formation"
    ]
    for run in shared:  # task formation (the shared policy): its own files and summary
        print(formation_results.collect(run, args.out))
    args.runs = [r for r in args.runs if r not in shared]
    if not args.runs:
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    print(collect(args.runs, args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
