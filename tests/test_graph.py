"""The true sensing graph: compiled and numpy paths agree with a brute-force definition."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_env.sim import graph as graph_module
from formation_env.sim.graph import sensing_graph
from formation_env.sim.lattice import triangular_lattice


def _brute(positions, desired, mast, rng):
    edges = []
    for i, p in enumerate(positions):
        for j, q in enumerate(positions):
            d = float(np.hypot(*(q - p)))
            if i != j and d - mast <= rng:
                edges.append((i, j, d, d - mast - desired[i]))
    return edges


#: The three ways to the graph: every pair compiled, the compiled neighbour search, numpy.
PATHS = ("dense", "search", "numpy")


def _graph_on(path, positions, desired, mast=0.05, reach=1.2):
    """``sensing_graph`` forced onto one path (the compiled ones fall back to numpy without numba)."""
    old = graph_module.COMPILED_MAX_ROBOTS, graph_module._search_graph
    limit = {"dense": 10**9, "search": -1, "numpy": -1}[path]
    graph_module.COMPILED_MAX_ROBOTS = limit
    if path == "numpy":
        graph_module._search_graph = None
    try:
        return sensing_graph(positions, desired, mast, reach)
    finally:
        graph_module.COMPILED_MAX_ROBOTS, graph_module._search_graph = old


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 150))
def test_graph_matches_definition_on_every_path(seed, n):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-4, 4, (n, 2))
    desired = rng.uniform(0.7, 1.0, n)
    expected = _brute(positions, desired, 0.05, 1.2)
    for path in PATHS:
        g = _graph_on(path, positions, desired)
        got = list(
            zip(g.source.tolist(), g.target.tolist(), g.distance.tolist(), g.error.tolist(), strict=True)
        )
        assert [(i, j) for i, j, *_ in got] == [(i, j) for i, j, *_ in expected]
        np.testing.assert_allclose(
            np.reshape([e[2:] for e in got], (-1, 2)),
            np.reshape([e[2:] for e in expected], (-1, 2)),
            atol=1e-12,
        )
        assert len(g.bounds) == n + 1 and g.bounds[-1] == len(expected)
        sums = np.zeros(n)
        for i, _, _, e in expected:
            sums[i] += e * e
        np.testing.assert_allclose(g.squared_error, sums, atol=1e-12)


def test_two_robots_hand_worked():
    g = sensing_graph(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.8, 1.0]), 0.05, 1.2)
    assert g.source.tolist() == [0, 1] and g.target.tolist() == [1, 0]
    assert g.error.tolist() == pytest.approx([0.15, -0.05])
    assert g.neighbor_count.tolist() == [1, 1]


def test_large_crowd_on_the_grid_path_keeps_source_then_target_order():
    # Above spatial.DENSE_PAIRS candidate pairs the neighbour search runs on a grid, whose
    # output is grouped by cell; the graph must still list edges by source, then target.
    rng = np.random.default_rng(3)
    positions = rng.uniform(-12, 12, (700, 2))
    desired = np.full(700, 0.8)
    g = sensing_graph(positions, desired, 0.05, 1.2)
    expected = [(i, j) for i, j, *_ in _brute(positions, desired, 0.05, 1.2)]
    assert list(zip(g.source.tolist(), g.target.tolist(), strict=True)) == expected
    np.testing.assert_array_equal(g.bounds, np.searchsorted(g.source, np.arange(701)))


@pytest.mark.parametrize(
    "layout",
    ["lattice-1000", "uniform-1500", "few-pairs-300", "line-800", "clump-600"],
)
def test_compiled_search_equals_the_numpy_path_bit_for_bit(layout):
    """Above ``spatial.DENSE_PAIRS`` pairs both run the same grid search (and below it both
    compare every pair): same edges in the same order, same floats, squared errors summed
    in the same order."""
    rng = np.random.default_rng(7)
    kind, n = layout.rsplit("-", 1)
    n = int(n)
    if kind == "lattice":
        positions = np.asarray(triangular_lattice(n, 0.85)) + rng.normal(0.0, 0.05, (n, 2))
    elif kind == "uniform":
        positions = rng.uniform(-15, 15, (n, 2))
    elif kind == "few-pairs":
        positions = rng.uniform(-40, 40, (n, 2))
    elif kind == "line":
        positions = np.c_[np.linspace(0.0, 400.0, n), np.zeros(n)]
    else:
        positions = rng.uniform(-1, 1, (n, 2))
    desired = rng.uniform(0.7, 1.0, n)
    search = _graph_on("search", positions, desired)
    reference = _graph_on("numpy", positions, desired)
    assert len(reference.source) > 0
    for field in ("source", "target", "distance", "error", "bounds", "squared_error"):
        np.testing.assert_array_equal(getattr(search, field), getattr(reference, field), err_msg=field)
        assert getattr(search, field).dtype == getattr(reference, field).dtype, field


@pytest.mark.parametrize("compiled", [True, False])
def test_neighbor_sums_of_many_worlds_equal_each_worlds_graph(compiled, monkeypatch):
    """Worlds of 0, 1, 3, 7 and 120 robots concatenated, against sensing_graph world by world."""
    from formation_env.sim import graph as graph_module

    if not compiled:
        monkeypatch.setattr(graph_module, "_neighbor_sums", None)
    rng = np.random.default_rng(4)
    sizes = [0, 1, 3, 7, 120]
    worlds = [rng.uniform(-4, 4, (n, 2)) for n in sizes]
    desired = [rng.uniform(0.7, 0.9, n) for n in sizes]
    starts = np.concatenate([[0], np.cumsum(sizes)])
    squared, count = graph_module.neighbor_sums_flat(
        np.concatenate(worlds), np.concatenate(desired), starts, 0.05, 1.2
    )
    for w, (p, d) in enumerate(zip(worlds, desired, strict=True)):
        lo, hi = starts[w], starts[w + 1]
        if hi == lo:
            continue
        g = graph_module.sensing_graph(p, d, 0.05, 1.2)
        assert np.array_equal(squared[lo:hi], g.squared_error) and np.array_equal(
            count[lo:hi], g.neighbor_count
        )
    # without the concatenated sizes all small, the big world forces the per-world path:
    small = graph_module.neighbor_sums_flat(
        np.concatenate(worlds[:4]), np.concatenate(desired[:4]), starts[:5], 0.05, 1.2
    )
    assert np.array_equal(small[0], squared[: starts[4]])


def test_positions_of_any_dtype_or_shape_are_measured_in_float64():
    """DESIGN/graph docstring: ``distance = sqrt(dx * dx + dy * dy)`` in float64. float32
    positions (here 0.1 and 0.3 m, not exact in float32) are widened first, not measured in
    float32 (whose sqrt would be 0.31622776837 instead of 0.31622777780); a flat list of
    coordinates is read as (n, 2) rows."""
    p32 = np.array([[0.0, 0.0], [0.1, 0.3]], dtype=np.float32)
    x, y = float(p32[1, 0]), float(p32[1, 1])
    expected = (x * x + y * y) ** 0.5
    for path in PATHS:
        g = _graph_on(path, p32, np.zeros(2))
        assert g.distance.dtype == np.float64 and g.distance.tolist() == [expected, expected], path
    flat = sensing_graph([0, 0, 1, 0], np.array([0.8, 1.0]), 0.05, 1.2)  # ints, flat
    assert flat.source.tolist() == [0, 1] and flat.distance.tolist() == [1.0, 1.0]
    assert flat.error.tolist() == pytest.approx([0.15, -0.05])


@pytest.mark.parametrize("search", [True, False], ids=["search", "numpy"])
def test_without_the_dense_loop_small_formations_take_the_other_paths(search, monkeypatch):
    """``_dense_graph = None`` (no numba, or a test's patch) sends every size to the search or
    the numpy path, with the same hand-worked graph: robots 0.9 m and 1.3 m apart."""
    monkeypatch.setattr(graph_module, "_dense_graph", None)
    if not search:
        monkeypatch.setattr(graph_module, "_search_graph", None)
    positions = np.array([[0.0, 0.0], [0.9, 0.0], [0.9, 1.3]])
    g = sensing_graph(positions, np.array([0.8, 0.8, 1.0]), 0.05, 1.2)
    # 0-1: 0.9 m (edge both ways), 1-2: 1.3 m -> 1.25 m > 1.2 m (none), 0-2: 1.58 m (none)
    assert g.source.tolist() == [0, 1] and g.target.tolist() == [1, 0]
    assert g.error.tolist() == pytest.approx([0.05, 0.05])
    assert g.bounds.tolist() == [0, 1, 2, 2] and g.neighbor_count.tolist() == [1, 1, 0]
    assert g.squared_error.tolist() == pytest.approx([0.0025, 0.0025, 0.0])


@pytest.mark.parametrize("n", [0, 1])
@pytest.mark.parametrize("path", ["dense", "search", "numpy"])
def test_no_robot_or_a_lone_robot_has_an_empty_graph(n, path, monkeypatch):
    """No edge; ``bounds`` has n + 1 zeros, ``squared_error`` n float64 zeros on every path
    (n = 0 always takes the numpy path)."""
    if path != "dense":
        monkeypatch.setattr(graph_module, "_dense_graph", None)
    if path == "numpy":
        monkeypatch.setattr(graph_module, "_search_graph", None)
    g = sensing_graph(np.zeros((n, 2)), np.full(n, 0.8), 0.05, 1.2)
    for field in ("source", "target", "distance", "error"):
        assert getattr(g, field).shape == (0,), field
    assert g.source.dtype == g.target.dtype == np.int64
    assert g.distance.dtype == g.error.dtype == np.float64
    assert g.bounds.tolist() == [0] * (n + 1) and g.neighbor_count.tolist() == [0] * n
    assert g.squared_error.shape == (n,) and g.squared_error.dtype == np.float64
