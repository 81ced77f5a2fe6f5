"""The true sensing graph: which robots would see each other within ``neighbor_range``.

Directed edge ``(i, j)`` exists when robot j's mast is within range of robot i's ideal LIDAR:
``|p_i - p_j| - mast_radius <= neighbor_range``. Its error is the one a perfect sensor shows
robot i, in the thesis's convention: ``e_ij = |p_i - p_j| - mast_radius - d_i``.

Without numba the graph comes from the neighbour search of :mod:`formation_env.sim.spatial`
(every pair while there are few, a uniform grid of cells of side ``neighbor_range +
mast_radius`` above :data:`~formation_env.sim.spatial.DENSE_PAIRS` pairs). With numba one
compiled call computes it: every pair for small formations (up to :data:`COMPILED_MAX_ROBOTS`),
and above that the same search as :mod:`~formation_env.sim.spatial` (same cells, same
candidate pairs, same test): about 0.2 ms for a 1000-robot lattice instead of about 2 ms.
All paths give the same edges in the same order (source ascending, then target
ascending) with the same float64 values bit for bit: ``distance = sqrt(dx * dx + dy * dy)``,
``error = distance - mast_radius - desired[source]``, ``squared_error`` summed in edge order
from 0.0. It runs on one thread: at 1000 robots it is about 1 % of the scan.

:func:`neighbor_sums_flat` gives only the per-robot sums (``sum_j e_ij^2`` and the neighbour
count) of many worlds in one call, as the vector env's rewards need them; each world's numbers are
bit-identical to its own :func:`sensing_graph` (same loop, same summation order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation_env.sim.compiled import AVAILABLE, maybe_jit
from formation_env.sim.spatial import DENSE_PAIRS, pairs_within

__all__ = ["COMPILED_MAX_ROBOTS", "SensingGraph", "neighbor_sums_flat", "sensing_graph"]

#: Up to this many robots the compiled dense loop is used (when numba is installed).
COMPILED_MAX_ROBOTS = 96


@dataclass(frozen=True)
class SensingGraph:
    """Directed edges grouped by source robot (rows of ``positions``).

    Attributes:
        source: (E,) source row i, non-decreasing.
        target: (E,) target row j.
        distance: (E,) centre distance ``|p_i - p_j|``, m.
        error: (E,) ``e_ij``, m.
        bounds: (n + 1,) edges of robot i are ``bounds[i]:bounds[i + 1]``.
        squared_error: (n,) ``sum_j e_ij^2`` per source robot, m^2.
    """

    source: np.ndarray
    target: np.ndarray
    distance: np.ndarray
    error: np.ndarray
    bounds: np.ndarray
    squared_error: np.ndarray

    @property
    def neighbor_count(self) -> np.ndarray:
        """(n,) number of true neighbours of each robot."""
        return self.bounds[1:] - self.bounds[:-1]  # np.diff, without its per-call overhead


def _dense_graph_impl(positions, desired, mast, reach):  # pragma: no cover - compiled
    n = positions.shape[0]
    cap = n * (n - 1) if n > 1 else 1
    source = np.empty(cap, np.int64)
    target = np.empty(cap, np.int64)
    distance = np.empty(cap)
    error = np.empty(cap)
    bounds = np.zeros(n + 1, np.int64)
    squared = np.zeros(n)
    reach2 = reach * reach
    count = 0
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            dx = positions[j, 0] - positions[i, 0]
            dy = positions[j, 1] - positions[i, 1]
            d2 = dx * dx + dy * dy
            if d2 <= reach2:
                d = math.sqrt(d2)
                e = d - mast - desired[i]
                source[count] = i
                target[count] = j
                distance[count] = d
                error[count] = e
                squared[i] += e * e
                count += 1
        bounds[i + 1] = count
    return source[:count], target[:count], distance[:count], error[:count], bounds, squared


#: The compiled dense loop. Compiled callers (:func:`_neighbor_sums_impl`) name this one, which
#: nothing replaces; :func:`sensing_graph` dispatches through ``_dense_graph``, which tests may
#: set to None to take the fallback path. (numba freezes a global's value when it compiles a
#: caller: had the callers named ``_dense_graph``, a caller compiled, and cached, while a test
#: had it patched would keep the patch.)
_dense_graph_kernel = maybe_jit(_dense_graph_impl) if AVAILABLE else None
_dense_graph = _dense_graph_kernel


def _search_graph_impl(positions, desired, mast, reach, dense_pairs):  # pragma: no cover - compiled
    """The graph through the search of :func:`~formation_env.sim.spatial.pairs_within`.

    Every pair (:func:`_dense_graph_impl`) where that search compares every pair (at most
    ``dense_pairs`` pairs, or a grid of at most 25 cells); otherwise its grid: cells of side
    ``reach`` indexed from 1 from the lowest coordinate, each robot paired with the robots in
    its own and the eight surrounding cells, kept when ``d2 <= reach * reach``.
    """
    n = positions.shape[0]
    lox = positions[0, 0]
    loy = positions[0, 1]
    hix = lox
    hiy = loy
    for i in range(n):
        lox = min(lox, positions[i, 0])
        loy = min(loy, positions[i, 1])
        hix = max(hix, positions[i, 0])
        hiy = max(hiy, positions[i, 1])
    cell = reach
    span0 = np.int64(math.floor((hix - lox) / cell)) + 3
    span1 = np.int64(math.floor((hiy - loy) / cell)) + 3
    if n * n <= dense_pairs or span0 * span1 <= 25:
        return _dense_graph_kernel(positions, desired, mast, reach)
    cx = np.empty(n, np.int64)
    cy = np.empty(n, np.int64)
    starts = np.zeros(span0 * span1 + 1, np.int64)
    for i in range(n):
        cx[i] = np.int64(math.floor((positions[i, 0] - lox) / cell)) + 1
        cy[i] = np.int64(math.floor((positions[i, 1] - loy) / cell)) + 1
        starts[cx[i] * span1 + cy[i] + 1] += 1
    for c in range(span0 * span1):
        starts[c + 1] += starts[c]
    members = np.empty(n, np.int64)
    fill = starts[:-1].copy()
    for i in range(n):
        key = cx[i] * span1 + cy[i]
        members[fill[key]] = i
        fill[key] += 1
    cap = 0  # candidates of all robots: an upper bound of the edge count
    for i in range(n):
        for ox in range(-1, 2):
            key = (cx[i] + ox) * span1 + cy[i]
            cap += starts[key + 2] - starts[key - 1]
    reach2 = reach * reach
    source = np.empty(cap, np.int64)
    target = np.empty(cap, np.int64)
    distance = np.empty(cap)
    error = np.empty(cap)
    bounds = np.zeros(n + 1, np.int64)
    squared = np.zeros(n)
    count = 0
    for i in range(n):
        base = count
        for ox in range(-1, 2):
            for oy in range(-1, 2):
                key = (cx[i] + ox) * span1 + cy[i] + oy
                for slot in range(starts[key], starts[key + 1]):
                    j = members[slot]
                    if j == i:
                        continue
                    dx = positions[j, 0] - positions[i, 0]
                    dy = positions[j, 1] - positions[i, 1]
                    if dx * dx + dy * dy <= reach2:
                        # insertion into target[base:count], kept ascending
                        k = count
                        while k > base and target[k - 1] > j:
                            target[k] = target[k - 1]
                            k -= 1
                        target[k] = j
                        count += 1
        for k in range(base, count):
            j = target[k]
            dx = positions[j, 0] - positions[i, 0]
            dy = positions[j, 1] - positions[i, 1]
            d = math.sqrt(dx * dx + dy * dy)
            e = d - mast - desired[i]
            source[k] = i
            distance[k] = d
            error[k] = e
            squared[i] += e * e
        bounds[i + 1] = count
    return source[:count], target[:count], distance[:count], error[:count], bounds, squared


_search_graph = maybe_jit(_search_graph_impl) if AVAILABLE else None


def sensing_graph(
    positions: np.ndarray, desired: np.ndarray, mast_radius: float, neighbor_range: float
) -> SensingGraph:
    """The true sensing graph of robots at ``positions`` ((n, 2), m) wanting ``desired`` ((n,), m)."""
    positions = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
    desired = np.ascontiguousarray(desired, dtype=np.float64)
    n = len(positions)
    reach = neighbor_range + mast_radius
    if _dense_graph is not None and 0 < n <= COMPILED_MAX_ROBOTS:
        source, target, distance, error, bounds, squared = _dense_graph(
            positions, desired, float(mast_radius), float(reach)
        )
        return SensingGraph(source, target, distance, error, bounds, squared)
    if _search_graph is not None and n > 0:
        source, target, distance, error, bounds, squared = _search_graph(
            positions, desired, float(mast_radius), float(reach), DENSE_PAIRS
        )
        return SensingGraph(source, target, distance, error, bounds, squared)
    source, target, _, _, d2 = pairs_within(positions, positions, reach, np.arange(n))
    order = np.lexsort((target, source))  # the grid search groups by cell, not by robot
    source, target, d2 = source[order], target[order], d2[order]
    distance = np.sqrt(d2)
    error = distance - mast_radius - desired[source]
    return SensingGraph(
        source=source,
        target=target,
        distance=distance,
        error=error,
        bounds=np.searchsorted(source, np.arange(n + 1)),
        # float64 also with no edge (bincount of no weights counts in int64)
        squared_error=np.bincount(source, weights=error * error, minlength=n).astype(np.float64, copy=False),
    )


def _neighbor_sums_impl(positions, desired, starts, mast, reach, squared, count):  # pragma: no cover
    # The compiled dense graph of each world (rows starts[w]:starts[w + 1]), keeping its sums.
    for w in range(starts.shape[0] - 1):
        lo = starts[w]
        hi = starts[w + 1]
        if hi > lo:
            _, _, _, _, bounds, sums = _dense_graph_kernel(positions[lo:hi], desired[lo:hi], mast, reach)
            for k in range(hi - lo):
                squared[lo + k] = sums[k]
                count[lo + k] = bounds[k + 1] - bounds[k]


_neighbor_sums = maybe_jit(_neighbor_sums_impl) if AVAILABLE else None


def neighbor_sums_flat(
    positions: np.ndarray, desired: np.ndarray, starts: np.ndarray, mast_radius: float, neighbor_range: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per-robot ``sum_j e_ij^2`` (m^2) and neighbour counts of many worlds at once.

    Args:
        positions: (N, 2) robot centres of the worlds concatenated, m.
        desired: (N,) desired distances d_i, m.
        starts: (W + 1,) row offsets: world w is ``starts[w]:starts[w + 1]``.

    Returns:
        ``(squared, count)``, (N,) float64 and int64; each world's rows equal its own
        :func:`sensing_graph`'s ``squared_error`` and ``neighbor_count`` bit for bit (worlds
        of more than :data:`COMPILED_MAX_ROBOTS` robots, or no numba: computed by it).
    """
    sizes = np.diff(starts)
    total = int(starts[-1])
    squared = np.zeros(total)
    count = np.zeros(total, dtype=np.int64)
    if total == 0:
        return squared, count
    if _neighbor_sums is not None and int(sizes.max()) <= COMPILED_MAX_ROBOTS:
        _neighbor_sums(
            np.ascontiguousarray(positions, dtype=np.float64),
            np.ascontiguousarray(desired, dtype=np.float64),
            np.ascontiguousarray(starts, dtype=np.int64),
            float(mast_radius),
            float(neighbor_range + mast_radius),
            squared,
            count,
        )
        return squared, count
    for w in range(len(sizes)):
        lo, hi = int(starts[w]), int(starts[w + 1])
        if hi > lo:
            graph = sensing_graph(positions[lo:hi], desired[lo:hi], mast_radius, neighbor_range)
            squared[lo:hi] = graph.squared_error
            count[lo:hi] = graph.neighbor_count
    return squared, count
