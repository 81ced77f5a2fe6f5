"""Fixed-radius neighbour search between two point sets, vectorised with a uniform grid.

Used by the LIDAR (which robot can see which circle) and by the environment (the true sensing
graph). Cells have the side of the largest reach; each query point is paired with the points
in its own and the eight surrounding cells, found for all query points at once by sorting cell
keys, so the cost grows with the number of candidate pairs, not with ``N x M``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Pairs", "pairs_within"]

#: Below this many query x target pairs, one dense block is cheaper than the grid.
DENSE_PAIRS = 250_000

_NEIGHBOR_OFFSETS = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)], dtype=np.int64)

Pairs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _empty() -> Pairs:
    return (np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0), np.zeros(0), np.zeros(0))


def _filter(queries, targets, qi, ti, reach, owner) -> Pairs:
    dx = targets[ti, 0] - queries[qi, 0]
    dy = targets[ti, 1] - queries[qi, 1]
    d2 = dx * dx + dy * dy
    keep = d2 <= reach[ti] ** 2
    if owner is not None:
        keep &= owner[ti] != qi
    return qi[keep], ti[keep], dx[keep], dy[keep], d2[keep]


def _dense(queries, targets, reach, owner) -> Pairs:
    dx = targets[None, :, 0] - queries[:, None, 0]
    dy = targets[None, :, 1] - queries[:, None, 1]
    d2 = dx * dx + dy * dy
    keep = d2 <= (reach * reach if np.ndim(reach) == 0 else (reach * reach)[None, :])
    if owner is not None:
        keep &= owner[None, :] != np.arange(len(queries))[:, None]
    qi, ti = np.nonzero(keep)
    return qi, ti, dx[qi, ti], dy[qi, ti], d2[qi, ti]


def pairs_within(
    queries: np.ndarray,
    targets: np.ndarray,
    reach: float | np.ndarray,
    owner: np.ndarray | None = None,
) -> Pairs:
    """Every (query, target) pair with ``|target - query| <= reach[target]``.

    Args:
        queries: (N, 2) query points, m.
        targets: (M, 2) target points, m.
        reach: scalar or (M,) per-target search radius, m.
        owner: optional (M,) query index each target belongs to; pairs of a query with its
            own targets are dropped (-1 owns nothing).

    Returns:
        ``(query_idx, target_idx, dx, dy, dist2)``, with ``dx, dy = target - query`` (m) and
        ``dist2`` their squared length (m^2); ``query_idx`` is non-decreasing (pairs are
        grouped by query).
    """
    queries = np.asarray(queries, dtype=np.float64).reshape(-1, 2)
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 2)
    n, m = len(queries), len(targets)
    if n == 0 or m == 0:
        return _empty()
    if n * m <= DENSE_PAIRS:
        return _dense(
            queries, targets, reach if np.ndim(reach) == 0 else np.asarray(reach, np.float64), owner
        )
    reach = np.broadcast_to(np.asarray(reach, dtype=np.float64), (m,))
    cell = float(reach.max())
    lo = np.minimum(queries.min(axis=0), targets.min(axis=0))
    span = np.floor((np.maximum(queries.max(axis=0), targets.max(axis=0)) - lo) / cell).astype(np.int64) + 3
    if span[0] * span[1] <= 25:
        return _dense(queries, targets, reach, owner)
    # Cells indexed from 1 so that every neighbour of an occupied cell has a valid key.
    tc = np.floor((targets - lo) / cell).astype(np.int64) + 1
    qc = np.floor((queries - lo) / cell).astype(np.int64) + 1
    tkey = tc[:, 0] * span[1] + tc[:, 1]
    order = np.argsort(tkey, kind="stable")
    sorted_keys = tkey[order]
    ncell = qc[:, None, :] + _NEIGHBOR_OFFSETS[None, :, :]  # (N, 9, 2)
    qkey = (ncell[..., 0] * span[1] + ncell[..., 1]).ravel()
    start = np.searchsorted(sorted_keys, qkey, side="left")
    count = np.searchsorted(sorted_keys, qkey, side="right") - start
    total = int(count.sum())
    if total == 0:
        return _empty()
    rep = np.repeat(np.arange(len(qkey)), count)
    ends = np.cumsum(count)
    within = np.arange(total) - (ends - count)[rep]
    ti = order[start[rep] + within]
    qi = rep // len(_NEIGHBOR_OFFSETS)
    return _filter(queries, targets, qi, ti, reach, owner)
