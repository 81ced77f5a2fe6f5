"""Vectorised 2-D LIDAR: every ray of every robot cast at once, plus the sensor model.

Scan convention (binding, see ``docs/conventions.md``)
------------------------------------------------------
A scan has ``G = LidarSpec.rays`` samples. Ray ``i`` points at bearing
``theta_i = -pi + i * 2 pi / G`` in the robot frame, counter-clockwise: index 0 straight back
(-x), ``G/4`` to the right (-y), ``G/2`` ahead (+x), ``3G/4`` to the left (+y). A reading is the
distance in metres from the robot centre to the first surface along the ray; rays that hit
nothing, and readings outside ``[range_min, range_max]``, report ``no_return`` (0.0).

Geometry
--------
:func:`cast` intersects rays in closed form, in float64, with circles (other robots' masts,
obstacle discs) and segments (arena walls, obstacle segments and polygon edges). A robot's own
shapes are excluded. Instead of testing every ray against every target, each (robot, target)
pair in reach (``distance - radius <= range_max``) is rasterised onto the few ray indices its
angular extent covers (plus one ray of margin each side), and only those rays are intersected;
results are reduced per ray with ``numpy.minimum.at``. Work thus scales with the number of
pairs in reach and the rays they cover, not with ``rays x targets``. Candidate pairs come from
a uniform grid (:mod:`formation_env.sim.spatial`), so robots far apart are never paired.

Sensor model (:func:`to_readings`), in this order, all drawn from a caller's seeded
``numpy.random.Generator``: bearing jitter (``bearing_std``, rad, applied to ray directions
before intersection), Gaussian range noise with an absolute (``noise_std``, m) and a
proportional (``noise_rel``) part, quantisation to ``resolution`` (m), range limits, then dropout
(a valid return is lost with probability ``dropout``). Output is float32.

Threads and many worlds
-----------------------
The compiled kernel (:mod:`formation_env.sensors.lidar_kernel`) can cast the robots of a call
with 64 robots or more (``lidar_kernel.PARALLEL_MIN_ROBOTS``) on several threads.
``Lidar(spec, threads=k)`` uses up to ``k`` (``threads=1``: one), always. ``threads=None``
(the default) uses threads only where they pay: calls of fewer than :data:`AUTO_MIN_ROBOTS`
robots run on one thread, and above that the Lidar times its calls on one thread and on all
(``numba.config.NUMBA_NUM_THREADS``, which the ``NUMBA_NUM_THREADS`` environment variable caps,
and :func:`~formation_env.sim.compiled.set_thread_limit` or ``FORMATION_ENV_THREADS`` cap for
the process) and runs the faster (:class:`~formation_env.sim.compiled.ThreadChooser`), so
a busy machine never makes the default slower than one thread by more than an occasional
retry. :func:`cast` and :func:`cast_many` take ``threads`` as a count (``None``: all
cores). :func:`cast_many` and :meth:`Lidar.scan_many` scan several worlds (e.g. the copies
of a vector env) in one compiled call, so that many small worlds also use every thread. Results are the same bit for bit for any thread count and as
one call per world: float64 (n_m, rays) distances from :func:`cast_many`, float32 (n_m, rays)
readings from :meth:`Lidar.scan_many`, each world drawing from its own generator in
:meth:`Lidar.scan`'s order. Without numba the numpy kernel runs one world after another on one
thread (``threads`` is validated and ignored).

The physics is pymunk's and stays serial: pymunk's threaded ("hasty") space with two threads
was measured not to reproduce the plain space bit for bit and to be only about 10 % faster.
"""

from __future__ import annotations

import functools
import math
import os
import time
from collections.abc import Sequence

import numpy as np

from formation_env.sensors import lidar_kernel
from formation_env.sensors.scan import ray_bearings
from formation_env.sim.compiled import ThreadChooser, resolve_threads
from formation_env.sim.spatial import pairs_within
from formation_env.sim.specs import LidarSpec
from formation_env.sim.world import WorldGeometry

__all__ = ["Lidar", "PackedScan", "cast", "cast_many", "pymunk_cast", "resolve_backend", "to_readings"]

#: Candidate pairs are kept up to this much beyond reach (m); the exact test decides.
_REACH_PAD = 1e-6

