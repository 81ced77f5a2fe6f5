"""Static figures of a recorded run, after the thesis' figures 11-22 (PNG, matplotlib).

Everything here reads a :class:`~formation_env.analysis.recording.Recording` only (no live env), in the
world frame and simulated time. Figures are built with the object-oriented matplotlib API
(:class:`matplotlib.figure.Figure` on a :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`),
never through ``pyplot``: no global figure manager, no GUI backend, so plotting is headless and
safe to call from several threads.

Usage
-----
>>> from formation_env.viz.plots import plot_all, build_perceived_errors_figure
>>> paths = plot_all(rec, "runs/spawn_approach")            # {name: Path} of four PNGs
>>> fig = build_perceived_errors_figure(rec)                # inspect without writing
>>> [ax.get_title() for ax in fig.axes][:1]
['Inter-agent distance error measured by Nexus 1']

Figures
-------
===================== ======================= ============================================
function              file (``plot_all``)     content
===================== ======================= ============================================
plot_perceived_errors perceived_errors.png    one subplot per robot, "Inter-agent distance
                                              error measured by Nexus i": lines ``e_1``,
                                              ``e_2``, ... = the k-th neighbour the robot
                                              itself perceived, in scan order (thesis
                                              figures 12, 14, 18, 19, 21), error m vs s;
                                              gaps where the slot is empty (NaN)
plot_true_errors      true_errors.png         one subplot per robot i, "True inter-agent
                                              distance error of Nexus i": ground-truth
                                              ``e_ij = |p_i - p_j| - mast_radius - d_i`` (m)
                                              for every j within ``neighbor_range``
                                              (:func:`formation_env.analysis.metrics.edge_series`),
                                              one line per neighbour, labelled by its id and
                                              coloured by it consistently across subplots
plot_velocities       velocities.png          one subplot per robot, "Input velocity Nexus
                                              i": commanded ``v_x``, ``v_y`` (world frame,
                                              m/s) vs s (thesis figures 11, 15, 17, 20, 22)
plot_trajectories     trajectories.png        world frame from above, equal aspect: each
                                              robot's path (solid while policy-controlled,
                                              dotted while scripted), start ``o``, end
                                              ``s``, id label, body circle at its last
                                              position to scale (dashed if it left before
                                              the end), the final true sensing graph as thin
                                              grey lines, event locations (``*`` spawn or
                                              approach start, ``D`` join, ``^`` exit start,
                                              ``X`` removal)
===================== ======================= ============================================

Common conventions: every robot of the recording gets a subplot (including ones that joined
late or left early, or never reported anything: "no data"); all time subplots share one x range,
the whole run; every event is a vertical dashed line labelled e.g. ``nexus_2 spawn`` (events at
the same time share one line and one label), coloured by type; a thin grey line marks 0.
Robot ids ``nexus_k`` are shown as "Nexus k", other names verbatim.

Each time-series figure has one :class:`~matplotlib.axes.Axes` per robot, in the recording's
column order, with ``ax.get_label()`` = the robot id. Data lines carry their legend label
(``$e_{1}$``, ``Nexus 3``, ``$v_x$``); helper lines (the zero line, event lines) have labels
starting with ``_`` so they stay out of legends and are easy to filter.

Output
------
``build_*_figure(rec) -> Figure`` builds a figure (fixed margins, no layout engine, so it is
drawn once); ``plot_*(rec, path) -> Path`` builds and writes it with :func:`save_figure`: one Agg
draw at 90 dpi, reduced to a 128-colour adaptive palette (median cut, no dithering: lines look
the same, files are ~3x smaller than RGB), PNG with PIL ``optimize=True``, written atomically (a
temporary file in the target directory, fsync, then ``os.replace``), parent directories
created. Typical sizes 10-20 KB per figure for 4-7 robots, ~45 KB for 9 robots over 90 s;
~0.3-0.6 s per figure on one core. :func:`plot_all` writes the four with stable names.
"""

from __future__ import annotations

import io
import math
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from numpy.typing import NDArray

from formation_env.analysis.edges import edge_errors, edge_series
from formation_env.analysis.recording import Recording
from formation_env.util.atomic import write_bytes_atomic

