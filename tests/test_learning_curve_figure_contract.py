"""``learning_curve.png`` (``baselines.learned.curve.plot_learning_curve``): two panels side by
side, success rate and peak displacement against timesteps, the learned curve and one
horizontal line per comparison controller at its validation level, a legend naming them all.

Truth: the curve module's docstring and hand-built rows and baseline summaries; the figure is
inspected as matplotlib built it (its ``savefig`` is wrapped to keep it), and the file is a PNG."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.figure import Figure

from baselines.learned.curve import plot_learning_curve

ROWS = [
    {"timesteps": 0, "success_rate": 0.0, "peak_displacement": 0.5},
    {"timesteps": 100, "success_rate": 0.25, "peak_displacement": 0.25},
    {"timesteps": 200, "success_rate": 0.75, "peak_displacement": 0.125},
]
BASELINES = {
    "thesis": {"success_rate": 0.5, "peak_displacement_mean": 0.3},
    "scripted-exit": {"success_rate": 0.9, "peak_displacement_mean": 0.2},
}


@pytest.fixture
def drawn(tmp_path, monkeypatch):
    figures = []
    original = Figure.savefig

    def keep(self, *args, **kwargs):
        figures.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    path = plot_learning_curve(tmp_path / "curve.png", ROWS, BASELINES, "tiny: ppo on task join_near")
    (figure,) = figures
    return path, figure


def test_the_figure_is_a_png_of_two_panels_side_by_side(drawn) -> None:
    path, figure = drawn
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    success, displacement = figure.axes
    left, right = success.get_position(), displacement.get_position()
    assert left.x1 <= right.x0  # success on the left, displacement on the right
    assert left.y0 == pytest.approx(right.y0) and left.height == pytest.approx(right.height)
    assert figure.get_suptitle() == "tiny: ppo on task join_near"
    assert success.get_ylabel() == "success rate (validation)"
    assert displacement.get_ylabel() == "peak incumbent displacement, m"
    assert success.get_xlabel() == displacement.get_xlabel() == "timesteps"
    assert success.get_ylim() == pytest.approx((-0.05, 1.05))


def test_each_panel_has_the_learned_curve_and_one_level_per_comparison(drawn) -> None:
    _, figure = drawn
    success, displacement = figure.axes
    for axes, column, summary_key in (
        (success, "success_rate", "success_rate"),
        (displacement, "peak_displacement", "peak_displacement_mean"),
    ):
        learned, *levels = axes.get_lines()
        assert learned.get_label() == "learned"
        np.testing.assert_array_equal(learned.get_xdata(), [0, 100, 200])
        np.testing.assert_array_equal(learned.get_ydata(), [row[column] for row in ROWS])
        assert [line.get_label() for line in levels] == list(BASELINES)
        assert [line.get_linestyle() for line in levels] == ["--", ":"]
        for line, summary in zip(levels, BASELINES.values(), strict=True):
            assert list(line.get_ydata()) == [summary[summary_key]] * 2  # a horizontal line
    legend = success.get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["learned", "thesis", "scripted-exit"]
