"""Obstacles within a robot's sensing range at the start: warnings, not errors, that name the
robot, the obstacle and the distance (``formation_env/config/validation.py``)."""

from formation_env.config import load_config
from formation_env.config.validation import obstacles_in_sensing_range
from formation_env.sim.specs import CircleObstacle, SegmentObstacle


def test_each_robot_with_an_obstacle_in_range_is_named_with_the_distance_by_hand():
    obstacles = [CircleObstacle(center=[1.0, 0.0], radius=0.1), SegmentObstacle(a=[3.0, 1.0], b=[4.0, 1.0])]
    warnings = obstacles_in_sensing_range(["nexus_1", "nexus_2"], [[0.0, 0.0], [3.0, 0.0]], obstacles, 1.2)
    # nexus_1: 1.0 - 0.1 = 0.90 m from the circle, hypot(3, 1) = 3.16 m from the segment;
    # nexus_2: 2.0 - 0.1 = 1.90 m from the circle, 1.00 m from the segment (its end point's foot)
    assert warnings == [
        "nexus_1 starts 0.90 m from world.obstacles[0] (circle at (1, 0) radius 0.1 m), within "
        "formation.neighbor_range (1.2 m): its LIDAR will see the obstacle as a neighbour",
        "nexus_2 starts 1.00 m from world.obstacles[1] (segment (3, 1)-(4, 1)), within "
        "formation.neighbor_range (1.2 m): its LIDAR will see the obstacle as a neighbour",
    ]
    assert obstacles_in_sensing_range(["nexus_1", "nexus_2"], [[0.0, 0.0], [3.0, 0.0]], obstacles, 0.8) == []


def test_a_shipped_scenario_with_posts_among_the_robots_warns_and_one_without_does_not():
    warnings = load_config("bench/lookalike_posts").sensing_warnings()
    assert warnings and all("within formation.neighbor_range" in w for w in warnings)
    assert {w.split(" ")[0] for w in warnings} <= set(load_config("bench/lookalike_posts").initial_names())
    assert load_config("thesis/basic_4").sensing_warnings() == []