__all__ = [
    "DPI",
    "FIGURE_FILES",
    "PNG_COLORS",
    "agent_title",
    "build_perceived_errors_figure",
    "build_trajectories_figure",
    "build_true_errors_figure",
    "build_velocities_figure",
    "event_location",
    "figure_png_bytes",
    "plot_all",
    "plot_perceived_errors",
    "plot_trajectories",
    "plot_true_errors",
    "plot_velocities",
    "save_figure",
]

#: Resolution of the written PNGs, dots per inch.
DPI = 90
#: Palette size of the written PNGs (None: full RGB).
PNG_COLORS: int | None = 128
#: ``plot_all`` keys and the file names they are written to.
FIGURE_FILES: dict[str, str] = {
    "perceived_errors": "perceived_errors.png",
    "true_errors": "true_errors.png",
    "velocities": "velocities.png",
    "trajectories": "trajectories.png",
}

_NEXUS_ID = re.compile(r"^nexus_(\d+)$")
_TIME_EPS = 1e-9  # s
_LINE_WIDTH = 0.9
_TITLE_SIZE = 8.0
_TICK_SIZE = 6.5
_LEGEND_SIZE = 6.0
_EVENT_TEXT_SIZE = 5.5
_PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)
_EVENT_COLORS: dict[str, str] = {
    "spawn": "#2ca02c",
    "approach": "#17a2b8",
    "join": "#1f4fb4",
    "exit": "#ff7f0e",
    "exit_done": "#9467bd",
    "despawn": "#d62728",
}
_EVENT_DEFAULT_COLOR = "#555555"
#: Trajectory markers of event locations: (marker, legend text).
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


# ---------------------------------------------------------------------- labels and colours
def _short(name: str) -> str:
    """``"3"`` for ``nexus_3``; other names verbatim."""
    match = _NEXUS_ID.match(name)
    return match.group(1) if match else name


def agent_title(name: str) -> str:
    """Display name of a robot id: ``"Nexus 3"`` for ``nexus_3``, other names verbatim."""
    match = _NEXUS_ID.match(name)
    return f"Nexus {match.group(1)}" if match else name


def _color(k: int) -> str:
    return _PALETTE[k % len(_PALETTE)]


