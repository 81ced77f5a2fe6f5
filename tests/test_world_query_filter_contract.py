"""The LIDAR's shape filter per robot, checked with pymunk's own segment query: a ray of one
robot skips its own shapes, hits another robot's mast, and passes through bodies unless
``RobotSpec.body_visible`` (formation_env/sim/world.py ``World.query_filter``)."""

from __future__ import annotations

import pytest

from formation_env.sim.specs import RobotSpec
from formation_env.sim.world import World


@pytest.mark.parametrize(("visible", "first_hit"), [(False, 1.0 - 0.05), (True, 1.0 - 0.2)])
def test_a_ray_hits_the_other_mast_and_a_body_only_when_visible(visible, first_hit) -> None:
    world = World(RobotSpec(body_visible=visible))
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (1.0, 0.0))
    hit = world.space.segment_query_first((0.0, 0.0), (3.0, 0.0), 0.0, world.query_filter("nexus_1"))
    assert hit is not None
    assert hit.point.x == pytest.approx(first_hit)
    # the other way: from nexus_2 towards nexus_1, nexus_2's own shapes are skipped
    back = world.space.segment_query_first((1.0, 0.0), (-2.0, 0.0), 0.0, world.query_filter("nexus_2"))
    assert back.point.x == pytest.approx(1.0 - first_hit)
    # nothing in the way: no hit
    assert world.space.segment_query_first((0.0, 0.0), (0.0, 3.0), 0.0, world.query_filter("nexus_1")) is None
