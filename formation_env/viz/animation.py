"""Animated replays of a recorded run (GIF, optionally MP4), drawn from the recording alone.

Everything here reads a :class:`~formation_env.analysis.recording.Recording` (no live env, no physics):
positions, headings, the ``controlled`` and ``collisions`` flags, ``desired`` distances, events,
the arena and obstacles, and the geometry in ``rec.meta``. A frame shows what ``env.render()``
shows, in the same colours and words (:mod:`formation_env.viz.style`). Frames are drawn with pygame on an off-screen 8-bit palettized
``Surface`` (no window, no display initialisation), so every pixel is one of a small fixed set of
flat colours: GIF frames need no colour quantization and compress well.

Usage
-----
>>> import formation_env
>>> from formation_env.experiments.rollout import run_episode
>>> from formation_env.policies import make_policy
>>> env = formation_env.parallel_env("basic_4", world={"max_time": 2.0})
>>> rec = run_episode(env, make_policy("thesis", env), seed=0)  # or Recording.load(path)
>>> from formation_env.viz.animation import write_animation, write_mp4
>>> write_animation(rec, "runs/basic_4/replay.gif").name            # fps=10, stride=2
'replay.gif'
>>> mp4 = write_mp4(rec, "runs/basic_4/replay.mp4")                 # None without ffmpeg

Frames
------
Frame ``f`` shows recorded row ``f * stride`` (:func:`frame_rows`), so a recording of ``T`` rows
gives ``ceil(T / stride)`` frames; at ``fps`` frames per second the replay runs at
``fps * stride * control_dt`` times real time (2x for the defaults and a 0.1 s control period).
The view box is fixed for the whole replay: it fits every position the run ever visited plus a
margin of one body radius and 0.3 m, and the arena and obstacles plus 0.3 m, with one scale
(px/m) for both axes (world x right, y up).

=============== ================================================================================
layer           appearance
=============== ================================================================================
grid            light grey lines every 1, 2 or 5 x 10^k m (at least ~40 px apart), with a
                scale bar of one step, bottom right. Colours: :mod:`formation_env.viz.style`
walls           the recording's arena walls (dark grey, 3 px) and obstacles (circles and
                polygons filled mid grey with a dark grey outline, segments dark grey, 3 px),
                as the renderer draws them; none for a version-1 recording
trails          each robot's path over the last ``trail`` seconds (default 3 s), light grey
edges           the true sensing graph at that row (:func:`formation_env.analysis.metrics.edge_errors`,
                ``|p_i - p_j| - mast_radius <= neighbor_range``), 3 px lines; the half next to
                robot i is coloured by ``|e_ij|`` in 11 flat steps from green (0) through yellow
                (0.1 m) to red (>= 0.2 m), each robot's own view of the edge
                (:func:`~formation_env.viz.style.stepped_error_ramp`; the renderer's is continuous)
robots          body circle to scale (``meta["body_radius"]``): blue if an agent (policy-
                controlled), orange if present but scripted (approaching / exiting); dark
                outline, red and thicker while the collision flag is set; a dark 2 px heading
                tick from the centre to one pixel inside the body edge (none if the recording
                does not know the heading); dark mast dot (``mast_radius``, at least 2 px);
                the id number ``k`` of ``nexus_k`` (other names verbatim)
text            top left: ``config`` (and ``policy``) from ``rec.meta`` and ``t = 12.3 s``;
                top right: the ``|e|`` colour scale; bottom left: events of the last ``event_hold``
                seconds (default 4 s), newest last, e.g. ``15.0 s  nexus_4 approach``; bottom
                right: the robot colour legend, "agent" and "scripted"
=============== ================================================================================

Files
-----
:func:`write_animation` writes a GIF (``loop=0``: repeat forever; frame duration
``1000 / fps`` ms, rounded by GIF to 10 ms) with one global palette. It encodes with Pillow
(the library behind imageio's GIF plugin) directly from the palettized frames, because going
through ``imageio`` would re-quantize every RGB frame; the result reads back with
``imageio.v3.imread(path, index=None)`` as ``(frames, H, W, 3)``. :func:`write_mp4` pipes RGB
frames to ffmpeg (H.264, yuv420p; odd sizes are padded to even) through ``imageio-ffmpeg`` if
installed, else an ``ffmpeg`` executable on ``PATH``; it returns ``None`` when neither exists.
Both write atomically: to a temporary file in the target directory, then ``os.replace``.

Size: a 60 s run at 10 Hz with ``stride=2`` (300 frames) gives a GIF of about 0.3 MB for a
formation that settles in place and about 1.2 MB for one that drifts across the view for the
whole run (the encoder stores only the box that changed between frames). Measured drawing and
encoding times are in the README's Performance section.

Scope: one module (a little over ~500 lines): :class:`Replay` draws a frame and the writers
encode the frames it draws; they share the palette-indexed canvas.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from formation_env.analysis.edges import edge_errors
from formation_env.analysis.recording import Recording
from formation_env.sim.ids import robot_label
from formation_env.util.atomic import atomic_path
from formation_env.viz.pygame_support import TextCache, import_pygame
from formation_env.viz.style import (
    AGENT_COLOR,
    AGENT_LABEL,
    BACKGROUND,
    COLLISION_COLOR,
    DIM_TEXT_COLOR,
    ERROR_SCALE,
    GRID_COLOR,
    GRID_MIN_PX,
    MAST_COLOR,
    OBSTACLE_COLOR,
    OUTLINE_COLOR,
    REPLAY_ERROR_STEPS,
    SCRIPTED_COLOR,
    SCRIPTED_LABEL,
    TEXT_COLOR,
    TRAIL_COLOR,
    UNKNOWN_EDGE_COLOR,
    WALL_COLOR,
    Color,
    event_label,
    nice_step,
    stepped_error_index,
    stepped_error_ramp,
)
from formation_env.viz.view import static_points
from formation_env.viz.walls import draw_walls

if TYPE_CHECKING:
    import pygame

__all__ = [
    "PALETTE",
    "Replay",
    "ffmpeg_available",
    "frame_rows",
    "render_frames",
    "write_animation",
    "write_mp4",
]

_EDGE_COLORS: list[Color] = stepped_error_ramp(REPLAY_ERROR_STEPS, ERROR_SCALE)
#: Every colour a frame can contain (index = GIF palette index).
PALETTE: list[Color] = [
    BACKGROUND,
    GRID_COLOR,
    TRAIL_COLOR,
    TEXT_COLOR,
    DIM_TEXT_COLOR,
    AGENT_COLOR,
    SCRIPTED_COLOR,
    OUTLINE_COLOR,
    COLLISION_COLOR,
    MAST_COLOR,
    UNKNOWN_EDGE_COLOR,
    *_EDGE_COLORS,
    WALL_COLOR,
    OBSTACLE_COLOR,
]

_HEADER_PX = 34  # top band for title and time
_FOOTER_PX = 58  # bottom band for event lines and legends
_MARGIN_M = 0.3
_EDGE_WIDTH_PX = 3
_MAX_EVENT_LINES = 4
_TEXT_CACHE_SIZE = 1024


def frame_rows(rec: Recording, stride: int = 2) -> NDArray[np.intp]:
    """Recorded rows shown by the frames: ``0, stride, 2 * stride, ... < T``."""
    if int(stride) < 1:
        raise ValueError(f"stride: must be >= 1, got {stride!r}")
    return np.arange(0, rec.n_steps, int(stride), dtype=np.intp)


class Replay:
    """Draws frames of one recording; see the module docstring for what a frame shows.

    Args:
        rec: the recording.
        size: frame ``(width, height)``, px.
        trail: length of the path trails, s (0: none).
        event_hold: how long an event stays listed, s.
    """

    def __init__(
        self,
        rec: Recording,
        size: tuple[int, int] = (480, 480),
        *,
        trail: float = 3.0,
        event_hold: float = 4.0,
    ) -> None:
        width, height = (int(size[0]), int(size[1]))
        if width < 64 or height < 64 + _HEADER_PX + _FOOTER_PX:
            raise ValueError(f"size: {size!r} is too small (at least 64 x {64 + _HEADER_PX + _FOOTER_PX} px)")
        self.rec = rec
        self.size = (width, height)
        self.pg = import_pygame(headless=True)
        self.body_radius = float(rec.meta.get("body_radius") or 0.2)
        self.mast_radius = float(rec.meta.get("mast_radius") or 0.05)
        self.neighbor_range = rec.meta.get("neighbor_range")
        self.present = rec.present
        self.controlled = rec.controlled
        dt = np.diff(rec.times)
        dt = dt[dt > 0]
        self._trail_rows = round(trail / float(np.median(dt))) if dt.size and trail > 0 else 0
        self.event_hold = float(event_hold)
        self._events = sorted(rec.events, key=lambda e: e["time"])
        self._text = TextCache(self.pg, antialias=False, max_size=_TEXT_CACHE_SIZE)
        self._fit_view()
        self._pix = self._to_pixel(rec.positions)
        tick_px = max(round(self.body_radius * self.scale), 3) - 1
        self._ticks: list[tuple[int, int] | None] = [
            (round(tick_px * math.cos(h)), -round(tick_px * math.sin(h))) if math.isfinite(h) else None
            for h in rec.headings.tolist()
        ]
        self._background = self._draw_background()
        self.surface = self._new_surface()

    # ------------------------------------------------------------------ view
    def _fit_view(self) -> None:
        width, height = self.size
        pts = self.rec.positions[self.present]
        pad = self.body_radius + _MARGIN_M
        if pts.size:
            lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
        else:
            lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
        statics = static_points(self.rec.arena, self.rec.obstacles)
        if statics:  # walls and obstacles, with room outside them for the scale bar
            lo = np.minimum(lo, np.min(statics, axis=0) - _MARGIN_M)
            hi = np.maximum(hi, np.max(statics, axis=0) + _MARGIN_M)
        span = np.maximum(hi - lo, 1.0)
        mid = 0.5 * (lo + hi)
        map_h = height - _HEADER_PX - _FOOTER_PX
        self.scale = float(min(width / span[0], map_h / span[1]))  # px/m
        self._origin = np.array(
            [width / 2 - mid[0] * self.scale, _HEADER_PX + map_h / 2 + mid[1] * self.scale]
        )

    def _to_pixel(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """World (..., 2) m -> pixel (..., 2) float, y down; NaN stays NaN."""
        out = np.empty_like(p)
        out[..., 0] = self._origin[0] + p[..., 0] * self.scale
        out[..., 1] = self._origin[1] - p[..., 1] * self.scale
        return out

    # ------------------------------------------------------------------ helpers
    def _new_surface(self) -> pygame.Surface:
        surf = self.pg.Surface(self.size, depth=8)
        surf.set_palette([*PALETTE, *[(0, 0, 0)] * (256 - len(PALETTE))])
        return surf

    def _draw_background(self) -> pygame.Surface:
        pg = self.pg
        surf = self._new_surface()
        surf.fill(BACKGROUND)
        width, height = self.size
        step = nice_step(GRID_MIN_PX / self.scale)
        top, bottom = _HEADER_PX, height - _FOOTER_PX
        x0 = -self._origin[0] / self.scale
        x1 = (width - self._origin[0]) / self.scale
        for k in range(math.ceil(x0 / step), math.floor(x1 / step) + 1):
            x = round(self._origin[0] + k * step * self.scale)
            pg.draw.line(surf, GRID_COLOR, (x, top), (x, bottom))
        y_hi = (self._origin[1] - top) / self.scale
        y_lo = (self._origin[1] - bottom) / self.scale
        for k in range(math.ceil(y_lo / step), math.floor(y_hi / step) + 1):
            y = round(self._origin[1] - k * step * self.scale)
            pg.draw.line(surf, GRID_COLOR, (0, y), (width, y))
        self._draw_statics(surf)
        # Scale bar (bottom right of the map).
        bar = round(step * self.scale)
        bx, by = width - 10 - bar, bottom - 8
        pg.draw.line(surf, TEXT_COLOR, (bx, by), (bx + bar, by), 2)
        label = self._text(f"{step:g} m", TEXT_COLOR, small=True)
        surf.blit(label, (bx + (bar - label.get_width()) // 2, by - label.get_height() - 2))
        # Title (top left).
        meta = self.rec.meta
        title = " | ".join(str(meta[k]) for k in ("config", "policy") if meta.get(k))
        if title:
            surf.blit(self._text(title, DIM_TEXT_COLOR, small=True), (6, 4))
        # Colour scale (top right): 11 swatches, 0 .. 0.2 m.
        sw = 8
        x = width - 8 - sw * REPLAY_ERROR_STEPS
        for k, c in enumerate(_EDGE_COLORS):
            pg.draw.rect(surf, c, (x + k * sw, 6, sw, 8))
        lab0, lab1 = self._text("0", TEXT_COLOR, True), self._text(f"{ERROR_SCALE:g} m", TEXT_COLOR, True)
        cap = self._text("|e|", TEXT_COLOR, True)
        surf.blit(cap, (x - cap.get_width() - 4, 5))
        surf.blit(lab0, (x, 16))
        surf.blit(lab1, (width - 8 - lab1.get_width(), 16))
        # Robot legend (bottom right).
        y = height - 16
        x = width - 8
        for text, color in ((SCRIPTED_LABEL, SCRIPTED_COLOR), (AGENT_LABEL, AGENT_COLOR)):
            lab = self._text(text, TEXT_COLOR, True)
            x -= lab.get_width()
            surf.blit(lab, (x, y))
            x -= 12
            pg.draw.circle(surf, color, (x + 5, y + 5), 5)
            x -= 10
        return surf

    def _draw_statics(self, surf: pygame.Surface) -> None:
        """Arena walls and obstacles of the recording, clipped to the map band."""
        width, height = self.size
        surf.set_clip(self.pg.Rect(0, _HEADER_PX, width, height - _HEADER_PX - _FOOTER_PX))
        draw_walls(self.pg, surf, self.rec.arena, self.rec.obstacles, self._to_pixel, self.scale)
        surf.set_clip(None)

    def _recent_events(self, t: float) -> list[str]:
        lines = [
            f"{ev['time']:.1f} s  {event_label(ev)}"
            for ev in self._events
            if t - self.event_hold < ev["time"] <= t + 1e-6
        ]
        return lines[-_MAX_EVENT_LINES:]

    # ------------------------------------------------------------------ drawing
    def draw(self, row: int) -> pygame.Surface:
        """Draw recorded row ``row`` on :attr:`surface` (8-bit, :data:`PALETTE`) and return it."""
        pg, rec, surf = self.pg, self.rec, self.surface
        surf.blit(self._background, (0, 0))
        present = self.present[row]
        pix = self._pix
        # Trails.
        if self._trail_rows > 0:
            a = max(0, row - self._trail_rows)
            for col in np.flatnonzero(present):
                seg = pix[a : row + 1, col]
                ok = np.isfinite(seg[:, 0])
                if ok.all():
                    runs = [seg]
                else:
                    cuts = np.flatnonzero(np.diff(ok.astype(np.int8))) + 1
                    runs = [r for r, m in zip(np.split(seg, cuts), np.split(ok, cuts), strict=True) if m[0]]
                for r in runs:
                    if len(r) >= 2:
                        pg.draw.lines(surf, TRAIL_COLOR, False, r.tolist(), 1)
        # Sensing graph edges, half per direction.
        if self.neighbor_range is not None:
            i, j, e = edge_errors(
                rec.positions[row], rec.desired, self.mast_radius, float(self.neighbor_range), present
            )
            p = pix[row]
            for a, b, err in zip(i.tolist(), j.tolist(), e.tolist(), strict=True):
                if math.isfinite(err):
                    color = _EDGE_COLORS[stepped_error_index(err, REPLAY_ERROR_STEPS, ERROR_SCALE)]
                else:
                    color = UNKNOWN_EDGE_COLOR
                start = p[a]
                mid = 0.5 * (p[a] + p[b])
                pg.draw.line(surf, color, start.tolist(), mid.tolist(), _EDGE_WIDTH_PX)
        # Robots.
        body_px = max(round(self.body_radius * self.scale), 3)
        mast_px = max(round(self.mast_radius * self.scale), 2)
        for col in np.flatnonzero(present):
            c = (round(pix[row, col, 0]), round(pix[row, col, 1]))
            fill = AGENT_COLOR if self.controlled[row, col] else SCRIPTED_COLOR
            pg.draw.circle(surf, fill, c, body_px)
            if rec.collisions[row, col]:
                pg.draw.circle(surf, COLLISION_COLOR, c, body_px, 3)
            else:
                pg.draw.circle(surf, OUTLINE_COLOR, c, body_px, 1)
            if self._ticks[col] is not None:  # heading, as the renderer draws it
                dx, dy = self._ticks[col]
                pg.draw.line(surf, MAST_COLOR, c, (c[0] + dx, c[1] + dy), 2)
            pg.draw.circle(surf, MAST_COLOR, c, mast_px)
            label = self._text(robot_label(rec.agents[col]))
            off = round(body_px * 0.72)
            surf.blit(label, (c[0] + off, c[1] - off - label.get_height() + 2))
        # Text.
        t = float(rec.times[row])
        surf.blit(self._text(f"t = {t:5.1f} s"), (6, 17))
        lines = self._recent_events(t)
        y = self.size[1] - 6 - 13 * len(lines)
        for line in lines:
            surf.blit(self._text(line, TEXT_COLOR, small=True), (6, y))
            y += 13
        return surf

    def indices(self, row: int) -> NDArray[np.uint8]:
        """Row ``row`` as an (H, W) uint8 array of :data:`PALETTE` indices."""
        surf = self.draw(row)
        data = self.pg.image.tobytes(surf, "P")
        return np.frombuffer(data, dtype=np.uint8).reshape(self.size[1], self.size[0])

    def rgb(self, row: int) -> NDArray[np.uint8]:
        """Row ``row`` as an (H, W, 3) uint8 RGB array (row 0 = top)."""
        return _PALETTE_ARRAY[self.indices(row)]


_PALETTE_ARRAY = np.array(PALETTE + [(0, 0, 0)] * (256 - len(PALETTE)), dtype=np.uint8)


def render_frames(
    rec: Recording, *, stride: int = 2, size: tuple[int, int] = (480, 480), **options: Any
) -> Iterator[NDArray[np.uint8]]:
    """Yield the replay's frames as (H, W, 3) uint8 RGB arrays, rows :func:`frame_rows`.

    ``options`` go to :class:`Replay` (``trail``, ``event_hold``).
    """
    rows = frame_rows(rec, stride)
    replay = Replay(rec, size, **options)
    for row in rows:
        yield replay.rgb(int(row))


# ---------------------------------------------------------------------- writing
def _atomic(path: str | os.PathLike[str], write: Callable[[Path], None], suffix: str) -> Path:
    """Call ``write(tmp)`` on a temporary file that then replaces ``path`` (see :mod:`formation_env.util.atomic`)."""
    with atomic_path(path, suffix) as tmp:
        write(tmp)
    return Path(path)


def write_animation(
    rec: Recording,
    path: str | os.PathLike[str],
    *,
    fps: float = 10,
    stride: int = 2,
    size: tuple[int, int] = (480, 480),
    **options: Any,
) -> Path:
    """Write an animated GIF replay of ``rec`` to ``path`` (atomically) and return the path.

    Args:
        rec: the recording (needs at least one row).
        path: output file (parent directories are created).
        fps: frames per second of playback.
        stride: show every ``stride``-th recorded row (:func:`frame_rows`).
        size: frame ``(width, height)``, px.
        **options: :class:`Replay` options (``trail`` s, ``event_hold`` s).

    The GIF loops forever and has ``len(frame_rows(rec, stride))`` frames of
    ``round(1000 / fps)`` ms, one global palette (:data:`PALETTE`). (A frame identical to the
    previous one, possible only if recorded times repeat, is merged into it by the encoder.)
    """
    from PIL import Image

    rows = frame_rows(rec, stride)
    if rows.size == 0:
        raise ValueError("rec: the recording has no rows to animate")
    if fps <= 0:
        raise ValueError(f"fps: must be > 0, got {fps!r}")
    replay = Replay(rec, size, **options)
    palette = _PALETTE_ARRAY.reshape(-1).tolist()
    images = []
    for row in rows:
        image = Image.frombytes("P", replay.size, replay.pg.image.tobytes(replay.draw(int(row)), "P"))
        image.putpalette(palette)
        images.append(image)

    def write(tmp: Path) -> None:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=round(1000.0 / fps),
            loop=0,
            optimize=False,
            disposal=1,
        )

    return _atomic(path, write, ".gif.tmp")


def ffmpeg_available() -> str | None:
    """How :func:`write_mp4` would encode: ``"imageio-ffmpeg"``, ``"ffmpeg"`` (on PATH) or None."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        pass
    else:
        return "imageio-ffmpeg"
    return "ffmpeg" if shutil.which("ffmpeg") else None


