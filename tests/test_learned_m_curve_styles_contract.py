"""``learning_curve.png`` with many comparison controllers: each one's level line takes the next
of the three dashed styles ``--``, ``:``, ``-.`` in turn (the fourth starts over), and the next
colour after the learned curve's ``C0``.

Truth: matplotlib's own line styles as it reports them (``Line2D.get_linestyle``) and
hand-built rows and summaries; the figure is inspected as matplotlib built it."""

from __future__ import annotations

import pytest

pytest.importorskip("matplotlib")

from matplotlib.figure import Figure

from baselines.learned.curve import plot_learning_curve

ROWS = [
    {"timesteps": 0, "success_rate": 0.0, "peak_displacement": 0.5},
    {"timesteps": 50, "success_rate": 0.5, "peak_displacement": 0.25},
]
FOUR = {
    "thesis": {"success_rate": 0.5, "peak_displacement_mean": 0.3},
    "scripted-exit": {"success_rate": 0.75, "peak_displacement_mean": 0.2},
    "zero": {"success_rate": 0.0, "peak_displacement_mean": 0.0},
    "random": {"success_rate": 0.25, "peak_displacement_mean": 0.125},
}


def _drawn(tmp_path, monkeypatch, baselines):
    figures = []
    original = Figure.savefig

    def keep(self, *args, **kwargs):
        figures.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    path = plot_learning_curve(tmp_path / "curve.png", ROWS, baselines, "four comparisons")
    (figure,) = figures
    return path, figure


def test_four_comparisons_cycle_through_the_three_dashed_styles(tmp_path, monkeypatch) -> None:
    path, figure = _drawn(tmp_path, monkeypatch, FOUR)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for axes in figure.axes:
        learned, *levels = axes.get_lines()
        assert learned.get_linestyle() == "-"
        assert [line.get_label() for line in levels] == list(FOUR)
        assert [line.get_linestyle() for line in levels] == ["--", ":", "-.", "--"]
        assert [line.get_color() for line in levels] == ["C1", "C2", "C3", "C4"]


def test_the_levels_of_four_comparisons_are_their_own_summaries(tmp_path, monkeypatch) -> None:
    _, figure = _drawn(tmp_path, monkeypatch, FOUR)
    success, displacement = figure.axes
    for axes, key in ((success, "success_rate"), (displacement, "peak_displacement_mean")):
        _, *levels = axes.get_lines()
        assert [list(line.get_ydata()) for line in levels] == [[s[key]] * 2 for s in FOUR.values()]
    assert [t.get_text() for t in success.get_legend().get_texts()] == ["learned", *FOUR]
