"""A sweep's ``summary.md``, ``summary.csv`` rows and ``outputs.json`` on hand-made cells.

Pins (``formation_env.experiments.benchmark.report``'s docstring):

* the exact table lines of ``summary.md``, headline and paired: the header names the policies
  in sweep order (the paired table the others only), ``n/a`` for a metric no seed defines, no
  interval when every seed gives the same value, ``–`` for a pair that does not apply, the
  line counting policies, scenarios and seeds (a range written ``0–4``, other sets listed);
* a ``summary.csv`` row of a pair that was not run: ``n`` 0, no success rate, an empty
  ``not_applicable`` unless the pair was skipped (then its reason), nothing paired;
* ``outputs.json`` lists every output; any of them gone (not only a figure) writes them all
  again; the returned paths name the tables first, then the figures.
"""

from __future__ import annotations

import json
import math

import pytest

from formation_env.experiments.benchmark import report
from formation_env.experiments.benchmark.cells import METRICS


def _rows(seeds=range(2)) -> list[dict]:
    """Policies a and b on scenario s, the same cell on every seed (no noise): a at 0.02 m
    steady RMS, b at 0.05 m; both succeed; no settling time defined."""
    rows = []
    for seed in seeds:
        base = {m: None for m in METRICS}
        rows.append(
            dict(base, policy="a", scenario="s", seed=seed, key="k", success=1, steady_rms_error=0.02)
        )
        rows.append(
            dict(base, policy="b", scenario="s", seed=seed, key="k", success=1, steady_rms_error=0.05)
        )
    return rows


def _lines_after(text: str, heading: str, count: int) -> list[str]:
    lines = text.splitlines()
    start = lines.index(heading)
    return lines[start : start + count]


def test_summary_md_tables_line_by_line():
    policies, scenarios = ["a", "b"], ["s"]
    summary = report.summarize(_rows(), policies, scenarios)
    text = report.summary_markdown(summary, policies, scenarios, [0, 1])
    assert text.splitlines()[0] == "# Benchmark summary"
    assert text.splitlines()[2].startswith("2 policies x 1 scenarios x 2 seeds (0–1). ")
    # Wilson 2 of 2: (1 + 1.96^2/4) / (1 + 1.96^2/2) -+ 1.96 * sqrt(1.96^2/16) / (1 + 1.96^2/2)
    assert _lines_after(text, "## success rate", 5) == [
        "## success rate",
        "",
        "| scenario | `a` | `b` |",
        "|---|---|---|",
        "| s | 100% (34%–100%) | 100% (34%–100%) |",
    ]
    assert _lines_after(text, "## steady RMS edge error (m)", 5)[2:] == [
        "| scenario | `a` | `b` |",
        "|---|---|---|",
        "| s | 0.0200 | 0.0500 |",
    ]
    assert _lines_after(text, "## settling time (s)", 5)[4] == "| s | n/a | n/a |"
    assert "## Paired with `a`" in text.splitlines()
    assert _lines_after(text, "### steady RMS edge error (m)", 5) == [
        "### steady RMS edge error (m)",
        "",
        "| scenario | `b` |",
        "|---|---|",
        "| s | +0.0300 (one episode) |",
    ]
    assert _lines_after(text, "### success rate", 5)[2:] == [
        "| scenario | `b` |",
        "|---|---|",
        "| s | +0 / −0 (one episode) |",
    ]
    assert _lines_after(text, "### settling time (s)", 5)[4] == "| s | – |"  # nothing paired
    assert text.endswith("|\n")


def test_summary_md_lists_seeds_that_are_no_range_and_marks_pairs_not_run():
    policies, scenarios = ["a", "b", "c"], ["s"]
    skipped = {("c", "s"): "names no learner"}
    summary = report.summarize(_rows([0, 2]), policies, scenarios, skipped)
    text = report.summary_markdown(summary, policies, scenarios, [0, 2], command="formation-env benchmark")
    lines = text.splitlines()
    assert lines[2].startswith("3 policies x 1 scenarios x 2 seeds (0, 2). ")
    assert "Regenerate: `formation-env benchmark`" in lines
    assert "- `c` on s: names no learner" in lines
    assert _lines_after(text, "## steady RMS edge error (m)", 5)[2:] == [
        "| scenario | `a` | `b` | `c` |",
        "|---|---|---|---|",
        "| s | 0.0200 | 0.0500 | – |",
    ]
    assert _lines_after(text, "### steady RMS edge error (m)", 5)[2:] == [
        "| scenario | `b` | `c` |",
        "|---|---|---|",
        "| s | +0.0300 (one episode) | – |",
    ]


