"""A sweep's summary on hand-worked cells: ``summarize``'s rows, ``summary_markdown``'s text and
``write_outputs``' files (``formation_env.experiments.benchmark.report``).

Pins (the module docstring): one summary row per (policy, scenario) in sweep order with ``n``,
the success rate and its Wilson interval, per metric the mean over the seeds that define it,
its interval (zero width when every seed agrees) and its count; the paired columns against
the first policy on the seeds both ran (McNemar's wins / losses / exact p, the per-seed mean
difference, its interval and Wilcoxon's p), no p-value where both policies repeat one
episode; ``summary.md``'s every line for a hand-built summary (titles with units, formats per
metric, intervals only when they show, ``n/a``, ``–``, bold below p 0.05, *one episode*); the
files ``write_outputs`` writes (cells sorted in sweep order, 10 significant digits, empty for
undefined) and the paths it returns.

Every expected number is worked out by hand: exact binary fractions so that differences are
exact, Wilson's closed form, McNemar's and Wilcoxon's exact p by counting sign patterns.
"""

from __future__ import annotations

import csv
import io
import json
import math

import pytest

from formation_env.experiments.benchmark import report
from formation_env.experiments.benchmark.cells import METRICS, ROW_FIELDS

Z95 = 1.959963984540054  # the 97.5 % quantile of the standard normal


