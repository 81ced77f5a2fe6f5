"""Scan -> neighbors: the thesis's data-processing node (Algorithms 1-6), faithful and robust.

A scan is a ``float32`` array of shape ``(G,)`` (``G`` rays, default 360). Ray ``i`` points at
bearing ``theta_i = -pi + i * 2 pi / G`` (rad) in the robot frame, counter-clockwise from
straight back; a ray that hits nothing reads ``no_return`` (0 m). Robots share one heading, so
the robot frame is parallel to the world frame. See ``docs/thesis.md`` ("Perception").

Modes
-----
``mode="thesis"`` (Algorithms 1-6 of Section 5.2.1, as ``docs/thesis.md`` states them):

1. keep readings ``r`` with ``min_range <= r <= max_range`` (0.25 m and 1.2 m, both ends kept);
2. take the indices of the kept readings in ascending order;
3. split them into clusters wherever two consecutive kept indices differ by more than ``gap``
   (10); each cluster is one neighbor, in scan order from index 0;
4. bearing index = ``round(mean(cluster indices))`` with **round-half-to-even** (``numpy.round``,
   as the thesis code ``int(np.round(...))``), distance = the minimum reading in the cluster;
5. ``x = cos(theta) * distance``, ``y = sin(theta) * distance`` with ``theta`` the bearing of
   that index.

It ignores the mast radius (``distance`` is to the mast's surface), and a robot straddling
index 0 (straight behind) becomes two neighbors, as in the thesis. Every cluster counts, even a
single ray (``min_cluster_size=1``).

``mode="robust"`` keeps steps 1-3 and then:

* merges the first and the last cluster when the gap across ``G-1 -> 0`` is at most ``gap``
  (a robot straight behind is one neighbor); neighbors are then ordered by bearing index;
* drops clusters with fewer than ``min_cluster_size`` rays (default 2): an isolated one-ray
  return is a noise spike. A real mast (radius 0.05 m) within range spans 4-19 rays at
  1 deg (4.6 deg at 1.2 m, 19 deg at 0.25 m); it shows fewer than 2 rays in range only when
  its closest reading lies within about 2 mm of ``max_range``, so only a mast grazing the
  range limit is lost;
* fits a circle of the known ``mast_radius`` R to the cluster's hit points (Gauss-Newton on
  ``|p_i - c| - R``, started from the midpoint of the angular extent and the median of the
  per-hit centre distances ``D_i = r_i cos(delta_i) + sqrt(R^2 - r_i^2 sin^2(delta_i))``;
  hits farther than ``outlier_tol`` from that initial circle are left out); the bearing is that
  of the fitted centre ``c`` and the distance is ``|c| - R``: the reading a perfect central ray
  would see, so it is directly comparable with the thesis's distance. If the fit fails a
  sanity check (centre bearing outside the cluster's angular extent widened by one ray, or
  distance outside ``[min reading - outlier_tol, max reading]``), as for a cluster that is not
  a mast, the cluster is reported with the midpoint bearing and the minimum reading.

Measured accuracy on noiseless scans (``tests/test_perception.py::test_robust_accuracy_beats_
thesis_by_four``; 400 masts of radius 0.05 m at uniform random bearing away from index 0,
centre distance uniform in 0.5-1.15 m, 360 rays, exact closed-form ray-circle intersection
stored as float32; error = reported - truth, truth distance = centre distance - R):

=========  ==============================  ==============================
mode       distance error, mean / max abs  bearing error, mean / max abs
=========  ==============================  ==============================
thesis     0.182 mm / 0.910 mm             0.313 deg / 0.929 deg
robust     6.2e-6 mm / 4.4e-5 mm           5.0e-7 deg / 2.2e-6 deg
=========  ==============================  ==============================

The thesis's errors come from the closest ray missing the mast's centre by up to half a ray
and from rounding the bearing index (up to one ray in all); the robust fit is exact up to the
float32 rounding of the scan. With Gaussian range noise (sigma 5 mm, masts at 0.6-1.0 m) the
thesis's minimum reading is biased short by about 0.6 sigma (mean abs error 3.7 mm) while the
fit is nearly unbiased (mean abs error 1.6 mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from formation_env.sensors.scan import THESIS_GAP, cluster_starts, hit_clusters
from formation_env.sim.specs import LidarSpec

__all__ = ["Neighbors", "Perception", "PerceptionMode", "perceive", "thesis_index_bearing"]

PerceptionMode = Literal["thesis", "robust"]


def thesis_index_bearing(index: np.ndarray | float, rays: int) -> np.ndarray:
    """Bearing (rad, robot frame) of a ray index, computed in the thesis code's order.

    ``index`` may be fractional or unwrapped (negative, or ``>= rays``). The value is
    ``(index - rays / 2) * 2 * pi / rays`` evaluated left to right, the thesis's
    ``(index - 180) * 2 pi / 360``, so the signs of ``cos`` and ``sin`` at the axis rays match
    the thesis code bit for bit (Algorithm 8 branches on them). The simulated sensor casts
    ray ``i`` at :func:`formation_env.sensors.scan.ray_bearings` (``-pi + i * (2 pi / rays)``),
    the same angle up to rounding: the two differ by up to 8.9e-16 rad on about 60 % of the
    indices at 360 rays. Perception keeps this order on purpose: computing it the sensor's way
    changes the controller's commands in the last bits, and the reproduced metrics with them.
    """
    return (np.asarray(index, dtype=np.float64) - rays / 2) * 2 * math.pi / rays  # thesis order


@dataclass(frozen=True)
class Neighbors:
    """Neighbors perceived in one scan, in scan order (ascending bearing index).

    All arrays have shape ``(n,)``. ``distance`` (m) is the reading a central ray would give
    (the distance to the mast's surface), ``bearing`` (rad, in ``[-pi, pi)``) is in the robot
    frame, ``x = distance * cos(bearing)``, ``y = distance * sin(bearing)`` (m) and ``indices``
    is the ray index of the bearing (int). ``clusters`` holds, per neighbor, the ray indices of
    its kept readings (in robust mode a cluster straddling index 0 lists ``G-1`` before ``0``).
    """

    distance: np.ndarray
    bearing: np.ndarray
    x: np.ndarray
    y: np.ndarray
    indices: np.ndarray
    clusters: tuple[np.ndarray, ...] = field(default=())

    def __len__(self) -> int:
        return int(self.distance.shape[0])

    @property
    def unit(self) -> np.ndarray:
        """Unit vectors ``(x, y) / distance`` towards each neighbor, shape ``(n, 2)``."""
        if len(self) == 0:
            return np.zeros((0, 2))
        return np.stack([self.x, self.y], axis=1) / self.distance[:, None]

    @classmethod
    def empty(cls) -> Neighbors:
        """No neighbor."""
        z = np.zeros(0)
        return cls(z, z.copy(), z.copy(), z.copy(), np.zeros(0, dtype=np.int64), ())

    @classmethod
    def from_polar(
        cls,
        distance: np.ndarray,
        bearing: np.ndarray,
        indices: np.ndarray,
        clusters: tuple[np.ndarray, ...] = (),
    ) -> Neighbors:
        """Build from distances (m) and bearings (rad); ``x``, ``y`` are derived."""
        distance = np.asarray(distance, dtype=np.float64)
        bearing = np.asarray(bearing, dtype=np.float64)
        return cls(
            distance=distance,
            bearing=bearing,
            x=np.cos(bearing) * distance,
            y=np.sin(bearing) * distance,
            indices=np.asarray(indices, dtype=np.int64),
            clusters=tuple(clusters),
        )


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)``, rad."""
    return np.remainder(angle + math.pi, 2.0 * math.pi) - math.pi


def _gauss_newton(
    px: np.ndarray, py: np.ndarray, w: np.ndarray, c: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Batched least-squares centres of circles of known radius through weighted points.

    ``px``, ``py``, ``w`` have shape ``(m, L)`` (``w`` is 1 for a used hit, 0 for padding or an
    outlier), ``c`` has shape ``(m, 2)``. Minimises ``sum w (|p - c| - radius)^2`` per row.
    Returns the centres ``(m, 2)`` and a success mask ``(m,)``.
    """
    cx, cy = c[:, 0].copy(), c[:, 1].copy()
    ok = np.ones(c.shape[0], dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(_GN_ITERATIONS):
            dx, dy = px - cx[:, None], py - cy[:, None]
            rho = np.hypot(dx, dy)
            scale = w / rho
            jx, jy = dx * scale, dy * scale  # minus the Jacobian of |p - c| w.r.t. c
            f = rho - radius
            a = np.einsum("ij,ij->i", jx, jx)
            b = np.einsum("ij,ij->i", jx, jy)
            d = np.einsum("ij,ij->i", jy, jy)
            gx = np.einsum("ij,ij->i", jx, f)
            gy = np.einsum("ij,ij->i", jy, f)
            det = a * d - b * b
            ok &= det > 1e-12 * a * d
            sx = np.where(ok, (d * gx - b * gy) / det, 0.0)
            sy = np.where(ok, (a * gy - b * gx) / det, 0.0)
            cx += sx
            cy += sy
            if np.abs(sx).max() < 1e-10 and np.abs(sy).max() < 1e-10:  # m
                break
    out = np.stack([cx, cy], axis=1)
    ok &= np.isfinite(out).all(axis=1)
    return out, ok


_GN_ITERATIONS = 12


def _fit_masts(
    clusters: list[np.ndarray], ranges: np.ndarray, radius: float, outlier_tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Robust (distance - radius, bearing) of each mast from its hits, shapes ``(m,)``.

    ``clusters`` hold ascending, unwrapped ray indices (a cluster straddling index 0 starts
    with negative indices).
    """
    rays = ranges.shape[0]
    m = len(clusters)
    length = max(k.size for k in clusters)
    idx = np.zeros((m, length), dtype=np.int64)
    valid = np.zeros((m, length), dtype=bool)
    first = np.empty(m)
    last = np.empty(m)
    for j, k in enumerate(clusters):
        idx[j, : k.size] = k
        idx[j, k.size :] = k[-1]
        valid[j, : k.size] = True
        first[j], last[j] = k[0], k[-1]
    theta = thesis_index_bearing(idx, rays)
    r = ranges[idx % rays]
    phi0 = thesis_index_bearing(0.5 * (first + last), rays)
    delta = theta - phi0[:, None]
    s = r * np.sin(delta)
    centre_d = r * np.cos(delta) + np.sqrt(np.clip(radius * radius - s * s, 0.0, None))
    count = valid.sum(1)
    ordered = np.sort(np.where(valid, centre_d, np.inf), axis=1)
    rows = np.arange(m)
    d0 = 0.5 * (ordered[rows, (count - 1) // 2] + ordered[rows, count // 2])  # median
    c0 = d0[:, None] * np.stack([np.cos(phi0), np.sin(phi0)], axis=1)

    px, py = r * np.cos(theta), r * np.sin(theta)

    # Hits farther than outlier_tol from the initial circle are spikes, not mast.
    residual = np.abs(np.hypot(px - c0[:, :1], py - c0[:, 1:]) - radius)
    inlier = valid & (residual <= outlier_tol)
    c, ok = _gauss_newton(px, py, inlier.astype(float), c0, radius)
    ok &= inlier.sum(1) >= 2

    distance = np.hypot(c[:, 0], c[:, 1]) - radius
    phi = phi0 + np.remainder(np.arctan2(c[:, 1], c[:, 0]) - phi0 + math.pi, 2 * math.pi) - math.pi
    lo = thesis_index_bearing(first - 1, rays)
    hi = thesis_index_bearing(last + 1, rays)
    r_min = np.where(valid, r, np.inf).min(1)
    r_max = np.where(valid, r, -np.inf).max(1)
    accept = ok & (phi >= lo) & (phi <= hi) & np.isfinite(distance)
    accept &= (distance >= r_min - outlier_tol) & (distance <= r_max) & (distance > 0.0)
    distance = np.where(accept, distance, r_min)
    phi = np.where(accept, phi, phi0)
    return distance, _wrap(phi)


def perceive(
    scan: np.ndarray,
    mode: PerceptionMode = "thesis",
    *,
    min_range: float = 0.25,
    max_range: float = 1.2,
    gap: int = THESIS_GAP,
    mast_radius: float = 0.05,
    min_cluster_size: int | None = None,
    outlier_tol: float = 0.05,
    no_return: float = 0.0,
) -> Neighbors:
    """Detect neighbors in one scan (see the module docstring for both modes).

    Args:
        scan: readings, m, shape ``(G,)``; ray ``i`` at bearing ``-pi + i * 2 pi / G``. The
            range limits are compared at the scan's floating precision (float32 for env
            observations), so a reading of exactly ``max_range`` is kept.
        mode: ``"thesis"`` (Algorithms 1-6) or ``"robust"``.
        min_range, max_range: kept readings satisfy ``min_range <= r <= max_range``, m.
        gap: a new cluster starts where consecutive kept indices differ by more than this.
        mast_radius: radius of the other robots' LIDAR masts, m (robust mode only).
        min_cluster_size: clusters with fewer rays are dropped; default 1 (thesis), 2 (robust).
        outlier_tol: robust fit drops hits farther than this from the fitted circle, m.
        no_return: value of a ray without a return; never kept.

    Returns:
        The neighbors in scan order.
    """
    if mode not in ("thesis", "robust"):
        raise ValueError(f"unknown perception mode {mode!r}; expected 'thesis' or 'robust'")
    raw = np.asarray(scan).reshape(-1)
    if not np.issubdtype(raw.dtype, np.floating):
        raw = raw.astype(np.float64)
    ranges = raw.astype(np.float64)
    rays = ranges.shape[0]
    if rays == 0:
        return Neighbors.empty()
    increment = 2.0 * math.pi / rays
    # Limits are compared at the scan's precision (a float32 reading of 1.2 is kept).
    lo, hi, none = (raw.dtype.type(v) for v in (min_range, max_range, no_return))
    keep = (raw >= lo) & (raw <= hi) & (raw != none)
    kept = np.flatnonzero(keep)
    if kept.size == 0:
        return Neighbors.empty()
    if min_cluster_size is None:
        min_cluster_size = 1 if mode == "thesis" else 2

    if mode == "thesis":
        starts = cluster_starts(kept, gap)  # Algorithm 3
        sizes = np.diff(np.append(starts, kept.size))
        mean = np.add.reduceat(kept, starts) / sizes
        idx = np.round(mean).astype(np.int64)  # round half to even, as numpy.round
        dist = np.minimum.reduceat(ranges[kept], starts)
        clusters = tuple(np.split(kept, starts[1:]))
        big = sizes >= min_cluster_size
        if not big.all():
            idx, dist = idx[big], dist[big]
            clusters = tuple(k for k, b in zip(clusters, big, strict=True) if b)
        return Neighbors.from_polar(dist, thesis_index_bearing(idx, rays), idx, clusters)

    # Robust: a cluster straddling index 0 is merged (its unwrapped indices start negative).
    clusters = [k for k in hit_clusters(keep, gap) if k.size >= min_cluster_size]
    if not clusters:
        return Neighbors.empty()
    distance, bearing = _fit_masts(clusters, ranges, mast_radius, outlier_tol)
    index = np.rint((bearing + math.pi) / increment).astype(np.int64) % rays
    order = np.argsort(index, kind="stable")
    return Neighbors.from_polar(
        distance[order], bearing[order], index[order], tuple(clusters[j] % rays for j in order)
    )


@dataclass(frozen=True)
class Perception:
    """A configured :func:`perceive`: call it on a scan to get :class:`Neighbors`.

    Fields are the keyword arguments of :func:`perceive` (units there).
    """

    mode: PerceptionMode = "thesis"
    min_range: float = 0.25
    max_range: float = 1.2
    gap: int = THESIS_GAP
    mast_radius: float = 0.05
    min_cluster_size: int | None = None
    outlier_tol: float = 0.05
    no_return: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in ("thesis", "robust"):
            raise ValueError(f"unknown perception mode {self.mode!r}; expected 'thesis' or 'robust'")
        if not 0.0 <= self.min_range < self.max_range:
            raise ValueError(f"need 0 <= min_range < max_range, got {self.min_range}, {self.max_range}")
        if self.gap < 0:
            raise ValueError(f"gap must be >= 0, got {self.gap}")

    @classmethod
    def from_spec(cls, spec: LidarSpec, **kw: object) -> Perception:
        """Perception for a sensor: takes ``no_return`` from the spec; ``kw`` as the fields."""
        kw.setdefault("no_return", spec.no_return)
        return cls(**kw)  # type: ignore[arg-type]

    def __call__(self, scan: np.ndarray) -> Neighbors:
        """Neighbors in ``scan`` (shape ``(G,)``, m)."""
        return perceive(
            scan,
            self.mode,
            min_range=self.min_range,
            max_range=self.max_range,
            gap=self.gap,
            mast_radius=self.mast_radius,
            min_cluster_size=self.min_cluster_size,
            outlier_tol=self.outlier_tol,
            no_return=self.no_return,
        )