def test_rows_of_pairs_not_run():
    policies, scenarios = ["a", "b", "c"], ["s", "t"]
    rows = report.summarize(_rows(), policies, scenarios, {("c", "s"): "names no learner"})
    by = {(r["policy"], r["scenario"]): r for r in rows}
    assert [(r["policy"], r["scenario"]) for r in rows] == [(p, s) for p in policies for s in scenarios]
    assert by[("a", "s")]["not_applicable"] == "" and by[("b", "s")]["not_applicable"] == ""
    assert by[("c", "s")]["not_applicable"] == "names no learner"
    for pair in (("a", "t"), ("c", "s"), ("c", "t")):
        row = by[pair]
        assert row["n"] == 0 and row["success_rate"] is None and row["success_low"] is None
        assert row["steady_rms_error_n"] == 0 and math.isnan(row["steady_rms_error_mean"])
        assert "reference" not in row and "success_wins" not in row
    assert by[("a", "t")]["not_applicable"] == "" and by[("c", "t")]["not_applicable"] == ""
    assert by[("b", "s")]["reference"] == "a"
    assert set(by[("a", "s")]) == {
        "policy",
        "scenario",
        "n",
        "success_rate",
        "success_low",
        "success_high",
        "not_applicable",
        *(f"{m}_{part}" for m in METRICS if m != "success" for part in ("mean", "low", "high", "n")),
    }


def _placeholder_figures(summary, policies, scenarios, folder):
    """Stands in for the drawing (matplotlib, seconds per figure): one small file per metric."""
    written = []
    for metric in report.FIGURE_METRICS:
        path = folder / f"{metric}.png"
        path.write_bytes(b"figure of " + metric.encode())
        written.append(path)
    return written


@pytest.fixture
def written(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "write_figures", _placeholder_figures)
    paths = report.write_outputs(tmp_path, _rows(), ["a", "b"], ["s"], [0, 1])
    return tmp_path, paths


def test_outputs_json_lists_every_output_and_the_paths_come_tables_first(written):
    out, paths = written
    figures = [f"figures/{m}.png" for m in METRICS]
    record = json.loads((out / "outputs.json").read_text())
    assert record["files"] == ["cells.csv", "summary.csv", "summary.md", *figures]
    assert len(record["inputs_sha256"]) == 64
    assert list(paths)[:3] == ["cells.csv", "summary.csv", "summary.md"]
    assert sorted(list(paths)[3:]) == sorted(figures) and len(paths) == 3 + len(figures)
    assert all(paths[name] == out / name and paths[name].is_file() for name in paths)


@pytest.mark.parametrize("gone", ["cells.csv", "summary.csv", "summary.md"])
def test_any_output_gone_writes_them_again(written, gone):
    out, _ = written
    before = (out / gone).read_bytes()
    (out / gone).unlink()
    again = report.write_outputs(out, _rows(), ["a", "b"], ["s"], [0, 1])
    assert (out / gone).read_bytes() == before and again[gone] == out / gone


def test_outputs_up_to_date_are_not_written_again(written, monkeypatch):
    out, paths = written
    stamps = {name: path.stat().st_mtime_ns for name, path in paths.items()}

    def refuse(*_args, **_kwargs):
        raise AssertionError("nothing should be computed")

    monkeypatch.setattr(report, "summarize", refuse)
    again = report.write_outputs(out, _rows(), ["a", "b"], ["s"], [0, 1])
    assert set(again) == set(paths)
    assert {name: path.stat().st_mtime_ns for name, path in again.items()} == stamps
