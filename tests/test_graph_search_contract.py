"""The compiled neighbour search of the sensing graph (``graph._search_graph_impl``).

Pins its whole output against the definition of ``formation_env.sim.graph``: edge ``(i, j)``
when ``|p_i - p_j| <= neighbor_range + mast_radius``, ordered by source then target,
``distance = sqrt(dx * dx + dy * dy)``, ``error = distance - mast_radius - desired[source]``,
``bounds`` per source and ``squared_error`` summed in edge order; on the grid (cells narrower
and wider than 1 m, crowds whose x and y ranges differ, robots on cell borders), on its
every-pair fallback, and for one and two robots.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_env.sim import graph as graph_module
from formation_env.sim.graph import sensing_graph


def _definition(positions, desired, mast, reach):
    """Edges one pair at a time, the six arrays of a SensingGraph."""
    n = len(positions)
    source, target, distance, error = [], [], [], []
    bounds = [0]
    squared = np.zeros(n)
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            dx = positions[j, 0] - positions[i, 0]
            dy = positions[j, 1] - positions[i, 1]
            if dx * dx + dy * dy <= reach * reach:
                d = math.sqrt(dx * dx + dy * dy)
                e = d - mast - desired[i]
                source.append(i)
                target.append(j)
                distance.append(d)
                error.append(e)
                squared[i] += e * e
        bounds.append(len(source))
    return source, target, distance, error, bounds, squared


def _check(got, want):
    source, target, distance, error, bounds, squared = got
    w_source, w_target, w_distance, w_error, w_bounds, w_squared = want
    assert source.tolist() == w_source
    assert target.tolist() == w_target
    np.testing.assert_array_equal(distance, np.asarray(w_distance, dtype=np.float64))
    np.testing.assert_array_equal(error, np.asarray(w_error, dtype=np.float64))
    assert bounds.tolist() == w_bounds
    np.testing.assert_array_equal(squared, w_squared)
    assert source.dtype == target.dtype == bounds.dtype == np.int64
    assert distance.dtype == error.dtype == squared.dtype == np.float64


def _search(positions, desired, mast, reach, dense_pairs=0):
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    desired = np.ascontiguousarray(desired, dtype=np.float64)
    return graph_module._search_graph_impl(positions, desired, float(mast), float(reach), dense_pairs)


@pytest.mark.parametrize(
    "reach, box", [(0.45, (8.0, 8.0)), (0.55, (12.0, 3.0)), (1.25, (20.0, 20.0)), (3.5, (40.0, 25.0))]
)
def test_the_grid_gives_the_defined_edges_for_narrow_and_wide_cells(reach, box):
    rng = np.random.default_rng(int(reach * 100))
    n = 160
    offset = rng.uniform(-50.0, 50.0, 2)
    positions = rng.uniform((0.0, 0.0), box, (n, 2)) + offset
    desired = rng.uniform(0.3, 1.0, n)
    want = _definition(positions, desired, 0.05, reach)
    assert len(want[0]) > 50
    _check(_search(positions, desired, 0.05, reach), want)


def test_a_crowd_whose_y_range_lies_below_its_x_range_gives_the_defined_edges():
    # x in [30, 45], y in [-40, -37]: a bounding box mixing the axes would misplace the cells
    rng = np.random.default_rng(12)
    positions = np.c_[rng.uniform(30.0, 45.0, 150), rng.uniform(-40.0, -37.0, 150)]
    positions[0] = (30.5, -37.5)
    desired = np.full(150, 0.6)
    _check(_search(positions, desired, 0.05, 0.7), _definition(positions, desired, 0.05, 0.7))


def test_a_crowd_whose_y_range_lies_above_its_x_range_gives_the_defined_edges():
    rng = np.random.default_rng(13)
    positions = np.c_[rng.uniform(-40.0, -37.0, 150), rng.uniform(30.0, 45.0, 150)]
    desired = np.full(150, 0.6)
    _check(_search(positions, desired, 0.05, 0.7), _definition(positions, desired, 0.05, 0.7))


def test_robots_exactly_one_reach_apart_on_cell_borders_are_neighbours():
    side = np.arange(12) * 0.75
    positions = np.array([(x, y) for x in side for y in side])
    desired = np.full(len(positions), 0.5)
    want = _definition(positions, desired, 0.05, 0.75)
    assert len(want[0]) == 2 * 2 * 12 * 11  # both directions of every lattice edge
    _check(_search(positions, desired, 0.05, 0.75), want)


def test_a_line_of_robots_along_y_gives_the_defined_edges():
    positions = np.c_[np.zeros(120), np.linspace(0.0, 60.0, 120)]
    desired = np.full(120, 0.4)
    _check(_search(positions, desired, 0.05, 0.6), _definition(positions, desired, 0.05, 0.6))


@pytest.mark.parametrize("dense_pairs", [0, 10**9])
def test_a_crowd_in_few_cells_or_under_the_pair_limit_gives_the_same_edges(dense_pairs):
    rng = np.random.default_rng(21)
    positions = rng.uniform(-1.0, 1.0, (60, 2))
    desired = rng.uniform(0.5, 0.9, 60)
    _check(_search(positions, desired, 0.05, 1.0, dense_pairs), _definition(positions, desired, 0.05, 1.0))


def test_one_robot_has_no_edge_and_two_robots_hand_worked():
    got = _search([[1.0, 2.0]], [0.8], 0.05, 1.2)
    assert [a.tolist() for a in got] == [[], [], [], [], [0, 0], [0.0]]
    source, target, distance, error, bounds, squared = _search(
        [[0.0, 0.0], [0.0, 1.0]], [0.8, 1.0], 0.05, 1.2
    )
    assert source.tolist() == [0, 1] and target.tolist() == [1, 0]
    assert distance.tolist() == [1.0, 1.0]
    assert error.tolist() == pytest.approx([0.15, -0.05])
    assert bounds.tolist() == [0, 1, 2]
    assert squared.tolist() == pytest.approx([0.0225, 0.0025])


def test_sensing_graph_above_the_compiled_dense_limit_is_the_defined_graph():
    rng = np.random.default_rng(5)
    n = graph_module.COMPILED_MAX_ROBOTS + 30
    positions = rng.uniform(-6.0, 6.0, (n, 2))
    desired = rng.uniform(0.5, 1.0, n)
    g = sensing_graph(positions, desired, 0.05, 0.8)
    want = _definition(positions, desired, 0.05, 0.85)
    _check((g.source, g.target, g.distance, g.error, g.bounds, g.squared_error), want)


@pytest.mark.parametrize("axis", [0, 1])
def test_a_crowd_starting_just_below_zero_gives_the_defined_edges(axis):
    # coordinates in [-1, 10] on one axis, [0, 10] on the other, robots in the corner cell:
    # the grid must span the whole range from the lowest coordinate to the highest
    rng = np.random.default_rng(30 + axis)
    positions = rng.uniform(0.0, 10.0, (220, 2))
    positions[:, axis] = rng.uniform(-1.0, 10.0, 220)
    positions[:2] = [(10.0, 10.0), (9.8, 9.9)]  # robots in the highest cell of both axes
    desired = np.full(220, 0.3)
    _check(_search(positions, desired, 0.05, 0.5), _definition(positions, desired, 0.05, 0.5))