#: With ``threads=None``, a scan call of fewer robots (all worlds of the call together) runs
#: on one thread, and above it :class:`~formation_env.sim.compiled.ThreadChooser` times both
#: and keeps the faster. Measured on 2 shared cores (``benchmarks/threads.py``, "crossover"
#: rows, numba's workqueue layer, other processes running): two threads 0.8-0.9x one thread at
#: 32-64 robots, 1.1x from about 96 to 256, 1.1-1.2x at 1000; on a quiet machine earlier they
#: broke even at about 64 and won 1.2-1.4x from 96. Above the threshold the gain depends on
#: what else runs, which is why the choice there is measured, not fixed.
AUTO_MIN_ROBOTS = 96

#: Widening of each target's angular extent, in rays, so float round-off in the bearing and
#: half-width never drops a ray that grazes the target (the exact test then decides).
_MARGIN_RAYS = 1e-6


def _expand(first_ray: np.ndarray, count: np.ndarray, rays: int) -> tuple[np.ndarray, np.ndarray]:
    """Repeat each pair over its ``count`` consecutive ray indices starting at ``first_ray``.

    ``first_ray`` and ``count`` have shape (P,), one entry per pair. Returns ``(pair_idx,
    ray_idx)``, each of shape (sum of counts,), ray indices wrapped into ``[0, rays)``.
    """
    count = np.maximum(count, 0)
    ends = np.cumsum(count)
    total = int(ends[-1]) if len(ends) else 0
    pair_idx = np.repeat(np.arange(len(count)), count)
    ray_idx = np.arange(total) + (first_ray - ends + count)[pair_idx]
    ray_idx %= rays
    return pair_idx, ray_idx


def _ray_directions(geometry: WorldGeometry, robot_idx, ray_idx, bearings, jitter):
    """World-frame unit directions (ux, uy) of the given rays."""
    if jitter is None:
        cos_b, sin_b = _direction_table(len(bearings))
        ux, uy = cos_b[ray_idx], sin_b[ray_idx]
        headings = geometry.headings
        if not geometry.rotated:
            return ux, uy
        ch, sh = np.cos(headings)[robot_idx], np.sin(headings)[robot_idx]
        return ch * ux - sh * uy, sh * ux + ch * uy
    angle = bearings[ray_idx] + jitter[robot_idx, ray_idx] + geometry.headings[robot_idx]
    return np.cos(angle), np.sin(angle)


@functools.lru_cache(maxsize=8)
def _bearing_table(rays: int) -> np.ndarray:
    """Read-only cached :func:`formation_env.sensors.scan.ray_bearings`."""
    bearings = ray_bearings(rays)
    bearings.flags.writeable = False
    return bearings


@functools.lru_cache(maxsize=8)
def _direction_table(rays: int) -> tuple[np.ndarray, np.ndarray]:
    """Cosines and sines of the ray bearings (robot frame), read-only, shape (rays,) each."""
    bearings = _bearing_table(rays)
    cos_b, sin_b = np.cos(bearings), np.sin(bearings)
    cos_b.flags.writeable = False
    sin_b.flags.writeable = False
    return cos_b, sin_b


#: The kernels :func:`cast` runs; it also accepts ``"auto"``, and the env's ``lidar_backend``
#: ``"pymunk"`` (the slow per-ray reference, :func:`pymunk_cast`).
_KERNELS = ("numba", "numpy")
_ACCEPTED = "'auto', 'numba', 'numpy' (or 'pymunk', the per-ray reference, as the env's lidar_backend)"


def resolve_backend(backend: str = "auto") -> str:
    """``"numba"`` or ``"numpy"``: the kernel :func:`cast` runs for ``backend``.

    ``"auto"`` picks numba when it is installed, unless the environment variable
    ``FORMATION_ENV_LIDAR`` names a kernel (``numpy``, ``numba``; ``auto`` or unset: the
    default choice).

    Raises:
        ValueError: ``backend`` (or ``FORMATION_ENV_LIDAR``) is not an accepted value (the
            message lists them), or names numba while numba is not installed.
    """
    origin = "lidar backend"
    if backend == "auto":
        forced = os.environ.get("FORMATION_ENV_LIDAR", "").strip().lower()
        if forced in ("", "auto"):
            return "numba" if lidar_kernel.AVAILABLE else "numpy"
        origin, backend = "FORMATION_ENV_LIDAR", forced
    if backend not in _KERNELS:
        raise ValueError(f"{origin}: {backend!r} is not one of {_ACCEPTED}")
    if backend == "numba" and not lidar_kernel.AVAILABLE:
        raise ValueError(f"{origin}: 'numba' requested but numba is not installed")
    return backend


