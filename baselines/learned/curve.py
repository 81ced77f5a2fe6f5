"""The learning curve: one row per validation evaluation, as CSV and as a figure.

``learning_curve.csv`` columns (:data:`COLUMNS`):

========================  ======================================================================
column                    meaning
========================  ======================================================================
``timesteps``             env steps trained when the row was taken
``wall_seconds``          wall time of the run so far (all sessions), s
``success_rate``          fraction of the validation episodes that succeeded
``time_to_success``       median time to success over the successes, s (nan: none)
``peak_displacement``     mean over episodes of the incumbents' peak displacement, m
``peak_edge_error``       mean over episodes of the peak incumbent edge error, m
``collision_rate``        fraction of episodes in which the learner touched something
``return_mean``           mean episode return of the validation episodes
``rollout_return_mean``   SB3's ``rollout/ep_rew_mean``: mean return of the last 100 training
                          episodes (raw rewards, before VecNormalize; nan before the first)
``rollout_success_rate``  SB3's ``rollout/success_rate`` over the same episodes
========================  ======================================================================

The figure (:func:`plot_learning_curve`) shows success rate and peak displacement against
timesteps, with the comparison controllers' levels on the same validation seeds as horizontal
lines.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from formation_env.util.atomic import atomic_path, write_text_atomic

__all__ = ["COLUMNS", "curve_row", "plot_learning_curve", "read_curve", "write_curve"]

COLUMNS = (
    "timesteps",
    "wall_seconds",
    "success_rate",
    "time_to_success",
    "peak_displacement",
    "peak_edge_error",
    "collision_rate",
    "return_mean",
    "rollout_return_mean",
    "rollout_success_rate",
)


def curve_row(
    timesteps: int, wall_seconds: float, summary: Mapping[str, Any], rollout: Mapping[str, float]
) -> dict[str, float]:
    """A row from an evaluation ``summary`` (:func:`formation_env.experiments.learner_eval.summarize`)
    and SB3's rollout figures (``{"return_mean": ..., "success_rate": ...}``)."""
    return {
        "timesteps": int(timesteps),
        "wall_seconds": float(wall_seconds),
        "success_rate": float(summary["success_rate"]),
        "time_to_success": float(summary["time_to_success_median"]),
        "peak_displacement": float(summary["peak_displacement_mean"]),
        "peak_edge_error": float(summary["peak_edge_error_mean"]),
        "collision_rate": float(summary["collision_rate"]),
        "return_mean": float(summary["return_mean"]),
        "rollout_return_mean": float(rollout.get("return_mean", math.nan)),
        "rollout_success_rate": float(rollout.get("success_rate", math.nan)),
    }


def _cell(value: float) -> str:
    if isinstance(value, int):
        return str(value)
    return "nan" if math.isnan(value) else f"{value:.6g}"


def write_curve(path: str | Path, rows: list[dict[str, float]]) -> Path:
    """Write ``rows`` as CSV with a header, atomically; returns ``path``. The columns are
    :data:`COLUMNS`, or the first row's own keys for a curve of other figures (the
    ``formation`` task's)."""
    columns = list(rows[0]) if rows and set(rows[0]) != set(COLUMNS) else list(COLUMNS)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row[c]) for c in columns])
    return write_text_atomic(path, buffer.getvalue())


def read_curve(path: str | Path) -> list[dict[str, float]]:
    """The rows of a CSV written by :func:`write_curve` (``timesteps`` as int); ``[]`` when
    ``path`` does not exist."""
    path = Path(path)
    if not path.is_file():
        return []
    with path.open(encoding="utf-8", newline="") as fh:
        return [
            {c: int(value) if c == "timesteps" else float(value) for c, value in row.items()}
            for row in csv.DictReader(fh)
        ]


def plot_learning_curve(
    path: str | Path, rows: list[dict[str, float]], baselines: Mapping[str, Mapping[str, Any]], title: str
) -> Path:
    """Success rate and peak displacement vs timesteps as a PNG, written atomically.

    Args:
        path: the PNG.
        rows: the learning curve.
        baselines: ``{label: summary}`` of the comparison controllers on the validation seeds,
            drawn as horizontal lines.
        title: the figure's title.
    """
    from matplotlib.figure import Figure  # the render extra, only needed here

    figure = Figure(figsize=(9.0, 3.6), layout="constrained")
    success, displacement = figure.subplots(1, 2)
    steps = [row["timesteps"] for row in rows]
    success.plot(steps, [row["success_rate"] for row in rows], "o-", color="C0", label="learned")
    displacement.plot(steps, [row["peak_displacement"] for row in rows], "o-", color="C0", label="learned")
    styles = ("--", ":", "-.")
    for k, (label, summary) in enumerate(baselines.items()):
        style = dict(color=f"C{k + 1}", linestyle=styles[k % len(styles)], label=label)
        success.axhline(float(summary["success_rate"]), **style)
        displacement.axhline(float(summary["peak_displacement_mean"]), **style)
    success.set(xlabel="timesteps", ylabel="success rate (validation)", ylim=(-0.05, 1.05))
    displacement.set(xlabel="timesteps", ylabel="peak incumbent displacement, m")
    displacement.set_ylim(bottom=0.0)
    success.legend(loc="best", fontsize="small")
    figure.suptitle(title)
    with atomic_path(path, suffix=".png") as tmp:
        figure.savefig(tmp, dpi=110)
    return Path(path)
