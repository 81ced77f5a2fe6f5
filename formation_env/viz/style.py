"""How pictures look: the colours, the edge-error colour ramp, palettes, grid spacing and sizes.

Every module of :mod:`formation_env.viz` takes its colours from here; robot labels and titles
come from :mod:`formation_env.sim.ids` (``robot_label``: ``"3"``, ``agent_title``: ``"Nexus 3"``).
Pygame colours are ``(r, g, b)`` tuples of ints in 0..255; matplotlib colours are hex strings
(:func:`hex_color` turns the one into the other, so walls and obstacles look alike everywhere).

Vocabulary
----------
Every picture and legend calls a robot under policy control (in ``env.agents``)
:data:`AGENT_LABEL` (``"agent"``) and one driven by an event script (approaching before it
joins, exiting after it leaves) :data:`SCRIPTED_LABEL` (``"scripted"``). A perceived neighbour
that is no robot (a wall, an obstacle, noise) is :data:`UNMATCHED_LABEL` (``"wall/other"``).

Robot order
-----------
Figures show robots in the order of their number (``nexus_1``, ``nexus_2``, ..., then other
names in recording order; :func:`robot_order`), and robot ``k`` of that order has colour
:func:`robot_color` ``(k)`` in every figure, whether it is a panel's robot or a line's neighbour.

Colours of the top-down pictures (pygame)
-----------------------------------------
====================== =============== ==========================================================
name                   RGB             used for
====================== =============== ==========================================================
``BACKGROUND``         255 255 255     frame background (renderer and replay)
``GRID_COLOR``         232 232 232     metric grid lines (renderer and replay)
``TEXT_COLOR``         20 20 20        text, scale bar (renderer and replay)
``AGENT_COLOR``        66 133 244      body of an agent (policy-controlled; renderer and replay)
``SCRIPTED_COLOR``     255 152 0       body of a scripted robot, approaching or exiting (both)
``MAST_COLOR``         25 25 25        mast dot and heading tick (renderer and replay): the tick
                                       runs from the centre to one pixel inside the body edge
``UNKNOWN_EDGE_COLOR`` 150 150 150     an edge whose error is not finite (renderer and replay)
``WALL_COLOR``         60 60 60        arena walls, segment obstacles, obstacle outlines (all
                                       three pictures; :data:`WALL_HEX` in figures)
``OBSTACLE_COLOR``     160 160 160     fill of circle and polygon obstacles (all three;
                                       :data:`OBSTACLE_HEX`)
``RAY_COLOR``          200 185 240     rays of the ``scan_agent`` (renderer)
``HIT_COLOR``          120 40 200      returns of the ``scan_agent`` (renderer)
``TRAIL_COLOR``        185 185 185     path trails (replay)
``DIM_TEXT_COLOR``     110 110 110     the config / policy title (replay)
``OUTLINE_COLOR``      40 40 40        body outline (replay; the renderer uses
                                       :func:`body_outline`, half the fill)
``COLLISION_COLOR``    200 0 0         body outline while the collision flag is set (replay)
====================== =============== ==========================================================

Edge-error colours
------------------
An edge is coloured by ``|e|`` (m): green (0, 180, 0) at 0, yellow (235, 200, 0) at
``scale / 2``, red (220, 0, 0) at ``scale`` and beyond, linear in between
(:func:`error_color`, :func:`error_colors`); ``scale`` is :data:`ERROR_SCALE` (0.2 m) unless a
caller sets its own. The two pygame pictures use the ramp differently:

=================== ======================================================================
picture             colour of an edge with error ``e``
=================== ======================================================================
renderer            continuous: ``error_color(e, scale)``
replay (GIF/MP4)    one of :data:`REPLAY_ERROR_STEPS` (11) flat colours
                    ``stepped_error_ramp(11, scale)``, index ``stepped_error_index(e, ...)``
                    (``|e|`` rounded to the nearest 0.02 m), so a palettized frame holds
                    every colour it can show
=================== ======================================================================

Figures (matplotlib)
--------------------
:data:`ROBOT_PALETTE` (the ten "tab10" colours) colours robot or line ``k`` (:func:`robot_color`);
beyond ten, :func:`robot_linestyle` changes the dash pattern. :data:`EVENT_COLORS` colours
event lines by type. Line widths and font sizes are in points.

Sizes, chosen so that a figure shown at README width (about 900 px) stays readable:

========================== ========== =========================================================
name                       value      meaning
========================== ========== =========================================================
:data:`FIGURE_DPI`         100        dots per inch of the written PNGs (1 pt = 100/72 px)
:data:`FIGURE_WIDTH_IN`    10.4       width of a per-robot figure of one or two panel
                                      columns, in: 1040 px (three columns: 1.5 x, 1560 px)
:data:`PANEL_HEIGHT_IN`    2.3        height of one row of panels with its title, in (230 px)
:data:`TRAJECTORY_SIZE_IN` 10.4 x 8.0 the trajectories figure, in: 1040 x 800 px
:data:`TITLE_SIZE`         11         panel titles, pt (15 px)
:data:`TICK_SIZE`          9          tick and axis labels, pt (12.5 px)
:data:`LEGEND_SIZE`        9          legends, pt
:data:`EVENT_TEXT_SIZE`    9          event labels, pt
:data:`LINE_WIDTH`         1.2        data lines, pt
========================== ========== =========================================================

Grid spacing
------------
:func:`nice_step` picks the grid step of the pygame pictures: the smallest 1, 2 or 5 x 10^k m
that is at least :data:`GRID_MIN_PX` (40 px) on screen.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np

from formation_env.sim.ids import AGENT_NAME_PATTERN, agent_index

__all__ = [
    "AGENT_COLOR",
    "AGENT_LABEL",
    "BACKGROUND",
    "COLLISION_COLOR",
    "DIM_TEXT_COLOR",
    "ERROR_SCALE",
    "EVENT_COLORS",
    "EVENT_DEFAULT_COLOR",
    "EVENT_TEXT_SIZE",
    "FIGURE_DPI",
    "FIGURE_WIDTH_IN",
    "FONT_PX",
    "GRID_COLOR",
    "GRID_MIN_PX",
    "HIT_COLOR",
    "LEGEND_SIZE",
    "LINE_WIDTH",
    "MAST_COLOR",
    "OBSTACLE_COLOR",
    "OBSTACLE_HEX",
    "OUTLINE_COLOR",
    "PANEL_HEIGHT_IN",
    "RAY_COLOR",
    "REPLAY_ERROR_STEPS",
    "ROBOT_PALETTE",
    "SCRIPTED_COLOR",
    "SCRIPTED_LABEL",
    "SMALL_FONT_PX",
    "TEXT_COLOR",
    "TICK_SIZE",
    "TITLE_SIZE",
    "TRAIL_COLOR",
    "TRAJECTORY_SIZE_IN",
    "UNKNOWN_EDGE_COLOR",
    "UNMATCHED_COLOR",
    "UNMATCHED_LABEL",
    "WALL_COLOR",
    "WALL_HEX",
    "Color",
    "body_outline",
    "error_color",
    "error_colors",
    "event_label",
    "hex_color",
    "nice_step",
    "robot_color",
    "robot_linestyle",
    "robot_order",
    "stepped_error_index",
    "stepped_error_ramp",
]

#: An ``(r, g, b)`` colour, each 0..255.
Color = tuple[int, int, int]

# ---------------------------------------------------------------------- vocabulary
#: What every picture and legend calls a robot under policy control (in ``env.agents``).
AGENT_LABEL = "agent"
#: ... and a robot driven by an event script (approaching, exiting).
SCRIPTED_LABEL = "scripted"
#: Label of a perceived neighbour that matches no robot (a wall, an obstacle, noise).
UNMATCHED_LABEL = "wall/other"

# ---------------------------------------------------------------------- pygame pictures
BACKGROUND: Color = (255, 255, 255)
GRID_COLOR: Color = (232, 232, 232)
TEXT_COLOR: Color = (20, 20, 20)
AGENT_COLOR: Color = (66, 133, 244)
SCRIPTED_COLOR: Color = (255, 152, 0)
MAST_COLOR: Color = (25, 25, 25)
UNKNOWN_EDGE_COLOR: Color = (150, 150, 150)
WALL_COLOR: Color = (60, 60, 60)
OBSTACLE_COLOR: Color = (160, 160, 160)
RAY_COLOR: Color = (200, 185, 240)
HIT_COLOR: Color = (120, 40, 200)
TRAIL_COLOR: Color = (185, 185, 185)
DIM_TEXT_COLOR: Color = (110, 110, 110)
OUTLINE_COLOR: Color = (40, 40, 40)
COLLISION_COLOR: Color = (200, 0, 0)

#: Pygame default-font sizes of ordinary and small text, px.
FONT_PX = 18
SMALL_FONT_PX = 15


def body_outline(fill: Color) -> Color:
    """The renderer's body outline: ``fill`` at half brightness."""
    return (fill[0] // 2, fill[1] // 2, fill[2] // 2)


def hex_color(color: Color) -> str:
    """A pygame colour as a matplotlib hex string: ``(60, 60, 60)`` -> ``"#3c3c3c"``."""
    return "#{:02x}{:02x}{:02x}".format(*color)


#: Figure colours of walls and obstacles: the pygame pictures' :data:`WALL_COLOR` and
#: :data:`OBSTACLE_COLOR`.
WALL_HEX = hex_color(WALL_COLOR)
OBSTACLE_HEX = hex_color(OBSTACLE_COLOR)


# ---------------------------------------------------------------------- edge errors
#: ``|e|`` (m) at and beyond which an edge is fully red.
ERROR_SCALE = 0.2
#: Number of flat colours of the replay's edge ramp, 0 .. ``ERROR_SCALE``.
REPLAY_ERROR_STEPS = 11

_GREEN: Color = (0, 180, 0)
_YELLOW: Color = (235, 200, 0)
_RED: Color = (220, 0, 0)


def error_colors(errors: np.ndarray, scale: float = ERROR_SCALE) -> np.ndarray:
    """Colours of edge errors ``errors`` (m, any shape): uint8 array of shape ``(..., 3)``.

    Green at 0, yellow at ``scale / 2``, red at ``scale`` (m) and beyond; ``|e|`` is used.
    Errors must be finite (see :func:`error_color` for the grey of a non-finite one).
    """
    green, yellow, red = (np.array(c, dtype=np.float64) for c in (_GREEN, _YELLOW, _RED))
    t = np.clip(np.abs(np.asarray(errors, dtype=np.float64)) / scale, 0.0, 1.0)[..., None]
    low = green + (yellow - green) * np.minimum(2.0 * t, 1.0)
    high = yellow + (red - yellow) * np.clip(2.0 * t - 1.0, 0.0, 1.0)
    return np.rint(np.where(t <= 0.5, low, high)).astype(np.uint8)


def error_color(error_m: float, scale: float = ERROR_SCALE) -> Color:
    """Colour of an edge with error ``error_m`` (m): green at 0, yellow at ``scale/2``, red at ``scale``.

    ``|error_m|`` is used, so under- and over-distance look alike; a non-finite error is
    :data:`UNKNOWN_EDGE_COLOR`.
    """
    if not math.isfinite(error_m):
        return UNKNOWN_EDGE_COLOR
    # Scalar twin of error_colors, numpy-free.
    t = min(abs(error_m) / scale, 1.0)
    if t <= 0.5:
        a, b, u = _GREEN, _YELLOW, 2.0 * t
    else:
        a, b, u = _YELLOW, _RED, 2.0 * t - 1.0
    return (
        round(a[0] + (b[0] - a[0]) * u),
        round(a[1] + (b[1] - a[1]) * u),
        round(a[2] + (b[2] - a[2]) * u),
    )


def stepped_error_ramp(steps: int = REPLAY_ERROR_STEPS, scale: float = ERROR_SCALE) -> list[Color]:
    """``steps`` flat colours of :func:`error_color` at ``|e| = 0, scale / (steps - 1), ..., scale`` (m)."""
    return [error_color(k / (steps - 1) * scale, scale) for k in range(steps)]


def stepped_error_index(error_m: float, steps: int = REPLAY_ERROR_STEPS, scale: float = ERROR_SCALE) -> int:
    """Index into :func:`stepped_error_ramp` of a finite error ``error_m`` (m): the nearest step."""
    return min(round(abs(error_m) / scale * (steps - 1)), steps - 1)


# ---------------------------------------------------------------------- figures
#: Colours of robots (and of lines) in figures, by index ("tab10").
ROBOT_PALETTE: tuple[str, ...] = (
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
#: Colours of event lines by event type.
EVENT_COLORS: dict[str, str] = {
    "spawn": "#2ca02c",
    "approach": "#17a2b8",
    "join": "#1f4fb4",
    "exit": "#ff7f0e",
    "exit_done": "#9467bd",
    "despawn": "#d62728",
}
#: Colour of an event of any other type.
EVENT_DEFAULT_COLOR = "#555555"
#: Colour of the perceived-error lines of :data:`UNMATCHED_LABEL` neighbours (dash-dot).
UNMATCHED_COLOR = "#444444"

#: Resolution of the written PNGs, dots per inch.
FIGURE_DPI = 100
#: Width of a per-robot figure with one or two panel columns, in (1040 px at FIGURE_DPI).
FIGURE_WIDTH_IN = 10.4
#: Height of one row of panels including its title, in.
PANEL_HEIGHT_IN = 2.3
#: Size of the trajectories figure, in (width, height).
TRAJECTORY_SIZE_IN = (10.4, 8.0)
#: Data line width, pt.
LINE_WIDTH = 1.2
#: Font sizes of subplot titles, tick and axis labels, legends and event labels, pt.
TITLE_SIZE = 11.0
TICK_SIZE = 9.0
LEGEND_SIZE = 9.0
EVENT_TEXT_SIZE = 9.0


def robot_color(k: int) -> str:
    """Figure colour of robot (or line) ``k`` of :func:`robot_order`; repeats after ten."""
    return ROBOT_PALETTE[k % len(ROBOT_PALETTE)]


def robot_order(names: Sequence[str]) -> list[int]:
    """Indices of ``names`` in figure order: ``nexus_k`` by ``k``, then other names as given.

    >>> robot_order(["nexus_1", "nexus_3", "scout", "nexus_10", "nexus_2"])
    [0, 4, 1, 3, 2]
    """
    ids = [
        (0, agent_index(n), k) if re.match(AGENT_NAME_PATTERN, n) else (1, 0, k) for k, n in enumerate(names)
    ]
    return [k for *_, k in sorted(ids)]


def robot_linestyle(k: int) -> str:
    """Dash pattern of robot (or line) ``k``: solid for the first ten, then dashed, dotted, ..."""
    return ("-", "--", ":", "-.")[(k // len(ROBOT_PALETTE)) % 4]


def event_label(event: dict) -> str:
    """``"nexus_2 spawn"`` for an event record with an agent, else its type alone."""
    agent = event.get("agent")
    return event["type"] if agent is None else f"{agent} {event['type']}"


# ---------------------------------------------------------------------- grid
#: Smallest on-screen grid spacing, px.
GRID_MIN_PX = 40.0


def nice_step(min_m: float) -> float:
    """Smallest of 1, 2, 5 x 10^k (m) that is at least ``min_m`` (m > 0)."""
    exponent = math.floor(math.log10(min_m))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        step = mantissa * 10.0**exponent
        if step >= min_m * (1 - 1e-9):
            return step
    return 10.0 ** (exponent + 1)  # pragma: no cover - the loop always returns
