"""Reading a scan: ray bearings, hit clusters across index 0, counting and locating objects."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_env.sensors.lidar import Lidar
from formation_env.sensors.scan import (
    cluster_gap,
    count_objects,
    hit_clusters,
    object_offsets,
    ray_bearings,
    split_clusters,
)
from formation_env.sim.world import World


def _mask(rays: int, hits: list[int]) -> np.ndarray:
    hit = np.zeros(rays, dtype=bool)
    hit[hits] = True
    return hit


def test_ray_bearings_point_back_right_ahead_left():
    np.testing.assert_allclose(ray_bearings(4), [-math.pi, -math.pi / 2, 0.0, math.pi / 2], atol=1e-15)
    assert ray_bearings(360).dtype == np.float64


@pytest.mark.parametrize(("rays", "gap"), [(360, 10), (720, 20), (90, 2), (36, 1), (7, 1)])
def test_cluster_gap_is_ten_degrees_of_rays(rays, gap):
    assert cluster_gap(rays) == gap


def test_clusters_split_only_beyond_the_gap():
    # 10 -> 20 differ by exactly the gap: one cluster; 20 -> 31 by 11: a new one.
    clusters = split_clusters(np.array([10, 20, 31, 32]), 10)
    assert [c.tolist() for c in clusters] == [[10, 20], [31, 32]]
    assert split_clusters(np.array([], dtype=np.int64), 10) == []


def test_cluster_straddling_index_zero_is_merged_first_and_unwrapped():
    clusters = hit_clusters(_mask(360, [0, 1, 2, 100, 101, 357, 358, 359]), 10)
    assert [c.tolist() for c in clusters] == [[-3, -2, -1, 0, 1, 2], [100, 101]]
    # Across 359 -> 0 the gap is 360 - 350 + 5 = 15 rays > 10: two clusters.
    clusters = hit_clusters(_mask(360, [5, 350]), 10)
    assert [c.tolist() for c in clusters] == [[5], [350]]
    # One cluster alone is never merged with itself.
    assert [c.tolist() for c in hit_clusters(_mask(360, [0, 359]), 10)] == [[-1, 0]]
    assert [c.tolist() for c in hit_clusters(_mask(360, [3, 4]), 10)] == [[3, 4]]


def test_a_robot_straight_behind_counts_once():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (-1.0, 0.0))  # hits rays 358, 359, 0, 1, 2
    world.add_robot("nexus_3", (0.0, 1.0))  # left, around ray 270
    scan = Lidar().scan(world.geometry())[0]
    assert count_objects(scan, max_range=1.2) == 2
    assert count_objects(scan, max_range=0.9) == 0  # both read 0.95 m


def test_object_offsets_average_the_hit_points_in_the_world_frame():
    rays = 360
    scan = np.zeros(rays, dtype=np.float32)
    scan[[359, 0]] = 1.0  # bearings 179 deg and -180 deg
    scan[90] = 2.0  # bearing -90 deg
    heading = math.pi / 2  # robot frame turned a quarter counter-clockwise
    offsets = object_offsets(scan, heading)
    a, b = math.radians(179) + heading, math.radians(-180) + heading
    expected = [
        [(math.cos(a) + math.cos(b)) / 2, (math.sin(a) + math.sin(b)) / 2],
        [2.0 * math.cos(math.radians(-90) + heading), 2.0 * math.sin(math.radians(-90) + heading)],
    ]
    np.testing.assert_allclose(offsets, expected, atol=1e-7)
    assert object_offsets(np.zeros(rays, dtype=np.float32), 0.0).shape == (0, 2)
