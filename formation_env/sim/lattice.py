"""Triangular-lattice geometry: compact formation patches and free boundary slots.

The thesis grows formations as a triangular lattice (Section 5, Fig. 5): every robot that joins
is placed next to two robots that are already neighbours of each other (a Henneberg vertex
addition), so the formation graph stays rigid and each robot has at most 6 neighbours.

- :func:`triangular_lattice` gives the ``n`` lattice points nearest the origin (a compact patch:
  7 points make a hexagon with its centre), used by ``agents: {lattice: ...}`` in the scenario
  config.
- :func:`free_boundary_slots` gives the empty lattice slots on the boundary of a formation where
  a new robot can be inserted, used by random join events.

Lattice orientation: with ``rotation`` ``r`` (rad), nearest-neighbour bearings are
``r + k * 60 deg``. The thesis kept neighbours away from the LIDAR reference point straight
behind (bearing ``pi``), where one robot shows up as two clusters; a rotation of 15 deg puts the
closest neighbour bearings at 165 and 195 deg (second neighbours at ``r + 30 + k * 60`` deg, also
15 deg away), so no robot of a compact patch sits within +-10 deg of straight behind another.

All coordinates are world-frame metres, angles radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["free_boundary_slots", "triangular_lattice"]

_SQRT3_2 = math.sqrt(3.0) / 2.0


def triangular_lattice(
    n: int,
    spacing: float,
    rotation: float = 0.0,
    origin: Sequence[float] = (0.0, 0.0),
) -> np.ndarray:
    """The ``n`` points of a triangular lattice nearest to ``origin``.

    Args:
        n: number of points (>= 0).
        spacing: nearest-neighbour (centre) distance, m (> 0).
        rotation: lattice orientation, rad: the first basis vector points at this bearing.
        origin: world position of the first point (the patch centre), m.

    Returns:
        ``float64`` array of shape ``(n, 2)``, world frame, m. Points are ordered by distance
        from ``origin``, ties broken by the counter-clockwise angle from the first basis vector
        in ``[0, 2 pi)``, so the order is the same for every ``rotation`` and the patch is
        compact: ``n = 7`` gives the centre followed by a hexagon, ``n = 3`` a triangle,
        ``n = 4`` a rhombus of two triangles.

    >>> points = triangular_lattice(7, spacing=0.85)
    >>> points.shape
    (7, 2)
    >>> np.round(np.hypot(points[:, 0], points[:, 1]), 3)          # centre, then a hexagon
    array([0.  , 0.85, 0.85, 0.85, 0.85, 0.85, 0.85])
    >>> np.round(triangular_lattice(3, spacing=0.85), 3)             # a triangle
    array([[0.   , 0.   ],
           [0.85 , 0.   ],
           [0.425, 0.736]])
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    if not spacing > 0:
        raise ValueError(f"spacing must be > 0, got {spacing}")
    if n == 0:
        return np.zeros((0, 2))
    # Enough rings to hold n points: ring k holds 6k points, so 1 + 3k(k+1) >= n.
    rings = 0
    while 1 + 3 * rings * (rings + 1) < n:
        rings += 1
    rings += 1  # a margin ring, so every point at radius <= rings is enumerated
    ij = np.array(
        [(i, j) for i in range(-2 * rings, 2 * rings + 1) for j in range(-2 * rings, 2 * rings + 1)],
        dtype=float,
    )
    unit = np.stack([ij[:, 0] + 0.5 * ij[:, 1], _SQRT3_2 * ij[:, 1]], axis=1)
    radius = np.hypot(unit[:, 0], unit[:, 1])
    angle = np.mod(np.arctan2(unit[:, 1], unit[:, 0]), 2.0 * math.pi)
    # Round so that equal radii/angles computed along different paths compare equal.
    radius_key = np.round(radius, 9)
    angle_key = np.round(angle, 9) % np.round(2.0 * math.pi, 9)
    order = np.lexsort((angle_key, radius_key))[:n]
    c, s = math.cos(rotation), math.sin(rotation)
    rot = np.array([[c, -s], [s, c]])
    points = (unit[order] * spacing) @ rot.T
    return points + np.asarray(origin, dtype=float)


def free_boundary_slots(
    positions: np.ndarray | Sequence[Sequence[float]],
    spacing: float,
    tol: float | None = None,
) -> list[tuple[np.ndarray, tuple[int, int]]]:
    """Empty lattice slots next to two mutually adjacent robots (Henneberg insertion points).

    Two robots ``i < j`` are adjacent when their centre distance is within ``tol`` of
    ``spacing``. Each adjacent pair has two apex slots (the third vertices of the equilateral
    triangles on the pair's edge, side ``spacing``); a slot is free when no robot centre is
    closer to it than ``spacing - tol``. A slot reachable from several pairs (a notch in the
    boundary) is returned once, with the first such pair.

    Args:
        positions: robot centres, shape ``(n, 2)``, world frame, m.
        spacing: lattice (centre) distance, m; for a settled formation ``d + mast_radius``.
        tol: distance tolerance, m; ``None`` means ``0.15 * spacing``.

    Returns:
        ``[(slot_xy, (i, j)), ...]`` with ``slot_xy`` a ``(2,)`` float array (m) and ``i < j``
        the indices of the two robots in ``positions`` the slot is adjacent to, ordered by pair
        then by side (left of ``i -> j`` first). Deterministic for given inputs.
    """
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    if not spacing > 0:
        raise ValueError(f"spacing must be > 0, got {spacing}")
    tol = 0.15 * spacing if tol is None else float(tol)
    if tol < 0:
        raise ValueError(f"tol must be >= 0, got {tol}")
    n = len(p)
    if n < 2:
        return []
    diff = p[None, :, :] - p[:, None, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    slots: list[tuple[np.ndarray, tuple[int, int]]] = []
    for i in range(n):
        for j in range(i + 1, n):
            if abs(dist[i, j] - spacing) > tol:
                continue
            edge = (p[j] - p[i]) / dist[i, j]
            normal = np.array([-edge[1], edge[0]])
            mid = 0.5 * (p[i] + p[j])
            for side in (1.0, -1.0):
                slot = mid + side * _SQRT3_2 * spacing * normal
                if np.min(np.hypot(*(p - slot).T)) < spacing - tol:
                    continue  # occupied (or too close to a robot)
                if any(np.hypot(*(slot - other)) < tol for other, _ in slots):
                    continue  # already found from another pair
                slots.append((slot, (i, j)))
    return slots
