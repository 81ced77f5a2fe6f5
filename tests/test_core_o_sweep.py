"""What :func:`run_sweep` tells its caller while it runs (``experiments.benchmark.sweep``).

Pins, on a one-cell sweep of a 2-second join scenario:

* with ``log``, each (policy, reason) a policy does not apply to is said on one line,
  ``P does not apply to SCENARIO, not run: REASON`` (the reason as :func:`check_plan` kept it);
* with ``progress=True`` and stderr a terminal, a ``benchmark`` progress bar counting the
  cells is drawn there; with ``progress=False`` nothing is drawn.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest
import yaml

from formation_env.experiments.benchmark.plan import SweepPlan, parse_policies, parse_scenarios
from formation_env.experiments.benchmark.sweep import run_sweep

ROOT = Path(__file__).resolve().parent.parent


def _short(folder: Path, name: str, base: str) -> None:
    """A shipped scenario cut to 2 s (its events moved inside the window), as a file."""
    data = yaml.safe_load((ROOT / "configs" / f"{base}.yaml").read_text())
    data["name"] = name
    data["world"] = {**data.get("world", {}), "max_time": 2.0}
    for event in data.get("events", []):
        event["time"] = 0.5
    folder.mkdir(exist_ok=True)
    (folder / f"{name}.yaml").write_text(yaml.safe_dump(data))


@pytest.fixture
def plan(tmp_path) -> SweepPlan:
    """``zero@learner+thesis`` on a join scenario (it applies) and a square (no learner)."""
    folder = tmp_path / "scenarios"
    _short(folder, "square", "thesis/basic_4")
    _short(folder, "join", "thesis/addition")
    return SweepPlan(parse_policies("zero@learner+thesis"), parse_scenarios(str(folder)), (0,))


class _Terminal(io.StringIO):
    """A stderr that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def test_a_sweep_logs_each_pair_that_does_not_apply_on_one_line(plan, tmp_path):
    lines: list[str] = []
    result = run_sweep(plan, tmp_path / "out", jobs=1, progress=False, figures=False, log=lines.append)
    reason = result.skipped[("zero@learner+thesis", "square")]
    assert "names no learner" in reason
    assert f"zero@learner+thesis does not apply to square, not run: {reason}" in lines
    assert result.ran == 1


def test_a_sweep_draws_a_cell_bar_on_a_terminal_when_asked(plan, tmp_path, monkeypatch):
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    run_sweep(plan, tmp_path / "out", jobs=1, progress=True, figures=False)
    drawn = terminal.getvalue()
    assert "benchmark" in drawn and "1/1" in drawn


def test_a_sweep_draws_nothing_on_a_terminal_without_progress(plan, tmp_path, monkeypatch):
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    run_sweep(plan, tmp_path / "out", jobs=1, progress=False, figures=False)
    assert "benchmark" not in terminal.getvalue()
