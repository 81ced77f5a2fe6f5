"""``neighbor_sums_flat`` with nothing to sum: no world at all, only empty worlds, and a lone
robot (no neighbour) give zeros of the documented dtypes (formation_env/sim/graph.py)."""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.sim.graph import neighbor_sums_flat


@pytest.mark.parametrize("starts", [[0], [0, 0], [0, 0, 0]])
def test_no_robot_gives_two_empty_arrays(starts) -> None:
    squared, count = neighbor_sums_flat(np.zeros((0, 2)), np.zeros(0), np.array(starts), 0.05, 1.2)
    assert squared.shape == count.shape == (0,)
    assert squared.dtype == np.float64 and count.dtype == np.int64


def test_a_lone_robot_and_an_empty_world_have_no_neighbours() -> None:
    squared, count = neighbor_sums_flat(
        np.array([[1.0, 2.0]]), np.array([0.8]), np.array([0, 0, 1]), 0.05, 1.2
    )
    assert squared.tolist() == [0.0] and count.tolist() == [0]
    assert squared.dtype == np.float64 and count.dtype == np.int64
    # two robots 1 m apart in one world: e = 1 - 0.05 - 0.8 = 0.15 m each way
    squared, count = neighbor_sums_flat(
        np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]]), np.full(3, 0.8), np.array([0, 2, 3]), 0.05, 1.2
    )
    np.testing.assert_allclose(squared, [0.15**2, 0.15**2, 0.0])
    assert count.tolist() == [1, 1, 0]
