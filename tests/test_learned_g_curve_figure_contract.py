"""``learning_curve.png``'s learned curve (``baselines.learned.curve.plot_learning_curve``): in
both panels one marked point per validation row joined by a solid line, in the first colour
of the cycle, so each evaluation shows as a dot and the comparison levels (dashed, dotted)
stay apart from it.

Truth: the curve module's docstring (one row per validation evaluation, plotted against
timesteps) and hand-built rows; the figure is inspected as matplotlib built it.
"""

from __future__ import annotations

import pytest

pytest.importorskip("matplotlib")

from matplotlib.figure import Figure

from baselines.learned.curve import plot_learning_curve

ROWS = [
    {"timesteps": 0, "success_rate": 0.0, "peak_displacement": 0.5},
    {"timesteps": 50, "success_rate": 0.5, "peak_displacement": 0.2},
]


def test_the_learned_curve_is_marked_points_on_a_solid_line_in_both_panels(tmp_path, monkeypatch) -> None:
    figures = []
    original = Figure.savefig

    def keep(self, *args, **kwargs):
        figures.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    baselines = {"thesis": {"success_rate": 0.4, "peak_displacement_mean": 0.1}}
    plot_learning_curve(tmp_path / "curve.png", ROWS, baselines, "t")
    (figure,) = figures
    for axes in figure.axes:
        learned, level = axes.get_lines()
        assert learned.get_label() == "learned"
        assert (learned.get_marker(), learned.get_linestyle(), learned.get_color()) == ("o", "-", "C0")
        assert level.get_marker() in ("None", None, "") and level.get_linestyle() == "--"
