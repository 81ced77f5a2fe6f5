"""Placement geometry against pymunk's own point queries: the signed clearance from a point to
each obstacle kind (negative inside), the sentence naming an overlapped segment, and the
arena test per axis (formation_env/sim/geometry.py)."""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

from formation_env.sim.geometry import check_placement, obstacle_clearance, point_segment_distance
from formation_env.sim.specs import Arena, CircleObstacle, PolygonObstacle, SegmentObstacle

# a convex pentagon listed counter-clockwise, and the same clockwise
PENTAGON = [(0.0, 0.0), (2.0, -0.5), (3.0, 1.0), (1.5, 2.5), (-0.5, 1.5)]
OBSTACLES = [
    CircleObstacle(center=(1.0, -2.0), radius=0.7),
    SegmentObstacle(a=(-1.0, 0.5), b=(2.5, 3.0)),
    PolygonObstacle(vertices=PENTAGON),
    PolygonObstacle(vertices=PENTAGON[::-1]),
    PolygonObstacle(vertices=[(4.0, 4.0), (5.0, 4.0), (5.0, 6.0)]),
]


def _pymunk_shape(obstacle) -> pymunk.Shape:
    space = pymunk.Space()
    body = space.static_body
    if isinstance(obstacle, CircleObstacle):
        shape = pymunk.Circle(body, obstacle.radius, obstacle.center)
    elif isinstance(obstacle, SegmentObstacle):
        shape = pymunk.Segment(body, obstacle.a, obstacle.b, 0.0)
    else:
        shape = pymunk.Poly(body, obstacle.vertices, radius=0.0)
    space.add(shape)  # places the shape (its body's transform)
    return shape


@pytest.mark.parametrize("k", range(len(OBSTACLES)))
def test_clearance_is_pymunks_signed_point_distance(k) -> None:
    obstacle = OBSTACLES[k]
    shape = _pymunk_shape(obstacle)
    rng = np.random.default_rng(k)
    points = rng.uniform(-2.0, 6.0, (300, 2))
    points[:3] = [(1.2, 1.0), (0.5, 0.4), (4.8, 4.5)]  # inside the pentagon / the triangle
    for p in points:
        want = shape.point_query(tuple(p)).distance
        assert obstacle_clearance(p, obstacle) == pytest.approx(want, abs=1e-9), (k, p)


def test_point_segment_distance_by_hand() -> None:
    a, b = np.array([0.0, 0.0]), np.array([4.0, 0.0])
    assert point_segment_distance(np.array([1.0, 3.0]), a, b) == pytest.approx(3.0)  # above the middle
    assert point_segment_distance(np.array([-3.0, 4.0]), a, b) == pytest.approx(5.0)  # past a
    assert point_segment_distance(np.array([7.0, -4.0]), a, b) == pytest.approx(5.0)  # past b
    slanted = point_segment_distance(np.array([0.0, 2.0]), np.array([0.0, 0.0]), np.array([2.0, 2.0]))
    assert slanted == pytest.approx(np.sqrt(2.0))


def test_an_overlapped_segment_is_named_with_its_end_points() -> None:
    wall = SegmentObstacle(a=(-1.0, 0.5), b=(2.5, 3.0))
    msg = check_placement((-1.0, 0.6), 0.2, None, [CircleObstacle(center=(9.0, 9.0), radius=1.0), wall])
    assert msg == "(-1, 0.6) overlaps world.obstacles[1] (segment (-1, 0.5)-(2.5, 3))"
    assert check_placement((-1.0, 0.75), 0.2, None, [wall]) is None  # 0.25 m clear


@pytest.mark.parametrize(
    ("position", "fits"),
    [
        ((0.0, 0.0), True),
        ((1.7, 0.0), True),  # 0.3 m from the right wall, radius 0.2
        ((1.9, 0.0), False),  # x out only
        ((0.0, -0.9), False),  # y out only
        ((-1.9, 0.9), False),  # both out
        ((-1.7, 0.7), True),
    ],
)
def test_the_arena_refuses_a_disc_out_on_either_axis(position, fits) -> None:
    arena = Arena(width=4.0, height=2.0)
    msg = check_placement(position, 0.2, arena)
    if fits:
        assert msg is None
    else:
        assert msg is not None and msg.endswith("is not inside world.arena (with the robot's radius 0.2 m)")
