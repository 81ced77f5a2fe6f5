"""The seed set in the first line of a sweep's ``summary.md`` (``benchmark.report``).

Pins: consecutive seeds are written as one range ``first–last`` whatever their count (not
only two), any other set is listed in order; the counts of policies, scenarios and seeds
lead the line.
"""

from __future__ import annotations

import pytest

from formation_env.experiments.benchmark import report
from formation_env.experiments.benchmark.cells import METRICS


def _summary(seeds) -> list[dict]:
    rows = [
        dict({m: None for m in METRICS}, policy="a", scenario="s", seed=s, key="k", success=1) for s in seeds
    ]
    return report.summarize(rows, ["a"], ["s"])


@pytest.mark.parametrize(
    ("seeds", "written"),
    [
        ((0, 1, 2), "3 seeds (0–2)"),
        ((5, 6, 7, 8), "4 seeds (5–8)"),
        ((0, 1, 3), "3 seeds (0, 1, 3)"),
        ((2, 3, 4, 9), "4 seeds (2, 3, 4, 9)"),
    ],
)
def test_summary_md_writes_consecutive_seeds_as_a_range_and_lists_the_others(seeds, written):
    text = report.summary_markdown(_summary(seeds), ["a"], ["s"], list(seeds))
    assert text.splitlines()[2].startswith(f"1 policies x 1 scenarios x {written}. ")
