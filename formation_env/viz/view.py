"""The renderer's view: which world box a frame shows, and the world-to-pixel mapping.

The world frame is x right, y up, metres; pixels are x right, y down, so y is flipped. One
scale (px/m) serves both axes; the view box is centred in the frame and the longer pixel axis
shows more world.

============================== =======================================================================
member                         meaning
============================== =======================================================================
:attr:`ViewBox.box`            the world box ``(xmin, xmax, ymin, ymax)``, m, kept in the frame
                               (``None`` before the first :meth:`~ViewBox.fit`)
:attr:`ViewBox.scale`          px/m
:attr:`ViewBox.center`         world point at the frame centre, m
:attr:`ViewBox.grid_step`      grid spacing, m (:func:`~formation_env.viz.style.nice_step`, at least
                               :data:`~formation_env.viz.style.GRID_MIN_PX` px)
:meth:`ViewBox.fit`            fixed box: nothing. Otherwise the first call fits the arena (if any), the
                               obstacles and every robot body with a margin; later calls only grow the
                               box, with a generous step, when a robot body would leave it
:meth:`ViewBox.reset`          forget the fitted box (the next :meth:`~ViewBox.fit` fits afresh)
:meth:`ViewBox.world_to_pixel` world points (m) to integer pixel ``(column, row)``
:func:`static_points`          points bounding an arena and obstacles (m), for any picture's view
============================== =======================================================================
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from formation_env.sim.specs import Arena, CircleObstacle, Obstacle, PolygonObstacle, SegmentObstacle
from formation_env.viz.style import GRID_MIN_PX, nice_step

if TYPE_CHECKING:
    from formation_env.sim.world import World

__all__ = ["View", "ViewBox", "check_view", "static_points"]

#: A world box ``(xmin, xmax, ymin, ymax)``, m.
View = tuple[float, float, float, float]

_MIN_VIEW_SPAN_M = 2.0


def check_view(view: Sequence[float]) -> View:
    """``view`` as a float box; raises ``ValueError`` unless finite with min < max (m)."""
    xmin, xmax, ymin, ymax = (float(v) for v in view)
    if not all(math.isfinite(v) for v in (xmin, xmax, ymin, ymax)) or xmin >= xmax or ymin >= ymax:
        raise ValueError(f"view: expected finite (xmin, xmax, ymin, ymax) with min < max, m; got {view}")
    return xmin, xmax, ymin, ymax


def _body_extent(world: World, positions: np.ndarray) -> View | None:
    """Bounding box of robot bodies (m), or ``None`` without robots."""
    if not len(positions):
        return None
    r = world.robot_spec.body_radius
    lo, hi = positions.min(axis=0) - r, positions.max(axis=0) + r
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def static_points(arena: Arena | None, obstacles: Iterable[Obstacle]) -> list[tuple[float, float]]:
    """Points bounding an arena and obstacles, world frame, m (the renderer, the replay and the
    trajectories figure all fit their view to them)."""
    points: list[tuple[float, float]] = []
    if arena is not None:
        points.extend(arena.corners())
    for obstacle in obstacles:
        if isinstance(obstacle, CircleObstacle):
            (cx, cy), r = obstacle.center, obstacle.radius
            points.extend([(cx - r, cy - r), (cx + r, cy + r)])
        elif isinstance(obstacle, SegmentObstacle):
            points.extend([obstacle.a, obstacle.b])
        elif isinstance(obstacle, PolygonObstacle):
            points.extend(obstacle.vertices)
    return points


def _first_fit(world: World, bodies: View | None) -> View:
    """The box of the first frame: arena, obstacles and robot bodies plus a margin (m)."""
    boxes = [bodies] if bodies is not None else []
    statics = static_points(world.arena, world.obstacles)
    if statics:
        xs, ys = zip(*statics, strict=True)
        boxes.append((min(xs), max(xs), min(ys), max(ys)))
    if not boxes:
        boxes.append((-1.0, 1.0, -1.0, 1.0))
    xmin, xmax = min(b[0] for b in boxes), max(b[1] for b in boxes)
    ymin, ymax = min(b[2] for b in boxes), max(b[3] for b in boxes)
    span = max(xmax - xmin, ymax - ymin, _MIN_VIEW_SPAN_M)
    # Free robots get a wide margin (they move); an arena only needs room for its walls.
    margin = 0.1 * span if world.arena is not None else max(0.5, 0.15 * span)
    return (xmin - margin, xmax + margin, ymin - margin, ymax + margin)


class ViewBox:
    """The world box of a ``size`` px frame and its world-to-pixel mapping (module docstring).

    Args:
        size: frame ``(width, height)``, px.
        fixed: a box ``(xmin, xmax, ymin, ymax)`` (m) to keep for good, or ``None`` to fit.
    """

    def __init__(self, size: tuple[int, int], fixed: View | None = None) -> None:
        self.size = size
        self.fixed = fixed
        self.box: View | None = fixed
        self.scale = 1.0  # px/m
        self.center = (0.0, 0.0)  # m
        self.grid_step = 1.0  # m
        if fixed is not None:
            self._set_mapping(fixed)

    def reset(self) -> None:
        """Forget the fitted box (no effect on a fixed one)."""
        self.box = self.fixed

    def _set_mapping(self, box: View) -> None:
        xmin, xmax, ymin, ymax = box
        width, height = self.size
        self.scale = min(width / (xmax - xmin), height / (ymax - ymin))
        self.center = ((xmin + xmax) / 2, (ymin + ymax) / 2)
        self.grid_step = nice_step(GRID_MIN_PX / self.scale)

    def fit(self, world: World, positions: np.ndarray) -> None:
        """Fit the box at the first call, then grow it when a robot body would leave it.

        ``positions``: (N, 2) robot centres, m, world frame.
        """
        if self.fixed is not None:
            return
        bodies = _body_extent(world, positions)
        if self.box is None:
            self.box = _first_fit(world, bodies)
        elif bodies is not None:
            xmin, xmax, ymin, ymax = self.box
            bx0, bx1, by0, by1 = bodies
            if bx0 < xmin or bx1 > xmax or by0 < ymin or by1 > ymax:
                # Grow by a generous step so the view changes rarely.
                step = 0.25 * max(xmax - xmin, ymax - ymin)
                self.box = (
                    min(xmin, bx0 - step),
                    max(xmax, bx1 + step),
                    min(ymin, by0 - step),
                    max(ymax, by1 + step),
                )
        self._set_mapping(self.box)

    def world_to_pixel(self, points: np.ndarray | Sequence[float]) -> np.ndarray:
        """Map world points (m, shape (..., 2)) to pixel ``(column, row)`` (int64, same shape).

        Row 0 is the top of the frame (world y is flipped); far-away points are clipped to
        +-1e5 px so pygame never sees huge coordinates.
        """
        pts = np.asarray(points, dtype=np.float64)
        width, height = self.size
        out = np.empty(pts.shape, dtype=np.float64)
        out[..., 0] = width / 2 + (pts[..., 0] - self.center[0]) * self.scale
        out[..., 1] = height / 2 - (pts[..., 1] - self.center[1]) * self.scale
        return np.rint(np.clip(out, -1e5, 1e5)).astype(np.int64)
