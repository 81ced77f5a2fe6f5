"""``learning_curve.png`` (``baselines.learned.curve.plot_learning_curve``): two panels side by
side, success rate and peak displacement against timesteps, the learned curve and one
horizontal line per comparison controller at its validation level, a legend naming them all.

Truth: the curve module's docstring and hand-built rows and baseline summaries; the figure is
inspected as matplotlib built it (its ``savefig`` is wrapped to keep it), and the file is a PNG
of 9 x 3.6 inches at 110 dpi with one small legend in the success panel."""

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


def test_the_png_is_nine_by_three_point_six_inches_at_110_dpi(drawn) -> None:
    path, figure = drawn
    data = path.read_bytes()
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")  # IHDR
    assert (width, height) == (990, 396)
    assert tuple(figure.get_size_inches()) == pytest.approx((9.0, 3.6))
    assert type(figure.get_layout_engine()).__name__ == "ConstrainedLayoutEngine"
    assert sorted(p.name for p in path.parent.iterdir()) == ["curve.png"]  # no temporary left


def test_one_small_legend_placed_where_it_hides_least(drawn) -> None:
    from matplotlib.font_manager import FontProperties

    _, figure = drawn
    success, displacement = figure.axes
    legend = success.get_legend()
    assert displacement.get_legend() is None
    assert legend._loc == 0  # matplotlib's code of loc="best"
    small = FontProperties(size="small").get_size_in_points()
    assert all(t.get_fontsize() == pytest.approx(small) for t in legend.get_texts())


def test_the_levels_take_the_colours_after_the_learned_curves(drawn) -> None:
    _, figure = drawn
    for axes in figure.axes:
        learned, *levels = axes.get_lines()
        assert learned.get_color() == "C0" and learned.get_marker() == "o" and learned.get_linestyle() == "-"
        assert [line.get_color() for line in levels] == ["C1", "C2"]


def test_a_path_given_as_text_comes_back_as_a_path(tmp_path) -> None:
    out = plot_learning_curve(str(tmp_path / "c.png"), ROWS, BASELINES, "t")
    assert out == tmp_path / "c.png" and out.read_bytes()[:4] == b"\x89PNG"
