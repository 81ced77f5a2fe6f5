"""Top-down rendering of a :class:`~formation_env.sim.world.World` with pygame: frames and a window.

:class:`Renderer` draws one frame of the world as seen from above: the arena walls, the static
obstacles, every robot, the sensing graph coloured by edge error, optionally one robot's LIDAR
rays, and a heads-up display (time, title, recent events, legends). It backs the environment's
``render_mode="rgb_array"`` and ``render_mode="human"``.

Usage
-----
>>> from formation_env.sim.world import lattice_world
>>> from formation_env.viz.render import Renderer
>>> world = lattice_world(2)                                     # nexus_1, nexus_2
>>> renderer = Renderer("rgb_array", size=(640, 640))
>>> frame = renderer.draw(world, edges=[("nexus_1", "nexus_2", 0.05)], events=[{"type": "spawn", "agent": "nexus_2"}])
>>> frame.shape, frame.dtype                                     # (H, W, 3) uint8, RGB
((640, 640, 3), dtype('uint8'))
>>> renderer.reset_view()       # at the start of the next episode: re-fit the view
>>> renderer.close()

Modes
-----
============== ==================================================== ==========================
mode           what :meth:`Renderer.draw` does                       returns
============== ==================================================== ==========================
``rgb_array``  draws on an off-screen ``pygame.Surface``; never     ``(H, W, 3)`` ``uint8``
               initialises the display or opens a window            RGB array (row 0 = top)
``human``      draws, blits to a window (``display.set_mode`` on    ``None``
               the first frame), pumps window events and waits so
               that frames come at most ``fps`` per second
============== ==================================================== ==========================

pygame is imported when the first :class:`Renderer` is built, so ``import formation_env`` does
not need it (``pip install formation-env[render]``). ``PYGAME_HIDE_SUPPORT_PROMPT`` is set to
silence its banner; set ``SDL_VIDEODRIVER=dummy`` to run ``human`` mode headless.

What is drawn (bottom layer first)
----------------------------------
=================== ===========================================================================
layer               appearance
=================== ===========================================================================
grid, scale bar     light grey lines every ``grid step`` metres (1, 2 or 5 x 10^k m, at least
                    ~40 px apart); a bar of one step, labelled in m, bottom right. Colours:
                    :mod:`formation_env.viz.style`
arena               the four walls of :attr:`World.arena`, dark grey, 3 px
obstacles           circles and convex polygons filled mid grey; segments as dark grey lines
                    (both layers: :mod:`formation_env.viz.walls`, shared with the replay)
rays                for ``scan_agent``: a thin lavender line from its centre to every return
edges               ``(name_i, name_j, error_m)`` as a 3 px line between the robot centres,
                    coloured by ``|error_m|`` (:func:`~formation_env.viz.style.error_color`,
                    continuous): green at 0, yellow at half ``error_scale``, red at
                    ``error_scale`` (0.2 m) and beyond, grey if not finite. When both
                    ``(i, j)`` and ``(j, i)`` are given, the half of the line next to robot ``i``
                    shows ``e_ij`` (each robot's own view of the edge); otherwise the whole
                    line shows the one error. A colour bar (top right, shown when an edge
                    is drawn) gives the scale.
robots              body circle (``body_radius``): blue for an agent (in ``controlled``), orange
                    otherwise (scripted: approaching / exiting); an outline at half the
                    fill's brightness; a dark mast dot (``mast_radius``, at least 1 px); a
                    short tick from the centre along the robot's fixed heading; the id number
                    ``k`` of ``nexus_k`` (other names verbatim) above right of the body
hits                for ``scan_agent``: a purple dot at every return
text                top left: ``title`` (if any) then ``t = 12.3 s``; bottom left: the last
                    ``max_events`` lines of ``events``; bottom right: robot colour legend,
                    "agent" and "scripted" (only when ``controlled`` is given)
=================== ===========================================================================

View (world to pixels)
----------------------
World x right, y up (m) to pixels x right, y down, one scale for both axes
(:class:`~formation_env.viz.view.ViewBox`). With ``view=(xmin, xmax, ymin, ymax)`` (m) the box is
fixed; with ``view=None`` the first frame fits the arena, the obstacles and the robots, and
afterwards the box only grows, so it is stable over an episode. :meth:`Renderer.reset_view`
forgets the fitted box (call it on ``env.reset``); :meth:`Renderer.world_to_pixel` exposes the
current mapping.

Arguments
---------
=============== ============== ==================================================================
argument        default        meaning
=============== ============== ==================================================================
``mode``        (required)     ``"rgb_array"`` or ``"human"``
``size``        ``(640, 640)`` frame width and height, px
``fps``         ``10``         ``human`` mode frame-rate cap, frames/s (0 = no cap)
``view``        ``None``       fixed world box ``(xmin, xmax, ymin, ymax)``, m; ``None`` = auto
``error_scale`` ``0.2``        ``|error|`` at which edges turn fully red, m
``grid``        ``True``       draw the metric grid and the scale bar
``max_events``  ``6``          how many of the most recent ``events`` lines to show
=============== ============== ==================================================================

Performance
-----------
Static layers (grid, arena, obstacles, scale bar) are drawn once per view into a cached
background; text surfaces (labels, events) and fonts are cached; the frame is drawn on a 24-bit
RGB surface whose pixel buffer is copied straight into the returned array (one copy, instead
of ``surfarray.array3d`` and a transpose). Measured frame times are in the README's
Performance section.

Scope
-----
This module is the :class:`Renderer` class alone: its layers share one canvas, view and text
cache, so they stay together. The view is :mod:`formation_env.viz.view`, the colours
:mod:`formation_env.viz.style`, the pygame import and text cache
:mod:`formation_env.viz.pygame_support`.

Version history
---------------
* 0.1.0: first version.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Literal

import numpy as np

from formation_env.sensors.scan import ray_bearings
from formation_env.sim.ids import robot_label
from formation_env.sim.specs import CircleObstacle, PolygonObstacle, SegmentObstacle
from formation_env.viz.pygame_support import TextCache, import_pygame
from formation_env.viz.style import (
    AGENT_COLOR,
    AGENT_LABEL,
    BACKGROUND,
    ERROR_SCALE,
    GRID_COLOR,
    HIT_COLOR,
    MAST_COLOR,
    RAY_COLOR,
    SCRIPTED_COLOR,
    SCRIPTED_LABEL,
    TEXT_COLOR,
    UNKNOWN_EDGE_COLOR,
    body_outline,
    error_colors,
    event_label,
)
from formation_env.viz.view import View, ViewBox, check_view
from formation_env.viz.walls import draw_walls

if TYPE_CHECKING:
    import pygame

    from formation_env.sim.world import World

__all__ = ["Renderer"]

_EDGE_WIDTH_PX = 3
_TEXT_CACHE_SIZE = 512


class Renderer:
    """Draws a :class:`~formation_env.sim.world.World` from above (see the module docstring).

    Args:
        mode: ``"rgb_array"`` (off-screen, :meth:`draw` returns a frame) or ``"human"`` (window).
        size: frame ``(width, height)``, px.
        fps: ``human`` mode frame-rate cap, frames/s; 0 for none.
        view: fixed world box ``(xmin, xmax, ymin, ymax)``, m; ``None`` fits the arena, the
            obstacles and the robots at the first frame and then only grows.
        error_scale: edge error at and beyond which edges are fully red, m.
        grid: draw the metric grid and the scale bar.
        max_events: number of most recent ``events`` lines shown.

    Raises:
        ValueError: unknown mode, non-positive size, negative fps, or an empty / non-finite view.
    """

    modes = ("rgb_array", "human")

    def __init__(
        self,
        mode: Literal["rgb_array", "human"] = "rgb_array",
        size: tuple[int, int] = (640, 640),
        fps: float = 10,
        view: View | None = None,
        *,
        error_scale: float = ERROR_SCALE,
        grid: bool = True,
        max_events: int = 6,
    ) -> None:
        if mode not in self.modes:
            raise ValueError(f"mode: expected one of {self.modes}, got {mode!r}")
        width, height = (int(v) for v in size)
        if width <= 0 or height <= 0 or (width, height) != tuple(size):
            raise ValueError(f"size: expected positive integer (width, height) in px, got {size}")
        if not (math.isfinite(fps) and fps >= 0):
            raise ValueError(f"fps: must be a finite number >= 0 frames/s, got {fps}")
        if not (math.isfinite(error_scale) and error_scale > 0):
            raise ValueError(f"error_scale: must be a positive number of metres, got {error_scale}")
        fixed_view = check_view(view) if view is not None else None
        self.mode = mode
        self.size = (width, height)
        self.fps = float(fps)
        self.error_scale = float(error_scale)
        self.grid = bool(grid)
        self.max_events = int(max_events)

        self._pg = pg = import_pygame()
        pg.font.init()
        self._text = TextCache(pg, antialias=True, max_size=_TEXT_CACHE_SIZE)
        # 24-bit surface with R, G, B byte order: its buffer is the frame, no channel shuffle.
        self._canvas = pg.Surface(self.size, 0, 24, (0xFF, 0xFF00, 0xFF0000, 0))
        self._background: pygame.Surface | None = None
        self._background_key: tuple | None = None
        self._colorbar = self._make_colorbar()
        self._view = ViewBox(self.size, fixed_view)
        self._window: pygame.Surface | None = None
        self._clock: pygame.time.Clock | None = None
        self.window_closed = False

    # ------------------------------------------------------------------ view
    @property
    def view(self) -> View | None:
        """The world box ``(xmin, xmax, ymin, ymax)`` kept in the frame, m (``None`` before fitting)."""
        return self._view.box

    @property
    def scale(self) -> float:
        """Current scale, px/m."""
        return self._view.scale

    def reset_view(self) -> None:
        """Forget the fitted view so the next :meth:`draw` fits afresh (no effect on a fixed view)."""
        self._view.reset()

    def world_to_pixel(self, points: np.ndarray | Sequence[float]) -> np.ndarray:
        """Map world points (m, shape (..., 2)) to pixel ``(column, row)`` (int, same shape).

        Row 0 is the top of the frame (world y is flipped). Uses the current view, i.e. the one
        of the last :meth:`draw` (or the fixed ``view``).
        """
        return self._view.world_to_pixel(points)

    # ------------------------------------------------------------------ cached pieces
    def _make_colorbar(self) -> pygame.Surface:
        """The edge-error colour bar, 100 x 8 px, 0 m left to ``error_scale`` right."""
        width, height = 100, 8
        colors = error_colors(np.linspace(0.0, self.error_scale, width), self.error_scale)
        pixels = np.repeat(colors[:, None, :], height, axis=1)  # (width, height, 3) for surfarray
        return self._pg.surfarray.make_surface(pixels)

    def _statics_key(self, world: World) -> tuple:
        """A value key of everything the background shows."""
        arena = world.arena
        arena_key = None if arena is None else (arena.width, arena.height, tuple(arena.center))
        obstacles = []
        for obstacle in world.obstacles:
            if isinstance(obstacle, CircleObstacle):
                obstacles.append(("circle", tuple(obstacle.center), obstacle.radius))
            elif isinstance(obstacle, SegmentObstacle):
                obstacles.append(("segment", tuple(obstacle.a), tuple(obstacle.b)))
            elif isinstance(obstacle, PolygonObstacle):
                obstacles.append(("polygon", tuple(map(tuple, obstacle.vertices))))
        return (self._view.box, self.size, self.grid, arena_key, tuple(obstacles))

    def _draw_background(self, world: World) -> pygame.Surface:
        """Grid, scale bar, walls and obstacles for the current view (cached)."""
        key = self._statics_key(world)
        if self._background is not None and key == self._background_key:
            return self._background
        pg = self._pg
        surface = pg.Surface(self.size, 0, self._canvas)
        surface.fill(BACKGROUND)
        width, height = self.size
        if self.grid:
            view = self._view
            step = view.grid_step
            # World box covered by the whole frame.
            half_w, half_h = width / (2 * view.scale), height / (2 * view.scale)
            cx, cy = view.center
            for k in range(math.ceil((cx - half_w) / step), math.floor((cx + half_w) / step) + 1):
                col = int(self.world_to_pixel((k * step, cy))[0])
                pg.draw.line(surface, GRID_COLOR, (col, 0), (col, height - 1))
            for k in range(math.ceil((cy - half_h) / step), math.floor((cy + half_h) / step) + 1):
                row = int(self.world_to_pixel((cx, k * step))[1])
                pg.draw.line(surface, GRID_COLOR, (0, row), (width - 1, row))
            # Scale bar of one grid step, bottom right.
            bar = round(step * view.scale)
            x1, y = width - 12, height - 12
            pg.draw.line(surface, TEXT_COLOR, (x1 - bar, y), (x1, y), 2)
            pg.draw.line(surface, TEXT_COLOR, (x1 - bar, y - 4), (x1 - bar, y + 4))
            pg.draw.line(surface, TEXT_COLOR, (x1, y - 4), (x1, y + 4))
            label = self._text(f"{step:g} m", small=True)
            surface.blit(label, (x1 - bar / 2 - label.get_width() / 2, y - 6 - label.get_height()))
        draw_walls(pg, surface, world.arena, world.obstacles, self.world_to_pixel, self._view.scale)
        self._background, self._background_key = surface, key
        return surface

    # ------------------------------------------------------------------ frame
    def draw(
        self,
        world: World,
        *,
        edges: Iterable[tuple[str, str, float]] = (),
        scans: np.ndarray | None = None,
        scan_agent: str | None = None,
        controlled: Iterable[str] | None = None,
        time: float | None = None,
        events: Iterable[str | dict] = (),
        title: str | None = None,
    ) -> np.ndarray | None:
        """Draw one frame of ``world``.

        Args:
            world: the world to draw.
            edges: sensing-graph edges ``(name_i, name_j, error_m)``; edges naming a robot not
                in the world are skipped. ``error_m`` is the edge error in m (colour by ``|e|``).
            scans: LIDAR readings, m, shape ``(N, rays)`` with rows in ``world.names`` order;
                0 (or non-finite) is no return; ray ``i`` at robot-frame bearing
                ``-pi + i * 2 pi / rays``. Only needed with ``scan_agent``.
            scan_agent: robot whose rays and returns are drawn; skipped if not in the world.
            controlled: names of the agents (under policy control); robots not in it are drawn
                as scripted. ``None``: every robot is an agent (and no robot legend is shown).
            time: time to show, s; ``None`` shows ``world.time``.
            events: recent events, as env event records (drawn with
                :func:`~formation_env.viz.style.event_label`, e.g. ``"nexus_2 spawn"``, as every
                other picture labels them) or ready-made lines; the last ``max_events`` show.
            title: optional heading line (also the window caption in ``human`` mode).

        Returns:
            ``rgb_array``: the frame, ``(H, W, 3)`` uint8 RGB, row 0 at the top.
            ``human``: ``None`` (the window is updated; nothing is drawn once the user closed it).

        Raises:
            ValueError: ``scans`` does not have one row per robot.
        """
        if self.mode == "human" and self.window_closed:
            return None
        pg = self._pg
        names = world.names
        positions = world.positions()
        self._view.fit(world, positions)
        canvas = self._canvas
        canvas.blit(self._draw_background(world), (0, 0))

        pixels = self.world_to_pixel(positions).tolist()
        index = {name: k for k, name in enumerate(names)}

        hits: list[list[int]] = []
        if scan_agent is not None and scan_agent in index:
            hits = self._draw_rays(world, scans, index[scan_agent], positions, pixels)
        drawn_edges = self._draw_edges(edges, index, pixels)
        self._draw_robots(world, names, pixels, controlled)
        for point in hits:
            pg.draw.circle(canvas, HIT_COLOR, point, 2)
        self._draw_text(world, time, events, title, controlled is not None, drawn_edges > 0)

        if self.mode == "human":
            self._show(title)
            return None
        return self._frame()

    def _draw_rays(
        self,
        world: World,
        scans: np.ndarray | None,
        row: int,
        positions: np.ndarray,
        pixels: list[list[int]],
    ) -> list[list[int]]:
        """Thin lines to each return of robot ``row``; returns the hit pixels (dots drawn later)."""
        if scans is None:
            return []
        scans = np.asarray(scans)
        if scans.ndim != 2 or scans.shape[0] != len(positions):
            raise ValueError(
                f"scans: expected shape (N, rays) with N = {len(positions)} robots "
                f"in world.names order, got {scans.shape}"
            )
        readings = scans[row].astype(np.float64)
        hit = np.isfinite(readings) & (readings != 0.0)
        if not hit.any():
            return []
        angles = ray_bearings(scans.shape[1])[hit] + world.headings()[row]
        ranges = readings[hit]
        ends = positions[row] + ranges[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        end_px = self.world_to_pixel(ends).tolist()
        origin = pixels[row]
        line = self._pg.draw.line
        canvas = self._canvas
        for end in end_px:
            line(canvas, RAY_COLOR, origin, end)
        return end_px

    def _draw_edges(
        self,
        edges: Iterable[tuple[str, str, float]],
        index: dict[str, int],
        pixels: list[list[int]],
    ) -> int:
        """Sensing-graph edges coloured by |error| (half lines when both directions are given).

        Returns the number of edges drawn.
        """
        errors: dict[tuple[str, str], float] = {}
        for name_i, name_j, error in edges:
            if name_i in index and name_j in index and name_i != name_j:
                errors[(name_i, name_j)] = float(error)
        if not errors:
            return 0
        values = np.fromiter(errors.values(), dtype=np.float64, count=len(errors))
        colors = error_colors(np.nan_to_num(values, nan=0.0, posinf=0.0, neginf=0.0), self.error_scale)
        colors[~np.isfinite(values)] = UNKNOWN_EDGE_COLOR
        line = self._pg.draw.line
        canvas = self._canvas
        for (name_i, name_j), color in zip(errors, colors.tolist(), strict=True):
            p, q = pixels[index[name_i]], pixels[index[name_j]]
            if (name_j, name_i) in errors:
                q = ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2)
            line(canvas, color, p, q, _EDGE_WIDTH_PX)
        return len(errors)

    def _draw_robots(
        self,
        world: World,
        names: list[str],
        pixels: list[list[int]],
        controlled: Iterable[str] | None,
    ) -> None:
        """Body circle, outline, mast dot, heading tick and id label of every robot."""
        pg = self._pg
        gfx = pg.gfxdraw
        canvas = self._canvas
        spec = world.robot_spec
        body_px = max(2, round(spec.body_radius * self._view.scale))
        mast_px = max(1, round(spec.mast_radius * self._view.scale))
        tick_px = body_px - 1
        scripted = set() if controlled is None else set(names) - set(controlled)
        headings = world.headings()
        cos_h, sin_h = np.cos(headings).tolist(), np.sin(headings).tolist()
        for k, (name, (x, y)) in enumerate(zip(names, pixels, strict=True)):
            fill = SCRIPTED_COLOR if name in scripted else AGENT_COLOR
            gfx.filled_circle(canvas, x, y, body_px, fill)
            gfx.aacircle(canvas, x, y, body_px, body_outline(fill))
            end = (x + round(tick_px * cos_h[k]), y - round(tick_px * sin_h[k]))
            pg.draw.line(canvas, MAST_COLOR, (x, y), end, 2)
            pg.draw.circle(canvas, MAST_COLOR, (x, y), mast_px)
            label = self._text(robot_label(name))
            canvas.blit(label, (x + 0.7 * body_px, y - 0.7 * body_px - label.get_height()))

    def _draw_text(
        self,
        world: World,
        time: float | None,
        events: Iterable[str | dict],
        title: str | None,
        robot_legend: bool,
        edge_legend: bool,
    ) -> None:
        """Title, time, recent events, and the legends."""
        canvas = self._canvas
        pg = self._pg
        width, height = self.size
        y = 6
        if title:
            surface = self._text(str(title))
            canvas.blit(surface, (8, y))
            y += surface.get_height() + 2
        t = world.time if time is None else float(time)
        canvas.blit(self._text.font.render(f"t = {t:.1f} s", True, TEXT_COLOR), (8, y))

        lines = [event_label(e) if isinstance(e, dict) else str(e) for e in events]
        lines = lines[-self.max_events :] if self.max_events > 0 else []
        line_h = self._text.font.get_linesize()
        y = height - 8 - line_h * len(lines)
        for text in lines:
            canvas.blit(self._text(text), (8, y))
            y += line_h

        if edge_legend:
            bar = self._colorbar
            x0 = width - bar.get_width() - 12
            title_surface = self._text("|e| (m)", small=True)
            canvas.blit(title_surface, (x0, 6))
            y0 = 6 + title_surface.get_height() + 1
            canvas.blit(bar, (x0, y0))
            for value, frac in ((0.0, 0.0), (self.error_scale / 2, 0.5), (self.error_scale, 1.0)):
                text = f"{value:g}" if frac < 1 else f"≥{value:g}"
                surface = self._text(text, small=True)
                x = x0 + frac * (bar.get_width() - 1) - frac * surface.get_width()
                canvas.blit(surface, (x, y0 + bar.get_height() + 1))

        if robot_legend:
            x, y = width - 90, height - 64
            for color, text in ((AGENT_COLOR, AGENT_LABEL), (SCRIPTED_COLOR, SCRIPTED_LABEL)):
                pg.draw.circle(canvas, color, (x, y), 5)
                canvas.blit(self._text(text, small=True), (x + 9, y - 5))
                y += 14

    def _frame(self) -> np.ndarray:
        """Copy the canvas into an (H, W, 3) uint8 RGB array."""
        width, height = self.size
        pitch = self._canvas.get_pitch()
        buffer = self._canvas.get_buffer()  # locks the surface until released
        try:
            rows = np.frombuffer(buffer, dtype=np.uint8).reshape(height, pitch)
            frame = rows[:, : 3 * width].reshape(height, width, 3).copy()
            del rows
        finally:
            del buffer
        return frame

    def _show(self, title: str | None) -> None:
        """Blit the canvas to the window (opened on first use), pump events, keep the fps cap."""
        pg = self._pg
        if self._window is None:
            pg.display.init()
            self._window = pg.display.set_mode(self.size)
            self._clock = pg.time.Clock()
        pg.display.set_caption(title or "formation_env")
        for event in pg.event.get():
            if event.type == pg.QUIT:
                self.window_closed = True
                self.close()
                return
        self._window.blit(self._canvas, (0, 0))
        pg.display.flip()
        if self._clock is not None and self.fps > 0:
            self._clock.tick(self.fps)

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Close the window if one was opened (safe to call more than once)."""
        if self._window is not None:
            self._pg.display.quit()
            self._window = None
            self._clock = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
