"""Static figures of a recorded run, after the thesis' figures 11-22 (PNG, matplotlib).

This module holds the per-robot time-series figures and :func:`plot_all`, which writes them
together with the trajectories figure of :mod:`formation_env.viz.trajectories`. Everything here reads a :class:`~formation_env.analysis.recording.Recording` only (no live env), in the
world frame and simulated time. Figures are built with the object-oriented matplotlib API
(:class:`matplotlib.figure.Figure` on a :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`),
never through ``pyplot``: no global figure manager, no GUI backend, so plotting is headless and
safe to call from several threads.

Usage
-----
>>> import formation_env
>>> from formation_env.experiments.rollout import run_episode
>>> from formation_env.policies import make_policy
>>> env = formation_env.parallel_env("basic_4", world={"max_time": 2.0})
>>> rec = run_episode(env, make_policy("thesis", env), seed=0)  # or Recording.load(path)
>>> from formation_env.viz.plots import plot_all, build_perceived_errors_figure
>>> paths = plot_all(rec, "runs/basic_4")                   # {name: Path} of four PNGs
>>> fig = build_perceived_errors_figure(rec)                # inspect without writing
>>> [ax.get_title() for ax in fig.axes][:1]
['Inter-agent distance error measured by Nexus 1']

Figures
-------
===================== ======================= ============================================
function              file (``plot_all``)     content
===================== ======================= ============================================
plot_perceived_errors perceived_errors.png    one subplot per robot, "Inter-agent distance
                                              error measured by Nexus i": the errors the
                                              robot itself perceived (thesis figures 12,
                                              14, 18, 19, 21), error m vs s, one line per
                                              true neighbour j it saw, labelled "Nexus j"
                                              and coloured as in true_errors.png (matched
                                              by bearing and range to ground truth,
                                              :mod:`formation_env.viz.neighbor_match`);
                                              "wall/other" for returns that are no robot;
                                              gaps where j was not perceived (NaN)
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
plot_trajectories     trajectories.png        world frame from above, equal aspect: the
(viz.trajectories)                            arena walls and obstacles, each robot's path
                                              (solid while an agent, dotted while
                                              scripted), start ``o``, end
                                              ``s``, id label, body circle at its last
                                              position to scale (dashed if it left before
                                              the end), the final true sensing graph as thin
                                              grey lines, event locations (``*`` spawn or
                                              approach start, ``D`` join, ``^`` exit start,
                                              ``X`` removal)
===================== ======================= ============================================

Common conventions: every robot of the recording gets a subplot (including ones that joined
late or left early, or never reported anything: "no data"), in the order of the robots' numbers
(Nexus 1, 2, 3, ... left to right, then down; :func:`~formation_env.viz.style.robot_order`);
robot k of that order has the same colour in every figure. All time subplots share one x
range, the whole run; every event is a vertical dashed line, coloured by type, labelled left
of it from the top, e.g. ``nexus_2 spawn``; events at the same time share one line and one
label, and a label that would overlap the one before it joins that one
(``nexus_2 spawn, join``), so labels never overlap. A thin grey line marks 0. Robot ids
``nexus_k`` are shown as "Nexus k", other names verbatim
(:func:`formation_env.sim.ids.agent_title`); colours, line widths, font sizes and figure sizes
come from :mod:`formation_env.viz.style` (1040 px wide, fonts of 9 pt and more at 100 dpi).

Each time-series figure has one :class:`~matplotlib.axes.Axes` per robot, in that order, with
``ax.get_label()`` = the robot id. Data lines carry their legend label (``Nexus 3``,
``$v_x$``); helper lines (the zero line, event lines) have labels starting with ``_`` so they
stay out of legends and are easy to filter. Event labels are the texts rotated by 90 degrees
(``gid="event"``). A version-1 recording has no headings, so its perceived neighbours cannot
be matched: their lines are the thesis's scan-order slots ``$e_{1}$``, ``$e_{2}$``, ...

Output
------
``build_*_figure(rec) -> Figure`` builds a figure (fixed margins, no layout engine, so it is
drawn once); ``plot_*(rec, path) -> Path`` builds and writes it with
:func:`formation_env.viz.figure_io.save_figure`: one Agg draw at 100 dpi, reduced to a
32-colour adaptive palette (octree, no dithering: lines look the same, files are ~4x smaller
than RGB), PNG with PIL ``optimize=True``, written atomically (a temporary file in the
target directory, fsync, then ``os.replace``), parent directories created. Typical sizes
12-25 KB per figure for 4-7 robots; ~0.4-0.8 s per figure on one core. :func:`plot_all`
writes the four with stable names.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text

from formation_env.analysis.edges import edge_series
from formation_env.analysis.recording import Recording
from formation_env.sim.ids import agent_title
from formation_env.viz.figure_io import DPI, save_figure
from formation_env.viz.neighbor_match import perceived_lines
from formation_env.viz.style import (
    EVENT_COLORS,
    EVENT_DEFAULT_COLOR,
    EVENT_TEXT_SIZE,
    FIGURE_WIDTH_IN,
    LEGEND_SIZE,
    LINE_WIDTH,
    PANEL_HEIGHT_IN,
    ROBOT_PALETTE,
    TICK_SIZE,
    TITLE_SIZE,
    UNMATCHED_COLOR,
    UNMATCHED_LABEL,
    robot_color,
    robot_linestyle,
    robot_order,
)
from formation_env.viz.trajectories import plot_trajectories

__all__ = [
    "FIGURE_FILES",
    "build_perceived_errors_figure",
    "build_true_errors_figure",
    "build_velocities_figure",
    "plot_all",
    "plot_perceived_errors",
    "plot_true_errors",
    "plot_velocities",
]

#: ``plot_all`` keys and the file names they are written to.
FIGURE_FILES: dict[str, str] = {
    "perceived_errors": "perceived_errors.png",
    "true_errors": "true_errors.png",
    "velocities": "velocities.png",
    "trajectories": "trajectories.png",
}


# ---------------------------------------------------------------------- events
_SAME_TIME = 1e-6  # s: events closer than this share one line
_LABEL_Y = 0.97  # top of the event labels, axes fraction


def _event_groups(rec: Recording) -> list[tuple[float, list[dict[str, Any]]]]:
    """Events merged by time: ``(time s, [events at that time])``, in time order."""
    groups: list[tuple[float, list[dict[str, Any]]]] = []
    for ev in sorted(rec.events, key=lambda e: e["time"]):
        if groups and abs(ev["time"] - groups[-1][0]) <= _SAME_TIME:
            groups[-1][1].append(ev)
        else:
            groups.append((ev["time"], [ev]))
    return groups


def _event_text(events: list[dict[str, Any]]) -> str:
    """One label for events: ``"nexus_2 exit, exit_done; nexus_4 spawn"`` (agent said once per run)."""
    parts: list[tuple[str | None, list[str]]] = []
    for ev in events:
        agent = ev.get("agent")
        if parts and agent is not None and parts[-1][0] == agent:
            parts[-1][1].append(ev["type"])
        else:
            parts.append((agent, [ev["type"]]))
    return "; ".join(
        ", ".join(types) if agent is None else f"{agent} {', '.join(types)}" for agent, types in parts
    )


def _event_color(events: list[dict[str, Any]]) -> str:
    return EVENT_COLORS.get(events[0]["type"], EVENT_DEFAULT_COLOR)


def _event_marks(ax: Axes, groups: list[tuple[float, list[dict[str, Any]]]], renderer: Any) -> None:
    """Vertical dashed event lines, each labelled by rotated text left of it, from the top.

    A label that would overlap the one before it (events close in time, e.g. a spawn and the
    join that follows) is not drawn; its events are added to that label instead
    (``"nexus_4 approach, join"``), so no two labels overlap. Needs ``ax``'s x range set.
    """
    placed: list[tuple[Text, list[dict[str, Any]]]] = []
    for t, events in groups:
        color = _event_color(events)
        ax.axvline(t, color=color, ls="--", lw=0.8, zorder=1, label="_event")
        text = ax.text(
            t,
            _LABEL_Y,
            f" {_event_text(events)} ",
            transform=ax.get_xaxis_transform(),
            rotation=90,
            ha="right",
            va="top",
            fontsize=EVENT_TEXT_SIZE,
            color=color,
            clip_on=True,
            gid="event",
            zorder=6,  # above the legend (5): a label is never hidden under it
            bbox={"boxstyle": "square,pad=0.1", "facecolor": "white", "edgecolor": "none", "alpha": 0.75},
        )
        if placed:
            previous, members = placed[-1]
            if text.get_window_extent(renderer).overlaps(previous.get_window_extent(renderer)):
                text.remove()
                members.extend(events)
                previous.set_text(f" {_event_text(members)} ")
                continue
        placed.append((text, list(events)))


# ---------------------------------------------------------------------- layout helpers
_MARGINS_IN = {"left": 0.8, "right": 0.15, "top": 0.02, "bottom": 0.55, "hgap": 0.36, "wgap": 0.8}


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
    """A figure sized for a rows x cols grid, with fixed margins (no layout engine: one draw).

    :data:`~formation_env.viz.style.FIGURE_WIDTH_IN` wide for up to two columns (1.5 x that for
    three), :data:`~formation_env.viz.style.PANEL_HEIGHT_IN` per row.
    """
    m = _MARGINS_IN
    width = FIGURE_WIDTH_IN * (1.0 if cols <= 2 else 1.5)
    height = PANEL_HEIGHT_IN * rows + m["top"] + m["bottom"]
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


def _per_robot_figure(
    rec: Recording,
    title: Callable[[str], str],
    ylabel: str,
    draw: Callable[[Axes, int], int],
    min_span: float,
) -> Figure:
    """One subplot per robot in figure order (:func:`robot_order`), shared time axis, events, zero line.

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
    xlim = _time_range(rec) or (0.0, 1.0)
    groups = _event_groups(rec)
    renderer = fig.canvas.get_renderer()
    first: Axes | None = None
    for slot, col in enumerate(robot_order(rec.agents)):
        name = rec.agents[col]
        r, c = divmod(slot, cols)
        ax = fig.add_subplot(grid[r, c], sharex=first, label=name)
        if first is None:
            first = ax
            ax.set_xlim(*xlim)
        ax.axhline(0.0, color="0.55", lw=0.6, zorder=1, label="_zero")
        drawn = draw(ax, col)
        if drawn == 0:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", color="0.5", transform=ax.transAxes)
        else:
            ax.legend(
                loc="best",
                fontsize=LEGEND_SIZE,
                ncol=min(drawn, 4),
                frameon=True,
                framealpha=0.8,
                handlelength=1.5,
                columnspacing=0.9,
                borderpad=0.3,
                labelspacing=0.2,
            )
            lo, hi = ax.get_ylim()
            if hi - lo < min_span:
                mid = 0.5 * (hi + lo)
                ax.set_ylim(mid - 0.5 * min_span, mid + 0.5 * min_span)
        _event_marks(ax, groups, renderer)
        ax.set_title(title(name), fontsize=TITLE_SIZE, pad=3)
        ax.set_ylabel(ylabel, fontsize=TICK_SIZE, labelpad=2)
        ax.tick_params(labelsize=TICK_SIZE, length=3, pad=2)
        ax.grid(True, lw=0.4, color="0.88")
        bottom = slot + cols >= n  # lowest subplot of its grid column
        ax.tick_params(axis="x", labelbottom=bottom)
        if bottom:
            ax.set_xlabel("time (s)", fontsize=TICK_SIZE, labelpad=1)
    return fig


