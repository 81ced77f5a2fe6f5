"""The trajectories figure of a recorded run: every robot's path from above (PNG, matplotlib).

Reads a :class:`~formation_env.analysis.recording.Recording` only, in the world frame (x right,
y up, m), equal aspect; built with the object-oriented matplotlib API, never ``pyplot``.

======================== ====================================================================
element                  appearance
======================== ====================================================================
arena, obstacles         the recording's arena walls (dark grey, 2 pt) and obstacles (mid
                         grey fill, dark grey outline; segments as dark grey lines), the
                         colours of ``env.render()``; none for a version-1 recording
path                     one per robot, coloured by its place in the figure order
                         (:func:`~formation_env.viz.style.robot_order`, robot_color): solid
                         while an agent, dotted while present but scripted
start, end               a hollow circle ``o`` at the first and a square ``s`` at the last
                         present position; the id number next to the end
body                     the body circle (``meta["body_radius"]``, default 0.2 m) at the last
                         position, to scale, dashed if the robot left before the final row,
                         with a dark heading tick from the centre (as the renderer draws it)
final sensing graph      thin grey lines between the true neighbours at the final row
                         (:func:`formation_env.analysis.edges.edge_errors`, geometry from
                         ``rec.meta``)
events                   black markers where they happened (:func:`event_location`): ``*``
                         spawn or approach start, ``D`` join, ``^`` exit start, ``X`` removal
legend                   right of the axes: agent, scripted, start, end, final sensing
                         graph, arena wall / obstacle (when there are any), the event markers
======================== ====================================================================

The figure is :data:`~formation_env.viz.style.TRAJECTORY_SIZE_IN` (1040 x 800 px); the view
is square and holds every path, body and the static geometry.

:func:`build_trajectories_figure` builds the figure, :func:`plot_trajectories` writes it with
:func:`~formation_env.viz.figure_io.save_figure`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon
from numpy.typing import NDArray

from formation_env.analysis.edges import edge_errors
from formation_env.analysis.recording import Recording
from formation_env.sim.ids import agent_title, robot_label
from formation_env.sim.specs import CircleObstacle, SegmentObstacle
from formation_env.viz.figure_io import DPI, save_figure
from formation_env.viz.style import (
    AGENT_LABEL,
    LEGEND_SIZE,
    LINE_WIDTH,
    MAST_COLOR,
    OBSTACLE_HEX,
    SCRIPTED_LABEL,
    TICK_SIZE,
    TITLE_SIZE,
    TRAJECTORY_SIZE_IN,
    WALL_HEX,
    hex_color,
    robot_color,
    robot_order,
)
from formation_env.viz.view import static_points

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


def _draw_statics(ax: Axes, rec: Recording) -> list[Line2D]:
    """Arena walls and obstacles, in the renderer's colours; returns their legend handles."""
    handles = []
    if rec.arena is not None:
        ax.add_patch(
            Polygon(
                rec.arena.corners(), closed=True, fill=False, ec=WALL_HEX, lw=2.0, zorder=1.6, gid="arena"
            )
        )
        handles.append(Line2D([], [], color=WALL_HEX, lw=2.0, label="arena wall"))
    for obstacle in rec.obstacles:
        style = {"fc": OBSTACLE_HEX, "ec": WALL_HEX, "lw": 1.0, "zorder": 1.6, "gid": "obstacle"}
        if isinstance(obstacle, CircleObstacle):
            ax.add_patch(Circle(obstacle.center, obstacle.radius, **style))
        elif isinstance(obstacle, SegmentObstacle):
            (x0, y0), (x1, y1) = obstacle.a, obstacle.b
            ax.plot(
                [x0, x1],
                [y0, y1],
                color=WALL_HEX,
                lw=2.0,
                solid_capstyle="butt",
                zorder=1.6,
                label="_obstacle",
            )
        else:
            ax.add_patch(Polygon(obstacle.vertices, closed=True, **style))
    if rec.obstacles:
        handles.append(
            Line2D([], [], ls="none", marker="s", ms=9, mfc=OBSTACLE_HEX, mec=WALL_HEX, label="obstacle")
        )
    return handles


def _draw_final_graph(ax: Axes, rec: Recording) -> None:
    """Thin grey lines between the true neighbours at the final row."""
    last = rec.n_steps - 1
    if "mast_radius" not in rec.meta or "neighbor_range" not in rec.meta:
        return
    i, j, _ = edge_errors(
        rec.positions[last],
        rec.desired,
        float(rec.meta["mast_radius"]),
        float(rec.meta["neighbor_range"]),
        rec.present[last],
    )
    keep = i < j
    segs = np.stack([rec.positions[last, i[keep]], rec.positions[last, j[keep]]], axis=1)
    if len(segs):
        ax.add_collection(LineCollection(segs, colors="0.6", linewidths=0.8, zorder=1, label="_graph"))


