"""``pairs_within`` with nothing to pair: five empty arrays of the documented kinds."""

import numpy as np

from formation_env.sim.spatial import pairs_within


def _check_empty(out):
    qi, ti, dx, dy, d2 = out
    assert [a.shape for a in out] == [(0,)] * 5
    assert qi.dtype == np.intp and ti.dtype == np.intp
    assert dx.dtype == dy.dtype == d2.dtype == np.float64


def test_no_queries_or_no_targets():
    _check_empty(pairs_within(np.zeros((0, 2)), np.ones((3, 2)), 1.0))
    _check_empty(pairs_within(np.ones((3, 2)), np.zeros((0, 2)), 1.0))


def test_far_apart_on_the_grid_gives_no_pairs():
    # 40 x 40 points on a 10 m lattice with 0.5 m reach: grid path, no pair in reach
    grid = np.stack(np.meshgrid(np.arange(40.0), np.arange(40.0)), -1).reshape(-1, 2) * 10.0
    out = pairs_within(grid, grid + 5.0, 0.5)
    _check_empty(out)
