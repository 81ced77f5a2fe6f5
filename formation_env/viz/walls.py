"""Arena walls and static obstacles drawn with pygame, the same in the renderer and the replay.

=================== ===========================================================================
shape               appearance (colours from :mod:`formation_env.viz.style`)
=================== ===========================================================================
arena               its four walls, ``WALL_COLOR``, :data:`WALL_WIDTH_PX` px
circle obstacle     filled ``OBSTACLE_COLOR``, 1 px ``WALL_COLOR`` outline
polygon obstacle    filled ``OBSTACLE_COLOR``, 1 px ``WALL_COLOR`` outline
segment obstacle    a ``WALL_COLOR`` line, :data:`WALL_WIDTH_PX` px
=================== ===========================================================================
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from formation_env.sim.specs import Arena, CircleObstacle, Obstacle, SegmentObstacle
from formation_env.viz.style import OBSTACLE_COLOR, WALL_COLOR

if TYPE_CHECKING:
    import pygame

__all__ = ["WALL_WIDTH_PX", "draw_walls"]

#: Line width of arena walls and segment obstacles, px.
WALL_WIDTH_PX = 3


def draw_walls(
    pg: ModuleType,
    surface: pygame.Surface,
    arena: Arena | None,
    obstacles: Iterable[Obstacle],
    to_pixel: Callable[[np.ndarray], np.ndarray],
    scale: float,
) -> None:
    """Draw ``obstacles`` then ``arena`` on ``surface``.

    Args:
        pg: the pygame module.
        surface: the target (any depth; the colours must be drawable on it).
        arena: arena walls, or None.
        obstacles: static obstacles (world frame, m).
        to_pixel: world points ``(n, 2)`` m -> pixels ``(n, 2)`` (column, row).
        scale: px/m, for circle radii.
    """

    def px(points: object) -> list[list[int]]:
        return np.rint(to_pixel(np.asarray(points, dtype=np.float64))).astype(int).tolist()

    for obstacle in obstacles:
        if isinstance(obstacle, CircleObstacle):
            (center,) = px([obstacle.center])
            radius = max(1, round(obstacle.radius * scale))
            pg.draw.circle(surface, OBSTACLE_COLOR, center, radius)
            pg.draw.circle(surface, WALL_COLOR, center, radius, 1)
        elif isinstance(obstacle, SegmentObstacle):
            a, b = px([obstacle.a, obstacle.b])
            pg.draw.line(surface, WALL_COLOR, a, b, WALL_WIDTH_PX)
        else:
            vertices = px(obstacle.vertices)
            pg.draw.polygon(surface, OBSTACLE_COLOR, vertices)
            pg.draw.polygon(surface, WALL_COLOR, vertices, 1)
    if arena is not None:
        pg.draw.lines(surface, WALL_COLOR, True, px(arena.corners()), WALL_WIDTH_PX)
