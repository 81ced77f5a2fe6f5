"""The four tables of ``docs/benchmark.md`` ("The current table"), from a sweep's ``summary.csv``.

``python -m benchmarks.bench_tables results/bench/summary.csv`` prints them (success %, steady
RMS, peak displacement during events, re-settling time after events); ``--write docs/benchmark.md`` replaces the section
between the ``<!-- tables: begin -->`` and ``<!-- tables: end -->`` markers of that page, so the
page's numbers are the committed sweep's (``tests/test_docs.py`` checks they agree).
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

from formation_env.util.atomic import write_text_atomic

#: Policy spec -> column heading, in column order; a policy of the summary not named here gets
#: a column of its own after these, headed by its spec.
COLUMNS = {
    "thesis": "thesis",
    "thesis:perception=robust": "thesis robust",
    "thesis-estimator": "thesis + est.",
    "thesis-estimator:perception=robust": "robust + est.",
    "learned:formation": "learned:formation",
    "learned:formation_dagger": "formation_dagger",
    "results/train/experiments/formation_dagger_ppo/model.zip": "formation_dagger_ppo",
    "learned:formation_dagger_ppo_hysteresis": "formation_dagger_ppo_hysteresis",
    "learned:formation_dagger_ppo_explore": "formation_dagger_ppo_explore",
    "learned:formation_dagger_mappo": "formation_dagger_mappo",
    "learned:formation_dagger_ppo_rllib": "formation_dagger_ppo_rllib",
    "learned:formation_residual": "formation_residual",
    "learned:join_near@learner+thesis": "join_near + thesis",
    "learned:join_near_dagger@learner+thesis": "join_near_dagger + thesis",
    "learned:join_far@learner+thesis": "join_far + thesis",
    "learned:join_far_dagger@learner+thesis": "join_far_dagger + thesis",
    "zero": "zero",
    "random": "random",
}
BEGIN, END = "<!-- tables: begin -->", "<!-- tables: end -->"


def _cell(row: dict[str, str] | None, column: str, percent: bool) -> str:
    if row is None or row.get("not_applicable", "") in ("True", "true", "1"):
        return "–"
    text = row.get(column, "")
    try:
        value = float(text)
    except ValueError:
        return "–"
    if math.isnan(value):
        return "–"
    return f"{100 * value:.0f}" if percent else f"{value:.3f}"


def tables(summary: Path) -> str:
    """The Markdown of the four tables."""
    with open(summary, encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    by = {(r["policy"], r["scenario"]): r for r in rows}
    present = list(dict.fromkeys(r["policy"] for r in rows))
    policies = [p for p in COLUMNS if p in present] + [p for p in present if p not in COLUMNS]
    scenarios = sorted({r["scenario"] for r in rows})
    head = (
        "| scenario | "
        + " | ".join(COLUMNS.get(p, p) for p in policies)
        + " |\n|---|"
        + "---|" * len(policies)
        + "\n"
    )
    out = []
    specs = [
        ("**success %**", "success_rate", True, scenarios),
        ("**steady RMS (m)**", "steady_rms_error_mean", False, scenarios),
        (
            "**peak displacement of the other controlled robots during an event (m)**, event scenarios only",
            "peak_displacement_mean",
            False,
            [s for s in scenarios if _cell(by.get(("thesis", s)), "peak_displacement_mean", False) != "–"],
        ),
        (
            "**re-settling time after an event (s)**, event scenarios only",
            "resettling_time_mean",
            False,
            [s for s in scenarios if _cell(by.get(("thesis", s)), "resettling_time_mean", False) != "–"],
        ),
    ]
    for title, column, percent, names in specs:
        body = "".join(
            f"| {s} | " + " | ".join(_cell(by.get((p, s)), column, percent) for p in policies) + " |\n"
            for s in names
        )
        out.append(f"{title}\n\n{head}{body}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("summary", type=Path, nargs="?", default=Path("results/bench/summary.csv"))
    parser.add_argument("--write", type=Path, help="the page whose marked section is replaced")
    args = parser.parse_args(argv)
    text = tables(args.summary)
    if args.write is None:
        print(text)
        return 0
    page = args.write.read_text(encoding="utf-8")
    start, stop = page.index(BEGIN) + len(BEGIN), page.index(END)
    write_text_atomic(args.write, page[:start] + "\n\n" + text + "\n" + page[stop:])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
