"""Placement geometry: distances to obstacles and whether a robot's disc fits in the world.

Used by config validation (initial robots and spawns must fit) and by the event engine (free
slots for random joins). Pure numpy on the static specs of :mod:`formation_env.sim.specs`;
lengths in m, points ``(x, y)`` in the world frame. Problems are returned as sentences that
name ``world.arena`` or ``world.obstacles[k]``, so that config errors can quote them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from formation_env.sim.specs import Arena, CircleObstacle, Obstacle, PolygonObstacle, SegmentObstacle

__all__ = [
    "check_placement",
    "describe_obstacle",
    "format_point",
    "obstacle_clearance",
    "point_segment_distance",
]


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.hypot(*(p - (a + t * ab))))


def obstacle_clearance(p: np.ndarray, obstacle: CircleObstacle | SegmentObstacle | PolygonObstacle) -> float:
    """Distance from ``p`` to the obstacle's surface, m; negative inside a circle/polygon."""
    if isinstance(obstacle, CircleObstacle):
        return float(np.hypot(*(p - np.asarray(obstacle.center)))) - obstacle.radius
    if isinstance(obstacle, SegmentObstacle):
        return point_segment_distance(p, np.asarray(obstacle.a), np.asarray(obstacle.b))
    v = np.asarray(obstacle.vertices, dtype=float)
    edges = list(zip(v, np.roll(v, -1, axis=0), strict=True))
    dist = min(point_segment_distance(p, a, b) for a, b in edges)
    crosses = [(b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) for a, b in edges]
    inside = all(c > 0 for c in crosses) or all(c < 0 for c in crosses)
    return -dist if inside else dist


def describe_obstacle(obstacle: CircleObstacle | SegmentObstacle | PolygonObstacle) -> str:
    if isinstance(obstacle, CircleObstacle):
        return f"circle at {format_point(obstacle.center)} radius {obstacle.radius:g} m"
    if isinstance(obstacle, SegmentObstacle):
        return f"segment {format_point(obstacle.a)}-{format_point(obstacle.b)}"
    return f"polygon with {len(obstacle.vertices)} vertices"


def format_point(p: Sequence[float] | np.ndarray) -> str:
    return f"({float(p[0]):.3g}, {float(p[1]):.3g})"


def check_placement(
    position: Sequence[float] | np.ndarray,
    radius: float,
    arena: Arena | None,
    obstacles: Sequence[Obstacle] = (),
) -> str | None:
    """Whether a disc of ``radius`` (m) at ``position`` (m) fits in the world.

    Returns ``None`` when it lies inside the arena (if any) and clear of every obstacle, else
    a sentence saying why not (naming ``world.arena`` or ``world.obstacles[k]``).
    """
    p = np.asarray(position, dtype=float)
    if arena is not None:
        cx, cy = arena.center
        if abs(p[0] - cx) > arena.width / 2 - radius or abs(p[1] - cy) > arena.height / 2 - radius:
            return f"{format_point(p)} is not inside world.arena (with the robot's radius {radius:g} m)"
    for k, obstacle in enumerate(obstacles):
        if obstacle_clearance(p, obstacle) < radius:
            return f"{format_point(p)} overlaps world.obstacles[{k}] ({describe_obstacle(obstacle)})"
    return None