# ---------------------------------------------------------------------- figures
def build_perceived_errors_figure(rec: Recording) -> Figure:
    """Each robot's own per-neighbour distance errors over the run (see the module docstring).

    Subplot of robot i: one line per true robot j that i perceived
    (:func:`~formation_env.viz.neighbor_match.perceived_lines`), labelled "Nexus j" and coloured
    as j is in the true-error figure; a second report of j in one scan is "Nexus j (split)",
    dashed; reports that match no robot are "wall/other", dark grey, dash-dot. y = the
    perceived error (m, reading minus d_i), x = ``times`` (s); NaN (not perceived, robot
    absent or not reporting) is a gap. A robot whose heading the recording lacks (version 1)
    gets the thesis's scan-order lines ``$e_{1}$``, ``$e_{2}$``, ... instead.
    """
    t = rec.times
    order = robot_order(rec.agents)
    rank = {col: k for k, col in enumerate(order)}
    matched = perceived_lines(rec, order)

    def draw(ax: Axes, col: int) -> int:
        lines = matched[col]
        if lines is None:
            return _draw_scan_order(ax, t, rec.perceived_error[:, col])
        for line in lines:
            if line.neighbor is None:
                label = UNMATCHED_LABEL if line.rank == 0 else f"{UNMATCHED_LABEL} {line.rank + 1}"
                color, style = UNMATCHED_COLOR, "-."
            else:
                label = agent_title(rec.agents[line.neighbor]) + (" (split)" if line.rank else "")
                k = rank[line.neighbor]
                color, style = robot_color(k), ("--" if line.rank else robot_linestyle(k))
            ax.plot(t, line.error, color=color, ls=style, lw=LINE_WIDTH, label=label)
        return len(lines)

    return _per_robot_figure(
        rec, lambda a: f"Inter-agent distance error measured by {agent_title(a)}", "error (m)", draw, 0.05
    )


