"""Thesis perception by hand at its edges: ``min_cluster_size`` drops the small clusters and
keeps the others' centre index, nearest reading and rays; ``Neighbors.from_polar`` gives
float64 distances and bearings whatever numbers it is given (baselines/thesis/perception.py)."""

from __future__ import annotations

import math

import numpy as np

from baselines.thesis.perception import Neighbors, perceive

G = 360


def test_thesis_mode_drops_clusters_smaller_than_min_cluster_size() -> None:
    scan = np.zeros(G, np.float32)
    scan[100:102] = 0.9  # 2 rays
    scan[200:205] = [1.0, 0.95, 0.9, 0.95, 1.0]  # 5 rays, centre 202, nearest 0.9
    scan[300:303] = 0.7  # 3 rays, centre 301
    nb = perceive(scan, "thesis", min_cluster_size=3)
    assert nb.indices.tolist() == [202, 301]
    np.testing.assert_allclose(nb.distance, [0.9, 0.7], rtol=1e-6)
    # bearing of ray i: (i - 180) * 2 pi / 360
    np.testing.assert_allclose(nb.bearing, [22 * math.pi / 180, 121 * math.pi / 180])
    assert [c.tolist() for c in nb.clusters] == [list(range(200, 205)), [300, 301, 302]]
    # the default (1) keeps all three
    assert perceive(scan, "thesis").indices.tolist() == [100, 202, 301]  # 100.5 -> 100 (even)
    # none big enough: no neighbor at all
    small = perceive(scan, "thesis", min_cluster_size=6)
    assert len(small) == 0 and small.indices.shape == (0,) and small.clusters == ()


def test_from_polar_gives_float64_whatever_it_is_given() -> None:
    nb = Neighbors.from_polar([1, 2], [0, 1], [180, 237])
    assert nb.distance.dtype == nb.bearing.dtype == nb.x.dtype == nb.y.dtype == np.float64
    assert nb.indices.dtype == np.int64
    np.testing.assert_array_equal(nb.bearing, [0.0, 1.0])
    np.testing.assert_allclose(nb.x, [1.0, 2 * math.cos(1.0)])
    np.testing.assert_allclose(nb.y, [0.0, 2 * math.sin(1.0)])
    f32 = Neighbors.from_polar(np.float32([0.5]), np.float32([0.25]), np.array([194]))
    assert f32.distance.dtype == f32.bearing.dtype == np.float64
    assert f32.bearing[0] == 0.25