def _draw_robot(ax: Axes, rec: Recording, col: int, color: str, body: float) -> None:
    """Path (solid while an agent, dotted while scripted), start, end, body, heading, label."""
    name = rec.agents[col]
    present = rec.present[:, col]
    rows = np.flatnonzero(present)
    p = rec.positions[:, col]
    scripted = present & ~rec.controlled[:, col]
    solid = np.where((~scripted)[:, None], p, np.nan)
    dotted = np.where(_dilate(scripted)[:, None] & present[:, None], p, np.nan)
    ax.plot(solid[:, 0], solid[:, 1], color=color, lw=LINE_WIDTH, zorder=2, label=agent_title(name))
    if scripted.any():
        ax.plot(dotted[:, 0], dotted[:, 1], color=color, lw=LINE_WIDTH, ls=":", zorder=2, label="_scripted")
    start, end = p[rows[0]], p[rows[-1]]
    ax.plot(*start, "o", ms=6, mfc="white", mec=color, mew=1.2, zorder=4, label="_start")
    ax.plot(*end, "s", ms=6, color=color, zorder=4, label="_end")
    gone = rows[-1] < rec.n_steps - 1
    ax.add_patch(Circle(end, body, fc=color, ec=color, alpha=0.3 if not gone else 0.12, lw=1.0, zorder=1.8))
    ax.add_patch(Circle(end, body, fill=False, ec=color, lw=1.0, ls="--" if gone else "-", zorder=1.8))
    heading = float(rec.headings[col])
    if np.isfinite(heading):  # the renderer's tick: centre to just inside the body edge
        tip = end + 0.9 * body * np.array([np.cos(heading), np.sin(heading)])
        ax.plot(
            [end[0], tip[0]],
            [end[1], tip[1]],
            color=hex_color(MAST_COLOR),
            lw=1.5,
            zorder=1.9,
            label="_heading",
        )
    ax.annotate(
        robot_label(name),
        end,
        xytext=(6, 6),
        textcoords="offset points",
        fontsize=TITLE_SIZE,
        color=color,
        fontweight="bold",
        zorder=5,
    )


def _draw_events(ax: Axes, rec: Recording) -> dict[str, Line2D]:
    """Black markers where events happened; returns ``{legend text: marker line}``."""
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
            ms=11 if symbol == "*" else 8,
            color="black",
            mfc="none" if symbol != "*" else "black",
            zorder=6,
            label="_event",
        )
        seen.setdefault(text, h)
    return seen


def build_trajectories_figure(rec: Recording) -> Figure:
    """Paths of every robot in the world frame (x right, y up, m), equal aspect.

    Per robot (in figure order, coloured by it: :func:`~formation_env.viz.style.robot_order`):
    the path, solid while an agent and dotted while scripted; a circle at its first and a
    square at its last present position; its id number next to the end; its body circle
    (``meta["body_radius"]``, default 0.2 m) at the last position, drawn to scale, dashed if the
    robot was gone before the final row, with the renderer's heading tick. Thin grey lines: the
    true sensing graph at the final row (metrics geometry from ``rec.meta``). Black markers:
    where events happened (:func:`event_location`). The arena walls and obstacles of the
    recording (none in a version-1 file) in the renderer's colours. Legend right of the axes.
    """
    width, height = TRAJECTORY_SIZE_IN
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    side = height - 0.5 - 0.45  # square axes, in
    ax = fig.add_axes((0.8 / width, 0.5 / height, side / width, side / height), label="trajectories")
    ax.set_aspect("equal", adjustable="box")
    body = float(rec.meta.get("body_radius") or 0.2)
    present = rec.present
    title = "Trajectories"
    if rec.meta.get("config"):
        title += f" ({rec.meta['config']})"
    ax.set_title(title, fontsize=TITLE_SIZE + 1, pad=5)
    if rec.n_agents == 0 or rec.n_steps == 0 or not present.any():
        ax.text(0.5, 0.5, "no robots in the recording", ha="center", va="center", transform=ax.transAxes)
        return fig

    static_handles = _draw_statics(ax, rec)
    _draw_final_graph(ax, rec)
    for k, col in enumerate(robot_order(rec.agents)):
        if present[:, col].any():
            _draw_robot(ax, rec, col, robot_color(k), body)
    seen = _draw_events(ax, rec)

    handles = [
        Line2D([], [], color="0.2", lw=LINE_WIDTH, label=AGENT_LABEL),
        Line2D([], [], color="0.2", lw=LINE_WIDTH, ls=":", label=SCRIPTED_LABEL),
        Line2D([], [], ls="none", marker="o", ms=6, mfc="white", mec="0.2", label="start"),
        Line2D([], [], ls="none", marker="s", ms=6, color="0.2", label="end"),
        Line2D([], [], color="0.6", lw=0.8, label="final sensing graph"),
        *static_handles,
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
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=LEGEND_SIZE
    )
    ax.set_xlabel("x (m)", fontsize=TICK_SIZE)
    ax.set_ylabel("y (m)", fontsize=TICK_SIZE)
    ax.tick_params(labelsize=TICK_SIZE)
    ax.grid(True, lw=0.4, color="0.88")
    # Fit paths, bodies and the static geometry in a square box (equal aspect fills it).
    pts = rec.positions[present]
    lo, hi = pts.min(axis=0) - body * 1.6, pts.max(axis=0) + body * 1.6
    statics = static_points(rec.arena, rec.obstacles)
    if statics:
        margin = 0.03 * float(np.max(hi - lo))
        lo = np.minimum(lo, np.min(statics, axis=0) - margin)
        hi = np.maximum(hi, np.max(statics, axis=0) + margin)
    mid, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    return fig


def plot_trajectories(rec: Recording, path: str | os.PathLike[str]) -> Path:
    """Write :func:`build_trajectories_figure` to the PNG ``path``; return the path."""
    return save_figure(build_trajectories_figure(rec), path)