def _wilson(k: int, n: int) -> tuple[float, float]:
    """Wilson's score interval, closed form."""
    p = k / n
    centre = (p + Z95**2 / (2 * n)) / (1 + Z95**2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n)) / (1 + Z95**2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _cell(policy, scenario, seed, **values):
    return dict({m: None for m in METRICS}, policy=policy, scenario=scenario, seed=seed, key="k", **values)


def _rows() -> list[dict]:
    """Policies a (the reference), b, c on scenarios s and t, seeds 0-5.

    On s: a never succeeds, steady RMS 0.25, 0.5, ... 1.5 m, settling time 10 s on seeds 0-2
    only, 1 collision every seed; b always succeeds, 0.125 m worse on every seed, settles at
    12 s, 1 collision; c ran seeds 0-2 only, succeeds on 0 and 2, steady 0.5 m.
    On t: a and b repeat one episode on every seed (a 0.02 m, b 0.05 m, both succeed); c is
    not applicable.
    """
    rows = []
    for seed in range(6):
        a_rms = 0.25 * (seed + 1)
        rows.append(
            _cell(
                "a",
                "s",
                seed,
                success=0,
                steady_rms_error=a_rms,
                settling_time=10.0 if seed < 3 else None,
                collisions=1,
            )
        )
        rows.append(
            _cell("b", "s", seed, success=1, steady_rms_error=a_rms + 0.125, settling_time=12.0, collisions=1)
        )
        if seed < 3:
            rows.append(_cell("c", "s", seed, success=int(seed != 1), steady_rms_error=0.5))
        rows.append(_cell("a", "t", seed, success=1, steady_rms_error=0.02))
        rows.append(_cell("b", "t", seed, success=1, steady_rms_error=0.05))
    return rows


SKIPPED = {("c", "t"): "names no learner"}


@pytest.fixture(scope="module")
def summary() -> dict[tuple[str, str], dict]:
    rows = report.summarize(_rows(), ["a", "b", "c"], ["s", "t"], SKIPPED)
    assert [(r["policy"], r["scenario"]) for r in rows] == [
        ("a", "s"),
        ("a", "t"),
        ("b", "s"),
        ("b", "t"),
        ("c", "s"),
        ("c", "t"),
    ]
    return {(r["policy"], r["scenario"]): r for r in rows}


# ------------------------------------------------------------------ summarize


def test_the_reference_row_has_counts_rates_and_means_but_nothing_paired(summary):
    a = summary[("a", "s")]
    assert (a["policy"], a["scenario"], a["n"], a["not_applicable"]) == ("a", "s", 6, "")
    assert a["success_rate"] == 0.0
    assert (a["success_low"], a["success_high"]) == pytest.approx(_wilson(0, 6))
    assert a["steady_rms_error_mean"] == pytest.approx(0.875)  # (0.25 + 1.5) / 2
    assert a["steady_rms_error_low"] < 0.875 < a["steady_rms_error_high"]
    assert a["steady_rms_error_n"] == 6
    # defined on three seeds, all 10 s: a zero-width interval over those three
    assert (a["settling_time_mean"], a["settling_time_low"], a["settling_time_high"]) == (10.0, 10.0, 10.0)
    assert a["settling_time_n"] == 3
    assert (a["collisions_mean"], a["collisions_low"], a["collisions_high"], a["collisions_n"]) == (
        1.0,
        1.0,
        1.0,
        6,
    )
    assert math.isnan(a["min_gap_mean"]) and math.isnan(a["min_gap_low"]) and a["min_gap_n"] == 0
    assert not any(k == "reference" or k.startswith("success_wins") or k.endswith("_diff") for k in a)


def test_a_policy_is_paired_with_the_reference_on_every_common_seed(summary):
    b = summary[("b", "s")]
    assert (b["n"], b["success_rate"]) == (6, 1.0)
    assert (b["success_low"], b["success_high"]) == pytest.approx(_wilson(6, 6))
    assert b["steady_rms_error_mean"] == pytest.approx(1.0)
    assert b["reference"] == "a"
    # six seeds where only b succeeded: McNemar's exact p = 2 * 0.5^6
    assert (b["success_wins"], b["success_losses"]) == (6, 0)
    assert b["success_p"] == pytest.approx(2 / 64)
    # +0.125 m on every seed: no spread; six positive ranks: Wilcoxon's exact p = 2 / 2^6
    assert (b["steady_rms_error_diff"], b["steady_rms_error_diff_low"], b["steady_rms_error_diff_high"]) == (
        0.125,
        0.125,
        0.125,
    )
    assert b["steady_rms_error_diff_p"] == pytest.approx(2 / 64)
    # settling time: paired on the three seeds a defines, +2 s each: p = 2 / 2^3
    assert (b["settling_time_diff"], b["settling_time_diff_low"], b["settling_time_diff_high"]) == (
        2.0,
        2.0,
        2.0,
    )
    assert b["settling_time_diff_p"] == pytest.approx(0.25)
    # the same number of collisions: a zero difference, p 1 (no nonzero difference)
    assert (b["collisions_diff"], b["collisions_diff_p"]) == (0.0, 1.0)
    # a metric neither defines has no paired columns at all
    assert not any(k.startswith("min_gap_diff") for k in b)
    paired = {k for k in b if k.endswith(("_diff", "_diff_low", "_diff_high", "_diff_p"))}
    assert paired == {
        f"{m}_{part}"
        for m in ("steady_rms_error", "settling_time", "collisions")
        for part in ("diff", "diff_low", "diff_high", "diff_p")
    }


def test_a_policy_run_on_fewer_seeds_is_paired_on_those_only(summary):
    c = summary[("c", "s")]
    assert (c["n"], c["reference"]) == (3, "a")
    assert c["success_rate"] == pytest.approx(2 / 3)
    assert (c["success_low"], c["success_high"]) == pytest.approx(_wilson(2, 3))
    assert (c["steady_rms_error_mean"], c["steady_rms_error_low"], c["steady_rms_error_n"]) == (0.5, 0.5, 3)
    # seeds 0-2: c succeeded on two where a did not: p = 2 * 0.5^2
    assert (c["success_wins"], c["success_losses"], c["success_p"]) == (2, 0, pytest.approx(0.5))
    # 0.5 - (0.25, 0.5, 0.75) = (+0.25, 0, -0.25): mean 0, tied ranks of opposite signs: p 1
    assert c["steady_rms_error_diff"] == pytest.approx(0.0)
    assert c["steady_rms_error_diff_low"] < 0.0 < c["steady_rms_error_diff_high"]
    assert c["steady_rms_error_diff_p"] == pytest.approx(1.0)
    assert "settling_time_diff" not in c and "collisions_diff" not in c


def test_cells_repeating_one_episode_get_differences_but_no_p_values(summary):
    b = summary[("b", "t")]
    assert b["steady_rms_error_diff"] == pytest.approx(0.03)
    assert math.isnan(b["steady_rms_error_diff_p"]) and math.isnan(b["success_p"])
    assert (b["success_wins"], b["success_losses"]) == (0, 0)


def test_a_pair_not_applicable_has_its_reason_and_no_figures(summary):
    c = summary[("c", "t")]
    assert (c["n"], c["not_applicable"]) == (0, "names no learner")
    assert c["success_rate"] is None and c["success_low"] is None and c["success_high"] is None
    assert math.isnan(c["steady_rms_error_mean"]) and c["steady_rms_error_n"] == 0
    assert "reference" not in c


def test_no_policies_no_rows_and_no_skipped_map_means_nothing_skipped():
    assert report.summarize(_rows(), [], ["s"]) == []
    rows = report.summarize(_rows(), ["a", "b"], ["s"])
    assert [r["not_applicable"] for r in rows] == ["", ""]
    assert report.summarize([], ["a"], ["s"])[0]["success_rate"] is None


def test_a_reference_without_cells_on_a_scenario_pairs_nothing():
    rows = [r for r in _rows() if not (r["policy"] == "a" and r["scenario"] == "s")]
    b = {(r["policy"], r["scenario"]): r for r in report.summarize(rows, ["a", "b"], ["s"])}[("b", "s")]
    assert b["reference"] == "a"
    assert "success_wins" not in b and "steady_rms_error_diff" not in b


# ------------------------------------------------------------------ summary_markdown


def _row(policy, scenario, **fields):
    base = {"policy": policy, "scenario": scenario, "not_applicable": ""}
    return dict(base, **fields)


def _hand_summary() -> list[dict]:
    """Rows written by hand, as ``summarize`` would give them."""
    nan = math.nan
    return [
        _row(
            "a",
            "s",
            success_rate=0.5,
            success_low=0.25,
            success_high=0.75,
            steady_rms_error_mean=0.012345,
            steady_rms_error_low=0.01,
            steady_rms_error_high=0.015,
            settling_time_mean=12.34,
            settling_time_low=12.34,
            settling_time_high=12.34,
            collisions_mean=nan,
            collisions_low=nan,
            collisions_high=nan,
            peak_displacement_mean=0.5,
            peak_displacement_low=0.45,
            peak_displacement_high=0.55,
        ),
        _row("a", "t", success_rate=1.0, success_low=0.61, success_high=1.0),
        _row(
            "b",
            "s",
            success_rate=1.0,
            success_low=0.61,
            success_high=1.0,
            steady_rms_error_mean=0.02,
            steady_rms_error_low=0.02,
            steady_rms_error_high=0.02,
            reference="a",
            success_wins=6,
            success_losses=0,
            success_p=0.03125,
            steady_rms_error_diff=0.0076,
            steady_rms_error_diff_low=0.005,
            steady_rms_error_diff_high=0.01,
            steady_rms_error_diff_p=0.03125,
            settling_time_diff=-1.5,
            settling_time_diff_low=-1.52,
            settling_time_diff_high=-1.48,
            settling_time_diff_p=0.25,
            collisions_diff=0.0,
            collisions_diff_low=0.0,
            collisions_diff_high=0.0,
            collisions_diff_p=1.0,
            peak_displacement_diff=0.2,
            peak_displacement_diff_low=0.2,
            peak_displacement_diff_high=0.2,
            peak_displacement_diff_p=nan,
        ),
        _row(
            "b",
            "t",
            success_rate=1.0,
            success_low=0.61,
            success_high=1.0,
            reference="a",
            success_wins=2,
            success_losses=1,
            success_p=nan,
        ),
        _row(
            "c", "s", success_rate=0.0, success_low=0.0, success_high=0.39, reference="a", success_wins=None
        ),
        _row(
            "c",
            "t",
            not_applicable="names no learner",
            success_rate=None,
            success_low=None,
            success_high=None,
        ),
    ]


SENTENCE = (
    "3 policies x 2 scenarios x 3 seeds (4, 7, 9). Each entry: the mean over the seeds and its 95 % "
    "interval (studentized bootstrap widened to Student's t where that is wider; Wilson for the "
    'success rate); metrics are defined in docs/metrics.md ("Benchmark cells").'
)
PAIRED_INTRO = (
    "Each policy against `a` on the same (scenario, seed) episodes. Success: seeds where only the "
    "policy succeeded / only `a` did, and McNemar's exact p. Other metrics: mean per-seed difference "
    "(policy minus reference) with its 95 % interval and the Wilcoxon signed-rank p. **Bold**: "
    "p < 0.05. *One episode*: both policies' cells are the same on every seed (no noise, "
    "deterministic policies), so the seeds are one episode repeated and no test applies."
)
EXPECTED_MD = [
    "# Benchmark summary",
    "",
    SENTENCE,
    "",
    "Regenerate: `formation-env benchmark --out x`",
    "",
    "Not applicable (not run, `–` below):",
    "- `c` on t: names no learner",
    "",
    "## success rate",
    "",
    "| scenario | `a` | `b` | `c` |",
    "|---|---|---|---|",
    "| s | 50% (25%–75%) | 100% (61%–100%) | 0% (0%–39%) |",
    "| t | 100% (61%–100%) | 100% (61%–100%) | – |",
    "",
    "## steady RMS edge error (m)",
    "",
    "| scenario | `a` | `b` | `c` |",
    "|---|---|---|---|",
    "| s | 0.0123 (0.0100–0.0150) | 0.0200 | n/a |",
    "| t | n/a | n/a | – |",
    "",
    "## settling time (s)",
    "",
    "| scenario | `a` | `b` | `c` |",
    "|---|---|---|---|",
    "| s | 12.3 | n/a | n/a |",
    "| t | n/a | n/a | – |",
    "",
    "## collisions per episode",
    "",
    "| scenario | `a` | `b` | `c` |",
    "|---|---|---|---|",
    "| s | n/a | n/a | n/a |",
    "| t | n/a | n/a | – |",
    "",
    "## peak displacement of the others (m)",
    "",
    "| scenario | `a` | `b` | `c` |",
    "|---|---|---|---|",
    "| s | 0.500 (0.450–0.550) | n/a | n/a |",
    "| t | n/a | n/a | – |",
    "",
    "## Paired with `a`",
    "",
    PAIRED_INTRO,
    "",
    "### success rate",
    "",
    "| scenario | `b` | `c` |",
    "|---|---|---|",
    "| s | **+6 / −0** (p 0.031) | – |",
    "| t | +2 / −1 (one episode) | – |",
    "",
    "### steady RMS edge error (m)",
    "",
    "| scenario | `b` | `c` |",
    "|---|---|---|",
    "| s | **+0.0076 (+0.0050 to +0.0100)** p 0.031 | – |",
    "| t | – | – |",
    "",
    "### settling time (s)",
    "",
    "| scenario | `b` | `c` |",
    "|---|---|---|",
    "| s | -1.5 p 0.25 | – |",
    "| t | – | – |",
    "",
    "### collisions per episode",
    "",
    "| scenario | `b` | `c` |",
    "|---|---|---|",
    "| s | 0.00 p 1.00 | – |",
    "| t | – | – |",
    "",
    "### peak displacement of the others (m)",
    "",
    "| scenario | `b` | `c` |",
    "|---|---|---|",
    "| s | +0.200 (one episode) | – |",
    "| t | – | – |",
]


def test_summary_md_every_line_of_a_hand_built_summary():
    text = report.summary_markdown(
        _hand_summary(), ["a", "b", "c"], ["s", "t"], [4, 7, 9], command="formation-env benchmark --out x"
    )
    assert text == "\n".join(EXPECTED_MD) + "\n"


def test_summary_md_without_a_command_or_skipped_pairs_has_neither_note():
    rows = [r for r in _hand_summary() if r["policy"] != "c"]
    lines = report.summary_markdown(rows, ["a", "b"], ["s", "t"], [3, 4, 5]).splitlines()
    assert lines[2].startswith("2 policies x 2 scenarios x 3 seeds (3–5). Each entry:")
    assert lines[3:6] == ["", "## success rate", ""]
    assert not any(line.startswith(("Regenerate", "Not applicable")) for line in lines)


def test_summary_md_of_one_policy_has_no_paired_section():
    rows = [r for r in _hand_summary() if r["policy"] == "a"]
    lines = report.summary_markdown(rows, ["a"], ["s", "t"], [0]).splitlines()
    assert lines[2].startswith("1 policies x 2 scenarios x 1 seeds (0–0). ")
    assert not any(line.startswith("## Paired") for line in lines)
    assert lines[-2:] == ["| s | 0.500 (0.450–0.550) |", "| t | n/a |"]


def test_summary_md_marks_a_difference_significant_below_005_only():
    row = _row(
        "b",
        "s",
        reference="a",
        success_wins=5,
        success_losses=0,
        success_p=0.05,
        steady_rms_error_diff=-0.25,
        steady_rms_error_diff_low=-0.25,
        steady_rms_error_diff_high=-0.25,
        steady_rms_error_diff_p=0.0499,
    )
    assert report._paired_text(row, "success") == "+5 / −0 (p 0.05)"
    assert report._paired_text(row, "steady_rms_error") == "**-0.2500** p 0.050"


# ------------------------------------------------------------------ write_outputs


def _placeholder_figures(summary, policies, scenarios, folder):
    written = []
    for metric in report.FIGURE_METRICS:
        path = folder / f"{metric}.png"
        path.write_bytes(b"figure")
        written.append(path)
    return written


def test_write_outputs_without_figures_writes_the_tables_sorted_in_sweep_order(tmp_path):
    rows = [
        _cell("b", "t", 10, success=1, steady_rms_error=1 / 3),
        _cell("a", "t", 2, success=0, steady_rms_error=math.inf),
        _cell("b", "s", 2, success=1),
        _cell("a", "t", 10, success=1, settling_time=12345678901.5),
        _cell("a", "s", 10, success=1, collisions=3),
    ]
    paths = report.write_outputs(tmp_path, rows, ["a", "b"], ["s", "t"], [2, 10], figures=False)
    assert list(paths) == ["cells.csv", "summary.csv", "summary.md"]
    assert all(paths[name] == tmp_path / name for name in paths)
    assert not (tmp_path / "figures").exists()
    cells = list(csv.reader(io.StringIO((tmp_path / "cells.csv").read_text())))
    assert cells[0] == list(ROW_FIELDS)
    at = {name: k for k, name in enumerate(ROW_FIELDS)}
    # policy order, then scenario order, then seed as a number (2 before 10)
    assert [(r[at["policy"]], r[at["scenario"]], r[at["seed"]]) for r in cells[1:]] == [
        ("a", "s", "10"),
        ("a", "t", "2"),
        ("a", "t", "10"),
        ("b", "s", "2"),
        ("b", "t", "10"),
    ]
    assert cells[1][at["collisions"]] == "3" and cells[1][at["min_gap"]] == ""
    assert cells[2][at["steady_rms_error"]] == ""  # not finite: empty
    assert cells[3][at["settling_time"]] == "1.23456789e+10"  # 10 significant digits
    assert cells[5][at["steady_rms_error"]] == "0.3333333333"
    summary = list(csv.DictReader(io.StringIO((tmp_path / "summary.csv").read_text())))
    assert list(summary[0]) == report.summary_fields()
    assert [(r["policy"], r["scenario"], r["n"]) for r in summary] == [
        ("a", "s", "1"),
        ("a", "t", "2"),
        ("b", "s", "1"),
        ("b", "t", "1"),
    ]
    assert summary[1]["success_rate"] == "0.5" and summary[1]["reference"] == ""
    assert summary[3]["reference"] == "a" and summary[3]["success_wins"] == "0"
    md = (tmp_path / "summary.md").read_text()
    assert md.splitlines()[2].startswith("2 policies x 2 scenarios x 2 seeds (2, 10). ")
    assert "Regenerate" not in md
    record = json.loads((tmp_path / "outputs.json").read_text())
    assert record["files"] == ["cells.csv", "summary.csv", "summary.md"]


def test_write_outputs_passes_the_command_and_the_skipped_pairs_on(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "write_figures", _placeholder_figures)
    rows = [_cell("a", "s", 0, success=1)]
    skipped = {("b", "s"): "not for this one"}
    paths = report.write_outputs(
        tmp_path, rows, ["a", "b"], ["s"], [0], command="formation-env benchmark", skipped=skipped
    )
    assert list(paths)[:3] == ["cells.csv", "summary.csv", "summary.md"]
    assert list(paths)[3:] == sorted(f"figures/{m}.png" for m in report.FIGURE_METRICS)
    assert all(paths[name] == tmp_path / name and paths[name].is_file() for name in paths)
    md = (tmp_path / "summary.md").read_text().splitlines()
    assert "Regenerate: `formation-env benchmark`" in md
    assert "- `b` on s: not for this one" in md
    summary = list(csv.DictReader(io.StringIO((tmp_path / "summary.csv").read_text())))
    assert [r["not_applicable"] for r in summary] == ["", "not for this one"]
    record = json.loads((tmp_path / "outputs.json").read_text())
    assert set(record) == {"inputs_sha256", "files"}
    assert (tmp_path / "outputs.json").read_text().startswith('{\n "inputs_sha256": ')


@pytest.mark.parametrize(
    "change",
    [
        {"command": "other"},
        {"skipped": {("b", "s"): "another reason"}},
        {"seeds": [0, 1]},
        {"rows": [_cell("a", "s", 0, success=0)]},
        {"scenarios": ["s", "u"]},
    ],
)
def test_write_outputs_writes_again_when_any_input_changes(tmp_path, monkeypatch, change):
    monkeypatch.setattr(report, "write_figures", _placeholder_figures)
    args = {
        "rows": [_cell("a", "s", 0, success=1)],
        "policies": ["a", "b"],
        "scenarios": ["s"],
        "seeds": [0],
        "command": "formation-env benchmark",
        "skipped": {("b", "s"): "not for this one"},
    }

    def call(**kw):
        a = {**args, **kw}
        return report.write_outputs(
            tmp_path,
            a["rows"],
            a["policies"],
            a["scenarios"],
            a["seeds"],
            command=a["command"],
            skipped=a["skipped"],
        )

    call()
    before = json.loads((tmp_path / "outputs.json").read_text())["inputs_sha256"]
    call()
    assert json.loads((tmp_path / "outputs.json").read_text())["inputs_sha256"] == before
    call(**change)
    assert json.loads((tmp_path / "outputs.json").read_text())["inputs_sha256"] != before