def _check_jitter(geometry: WorldGeometry, spec: LidarSpec, bearing_jitter: np.ndarray | None) -> None:
    shape = (len(geometry.origins), spec.rays)
    if bearing_jitter is not None and np.shape(bearing_jitter) != shape:
        raise ValueError(
            f"bearing_jitter: expected shape {shape} (robots, rays), got {np.shape(bearing_jitter)}"
        )


def _margin(spec: LidarSpec, bearing_jitter: np.ndarray | None) -> float:
    """Widening (rays) of every target's angular extent in the compiled kernel."""
    step = 2.0 * math.pi / spec.rays
    max_jitter = 0.0 if bearing_jitter is None else float(np.abs(bearing_jitter).max(initial=0.0))
    return _MARGIN_RAYS + (lidar_kernel.APPROX_ERROR + max_jitter) / step


def _kernel_worlds(
    geometries: list[WorldGeometry], spec: LidarSpec, jitters: list[np.ndarray | None]
) -> list[lidar_kernel.KernelWorld]:
    """The geometries as the compiled kernel's input (:class:`lidar_kernel.KernelWorld`)."""
    plain = _margin(spec, None)
    worlds = []
    for g, jitter in zip(geometries, jitters, strict=True):
        if jitter is not None:
            _check_jitter(g, spec, jitter)
        worlds.append(
            lidar_kernel.KernelWorld(
                g.origins,
                g.headings,
                g.rotated,
                jitter,
                g.circle_centers,
                g.circle_radii,
                g.circle_owner,
                g.segment_a,
                g.segment_b,
                plain if jitter is None else _margin(spec, jitter),
            )
        )
    return worlds


def cast(
    geometry: WorldGeometry,
    spec: LidarSpec,
    bearing_jitter: np.ndarray | None = None,
    backend: str = "auto",
    threads: int | None = None,
) -> np.ndarray:
    """Exact first-hit distances of every ray of every robot.

    Args:
        geometry: the world's ray-reflecting shapes and the scan origins.
        spec: sensor spec (``rays``, ``range_max`` are used here).
        bearing_jitter: optional (N, rays) perturbation added to each ray's bearing, rad.
        backend: ``"auto"``, ``"numba"`` (compiled, :mod:`formation_env.sensors.lidar_kernel`) or
            ``"numpy"`` (vectorised, below); both compute the same closed-form geometry.
        threads: threads of the compiled kernel (``None``: all cores, see the module
            docstring); the result is the same bit for bit for any count. The numpy kernel
            validates and ignores it.

    Returns:
        float64 array (N, rays): distance in m from each origin to the first surface hit along
        each ray, or ``inf`` when nothing is hit within ``range_max``.

    Raises:
        ValueError: a bad ``backend`` or ``threads``, or ``bearing_jitter`` not of shape
            (N, rays) (the message names it).
    """
    count = resolve_threads(threads)
    _check_jitter(geometry, spec, bearing_jitter)
    if resolve_backend(backend) == "numba":
        cos_b, sin_b = _direction_table(spec.rays)
        return lidar_kernel.cast_compiled(
            geometry.origins,
            geometry.headings,
            geometry.rotated,
            cos_b,
            sin_b,
            bearing_jitter,
            geometry.circle_centers,
            geometry.circle_radii,
            geometry.circle_owner,
            geometry.segment_a,
            geometry.segment_b,
            spec.range_max,
            _REACH_PAD,
            _margin(spec, bearing_jitter),
            count,
        )
    return _cast_numpy(geometry, spec, bearing_jitter)


