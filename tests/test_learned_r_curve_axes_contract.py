"""``learning_curve.png``'s displacement panel (``plot_learning_curve``): a peak displacement is a
distance (m, >= 0), so the panel's axis starts at 0 m and runs upwards, and every learned point
and every comparison level is inside the view.

Truth: the curve module's docstring (peak displacement, m, against timesteps, comparison
levels as horizontal lines) and hand-built rows; the figure is inspected as matplotlib built it
(its ``savefig`` is wrapped to keep it)."""

from __future__ import annotations

import pytest

pytest.importorskip("matplotlib")

from matplotlib.figure import Figure

from baselines.learned.curve import plot_learning_curve

ROWS = [
    {"timesteps": 0, "success_rate": 0.0, "peak_displacement": 0.5},
    {"timesteps": 100, "success_rate": 0.5, "peak_displacement": 0.25},
    {"timesteps": 200, "success_rate": 1.0, "peak_displacement": 0.125},
]
BASELINES = {"thesis": {"success_rate": 0.4, "peak_displacement_mean": 0.3}}


def test_the_displacement_axis_starts_at_zero_and_shows_every_point(tmp_path, monkeypatch) -> None:
    figures = []
    original = Figure.savefig

    def keep(self, *args, **kwargs):
        figures.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    plot_learning_curve(tmp_path / "curve.png", ROWS, BASELINES, "t")
    (figure,) = figures
    _, displacement = figure.axes
    low, high = displacement.get_ylim()
    assert low == 0.0 and high > low
    shown = [row["peak_displacement"] for row in ROWS] + [BASELINES["thesis"]["peak_displacement_mean"]]
    assert all(low <= value <= high for value in shown)