def _draw_scan_order(ax: Axes, t: np.ndarray, errors: np.ndarray) -> int:
    """Lines ``$e_{k}$`` of the k-th perceived neighbour in scan order (``errors`` (T, K), m)."""
    drawn = 0
    for k in range(errors.shape[1]):
        if np.isfinite(errors[:, k]).any():
            label = f"$e_{{{k + 1}}}$"
            ax.plot(t, errors[:, k], color=robot_color(k), ls=robot_linestyle(k), lw=LINE_WIDTH, label=label)
            drawn += 1
    return drawn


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
    j's place in the figure order (:func:`~formation_env.viz.style.robot_order`), the same in
    every subplot and in the perceived-error figure. With ``include_scripted=False`` only the edges the
    formation metrics count (both ends policy-controlled) are drawn.
    """
    table = _true_error_table(rec, include_scripted)
    t = rec.times
    rank = {col: k for k, col in enumerate(robot_order(rec.agents))}

    def draw(ax: Axes, col: int) -> int:
        lines = sorted(table.get(col, []), key=lambda line: rank[line[0]])
        for j, y in lines:
            ax.plot(
                t,
                y,
                color=robot_color(rank[j]),
                ls=robot_linestyle(rank[j]),
                lw=LINE_WIDTH,
                label=agent_title(rec.agents[j]),
            )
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
        ax.plot(t, u[:, 0], color=ROBOT_PALETTE[0], lw=LINE_WIDTH, label="$v_x$")
        ax.plot(t, u[:, 1], color=ROBOT_PALETTE[1], lw=LINE_WIDTH, label="$v_y$")
        return 2

    return _per_robot_figure(rec, lambda a: f"Input velocity {agent_title(a)}", "velocity (m/s)", draw, 0.05)


# ---------------------------------------------------------------------- writing
def plot_perceived_errors(rec: Recording, path: str | os.PathLike[str]) -> Path:
    """Write :func:`build_perceived_errors_figure` to the PNG ``path``; return the path."""
    return save_figure(build_perceived_errors_figure(rec), path)


def plot_true_errors(rec: Recording, path: str | os.PathLike[str], *, include_scripted: bool = True) -> Path:
    """Write :func:`build_true_errors_figure` to the PNG ``path``; return the path."""
    return save_figure(build_true_errors_figure(rec, include_scripted=include_scripted), path)


def plot_velocities(rec: Recording, path: str | os.PathLike[str]) -> Path:
    """Write :func:`build_velocities_figure` to the PNG ``path``; return the path."""
    return save_figure(build_velocities_figure(rec), path)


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
