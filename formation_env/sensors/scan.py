"""Reading a scan: where each ray points, which hits form one object, where the objects are.

Shared by the scripted robots of :mod:`formation_env.scenario.events` and by the thesis
perception (``baselines.thesis.perception``), so both split a scan the same way.

Convention (the one :mod:`formation_env.sensors.lidar` casts): a scan has ``G`` samples; ray
``i`` points at bearing ``-pi + i * 2 pi / G`` (rad) in the robot frame, counter-clockwise from
straight back; a ray without a return reads ``no_return``.

Clusters. The hit ray indices, ascending, are split wherever two consecutive ones differ by
more than ``gap`` rays (the thesis's Algorithm 3, ``gap = 10`` at 360 rays; :func:`cluster_gap`
scales it to other ray counts). Rays wrap around, so an object straight behind the robot shows
up as a last cluster ending near ``G - 1`` and a first one starting near 0;
:func:`hit_clusters` merges those two when the gap across ``G - 1 -> 0`` is at most ``gap``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "THESIS_GAP",
    "away_from_seen",
    "cluster_gap",
    "cluster_starts",
    "count_objects",
    "hit_clusters",
    "merge_across_zero",
    "object_offsets",
    "ray_bearings",
    "split_clusters",
]

#: The thesis's cluster gap, in rays, at 360 rays per revolution (10 deg).
THESIS_GAP = 10


def ray_bearings(rays: int) -> np.ndarray:
    """Bearing of every ray in the robot frame, rad, float64, shape ``(rays,)``.

    Computed as ``-pi + i * (2 pi / rays)``: the directions the simulated LIDAR casts
    (:func:`formation_env.sensors.lidar.cast`, and the compiled kernel ray by ray), so a
    reading ``r`` of ray ``i`` is the hit at ``r * (cos, sin)(bearing_i)`` exactly as cast.
    The thesis perception converts indices with its own order of operations
    (``baselines.thesis.perception.thesis_index_bearing``), which differs from this in the
    last bits (up to 8.9e-16 rad).
    """
    return -math.pi + np.arange(rays, dtype=np.float64) * (2.0 * math.pi / rays)


def cluster_gap(rays: int) -> int:
    """The thesis's gap of :data:`THESIS_GAP` rays at 360 rays, scaled to ``rays`` (at least 1)."""
    return max(1, round(THESIS_GAP * rays / 360))


def cluster_starts(indices: np.ndarray, gap: int) -> np.ndarray:
    """Positions in ``indices`` where a cluster starts (the first is 0), int, shape ``(k,)``.

    Args:
        indices: ascending hit ray indices, shape ``(n,)``, ``n >= 1``.
        gap: a new cluster starts where consecutive indices differ by more than this (rays).
    """
    return np.concatenate([[0], np.flatnonzero(np.diff(indices) > gap) + 1])


def split_clusters(indices: np.ndarray, gap: int) -> list[np.ndarray]:
    """Ascending hit ray indices split into clusters (no wrap-around); see :func:`cluster_starts`."""
    if indices.size == 0:
        return []
    return np.split(indices, cluster_starts(indices, gap)[1:])


def merge_across_zero(clusters: list[np.ndarray], rays: int, gap: int) -> list[np.ndarray]:
    """Join the last and the first cluster when the gap across ``rays - 1 -> 0`` is at most ``gap``.

    The joined cluster comes first, its indices before 0 unwrapped to ``i - rays`` (negative),
    so that every cluster stays ascending; take ``% rays`` for ray indices. Other clusters and
    their order are unchanged.
    """
    if len(clusters) >= 2 and clusters[0][0] + rays - clusters[-1][-1] <= gap:
        return [np.concatenate([clusters[-1] - rays, clusters[0]]), *clusters[1:-1]]
    return clusters


def hit_clusters(hit: np.ndarray, gap: int) -> list[np.ndarray]:
    """Clusters of the rays where ``hit`` (bool, shape ``(G,)``) is set, merged across index 0.

    Returns ascending int index arrays in scan order; a cluster straddling index 0 is first and
    starts with negative (unwrapped) indices, see :func:`merge_across_zero`.
    """
    return merge_across_zero(split_clusters(np.flatnonzero(hit), gap), len(hit), gap)


def count_objects(scan: np.ndarray, max_range: float, no_return: float = 0.0) -> int:
    """How many separate objects ``scan`` (m, shape ``(G,)``) shows within ``max_range`` (m).

    Objects are the :func:`hit_clusters` of the returns, with the :func:`cluster_gap` of ``G``.
    """
    hit = (scan != no_return) & (scan <= max_range)
    return len(hit_clusters(hit, cluster_gap(len(scan))))


def object_offsets(scan: np.ndarray, heading: float, no_return: float = 0.0) -> np.ndarray:
    """One point per object ``scan`` (m, shape ``(G,)``) shows: the mean of its hit points.

    Args:
        scan: readings of one robot, m.
        heading: the robot's heading, rad (robot frame -> world frame).
        no_return: reading of a ray without a return.

    Returns:
        World-frame offsets from the robot centre, m, shape ``(k, 2)``, one row per
        :func:`hit_clusters` cluster (gap :func:`cluster_gap`), in scan order.
    """
    rays = len(scan)
    clusters = hit_clusters(scan != no_return, cluster_gap(rays))
    if not clusters:
        return np.zeros((0, 2))
    angles = ray_bearings(rays) + heading
    points = np.stack([scan * np.cos(angles), scan * np.sin(angles)], axis=1)
    return np.array([points[k % rays].mean(axis=0) for k in clusters])


def away_from_seen(
    scan: np.ndarray | None, heading: float, previous: np.ndarray, no_return: float = 0.0
) -> np.ndarray:
    """Unit direction pointing away from the centroid of the objects ``scan`` shows: how a
    scripted exit drives (the ``exit`` event; ``baselines.scripted.ScriptedExitPolicy``).

    Args:
        scan: readings of one robot, m (None: nothing was scanned).
        heading: rad; the result is in the frame ``heading`` rotates into (pass the robot's
            heading for the world frame, 0 for its own frame).
        previous: the last direction, ``(2,)``, kept when nothing is seen.
        no_return: reading of a ray without a return.

    Returns:
        ``(2,)`` unit vector, or zeros when nothing is seen and ``previous`` is zero.
    """
    seen = object_offsets(scan, heading, no_return) if scan is not None else np.zeros((0, 2))
    direction = -seen.mean(axis=0) if len(seen) else np.asarray(previous, dtype=float)
    norm = float(np.linalg.norm(direction))
    return direction / norm if norm > 1e-12 else np.zeros(2)
