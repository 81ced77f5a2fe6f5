"""The trajectories figure of a recorded run: every robot's path from above (PNG, matplotlib).

Reads a :class:`~formation_env.analysis.recording.Recording` only, in the world frame (x right,
y up, m), equal aspect; built with the object-oriented matplotlib API, never ``pyplot``.

======================== ====================================================================
element                  appearance
======================== ====================================================================
path                     one per robot, coloured by its column
                         (:func:`~formation_env.viz.style.robot_color`): solid while
                         policy-controlled, dotted while present but scripted
start, end               a hollow circle ``o`` at the first and a square ``s`` at the last
                         present position; the id number next to the end
body                     the body circle (``meta["body_radius"]``, default 0.2 m) at the last
                         position, to scale, dashed if the robot left before the final row
final sensing graph      thin grey lines between the true neighbours at the final row
                         (:func:`formation_env.analysis.metrics.edge_errors`, geometry from
                         ``rec.meta``)
events                   black markers where they happened (:func:`event_location`): ``*``
                         spawn or approach start, ``D`` join, ``^`` exit start, ``X`` removal
======================== ====================================================================

:func:`build_trajectories_figure` builds the figure, :func:`plot_trajectories` writes it with
:func:`~formation_env.viz.figure_io.save_figure`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from numpy.typing import NDArray

from formation_env.analysis.edges import edge_errors
from formation_env.analysis.recording import Recording
from formation_env.sim.ids import agent_title, robot_label
from formation_env.viz.figure_io import DPI, save_figure
from formation_env.viz.style import LEGEND_SIZE, LINE_WIDTH, TICK_SIZE, TITLE_SIZE, robot_color

__all__ = ["build_trajectories_figure", "event_location", "plot_trajectories"]

_TIME_EPS = 1e-9  # s
#: Markers of event locations: (marker, legend text).
_EVENT_MARKERS: dict[str, tuple[str, str]] = {
    "spawn": ("*", "spawn / approach start"),
    "approach": ("*", "spawn / approach start"),
    "join": ("D", "join (handover)"),
    "exit": ("^", "exit start"),
    "exit_done": ("X", "removed"),
    "despawn": ("X", "removed"),
}
_APPEARING = frozenset({"spawn", "approach"})
_REMOVING = frozenset({"despawn", "exit_done"})


def event_location(rec: Recording, event: dict[str, Any]) -> NDArray[np.float64] | None:
    """World position (2,) m of ``event``'s robot when it happened, or None.

    Appearing events (``spawn``, ``approach``) use the robot's first present row at or after
    the event time; removals (``despawn``, ``exit_done``) its last present row at or before it;
    others (``join``, ``exit``, ...) the row at the event time, else the nearest present row
    before, else after. None if the event has no robot or the robot is never present.
    """
    agent = event.get("agent")
    if agent is None or agent not in rec.agents:
        return None
    col = rec.index(agent)
    rows = np.flatnonzero(rec.present[:, col])
    if rows.size == 0:
        return None
    t = float(event["time"])
    after = rows[rec.times[rows] >= t - _TIME_EPS]
    before = rows[rec.times[rows] <= t + _TIME_EPS]
    if event["type"] in _APPEARING:
        order = (after[:1], before[-1:])
    elif event["type"] in _REMOVING:
        order = (before[-1:], after[:1])
    else:
        at = rows[np.abs(rec.times[rows] - t) <= _TIME_EPS]
        order = (at[:1], before[-1:], after[:1])
    for cand in order:
        if cand.size:
            return rec.positions[int(cand[0]), col].copy()
    return None  # pragma: no cover - rows is not empty


def _dilate(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Grow a (T,) mask by one row each way (so adjacent path segments join up)."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    return out


def build_trajectories_figure(rec: Recording) -> Figure:
    """Paths of every robot in the world frame (x right, y up, m), equal aspect.

    Per robot (colour by column): the path, solid while policy-controlled and dotted while
    present but scripted; a circle at its first and a square at its last present position; its
    id number next to the end; its body circle (``meta["body_radius"]``, default 0.2 m) at the
    last position, drawn to scale, dashed if the robot was gone before the final row. Thin grey
    lines: the true sensing graph at the final row (metrics geometry from ``rec.meta``).
    Black markers: where events happened (:func:`event_location`).
    """
    fig = Figure(figsize=(5.6, 5.6), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.1, 0.08, 0.87, 0.86), label="trajectories")
    ax.set_aspect("equal", adjustable="box")
    body = float(rec.meta.get("body_radius") or 0.2)
    present = rec.present
    title = "Trajectories"
    if rec.meta.get("config"):
        title += f" ({rec.meta['config']})"
    ax.set_title(title, fontsize=TITLE_SIZE + 1, pad=4)
    if rec.n_agents == 0 or rec.n_steps == 0 or not present.any():
        ax.text(0.5, 0.5, "no robots in the recording", ha="center", va="center", transform=ax.transAxes)
        return fig

    # Final sensing graph.
    last = rec.n_steps - 1
    if "mast_radius" in rec.meta and "neighbor_range" in rec.meta:
        i, j, _ = edge_errors(
            rec.positions[last],
            rec.desired,
            float(rec.meta["mast_radius"]),
            float(rec.meta["neighbor_range"]),
            present[last],
        )
        keep = i < j
        segs = np.stack([rec.positions[last, i[keep]], rec.positions[last, j[keep]]], axis=1)
        if len(segs):
            ax.add_collection(LineCollection(segs, colors="0.6", linewidths=0.6, zorder=1, label="_graph"))

    for col, name in enumerate(rec.agents):
        rows = np.flatnonzero(present[:, col])
        if rows.size == 0:
            continue
        color = robot_color(col)
        p = rec.positions[:, col]
        scripted = present[:, col] & ~rec.controlled[:, col]
        solid = np.where((~scripted)[:, None], p, np.nan)
        dotted = np.where(_dilate(scripted)[:, None] & present[:, col, None], p, np.nan)
        ax.plot(solid[:, 0], solid[:, 1], color=color, lw=LINE_WIDTH, zorder=2, label=agent_title(name))
        if scripted.any():
            ax.plot(
                dotted[:, 0], dotted[:, 1], color=color, lw=LINE_WIDTH, ls=":", zorder=2, label="_scripted"
            )
        start, end = p[rows[0]], p[rows[-1]]
        ax.plot(*start, "o", ms=4, mfc="white", mec=color, mew=1.0, zorder=4, label="_start")
        ax.plot(*end, "s", ms=4, color=color, zorder=4, label="_end")
        gone = rows[-1] < last
        ax.add_patch(
            Circle(end, body, fc=color, ec=color, alpha=0.18 if not gone else 0.08, lw=0.8, zorder=3)
        )
        ax.add_patch(Circle(end, body, fill=False, ec=color, lw=0.8, ls="--" if gone else "-", zorder=3))
        ax.annotate(
            robot_label(name),
            end,
            xytext=(5, 5),
            textcoords="offset points",
            fontsize=8,
            color=color,
            fontweight="bold",
            zorder=5,
        )

    seen: dict[str, Line2D] = {}
    for ev in rec.events:
        where = event_location(rec, ev)
        marker = _EVENT_MARKERS.get(ev["type"])
        if where is None or marker is None:
            continue
        symbol, text = marker
        (h,) = ax.plot(
            *where,
            symbol,
            ms=8 if symbol == "*" else 6,
            color="black",
            mfc="none" if symbol != "*" else "black",
            zorder=6,
            label="_event",
        )
        seen.setdefault(text, h)

    handles = [
        Line2D([], [], ls="none", marker="o", ms=4, mfc="white", mec="0.2", label="start"),
        Line2D([], [], ls="none", marker="s", ms=4, color="0.2", label="end"),
        Line2D([], [], color="0.2", lw=LINE_WIDTH, ls=":", label="scripted"),
        Line2D([], [], color="0.6", lw=0.6, label="final sensing graph"),
    ]
    for text, h in seen.items():
        handles.append(
            Line2D(
                [],
                [],
                ls="none",
                marker=h.get_marker(),
                ms=h.get_markersize(),
                mfc=h.get_markerfacecolor(),
                mec="black",
                label=text,
            )
        )
    ax.legend(handles=handles, loc="best", fontsize=LEGEND_SIZE + 0.5, framealpha=0.7)
    ax.set_xlabel("x (m)", fontsize=TICK_SIZE + 0.5)
    ax.set_ylabel("y (m)", fontsize=TICK_SIZE + 0.5)
    ax.tick_params(labelsize=TICK_SIZE + 0.5)
    ax.grid(True, lw=0.3, color="0.88")
    # Fit paths and bodies.
    pts = rec.positions[present]
    lo, hi = pts.min(axis=0) - body * 1.6, pts.max(axis=0) + body * 1.6
    mid, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))  # square box: equal aspect fills it
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    return fig


def plot_trajectories(rec: Recording, path: str | os.PathLike[str]) -> Path:
    """Write :func:`build_trajectories_figure` to the PNG ``path``; return the path."""
    return save_figure(build_trajectories_figure(rec), path)