def _ffmpeg_exe() -> str | None:
    try:
        import imageio_ffmpeg
    except ImportError:
        return shutil.which("ffmpeg")
    return str(imageio_ffmpeg.get_ffmpeg_exe())


def write_mp4(
    rec: Recording,
    path: str | os.PathLike[str],
    *,
    fps: float = 10,
    stride: int = 2,
    size: tuple[int, int] = (480, 480),
    crf: int = 23,
    **options: Any,
) -> Path | None:
    """Write an H.264 MP4 replay of ``rec`` to ``path`` (atomically); None without ffmpeg.

    Same frames as :func:`write_animation`; odd frame sizes are padded by one white pixel to
    even (yuv420p needs it). ``crf`` is x264's quality (lower = better, 23 = default). ffmpeg
    comes from ``imageio-ffmpeg`` if installed, else from ``PATH``.
    """
    exe = _ffmpeg_exe()
    if exe is None:
        return None
    rows = frame_rows(rec, stride)
    if rows.size == 0:
        raise ValueError("rec: the recording has no rows to animate")
    replay = Replay(rec, size, **options)
    width, height = replay.size
    even_w, even_h = width + width % 2, height + height % 2

    def write(tmp: Path) -> None:
        cmd: Sequence[str] = [
            exe,
            "-y",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-s",
            f"{even_w}x{even_h}",
            "-r",
            f"{fps:g}",
            "-i",
            "-",
            "-an",
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",
            "-crf",
            str(int(crf)),
            "-movflags",
            "+faststart",
            "-f",
            "mp4",
            str(tmp),
        ]
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
        assert proc.stdin is not None
        frame = np.full((even_h, even_w, 3), 255, dtype=np.uint8)
        try:
            for row in rows:
                frame[:height, :width] = replay.rgb(int(row))
                proc.stdin.write(frame.tobytes())
        except BrokenPipeError:
            pass
        finally:
            proc.stdin.close()
        err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
        if proc.wait() != 0:
            raise RuntimeError(f"ffmpeg failed ({proc.returncode}): {err.strip()}")

    return _atomic(path, write, ".mp4.tmp")