def _cast_numpy(geometry: WorldGeometry, spec: LidarSpec, bearing_jitter: np.ndarray | None) -> np.ndarray:
    """The numpy kernel of :func:`cast`."""
    rays = spec.rays
    n = len(geometry.origins)
    out = np.full(n * rays, np.inf)
    if n == 0:
        return out.reshape(0, rays)
    bearings = _bearing_table(rays)
    step = 2.0 * math.pi / rays
    max_jitter = 0.0 if bearing_jitter is None else float(np.abs(bearing_jitter).max(initial=0.0))
    margin = _MARGIN_RAYS + max_jitter / step

    # ---- circles -------------------------------------------------------------------------
    radii = geometry.circle_radii
    ri, ci, dx, dy, d2 = pairs_within(
        geometry.origins, geometry.circle_centers, spec.range_max + radii + _REACH_PAD, geometry.circle_owner
    )
    if len(ri):
        r = radii[ci]
        center_bearing = np.arctan2(dy, dx)
        if geometry.rotated:
            center_bearing -= geometry.headings[ri]
        center_bearing += math.pi
        half = np.arcsin(np.minimum(r / np.sqrt(d2), 1.0))
        first = np.ceil((center_bearing - half) * (1.0 / step) - margin).astype(np.int64)
        last = np.floor((center_bearing + half) * (1.0 / step) + margin).astype(np.int64)
        pair, ray = _expand(first, np.minimum(last - first + 1, rays), rays)
        robot = ri[pair]
        ux, uy = _ray_directions(geometry, robot, ray, bearings, bearing_jitter)
        pdx, pdy, rp = dx[pair], dy[pair], r[pair]
        proj = ux * pdx + uy * pdy
        perp = np.abs(ux * pdy - uy * pdx)  # distance of the centre from the ray line
        disc = (rp - perp) * (rp + perp)  # r^2 - perp^2 without cancellation
        t = proj - np.sqrt(np.maximum(disc, 0.0))
        ok = (disc >= 0.0) & (proj > 0.0) & (t >= 0.0) & (t <= spec.range_max)
        np.minimum.at(out, (robot * rays + ray)[ok], t[ok])

    # ---- segments --------------------------------------------------------------------------
    if len(geometry.segment_a):
        o = geometry.origins
        a = geometry.segment_a[None, :, :] - o[:, None, :]
        b = geometry.segment_b[None, :, :] - o[:, None, :]
        ab = b - a
        # Closest distance of each segment to each origin, to skip those out of reach.
        along = np.clip(-np.einsum("nsk,nsk->ns", a, ab) / np.einsum("nsk,nsk->ns", ab, ab), 0, 1)
        closest = a + along[..., None] * ab
        near = np.einsum("nsk,nsk->ns", closest, closest) <= (spec.range_max + _REACH_PAD) ** 2
        si, sj = np.nonzero(near)
        if len(si):
            pa, pb = a[si, sj], b[si, sj]
            ang_a = np.arctan2(pa[:, 1], pa[:, 0]) - geometry.headings[si]
            delta = np.arctan2(pb[:, 1], pb[:, 0]) - geometry.headings[si] - ang_a
            delta = (delta + math.pi) % (2 * math.pi) - math.pi
            start = ang_a + np.minimum(delta, 0.0)
            first = np.ceil((start + math.pi) / step - margin).astype(np.int64)
            last = np.floor((start + np.abs(delta) + math.pi) / step + margin).astype(np.int64)
            count = np.minimum(last - first + 1, rays)
            pair, ray = _expand(first, count, rays)
            robot = si[pair]
            ux, uy = _ray_directions(geometry, robot, ray, bearings, bearing_jitter)
            ea, eab = pa[pair], (pb - pa)[pair]
            denom = ux * eab[:, 1] - uy * eab[:, 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (ea[:, 0] * eab[:, 1] - ea[:, 1] * eab[:, 0]) / denom
                s = (ea[:, 0] * uy - ea[:, 1] * ux) / denom
            ok = (denom != 0.0) & (t >= 0.0) & (t <= spec.range_max) & (s >= 0.0) & (s <= 1.0)
            np.minimum.at(out, robot[ok] * rays + ray[ok], t[ok])
    return out.reshape(n, rays)


def cast_many(
    geometries: Sequence[WorldGeometry],
    spec: LidarSpec,
    jitters: Sequence[np.ndarray | None] | None = None,
    backend: str = "auto",
    threads: int | None = None,
) -> list[np.ndarray]:
    """:func:`cast` of several worlds at once (e.g. the copies of a vector env).

    Element ``m`` is float64 (n_m, rays) and equal bit for bit to ``cast(geometries[m], spec,
    jitters[m], backend)``. Worlds may differ in robot count (0 included) and in their statics.
    The compiled kernel casts all worlds in one call, their robots dealt to ``threads``
    threads (``None``: all cores); the numpy kernel loops over :func:`cast`.

    Args:
        geometries: one :class:`WorldGeometry` per world.
        spec: sensor spec shared by every world.
        jitters: per world, ``None`` or an (n_m, rays) bearing perturbation, rad; ``None``:
            no jitter anywhere.
        backend: as for :func:`cast`.
        threads: as for :func:`cast`.

    Raises:
        ValueError: ``jitters`` has another length than ``geometries``, a bad ``backend`` or
            ``threads``.
    """
    count = resolve_threads(threads)
    geometries = list(geometries)
    jitters = [None] * len(geometries) if jitters is None else list(jitters)
    if len(jitters) != len(geometries):
        raise ValueError(f"jitters: {len(jitters)} entries for {len(geometries)} geometries")
    if resolve_backend(backend) == "numba":
        cos_b, sin_b = _direction_table(spec.rays)
        worlds = _kernel_worlds(geometries, spec, jitters)
        return lidar_kernel.cast_many_compiled(worlds, cos_b, sin_b, spec.range_max, _REACH_PAD, count)
    return [cast(g, spec, j, "numpy") for g, j in zip(geometries, jitters, strict=True)]


def to_readings(
    distances: np.ndarray,
    spec: LidarSpec,
    rng: np.random.Generator | None = None,
    backend: str = "auto",
) -> np.ndarray:
    """Turn exact distances (``inf`` = no hit) into sensor readings.

    Applies range noise, quantisation, the range limits and dropout (see the module docstring);
    ``rng`` is required when ``spec`` has any range noise or dropout.

    Args:
        distances: float64 (N, rays) from :func:`cast`.
        spec: sensor spec.
        rng: seeded generator for the noise draws.
        backend: as for :func:`cast`; an ideal sensor's readings come from the compiled
            kernel only when it resolves to ``"numba"`` (both give the same float32 values).

    Returns:
        float32 (N, rays) readings in ``[0, range_max]``, ``no_return`` where nothing valid.
    """
    if spec.is_ideal:  # inf (no hit) fails the range test too
        if resolve_backend(backend) == "numba":
            return lidar_kernel.ideal_readings(distances, spec.range_min, spec.range_max, spec.no_return)
        valid = (distances >= spec.range_min) & (distances <= spec.range_max)
        return np.where(valid, distances, spec.no_return).astype(np.float32)
    r = np.array(distances, dtype=np.float64, copy=True)
    hit = np.isfinite(r)
    noisy = spec.noise_std > 0 or spec.noise_rel > 0 or spec.dropout > 0
    if noisy and rng is None:
        raise ValueError("lidar: a noisy sensor spec needs a numpy Generator (rng)")
    if spec.noise_std > 0 or spec.noise_rel > 0:
        sigma = spec.noise_std + spec.noise_rel * np.where(hit, r, 0.0)
        r = np.where(hit, r + sigma * rng.standard_normal(r.shape), r)
    if spec.resolution > 0:
        r = np.where(hit, np.round(r / spec.resolution) * spec.resolution, r)
    valid = hit & (r >= spec.range_min) & (r <= spec.range_max)
    if spec.dropout > 0:
        valid &= rng.random(r.shape) >= spec.dropout
    return np.where(valid, r, spec.no_return).astype(np.float32)


class Lidar:
    """The sensor of every robot: :meth:`scan` = geometry -> cast -> noise -> float32.

    Args:
        spec: sensor spec shared by all robots.
        backend: kernel of :func:`cast` and :func:`to_readings` (``"auto"``: numba when
            installed; ``"numpy"`` runs nothing compiled).
        threads: threads of the compiled kernel: an integer ``k``: up to ``k`` (1 serial;
            more than there are is capped); ``None`` (default): one or all cores
            (:func:`~formation_env.sim.compiled.thread_limit`) per call, whichever is
            measured faster (module docstring; :attr:`chooser`). Scans are the same bit for
            bit for any count. Without numba it is validated and ignored.

    Raises:
        ValueError: a bad ``backend``, or ``threads`` not ``None`` or an integer >= 1.
    """

    def __init__(
        self, spec: LidarSpec | None = None, backend: str = "auto", threads: int | None = None
    ) -> None:
        self.spec = spec if spec is not None else LidarSpec()
        self.backend = resolve_backend(backend)
        #: Most threads the compiled kernel runs on (validated, capped at the cores numba has).
        self.threads = resolve_threads(threads)
        #: ``threads=None``: parallel only where measured to win (:class:`ThreadChooser`).
        self.chooser: ThreadChooser | None = (
            ThreadChooser(self.threads, AUTO_MIN_ROBOTS)
            if threads is None and self.threads > 1 and self.backend == "numba"
            else None
        )

    def _run(self, robots: int, call):
        """``call(threads)`` on the thread count for a call of ``robots`` robots (timed for
        the chooser when ``threads=None``)."""
        chooser = self.chooser
        if chooser is None:
            return call(self.threads)
        threads = chooser.pick(robots)
        start = time.perf_counter()
        out = call(threads)
        chooser.record(robots, threads, time.perf_counter() - start)
        return out

    def _jitter(self, geometry: WorldGeometry, rng: np.random.Generator | None) -> np.ndarray | None:
        """Bearing jitter (N, rays), rad, drawn from ``rng``; None for a sensor without."""
        if self.spec.bearing_std <= 0:
            return None
        if rng is None:
            raise ValueError("lidar: bearing_std > 0 needs a numpy Generator (rng)")
        return self.spec.bearing_std * rng.standard_normal((len(geometry.origins), self.spec.rays))

    def distances(self, geometry: WorldGeometry, rng: np.random.Generator | None = None) -> np.ndarray:
        """Exact float64 (N, rays) distances, ``inf`` for no hit; bearing jitter drawn from ``rng``."""
        jitter = self._jitter(geometry, rng)
        return self._run(len(geometry.origins), lambda t: cast(geometry, self.spec, jitter, self.backend, t))

    def _fused(self, robots: int) -> bool:
        """Whether ideal readings come straight from the compiled kernel (no float64 pass)."""
        return self.backend == "numba" and self.spec.is_ideal and robots >= lidar_kernel.PARALLEL_MIN_ROBOTS

    def _ideal_many(self, geometries: list[WorldGeometry]) -> list[np.ndarray]:
        cos_b, sin_b = _direction_table(self.spec.rays)
        worlds = _kernel_worlds(geometries, self.spec, [None] * len(geometries))
        readings = (self.spec.range_min, self.spec.no_return)
        robots = sum(len(g.origins) for g in geometries)
        return self._run(
            robots,
            lambda t: lidar_kernel.cast_many_compiled(
                worlds, cos_b, sin_b, self.spec.range_max, _REACH_PAD, t, readings
            ),
        )

    def packed(self, geometries: Sequence[WorldGeometry]) -> PackedScan | None:
        """A :class:`PackedScan` of these worlds, or None where it does not apply: a sensor
        that is not ideal, the numpy kernel, or a world whose LIDAR sees more than the robots'
        masts (visible bodies, static circles: its circle centres are not its origins)."""
        if not (self.backend == "numba" and self.spec.is_ideal):
            return None
        if not all(g.circle_centers is g.origins for g in geometries):
            return None
        return PackedScan(self, geometries)

    def scan(self, geometry: WorldGeometry, rng: np.random.Generator | None = None) -> np.ndarray:
        """Readings of every robot, float32 (N, rays), rows in ``geometry.origins`` order."""
        if self._fused(len(geometry.origins)):
            return self._ideal_many([geometry])[0]
        return to_readings(self.distances(geometry, rng), self.spec, rng, self.backend)

    def scan_many(
        self,
        geometries: Sequence[WorldGeometry],
        rngs: Sequence[np.random.Generator | None] | None = None,
    ) -> list[np.ndarray]:
        """:meth:`scan` of several worlds: float32 (n_m, rays) each, bit for bit
        ``[self.scan(g, rng) for g, rng in zip(geometries, rngs)]``.

        Each world draws from its own generator in the order :meth:`scan` does (bearing
        jitter, then range noise and dropout), so generators end in the same states too. An
        ideal sensor's readings of all worlds come from one compiled call; otherwise the
        distances do (:func:`cast_many`) and the sensor model runs per world. A generator
        passed for more than one world is drawn world after world, as the loop would.

        Args:
            geometries: one :class:`WorldGeometry` per world.
            rngs: one generator (or ``None``) per world; ``None``: no generator anywhere
                (fine for an ideal sensor).

        Raises:
            ValueError: ``rngs`` has another length than ``geometries``, or a noisy sensor
                has no generator for a world.
        """
        geometries = list(geometries)
        rngs = [None] * len(geometries) if rngs is None else list(rngs)
        if len(rngs) != len(geometries):
            raise ValueError(f"rngs: {len(rngs)} generators for {len(geometries)} geometries")
        if self.backend == "numba" and self.spec.is_ideal:
            return self._ideal_many(geometries)
        shared = [r for r in rngs if r is not None]
        if len({id(r) for r in shared}) < len(shared):  # draws would interleave differently
            return [self.scan(g, r) for g, r in zip(geometries, rngs, strict=True)]
        jitters = [self._jitter(g, r) for g, r in zip(geometries, rngs, strict=True)]
        robots = sum(len(g.origins) for g in geometries)
        distances = self._run(robots, lambda t: cast_many(geometries, self.spec, jitters, self.backend, t))
        return [to_readings(d, self.spec, r, self.backend) for d, r in zip(distances, rngs, strict=True)]


class PackedScan:
    """Ideal scans of a fixed set of worlds whose robots only move, for :meth:`Lidar.packed`.

    The worlds' static input to the compiled kernel (headings, radii, owners, walls, offsets)
    is packed once; each :meth:`scan` passes only the new robot centres. Readings equal
    :meth:`Lidar.scan_many` of the worlds' geometries at those centres bit for bit.
    """

    def __init__(self, lidar: Lidar, geometries: Sequence[WorldGeometry]) -> None:
        self.lidar = lidar
        cos_b, sin_b = _direction_table(lidar.spec.rays)
        worlds = _kernel_worlds(list(geometries), lidar.spec, [None] * len(geometries))
        self._packed = list(lidar_kernel.pack_worlds(worlds, cos_b, sin_b))
        #: (W + 1,) offsets of each world's robots in the rows of :meth:`scan`.
        self.starts = self._packed[3]
        self.robots = int(self.starts[-1])

    def scan(self, origins: np.ndarray) -> np.ndarray:
        """float32 (N, rays) readings of every world's robots at ``origins`` ((N, 2) m, the
        worlds' robot centres concatenated, in the order the worlds were packed)."""
        origins = np.ascontiguousarray(origins, dtype=np.float64)
        if origins.shape != (self.robots, 2):
            raise ValueError(f"origins: expected shape ({self.robots}, 2), got {origins.shape}")
        packed = self._packed
        packed[0] = packed[8] = origins  # every circle is a robot's mast (see Lidar.packed)
        spec, frozen = self.lidar.spec, tuple(packed)
        readings = (spec.range_min, spec.no_return)
        return self.lidar._run(
            self.robots,
            lambda t: lidar_kernel.cast_packed(frozen, spec.range_max, _REACH_PAD, t, readings),
        )


def pymunk_cast(world, spec: LidarSpec) -> np.ndarray:
    """Reference implementation: one ``Space.segment_query_first`` per ray (slow: one Python call per ray).

    Same contract as :func:`cast` (float64 (N, rays), ``inf`` for no hit within
    ``range_max``), computed by pymunk's own ray queries on the world's shapes. It is the
    oracle of the tests and the naive baseline of ``make bench``.

    Args:
        world: a :class:`formation_env.sim.world.World`.
        spec: sensor spec.
    """
    bearings = ray_bearings(spec.rays)
    names = world.names
    out = np.full((len(names), spec.rays), np.inf)
    space = world.space
    for row, name in enumerate(names):
        robot = world.robot(name)
        ox, oy = robot.body.position
        query_filter = world.query_filter(name)
        angles = bearings + robot.heading
        ends_x = ox + spec.range_max * np.cos(angles)
        ends_y = oy + spec.range_max * np.sin(angles)
        for k in range(spec.rays):
            info = space.segment_query_first((ox, oy), (ends_x[k], ends_y[k]), 0.0, query_filter)
            if info is not None:
                out[row, k] = info.alpha * spec.range_max
    return out
