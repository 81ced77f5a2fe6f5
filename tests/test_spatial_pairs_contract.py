"""``spatial.pairs_within``: every (query, target) pair within the target's reach, on both paths.

Pins the whole contract of the fixed-radius search: the pair set (``|target - query| <=
reach[target]``, the boundary included), ``dx, dy = target - query`` and their squared length,
the query index non-decreasing, owner exclusion (-1 owns nothing), scalar and per-target reach,
the dtypes, and empty inputs; each on the dense block (few pairs) and on the uniform grid
(above ``DENSE_PAIRS`` query x target pairs, spread over more than 5 x 5 cells), against a
pair-by-pair definition.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.sim import spatial
from formation_env.sim.spatial import pairs_within


def _definition(queries, targets, reach, owner=None):
    """Sorted (query, target) pairs of the definition, one pair at a time (small inputs)."""
    reach = np.broadcast_to(np.asarray(reach, dtype=np.float64), (len(targets),))
    out = []
    for i, q in enumerate(queries):
        for j, t in enumerate(targets):
            if owner is not None and owner[j] == i:
                continue
            dx, dy = t[0] - q[0], t[1] - q[1]
            if dx * dx + dy * dy <= reach[j] ** 2:
                out.append((i, j))
    return out


def _blockwise(queries, targets, reach, owner=None):
    """The same definition for large inputs, in blocks of queries."""
    reach = np.broadcast_to(np.asarray(reach, dtype=np.float64), (len(targets),))
    out = []
    for i0 in range(0, len(queries), 50):
        q = queries[i0 : i0 + 50]
        dx = targets[None, :, 0] - q[:, None, 0]
        dy = targets[None, :, 1] - q[:, None, 1]
        keep = dx * dx + dy * dy <= reach[None, :] ** 2
        if owner is not None:
            keep &= owner[None, :] != np.arange(i0, i0 + len(q))[:, None]
        qi, ti = np.nonzero(keep)
        out += list(zip((qi + i0).tolist(), ti.tolist(), strict=True))
    return out


def _check(queries, targets, reach, owner, expected):
    qi, ti, dx, dy, d2 = pairs_within(queries, targets, reach, owner)
    assert qi.dtype == np.intp and ti.dtype == np.intp
    assert dx.dtype == dy.dtype == d2.dtype == np.float64
    assert len(qi) == len(ti) == len(dx) == len(dy) == len(d2)
    assert np.all(np.diff(qi) >= 0), "pairs are grouped by query"
    assert sorted(zip(qi.tolist(), ti.tolist(), strict=True)) == sorted(expected)
    np.testing.assert_array_equal(dx, targets[ti, 0] - queries[qi, 0])
    np.testing.assert_array_equal(dy, targets[ti, 1] - queries[qi, 1])
    np.testing.assert_array_equal(d2, dx * dx + dy * dy)


def test_hand_worked_pairs_with_the_boundary_included():
    queries = np.array([[0.0, 0.0], [10.0, 0.0]])
    targets = np.array([[3.0, 4.0], [3.0, 4.0001], [10.0, -1.0], [-1.0, 0.0]])
    qi, ti, dx, dy, d2 = pairs_within(queries, targets, 5.0)
    assert qi.tolist() == [0, 0, 1]
    assert ti.tolist() == [0, 3, 2]
    assert dx.tolist() == [3.0, -1.0, 0.0]
    assert dy.tolist() == [4.0, 0.0, -1.0]
    assert d2.tolist() == [25.0, 1.0, 1.0]


def test_per_target_reach_is_each_targets_own():
    queries = np.array([[0.0, 0.0]])
    targets = np.array([[2.0, 0.0], [0.0, 2.0], [-3.0, 0.0]])
    _, ti, *_ = pairs_within(queries, targets, np.array([2.0, 1.9, 3.5]))
    assert ti.tolist() == [0, 2]


def test_owner_drops_a_querys_own_targets_and_minus_one_owns_nothing():
    queries = np.array([[0.0, 0.0], [1.0, 0.0]])
    targets = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]])
    owner = np.array([0, 1, -1])
    qi, ti, *_ = pairs_within(queries, targets, 2.0, owner)
    assert list(zip(qi.tolist(), ti.tolist(), strict=True)) == [(0, 1), (0, 2), (1, 0), (1, 2)]
    qi, ti, *_ = pairs_within(queries, targets, 2.0)
    assert len(qi) == 6


@pytest.mark.parametrize("n, m", [(0, 3), (3, 0), (0, 0)])
def test_no_queries_or_no_targets_give_five_empty_arrays(n, m):
    out = pairs_within(np.zeros((n, 2)), np.zeros((m, 2)), 1.0)
    assert len(out) == 5
    assert all(len(a) == 0 for a in out)
    assert out[0].dtype == out[1].dtype == np.intp
    assert out[2].dtype == out[3].dtype == out[4].dtype == np.float64


def test_flat_inputs_are_read_as_points():
    qi, ti, *_, d2 = pairs_within([0.0, 0.0, 5.0, 5.0], [1.0, 0.0], 1.0)
    assert qi.tolist() == [0] and ti.tolist() == [0] and d2.tolist() == [1.0]


@pytest.mark.parametrize("per_target", [False, True])
@pytest.mark.parametrize("with_owner", [False, True])
def test_small_random_sets_on_the_dense_block_match_the_definition(per_target, with_owner):
    rng = np.random.default_rng(4 + 2 * per_target + with_owner)
    queries = rng.uniform(-3, 3, (40, 2))
    targets = np.vstack([queries[:20], rng.uniform(-3, 3, (30, 2))])
    reach = rng.uniform(0.3, 1.5, 50) if per_target else 1.1
    owner = np.concatenate([np.arange(20), np.full(30, -1)]) if with_owner else None
    _check(queries, targets, reach, owner, _definition(queries, targets, reach, owner))


@pytest.mark.parametrize("per_target", [False, True])
@pytest.mark.parametrize("with_owner", [False, True])
def test_large_spread_sets_on_the_grid_match_the_definition(per_target, with_owner):
    rng = np.random.default_rng(40 + 2 * per_target + with_owner)
    n, extra = 520, 500
    assert n * (n + extra) > spatial.DENSE_PAIRS
    queries = rng.uniform(-20, 15, (n, 2))
    targets = np.vstack([queries, rng.uniform(-15, 20, (extra, 2))])
    reach = rng.uniform(0.2, 1.5, n + extra) if per_target else 1.2
    owner = np.concatenate([np.arange(n), np.full(extra, -1)]) if with_owner else None
    expected = _blockwise(queries, targets, reach, owner)
    assert len(expected) > 500
    _check(queries, targets, reach, owner, expected)


def test_points_on_cell_borders_and_on_the_grid_edges_are_all_found():
    # a lattice with spacing equal to the reach: every neighbour sits exactly on the boundary
    # and on a cell border; queries off the lattice sit at the lowest and highest corners
    side = np.arange(0.0, 24.0, 1.0)
    targets = np.array([(x, y) for x in side for y in side])
    queries = np.vstack([targets, [[-0.5, -0.5], [23.5, 23.5]]])
    expected = _blockwise(queries, targets, 1.0)
    # each point itself, both directions of the 2 * 24 * 23 lattice edges, one per corner query
    assert len(expected) == len(targets) + 4 * 24 * 23 + 2
    _check(queries, targets, 1.0, None, expected)


def test_far_apart_clusters_on_the_grid_pair_only_within_a_cluster():
    rng = np.random.default_rng(8)
    a = rng.uniform(0, 2, (300, 2))
    b = rng.uniform(100, 102, (300, 2))
    queries = np.vstack([a, b])
    targets = np.vstack([b[:250], a[:250]])
    expected = _blockwise(queries, targets, 0.3)
    _check(queries, targets, 0.3, None, expected)
    qi, ti, *_ = pairs_within(queries, targets, 0.3)
    assert np.all((qi < 300) == (ti >= 250))


def test_a_grid_with_no_pair_in_reach_is_empty():
    queries = np.array([[float(x), 0.0] for x in range(600)]) * 10.0
    targets = queries[:500] + np.array([5.0, 5.0])
    out = pairs_within(queries, targets, 1.0)
    assert all(len(a) == 0 for a in out)
    assert out[0].dtype == np.intp and out[4].dtype == np.float64


def test_many_pairs_in_few_cells_fall_back_to_every_pair():
    # more than DENSE_PAIRS pairs, but the points fill at most 5 x 5 cells of the reach
    rng = np.random.default_rng(2)
    queries = rng.uniform(0, 2.5, (600, 2))
    targets = rng.uniform(0, 2.5, (500, 2))
    owner = rng.integers(-1, 600, 500)
    _check(queries, targets, 1.0, owner, _blockwise(queries, targets, 1.0, owner))


def test_integer_points_give_float64_offsets_and_squared_distances():
    qi, ti, dx, dy, d2 = pairs_within([[0, 0], [5, 5]], [[3, 4], [5, 6]], 5)
    assert list(zip(qi.tolist(), ti.tolist(), strict=True)) == [(0, 0), (1, 0), (1, 1)]
    assert dx.dtype == dy.dtype == d2.dtype == np.float64
    assert d2.tolist() == [25.0, 5.0, 1.0]


def test_a_per_target_reach_may_be_a_plain_sequence():
    queries = np.array([[0.0, 0.0]])
    targets = np.array([[2.0, 0.0], [0.0, 2.0], [-3.0, 0.0]])
    _, ti, *_ = pairs_within(queries, targets, [2.0, 1.9, 3.5])
    assert ti.tolist() == [0, 2]
