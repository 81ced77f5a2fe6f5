"""The true sensing graph of a recording: edges, their errors, rigidity.

Pure numpy, ground truth only (positions from the recording). Units: m.

Definitions
-----------
True sensing graph (at one recorded row)
    Robots i != j, both present, are neighbors when the ideal LIDAR reading of j's mast from i,
    ``|p_i - p_j| - mast_radius``, is at most ``neighbor_range`` (the env's
    ``formation.neighbor_range``). The relation is symmetric; the graph has a directed edge
    (i, j) and (j, i) for each neighbor pair. The pairs are those of
    :func:`formation_env.sim.graph.sensing_graph`, the env's own graph.
Edge error
    ``e_ij = |p_i - p_j| - mast_radius - d_i`` (m): the error a perfect sensor shows robot i for
    neighbor j (thesis convention, ``d_i`` = robot i's desired reading). Positive = too far.
Counted edges
    Metrics of the formation count only edges whose two ends are both *controlled* at that row
    (under policy control). A robot under a scripted approach or exit is in the world but is
    meant to move independently (e.g. to leave), so its edges are excluded; pass
    ``include_scripted=True`` to count every present robot instead.
Max error series
    ``max_abs_error[t] = max |e_ij|`` over counted edges at row t; NaN when there are none.
Rigidity (:func:`rigidity`)
    Rank of the rigidity matrix of the undirected counted sensing graph (rows normalized to
    unit edge directions, so the rank tolerance is scale-free: singular values above
    ``rtol * max``) against ``required = max(2n - 3, 0)``; ``rigid = rank >= required``
    (an empty or one-robot formation is vacuously rigid).

Geometry (``mast_radius``, ``neighbor_range``) is read from ``rec.meta`` unless passed
explicitly (:func:`meta_float`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_env.analysis.recording import Recording
from formation_env.sim.graph import sensing_graph

__all__ = [
    "EdgeSeries",
    "edge_errors",
    "edge_series",
    "max_abs_error",
    "meta_float",
    "rigidity",
    "rigidity_matrix",
]


def meta_float(rec: Recording, key: str, override: float | None, required: bool = True) -> Any:
    """``override`` if given, else ``rec.meta[key]`` as a float; None if absent and not ``required``.

    Raises:
        ValueError: the key is absent, ``required`` is True and there is no ``override``.
    """
    if override is not None:
        return float(override)
    if key in rec.meta and rec.meta[key] is not None:
        return float(rec.meta[key])
    if required:
        raise ValueError(f"meta.{key}: missing from the recording; pass {key}= explicitly")
    return None


def edge_errors(
    positions: ArrayLike,
    desired: ArrayLike,
    mast_radius: float,
    neighbor_range: float,
    present: ArrayLike | None = None,
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
    """Directed edges of the true sensing graph at one instant and their errors.

    Args:
        positions: (N, 2) world-frame centres, m (NaN rows are absent).
        desired: (N,) desired readings d_i, m.
        mast_radius: mast radius, m.
        neighbor_range: longest reading that counts as a neighbor, m.
        present: (N,) bool mask of robots to consider; default: finite positions.

    Returns:
        ``(i, j, e)``: column indices (E,) sorted by i then j, and ``e_ij = |p_i - p_j| -
        mast_radius - d_i`` (E,) in m, for every ordered pair i != j of present robots with
        ``|p_i - p_j| - mast_radius <= neighbor_range``.
    """
    d = np.asarray(desired, dtype=np.float64)
    i, j, dist = _sensing_pairs(positions, mast_radius, neighbor_range, present)
    return i, j, dist - mast_radius - d[i]


def _sensing_pairs(
    positions: ArrayLike, mast_radius: float, neighbor_range: float, present: ArrayLike | None
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
    """Ordered neighbor pairs (i, j) and their centre distances (m); see :func:`edge_errors`.

    The pairs are those of :func:`formation_env.sim.graph.sensing_graph`, the graph behind the
    env's rewards and infos, so metrics and env agree on who neighbors whom by construction.
    The distances are ``numpy.hypot`` of the offsets, as the metrics have always computed
    them: they may differ from the graph's ``sqrt(dx^2 + dy^2)`` in the last bit, and
    recorded metrics stay bit for bit what they were.
    """
    p = np.asarray(positions, dtype=np.float64)
    mask = np.isfinite(p).all(axis=1)
    if present is not None:
        mask &= np.asarray(present, dtype=bool)
    idx = np.flatnonzero(mask)
    q = p[idx]
    graph = sensing_graph(q, np.zeros(idx.size), mast_radius, neighbor_range)
    order = np.lexsort((graph.target, graph.source))  # i then j (the graph groups by i only)
    a, b = graph.source[order], graph.target[order]
    return idx[a], idx[b], np.hypot(q[a, 0] - q[b, 0], q[a, 1] - q[b, 1])


@dataclass(frozen=True)
class EdgeSeries:
    """Directed true-sensing-graph edges of every row of a recording, stacked (E edges).

    ``row``, ``i``, ``j``: (E,) row and column indices; ``distance`` (E,) centre-to-centre m;
    ``error`` (E,) ``e_ij`` m; ``controlled`` (E,) both ends under policy control at that row.
    """

    n_rows: int
    row: NDArray[np.intp]
    i: NDArray[np.intp]
    j: NDArray[np.intp]
    distance: NDArray[np.float64]
    error: NDArray[np.float64]
    controlled: NDArray[np.bool_]

    def counted(self, include_scripted: bool = False) -> NDArray[np.bool_]:
        """(E,) mask of the edges formation metrics count (see the module docstring)."""
        return np.ones_like(self.controlled) if include_scripted else self.controlled

    def row_max_abs(self, mask: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
        """(T,) ``max |e|`` per row over the edges selected by ``mask`` (NaN where none)."""
        out = np.full(self.n_rows, np.nan)
        sel = slice(None) if mask is None else mask
        np.fmax.at(out, self.row[sel], np.abs(self.error[sel]))
        return out


def edge_series(
    rec: Recording, *, mast_radius: float | None = None, neighbor_range: float | None = None
) -> EdgeSeries:
    """Compute :class:`EdgeSeries` for every row of ``rec`` (geometry from ``rec.meta``)."""
    mast = meta_float(rec, "mast_radius", mast_radius)
    sensing_range = meta_float(rec, "neighbor_range", neighbor_range)
    present = rec.present
    parts: list[tuple[np.ndarray, ...]] = []
    for t in range(rec.n_steps):
        i, j, dist = _sensing_pairs(rec.positions[t], mast, sensing_range, present[t])
        ctrl = rec.controlled[t, i] & rec.controlled[t, j]
        e = dist - mast - rec.desired[i]
        parts.append((np.full(i.shape, t, dtype=np.intp), i, j, dist, e, ctrl))
    if parts:
        cols = [np.concatenate(c) for c in zip(*parts, strict=True)]
    else:
        cols = [np.empty(0, np.intp)] * 3 + [np.empty(0)] * 2 + [np.empty(0, bool)]
    return EdgeSeries(rec.n_steps, *cols)


def max_abs_error(
    rec: Recording,
    *,
    include_scripted: bool = False,
    mast_radius: float | None = None,
    neighbor_range: float | None = None,
    edges: EdgeSeries | None = None,
) -> NDArray[np.float64]:
    """(T,) ``max |e_ij|`` (m) per row over counted edges (both ends controlled); NaN if none."""
    es = (
        edges
        if edges is not None
        else edge_series(rec, mast_radius=mast_radius, neighbor_range=neighbor_range)
    )
    return es.row_max_abs(es.counted(include_scripted))


def rigidity_matrix(
    positions: ArrayLike, i: ArrayLike, j: ArrayLike, normalize: bool = False
) -> NDArray[np.float64]:
    """(M, 2N) rigidity matrix of the framework (positions (N, 2) m, undirected edges i-j).

    Row k has ``p_i - p_j`` in columns ``2i, 2i+1`` and ``p_j - p_i`` in ``2j, 2j+1``; with
    ``normalize`` each row is divided by the edge length (zero-length edges stay zero).
    """
    p = np.asarray(positions, dtype=np.float64)
    i = np.asarray(i, dtype=np.intp)
    j = np.asarray(j, dtype=np.intp)
    diff = p[i] - p[j]
    if normalize:
        length = np.hypot(diff[:, 0], diff[:, 1])
        diff = np.divide(diff, length[:, None], out=np.zeros_like(diff), where=length[:, None] > 0)
    m = np.arange(i.size)
    r = np.zeros((i.size, 2 * p.shape[0]))
    r[m, 2 * i], r[m, 2 * i + 1] = diff[:, 0], diff[:, 1]
    r[m, 2 * j], r[m, 2 * j + 1] = -diff[:, 0], -diff[:, 1]
    return r


def rigidity(
    positions: ArrayLike,
    mast_radius: float,
    neighbor_range: float,
    nodes: ArrayLike | None = None,
    rtol: float = 1e-6,
) -> dict[str, Any]:
    """Infinitesimal rigidity of the true sensing graph over ``nodes`` at one instant.

    Args:
        positions: (N, 2) world-frame centres, m.
        mast_radius, neighbor_range: sensing-graph geometry, m (see :func:`edge_errors`).
        nodes: (N,) bool mask of the robots in the formation; default: finite positions.
        rtol: singular values above ``rtol * max singular value`` count towards the rank of
            the row-normalized rigidity matrix.

    Returns:
        dict: ``{"rank": r, "required": max(2n - 3, 0), "rigid": r >= required, "n": n, "edges": m}``
        with m the number of undirected edges.
    """
    p = np.asarray(positions, dtype=np.float64)
    mask = np.isfinite(p).all(axis=1)
    if nodes is not None:
        mask &= np.asarray(nodes, dtype=bool)
    q = p[mask]
    n = q.shape[0]
    i, j, _ = _sensing_pairs(q, mast_radius, neighbor_range, None)
    keep = i < j
    i, j = i[keep], j[keep]
    rank = 0
    if i.size:
        r = rigidity_matrix(q, i, j, normalize=True)
        s = np.linalg.svd(r, compute_uv=False)
        rank = int(np.linalg.matrix_rank(r, tol=rtol * s.max())) if s.max() > 0 else 0
    required = max(2 * n - 3, 0)
    return {
        "rank": rank,
        "required": required,
        "rigid": rank >= required,
        "n": n,
        "edges": int(i.size),
    }