def _linestyle(k: int) -> str:
    return ("-", "--", ":", "-.")[(k // len(_PALETTE)) % 4]


def _event_label(ev: dict[str, Any]) -> str:
    return ev["type"] if ev.get("agent") is None else f"{ev['agent']} {ev['type']}"


def _event_groups(rec: Recording) -> list[tuple[float, str, str]]:
    """Events merged by time: ``(time s, "a spawn; b exit", colour of the first)``."""
    groups: list[tuple[float, list[dict[str, Any]]]] = []
    for ev in sorted(rec.events, key=lambda e: e["time"]):
        if groups and abs(ev["time"] - groups[-1][0]) <= 1e-6:
            groups[-1][1].append(ev)
        else:
            groups.append((ev["time"], [ev]))
    return [
        (
            t,
            "; ".join(_event_label(e) for e in evs),
            _EVENT_COLORS.get(evs[0]["type"], _EVENT_DEFAULT_COLOR),
        )
        for t, evs in groups
    ]


# ---------------------------------------------------------------------- layout helpers
_COL_WIDTH_IN = 4.3  # width of one subplot column, in
_ROW_HEIGHT_IN = 1.55  # height of one subplot row incl. its title, in
_MARGINS_IN = {"left": 0.5, "right": 0.1, "top": 0.08, "bottom": 0.38, "hgap": 0.32, "wgap": 0.5}


def _grid_shape(n: int) -> tuple[int, int]:
    """(rows, cols) of the per-robot subplot grid."""
    cols = 1 if n <= 3 else (2 if n <= 10 else 3)
    return max(math.ceil(n / cols), 1), cols


def _time_range(rec: Recording) -> tuple[float, float] | None:
    if rec.n_steps == 0:
        return None
    t0, t1 = float(rec.times[0]), float(rec.times[-1])
    return (t0, t1) if t1 > t0 else (t0 - 0.5, t1 + 0.5)


def _new_grid_figure(rows: int, cols: int) -> tuple[Figure, Any]:
    """A figure sized for a rows x cols grid, with fixed margins (no layout engine: one draw)."""
    m = _MARGINS_IN
    width = _COL_WIDTH_IN * cols
    height = _ROW_HEIGHT_IN * rows + m["top"] + m["bottom"]
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    ax_w = (width - m["left"] - m["right"] - m["wgap"] * (cols - 1)) / cols
    ax_h = (height - m["top"] - m["bottom"] - rows * m["hgap"]) / rows
    grid = fig.add_gridspec(
        rows,
        cols,
        left=m["left"] / width,
        right=1 - m["right"] / width,
        bottom=m["bottom"] / height,
        top=1 - (m["top"] + m["hgap"]) / height,
        wspace=m["wgap"] / ax_w,
        hspace=m["hgap"] / ax_h,
    )
    return fig, grid


def _event_marks(ax: Axes, groups: list[tuple[float, str, str]], span: float) -> None:
    """Vertical dashed event lines with rotated labels; close labels alternate top / bottom."""
    level, last = 0, -math.inf
    for t, text, color in groups:
        level = 1 - level if t - last < 0.06 * span else 0
        last = t
        ax.axvline(t, color=color, ls="--", lw=0.7, zorder=1, label="_event")
        ax.text(
            t,
            0.97 if level == 0 else 0.03,
            f" {text} ",
            transform=ax.get_xaxis_transform(),
            rotation=90,
            ha="right",
            va="top" if level == 0 else "bottom",
            fontsize=_EVENT_TEXT_SIZE,
            color=color,
            clip_on=True,
        )


def _per_robot_figure(
    rec: Recording,
    title: Callable[[str], str],
    ylabel: str,
    draw: Callable[[Axes, int], int],
    min_span: float,
) -> Figure:
    """One subplot per robot (column order), shared time axis, events, zero line.

    ``draw(ax, col)`` plots robot ``col``'s data lines and returns how many it drew (0 shows
    "no data"). The y range is widened to at least ``min_span`` (data units) so that a flat
    line does not magnify numerical noise.
    """
    n = rec.n_agents
    rows, cols = _grid_shape(n)
    fig, grid = _new_grid_figure(rows, cols)
    if n == 0:
        ax = fig.add_subplot(grid[0, 0])
        ax.text(0.5, 0.5, "no robots in the recording", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
        return fig
    xlim = _time_range(rec)
    span = 1.0 if xlim is None else xlim[1] - xlim[0]
    groups = _event_groups(rec)
    first: Axes | None = None
    for col, name in enumerate(rec.agents):
        r, c = divmod(col, cols)
        ax = fig.add_subplot(grid[r, c], sharex=first, label=name)
        first = first or ax
        ax.axhline(0.0, color="0.55", lw=0.5, zorder=1, label="_zero")
        _event_marks(ax, groups, span)
        drawn = draw(ax, col)
        if drawn == 0:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", color="0.5", transform=ax.transAxes)
        else:
            ax.legend(
                loc="upper right",
                fontsize=_LEGEND_SIZE,
                ncol=min(drawn, 6),
                frameon=True,
                framealpha=0.7,
                handlelength=1.2,
                columnspacing=0.8,
                borderpad=0.3,
                labelspacing=0.2,
            )
            lo, hi = ax.get_ylim()
            if hi - lo < min_span:
                mid = 0.5 * (hi + lo)
                ax.set_ylim(mid - 0.5 * min_span, mid + 0.5 * min_span)
        ax.set_title(title(name), fontsize=_TITLE_SIZE, pad=3)
        ax.set_ylabel(ylabel, fontsize=_TICK_SIZE, labelpad=2)
        ax.tick_params(labelsize=_TICK_SIZE, length=2.5, pad=1.5)
        ax.grid(True, lw=0.3, color="0.88")
        bottom = col + cols >= n  # lowest subplot of its grid column
        ax.tick_params(axis="x", labelbottom=bottom)
        if bottom:
            ax.set_xlabel("time (s)", fontsize=_TICK_SIZE, labelpad=1)
    if xlim is not None and first is not None:
        first.set_xlim(*xlim)
    return fig


# ---------------------------------------------------------------------- figures
def build_perceived_errors_figure(rec: Recording) -> Figure:
    """Each robot's own per-neighbour distance errors over the run (see the module docstring).

    Subplot of robot i: one line per perception slot k (``$e_{k}$``, the k-th neighbour in scan
    order, as the thesis plots them) that is finite at least once; y = ``perceived_error``
    (m, reading minus d_i), x = ``times`` (s). NaN (slot empty, robot absent or not reporting)
    stays NaN, so the line has a gap there.
    """
    t = rec.times

    def draw(ax: Axes, col: int) -> int:
        drawn = 0
        for k in range(rec.perceived_error.shape[2]):
            y = rec.perceived_error[:, col, k]
            if not np.isfinite(y).any():
                continue
            ax.plot(t, y, color=_color(k), ls=_linestyle(k), lw=_LINE_WIDTH, label=f"$e_{{{k + 1}}}$")
            drawn += 1
        return drawn

    return _per_robot_figure(
        rec, lambda a: f"Inter-agent distance error measured by {agent_title(a)}", "error (m)", draw, 0.05
    )


def _true_error_table(rec: Recording, include_scripted: bool) -> dict[int, list[tuple[int, np.ndarray]]]:
    """``{i: [(j, (T,) e_ij m, NaN where no edge), ...]}`` from :func:`edge_series`."""
    out: dict[int, list[tuple[int, np.ndarray]]] = {}
    if rec.n_agents == 0 or rec.n_steps == 0:
        return out
    es = edge_series(rec)
    mask = es.counted(include_scripted)
    row, i, j, err = es.row[mask], es.i[mask], es.j[mask], es.error[mask]
    key = i * rec.n_agents + j
    pairs, inverse = np.unique(key, return_inverse=True)
    table = np.full((pairs.size, rec.n_steps), np.nan)
    table[inverse, row] = err
    for p, series in zip(pairs, table, strict=True):
        a, b = divmod(int(p), rec.n_agents)
        out.setdefault(a, []).append((b, series))
    return out


def build_true_errors_figure(rec: Recording, *, include_scripted: bool = True) -> Figure:
    """Ground-truth edge errors ``e_ij`` (m) of every robot i over the run.

    Subplot of robot i: one line per robot j that was ever i's true neighbour (ideal LIDAR
    reading ``|p_i - p_j| - mast_radius <= neighbor_range``, geometry from ``rec.meta``),
    ``e_ij = |p_i - p_j| - mast_radius - d_i`` from :func:`formation_env.analysis.metrics.edge_series`,
    NaN (a gap) where j is not a neighbour. Lines are labelled by j ("Nexus j") and coloured by
    j's column, the same in every subplot. With ``include_scripted=False`` only the edges the
    formation metrics count (both ends policy-controlled) are drawn.
    """
    table = _true_error_table(rec, include_scripted)
    t = rec.times

    def draw(ax: Axes, col: int) -> int:
        lines = table.get(col, [])
        for j, y in lines:
            ax.plot(t, y, color=_color(j), ls=_linestyle(j), lw=_LINE_WIDTH, label=agent_title(rec.agents[j]))
        return len(lines)

    return _per_robot_figure(
        rec, lambda a: f"True inter-agent distance error of {agent_title(a)}", "error (m)", draw, 0.05
    )


def build_velocities_figure(rec: Recording) -> Figure:
    """Each robot's commanded velocity over the run (thesis' "Input velocity" figures).

    Subplot of robot i: ``$v_x$`` and ``$v_y$`` = ``commands[:, i]`` (world frame, m/s) vs
    ``times`` (s); NaN (absent, or no command, e.g. the last row) is a gap.
    """
    t = rec.times

    def draw(ax: Axes, col: int) -> int:
        u = rec.commands[:, col]
        if not np.isfinite(u).any():
            return 0
        ax.plot(t, u[:, 0], color=_PALETTE[0], lw=_LINE_WIDTH, label="$v_x$")
        ax.plot(t, u[:, 1], color=_PALETTE[1], lw=_LINE_WIDTH, label="$v_y$")
        return 2

    return _per_robot_figure(rec, lambda a: f"Input velocity {agent_title(a)}", "velocity (m/s)", draw, 0.05)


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
    ax.set_title(title, fontsize=_TITLE_SIZE + 1, pad=4)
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
        color = _color(col)
        p = rec.positions[:, col]
        scripted = present[:, col] & ~rec.controlled[:, col]
        solid = np.where((~scripted)[:, None], p, np.nan)
        dotted = np.where(_dilate(scripted)[:, None] & present[:, col, None], p, np.nan)
        ax.plot(solid[:, 0], solid[:, 1], color=color, lw=_LINE_WIDTH, zorder=2, label=agent_title(name))
        if scripted.any():
            ax.plot(
                dotted[:, 0], dotted[:, 1], color=color, lw=_LINE_WIDTH, ls=":", zorder=2, label="_scripted"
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
            _short(name),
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
        Line2D([], [], color="0.2", lw=_LINE_WIDTH, ls=":", label="scripted"),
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
    ax.legend(handles=handles, loc="best", fontsize=_LEGEND_SIZE + 0.5, framealpha=0.7)
    ax.set_xlabel("x (m)", fontsize=_TICK_SIZE + 0.5)
    ax.set_ylabel("y (m)", fontsize=_TICK_SIZE + 0.5)
    ax.tick_params(labelsize=_TICK_SIZE + 0.5)
    ax.grid(True, lw=0.3, color="0.88")
    # Fit paths and bodies.
    pts = rec.positions[present]
    lo, hi = pts.min(axis=0) - body * 1.6, pts.max(axis=0) + body * 1.6
    mid, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))  # square box: equal aspect fills it
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    return fig


# ---------------------------------------------------------------------- writing


def figure_png_bytes(fig: Figure, *, dpi: int = DPI, colors: int | None = PNG_COLORS) -> bytes:
    """Render ``fig`` (one Agg draw at ``dpi``) and encode it as PNG bytes.

    With ``colors`` (default :data:`PNG_COLORS`) the RGB image is reduced to an adaptive
    palette of that many colours (median cut, no dithering): line plots look the same and the
    file is ~3x smaller. ``colors=None`` keeps 24-bit RGB. PIL ``optimize=True`` either way.
    """
    from PIL import Image  # matplotlib depends on Pillow

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    if fig.dpi != dpi:
        fig.set_dpi(dpi)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    image = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
    if colors is not None:
        image = image.quantize(colors=int(colors), method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    buf = io.BytesIO()
    image.save(buf, format="png", optimize=True, dpi=(dpi, dpi))
    return buf.getvalue()


def save_figure(
    fig: Figure, path: str | os.PathLike[str], *, dpi: int = DPI, colors: int | None = PNG_COLORS
) -> Path:
    """Write ``fig`` as a PNG to ``path`` atomically (see :func:`figure_png_bytes`); return the path.

    The PNG is encoded in memory, written to a temporary file in the target directory, fsync'ed
    and renamed over ``path`` (``os.replace``); parent directories are created. On any error the
    temporary file is removed and ``path`` is untouched.
    """
    return write_bytes_atomic(Path(path), figure_png_bytes(fig, dpi=dpi, colors=colors))


def plot_perceived_errors(rec: Recording, path: str | os.PathLike[str]) -> Path:
    """Write :func:`build_perceived_errors_figure` to the PNG ``path``; return the path."""
    return save_figure(build_perceived_errors_figure(rec), path)


def plot_true_errors(rec: Recording, path: str | os.PathLike[str], *, include_scripted: bool = True) -> Path:
    """Write :func:`build_true_errors_figure` to the PNG ``path``; return the path."""
    return save_figure(build_true_errors_figure(rec, include_scripted=include_scripted), path)


def plot_velocities(rec: Recording, path: str | os.PathLike[str]) -> Path:
    """Write :func:`build_velocities_figure` to the PNG ``path``; return the path."""
    return save_figure(build_velocities_figure(rec), path)


def plot_trajectories(rec: Recording, path: str | os.PathLike[str]) -> Path:
    """Write :func:`build_trajectories_figure` to the PNG ``path``; return the path."""
    return save_figure(build_trajectories_figure(rec), path)


_PLOTTERS: dict[str, Callable[[Recording, str | os.PathLike[str]], Path]] = {
    "perceived_errors": plot_perceived_errors,
    "true_errors": plot_true_errors,
    "velocities": plot_velocities,
    "trajectories": plot_trajectories,
}


def plot_all(
    rec: Recording, out_dir: str | os.PathLike[str], *, only: Sequence[str] | None = None
) -> dict[str, Path]:
    """Write the figures to ``out_dir`` (created) under :data:`FIGURE_FILES` names.

    Returns ``{"perceived_errors": .../perceived_errors.png, "true_errors": ...,
    "velocities": ..., "trajectories": ...}``; ``only`` restricts to some of those keys.
    """
    out = Path(out_dir)
    keys = list(FIGURE_FILES) if only is None else list(only)
    unknown = [k for k in keys if k not in FIGURE_FILES]
    if unknown:
        raise ValueError(f"only: unknown figures {unknown}; choose from {list(FIGURE_FILES)}")
    return {k: _PLOTTERS[k](rec, out / FIGURE_FILES[k]) for k in keys}
