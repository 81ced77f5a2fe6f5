"""Progress for logs and terminals (:mod:`formation_env.experiments.progress`): the plain
lines of :class:`Milestones` with a stand-in clock (every line by hand, the tenths of a count
included), :func:`bars_shown` on streams that are and are not terminals, and the two bars of
:class:`RunProgress` drawn on a stand-in terminal."""

from __future__ import annotations

import io
import sys

import pytest

from formation_env.experiments import progress
from formation_env.experiments.progress import Milestones, RunProgress, bars_shown


class _Clock:
    def __init__(self, *times: float) -> None:
        self.times = list(times)

    def __call__(self) -> float:
        return self.times.pop(0)


class _Log(list):
    def __call__(self, line: str) -> None:
        self.append(line)


def test_a_line_per_item_with_its_label_count_and_whole_seconds():
    log = _Log()
    lines = Milestones(3, log, clock=_Clock(100.0, 101.4, 114.6, 200.0))
    assert lines.count == 0 and lines.total == 3
    lines.done("basic_4")
    lines.done("addition")
    lines.done()
    assert log == ["basic_4: done (1 of 3, 1 s)", "addition: done (2 of 3, 15 s)", ": done (3 of 3, 100 s)"]


def test_elapsed_is_seconds_since_the_start():
    assert Milestones(1, _Log(), clock=_Clock(5.0, 7.5)).elapsed() == 2.5


@pytest.mark.parametrize(
    ("total", "lines_at"),
    [
        (40, [4, 8, 12, 16, 20, 24, 28, 32, 36, 40]),
        (25, [3, 5, 8, 10, 13, 15, 18, 20, 23, 25]),
        (3, [1, 2, 3]),
        (1, [1]),
    ],
)
def test_with_a_unit_a_line_at_each_tenth_and_at_the_end(total, lines_at):
    log = _Log()
    lines = Milestones(total, log, unit="cells", what="benchmark", clock=_Clock(*range(total + 1)))
    for _ in range(total):
        lines.done("ignored")
    assert log == [f"benchmark: {k} of {total} cells ({k} s)" for k in lines_at]


def test_with_a_unit_and_nothing_to_count_a_finished_item_still_says_so():
    log = _Log()
    Milestones(0, log, unit="cells", what="sweep", clock=_Clock(0.0, 3.0)).done()
    assert log == ["sweep: 1 of 0 cells (3 s)"]


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


class _Closed(io.StringIO):
    def isatty(self) -> bool:
        raise ValueError("I/O operation on closed file")


def test_bars_are_shown_only_on_a_terminal(monkeypatch):
    assert bars_shown(_Terminal()) is True
    assert bars_shown(io.StringIO()) is False
    assert bars_shown(object()) is False  # no isatty at all
    assert bars_shown(_Closed()) is False
    monkeypatch.setattr(sys, "stderr", _Terminal())
    assert bars_shown() is True
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert bars_shown() is False


def test_run_progress_draws_the_simulation_then_the_files_on_a_terminal(monkeypatch):
    pytest.importorskip("tqdm")
    screen = _Terminal()
    monkeypatch.setattr(sys, "stderr", screen)
    bars = RunProgress("basic_4", 10.04)
    assert bars.total_time == 10.04
    bars.simulated(4.0)
    bars.simulated(12.0)  # past the end: the bar stops at the total
    assert bars._simulation.n == pytest.approx(10.0) and bars._simulation.total == pytest.approx(10.0)
    bars.start_files(2)
    with bars.writing("metrics.json"):
        assert bars._files.n == 0
    with bars.writing("animation.gif"):
        pass
    assert bars._files.n == 2 and bars._files.total == 2
    bars.close()
    text = screen.getvalue()
    simulation, files = text.split("\n")[:2]
    assert simulation.split("\r")[-1].startswith("basic_4: 100%") and "10.0/10.0" in simulation
    assert "sim s" in simulation
    states = files.strip("\r").split("\r")
    assert "0/2" in states[1] and "metrics.json" in states[1]  # the file being written follows the bar
    assert "1/2" in states[2] and "animation.gif" in states[2]
    assert states[-1].startswith("basic_4: files: 100%") and "2/2" in states[-1]
    assert "animation.gif" not in states[-1]  # done: the last file's name is cleared


def test_run_progress_disabled_or_without_a_terminal_draws_nothing(monkeypatch):
    screen = io.StringIO()
    monkeypatch.setattr(sys, "stderr", screen)
    for enabled in (False, True):
        bars = RunProgress("basic_4", 5.0, enabled=enabled)
        bars.simulated(2.0)
        bars.start_files(1)
        with bars.writing("metrics.json"):
            pass
        bars.close()
    assert screen.getvalue() == ""
    off = RunProgress("x", 1.0, enabled=False)
    assert isinstance(off._simulation, progress._NoBar)
    with off.writing("before the files bar"):  # writing before start_files is harmless
        pass
    off.close()
