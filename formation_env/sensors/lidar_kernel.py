"""Compiled LIDAR kernel (numba): the same closed-form geometry as :func:`formation_env.sensors.lidar.cast`.

The numpy kernel in :mod:`formation_env.sensors.lidar` is vectorised across all robots at once but
pays a fixed cost per numpy call and materialises every (robot, target, ray) triple. This
kernel loops robot by robot in compiled code: candidate circles come from a uniform grid
(cells of side ``cell``), each candidate in reach is rasterised onto the rays its angular extent
covers and intersected exactly, keeping the nearest hit per ray. Results agree with the numpy
kernel and with pymunk's ``segment_query_first`` to within float round-off (1e-9 m is tested).

Structure. Two compiled building blocks, :func:`_grid_shape` + :func:`_grid_fill` (the grid of
one world's circles, a counting sort by cell) and :func:`_cast_robot` (every ray of one robot,
into a float64 row of ``rays``), and three drivers built from them:

* :func:`_cast_impl`: one world, robot after robot (small worlds, or one thread);
* :func:`_cast_worlds_serial`: the robots of several worlds, one after the other (each world
  keeps its own grid, circles and segments, at offsets into concatenated arrays);
* :func:`_cast_worlds_parallel`: the same on several threads (``numba.prange``), each taking
  runs of up to :data:`_CHUNK_MAX` robot rows from a shared atomic counter, so that a thread
  slowed down by another process takes fewer; one world with many robots goes this way too.

Every robot's arithmetic is the same whichever driver runs it, so distances are the same bit
for bit for any thread count and any grouping of worlds (tested). The many-world drivers can
also write float32 ideal readings directly (no float64 pass), as :class:`~.lidar.Lidar` does
for an ideal sensor.

Threads. :func:`cast_compiled` and :func:`cast_many_compiled` take a thread count; more than
one is used from :data:`PARALLEL_MIN_ROBOTS` robots in the call on (below, a parallel launch
costs more than it saves). The count is applied with ``numba.set_num_threads`` around the call
(only when it differs from the calling thread's setting: a few microseconds), and parallel
launches are serialised by a lock (:func:`formation_env.sim.compiled.run_parallel`). The
``NUMBA_NUM_THREADS`` environment variable caps "all cores". In a process forked after its
parent ran parallel code on GNU OpenMP (numba's ``omp`` layer), which numba would terminate at
its first parallel launch, the serial drivers run instead (same results). Every function is
cached on disk (``cache=True``, the parallel one included): a fresh process loads them in a
fraction of a second; the first build takes 10-15 s.

Used automatically when numba is installed (``Lidar(backend="auto")``); without numba the
numpy kernel runs. ``FORMATION_ENV_LIDAR=numpy`` forces the numpy kernel.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from formation_env.sim.compiled import AVAILABLE, fetch_add, maybe_jit, parallel_usable, prange, run_parallel

__all__ = [
    "AVAILABLE",
    "PARALLEL_MIN_ROBOTS",
    "KernelWorld",
    "cast_compiled",
    "cast_many_compiled",
    "ideal_readings",
]

_TWO_PI = 2.0 * math.pi


#: Largest error of :func:`_fast_atan2` and :func:`_fast_asin` (rad), covered by the caller's
#: angular margin (the exact ray test decides every hit, so extra rays cost time only).
APPROX_ERROR = 1e-7


@maybe_jit
def _atan_unit(z):  # pragma: no cover - compiled
    """atan(z) for 0 <= z <= 1 (Abramowitz & Stegun 4.4.49 polynomial, error < 2e-8 rad)."""
    z2 = z * z
    p = 0.0028662257
    p = p * z2 - 0.0161657367
    p = p * z2 + 0.0429096138
    p = p * z2 - 0.0752896400
    p = p * z2 + 0.1065626393
    p = p * z2 - 0.1420889944
    p = p * z2 + 0.1999355085
    p = p * z2 - 0.3333314528
    return z * (1.0 + p * z2)


@maybe_jit
def _fast_atan2(y, x):  # pragma: no cover - compiled
    """atan2(y, x) in (-pi, pi] to within 2e-8 rad."""
    ax = abs(x)
    ay = abs(y)
    if ax == 0.0 and ay == 0.0:
        return 0.0
    if ay <= ax:
        a = _atan_unit(ay / ax)
    else:
        a = 0.5 * math.pi - _atan_unit(ax / ay)
    if x < 0.0:
        a = math.pi - a
    return -a if y < 0.0 else a


@maybe_jit
def _fast_asin(x):  # pragma: no cover - compiled
    """asin(x) for 0 <= x <= 1; a series below 0.3 (error < 5e-8 rad), libm above."""
    if x >= 0.3:
        return math.asin(min(x, 1.0))
    x2 = x * x
    return x * (1.0 + x2 * (1.0 / 6.0 + x2 * (3.0 / 40.0 + x2 * (5.0 / 112.0 + x2 * (35.0 / 1152.0)))))


@maybe_jit(inline=True)
def _ray_direction(
    k, jrow, step, h, ch, sh, rotated, has_jitter, jitter, cos_table, sin_table
):  # pragma: no cover
    """World-frame unit direction of ray k of a robot (heading h, bearing jitter row ``jrow``)."""
    if has_jitter:
        a = -math.pi + k * step + jitter[jrow, k] + h
        return math.cos(a), math.sin(a)
    if rotated:
        return ch * cos_table[k] - sh * sin_table[k], sh * cos_table[k] + ch * sin_table[k]
    return cos_table[k], sin_table[k]


@maybe_jit
def _cell_side(radii, range_max):  # pragma: no cover - compiled
    """Grid cell side, m: about two lattice spacings keeps the candidate loop short at any range."""
    rmax = 0.0  # as radii.max(initial=0.0)
    for j in range(radii.shape[0]):
        rmax = max(rmax, radii[j])
    return max(1.0, (range_max + rmax) / 8.0)


@maybe_jit
def _grid_shape(centers, radii, cell):  # pragma: no cover - compiled
    """Bounding box and size of the uniform grid over ``centers``: (xmin, ymin, rmax, nx, ny)."""
    m = centers.shape[0]
    if m == 0:
        return 0.0, 0.0, 0.0, 0, 0
    xmin = centers[0, 0]
    ymin = centers[0, 1]
    xmax = xmin
    ymax = ymin
    rmax = 0.0
    for j in range(m):
        xmin = min(xmin, centers[j, 0])
        ymin = min(ymin, centers[j, 1])
        xmax = max(xmax, centers[j, 0])
        ymax = max(ymax, centers[j, 1])
        rmax = max(rmax, radii[j])
    nx = int((xmax - xmin) / cell) + 1
    ny = int((ymax - ymin) / cell) + 1
    return xmin, ymin, rmax, nx, ny


@maybe_jit
def _grid_fill(centers, xmin, ymin, cell, ny, counts, order):  # pragma: no cover - compiled
    """Counting sort of the circles by cell: ``counts`` (zeros, nx * ny + 1) becomes the cell
    start offsets into ``order`` (M,), which lists circle indices cell by cell."""
    m = centers.shape[0]
    keys = np.empty(m, np.int64)
    for j in range(m):
        key = int((centers[j, 0] - xmin) / cell) * ny + int((centers[j, 1] - ymin) / cell)
        keys[j] = key
        counts[key + 1] += 1
    for c in range(counts.shape[0] - 1):
        counts[c + 1] += counts[c]
    fill = counts[:-1].copy()
    for j in range(m):
        order[fill[keys[j]]] = j
        fill[keys[j]] += 1


@maybe_jit
def _cast_robot(
    i,
    jrow,
    ox,
    oy,
    h,
    rotated,
    cos_table,
    sin_table,
    jitter,
    centers,
    radii,
    owner,
    seg_a,
    seg_b,
    range_max,
    reach_pad,
    margin,
    cell,
    xmin,
    ymin,
    rmax,
    nx,
    ny,
    counts,
    order,
    cand,
    row,
):  # pragma: no cover - compiled
    """Nearest hit along every ray of robot ``i`` at (ox, oy), heading ``h``, into ``row``.

    ``row`` (rays,) holds ``inf`` on entry. Circles ``owner == i`` are the robot's own and
    skipped; ``jrow`` is the robot's row of ``jitter`` (-1: no bearing jitter). ``cand`` is a
    (7, M) scratch buffer. The grid (``xmin .. order``) comes from :func:`_grid_shape` and
    :func:`_grid_fill` over ``centers``.
    """
    rays = cos_table.shape[0]
    step = _TWO_PI / rays
    inv_step = 1.0 / step
    has_jitter = jrow >= 0
    m = centers.shape[0]
    ch = math.cos(h)
    sh = math.sin(h)
    cand_dx = cand[0]
    cand_dy = cand[1]
    cand_d2 = cand[2]
    cand_r = cand[3]
    cand_half = cand[4]
    cand_center = cand[5]
    cand_near = cand[6]

    # ---- circles -------------------------------------------------------------------------
    if m > 0:
        reach_all = range_max + rmax + reach_pad
        cx0 = max(math.floor((ox - reach_all - xmin) / cell), 0)
        cx1 = min(math.floor((ox + reach_all - xmin) / cell), nx - 1)
        cy0 = max(math.floor((oy - reach_all - ymin) / cell), 0)
        cy1 = min(math.floor((oy + reach_all - ymin) / cell), ny - 1)
        # Phase 1: the circles in reach (branchy, cheap).
        found = 0
        for cx in range(cx0, cx1 + 1):
            for cy in range(cy0, cy1 + 1):
                key = cx * ny + cy
                for slot in range(counts[key], counts[key + 1]):
                    j = order[slot]
                    if owner[j] == i:
                        continue
                    dx = centers[j, 0] - ox
                    dy = centers[j, 1] - oy
                    d2 = dx * dx + dy * dy
                    reach = range_max + radii[j] + reach_pad
                    if d2 <= reach * reach:
                        cand_dx[found] = dx
                        cand_dy[found] = dy
                        cand_d2[found] = d2
                        cand_r[found] = radii[j]
                        found += 1
        # Phase 2: angular extent of each (straight-line arithmetic the compiler vectorises).
        for c in range(found):
            dist = math.sqrt(cand_d2[c])
            cand_half[c] = _fast_asin(cand_r[c] / dist)
            cand_center[c] = _fast_atan2(cand_dy[c], cand_dx[c]) - h + math.pi
            cand_near[c] = dist - cand_r[c]
        # Phase 3: rasterise onto the covered rays and intersect exactly.
        for c in range(found):
            dx = cand_dx[c]
            dy = cand_dy[c]
            r = cand_r[c]
            nearest = cand_near[c]
            first = math.ceil((cand_center[c] - cand_half[c]) * inv_step - margin)
            last = math.floor((cand_center[c] + cand_half[c]) * inv_step + margin)
            if last - first + 1 > rays:
                last = first + rays - 1
            if first < 0:
                first += rays
                last += rays
            for kk in range(first, last + 1):
                k = kk - rays if kk >= rays else kk
                if row[k] <= nearest:
                    continue  # occluded: this ray already hit something closer
                ux, uy = _ray_direction(
                    k, jrow, step, h, ch, sh, rotated, has_jitter, jitter, cos_table, sin_table
                )
                proj = ux * dx + uy * dy
                if proj <= 0.0:
                    continue
                perp = abs(ux * dy - uy * dx)
                if perp > r:
                    continue
                t = proj - math.sqrt((r - perp) * (r + perp))
                if t >= 0.0 and t <= range_max and t < row[k]:
                    row[k] = t

    # ---- segments ------------------------------------------------------------------------
    for s in range(seg_a.shape[0]):
        ax = seg_a[s, 0] - ox
        ay = seg_a[s, 1] - oy
        bx = seg_b[s, 0] - ox
        by = seg_b[s, 1] - oy
        ex = bx - ax
        ey = by - ay
        along = -(ax * ex + ay * ey) / (ex * ex + ey * ey)
        along = min(max(along, 0.0), 1.0)
        qx = ax + along * ex
        qy = ay + along * ey
        if qx * qx + qy * qy > (range_max + reach_pad) ** 2:
            continue
        ang_a = _fast_atan2(ay, ax) - h
        delta = _fast_atan2(by, bx) - h - ang_a
        delta = (delta + math.pi) % _TWO_PI - math.pi
        start = ang_a + min(delta, 0.0) + math.pi
        first = math.ceil(start * inv_step - margin)
        last = math.floor((start + abs(delta)) * inv_step + margin)
        if last - first + 1 > rays:
            last = first + rays - 1
        for kk in range(first, last + 1):
            k = kk % rays
            ux, uy = _ray_direction(
                k, jrow, step, h, ch, sh, rotated, has_jitter, jitter, cos_table, sin_table
            )
            denom = ux * ey - uy * ex
            if denom == 0.0:
                continue
            t = (ax * ey - ay * ex) / denom
            u = (ax * uy - ay * ux) / denom
            if t >= 0.0 and t <= range_max and u >= 0.0 and u <= 1.0 and t < row[k]:
                row[k] = t


@maybe_jit
def _cast_impl(
    origins,
    headings,
    rotated,
    cos_table,
    sin_table,
    jitter,
    centers,
    radii,
    owner,
    seg_a,
    seg_b,
    range_max,
    reach_pad,
    margin,
    out,
):  # pragma: no cover - compiled; covered through cast_compiled
    """One world, robot after robot: ``out`` (N, rays), ``inf`` on entry, gets the hits."""
    cell = _cell_side(radii, range_max)
    xmin, ymin, rmax, nx, ny = _grid_shape(centers, radii, cell)
    counts = np.zeros(nx * ny + 1, np.int64)
    order = np.empty(centers.shape[0], np.int64)
    _grid_fill(centers, xmin, ymin, cell, ny, counts, order)
    cand = np.empty((7, centers.shape[0]))
    has_jitter = jitter.shape[0] > 0
    for i in range(origins.shape[0]):
        _cast_robot(
            i,
            i if has_jitter else -1,
            origins[i, 0],
            origins[i, 1],
            headings[i],
            rotated,
            cos_table,
            sin_table,
            jitter,
            centers,
            radii,
            owner,
            seg_a,
            seg_b,
            range_max,
            reach_pad,
            margin,
            cell,
            xmin,
            ymin,
            rmax,
            nx,
            ny,
            counts,
            order,
            cand,
            out[i],
        )


@maybe_jit
def _world_grids(centers, radii, circle_off, range_max):  # pragma: no cover - compiled
    """The grid of every world (circles ``circle_off[w]:circle_off[w + 1]``).

    Returns per-world ``cell`` (:func:`_cell_side`), ``xmin, ymin, rmax, nx, ny``, the offsets
    ``count_off`` (W + 1) of each world's cell table in ``counts``, ``counts`` and ``order``
    (circle indices local to their world, at the world's circle offset), and the largest
    circle count of a world.
    """
    worlds = circle_off.shape[0] - 1
    cells = np.empty(worlds)
    for w in range(worlds):
        cells[w] = _cell_side(radii[circle_off[w] : circle_off[w + 1]], range_max)
    gx = np.zeros(worlds)
    gy = np.zeros(worlds)
    grmax = np.zeros(worlds)
    gnx = np.zeros(worlds, np.int64)
    gny = np.zeros(worlds, np.int64)
    count_off = np.zeros(worlds + 1, np.int64)
    cmax = 0
    for w in range(worlds):
        c0 = circle_off[w]
        c1 = circle_off[w + 1]
        gx[w], gy[w], grmax[w], gnx[w], gny[w] = _grid_shape(centers[c0:c1], radii[c0:c1], cells[w])
        count_off[w + 1] = count_off[w] + gnx[w] * gny[w] + 1
        cmax = max(cmax, c1 - c0)
    counts = np.zeros(count_off[worlds], np.int64)
    order = np.empty(centers.shape[0], np.int64)
    for w in range(worlds):
        c0 = circle_off[w]
        c1 = circle_off[w + 1]
        _grid_fill(
            centers[c0:c1],
            gx[w],
            gy[w],
            cells[w],
            gny[w],
            counts[count_off[w] : count_off[w + 1]],
            order[c0:c1],
        )
    return cells, gx, gy, grmax, gnx, gny, count_off, counts, order, cmax


@maybe_jit
def _cast_worlds_share(
    worlds, params, grids, robot_world, next_robot, chunk, out64, out32
):  # pragma: no cover
    """One thread's share: runs of ``chunk`` robot rows (of all worlds) taken from the shared
    counter ``next_robot[0]`` until none is left, so that a thread slowed down by another
    process simply takes fewer.

    ``worlds`` and ``params`` are the tuples :func:`cast_many_compiled` builds. Each robot is
    cast exactly as :func:`_cast_impl` casts it in its own world. With ``readings`` the hits go
    through a scratch row into float32 ideal readings in ``out32``, else into ``out64`` (rows
    set to ``inf`` first).
    """
    (
        origins,
        headings,
        rotated,
        robot_off,
        cos_table,
        sin_table,
        jitter,
        jitter_off,
        centers,
        radii,
        owner,
        circle_off,
        seg_a,
        seg_b,
        seg_start,
        seg_stop,
        margins,
    ) = worlds
    range_max, reach_pad, readings, range_min, no_return = params
    cells, gx, gy, grmax, gnx, gny, count_off, counts, order, cmax = grids
    rays = cos_table.shape[0]
    total = origins.shape[0]
    cand = np.empty((7, cmax))
    scratch = np.empty(rays)
    while True:
        begin = fetch_add(next_robot, 0, chunk)
        if begin >= total:
            return
        for g in range(begin, min(begin + chunk, total)):
            w = robot_world[g]
            i = g - robot_off[w]
            c0 = circle_off[w]
            c1 = circle_off[w + 1]
            row = scratch if readings else out64[g]
            row[:] = np.inf
            _cast_robot(
                i,
                jitter_off[w] + i if jitter_off[w] >= 0 else -1,
                origins[g, 0],
                origins[g, 1],
                headings[g],
                rotated[w],
                cos_table,
                sin_table,
                jitter,
                centers[c0:c1],
                radii[c0:c1],
                owner[c0:c1],
                seg_a[seg_start[w] : seg_stop[w]],
                seg_b[seg_start[w] : seg_stop[w]],
                range_max,
                reach_pad,
                margins[w],
                cells[w],
                gx[w],
                gy[w],
                grmax[w],
                gnx[w],
                gny[w],
                counts[count_off[w] : count_off[w + 1]],
                order[c0:c1],
                cand,
                row,
            )
            if readings:
                dst = out32[g]
                for k in range(rays):
                    d = row[k]
                    dst[k] = d if range_min <= d <= range_max else no_return


@maybe_jit
def _prepare_worlds(worlds, range_max):  # pragma: no cover - compiled
    """The grids of every world and the world index of every robot row."""
    robot_off = worlds[3]
    centers, radii, _, circle_off = worlds[8:12]
    robot_world = np.empty(robot_off[-1], np.int64)
    for w in range(robot_off.shape[0] - 1):
        robot_world[robot_off[w] : robot_off[w + 1]] = w
    return _world_grids(centers, radii, circle_off, range_max), robot_world


@maybe_jit
def _cast_worlds_serial(worlds, params, out64, out32):  # pragma: no cover - compiled
    """Every robot of every world, one after the other (see :func:`_cast_worlds_share`)."""
    grids, robot_world = _prepare_worlds(worlds, params[0])
    next_robot = np.zeros(1, np.int64)
    _cast_worlds_share(worlds, params, grids, robot_world, next_robot, robot_world.shape[0], out64, out32)


@maybe_jit(parallel=True)
def _cast_worlds_parallel(worlds, params, threads, chunk, out64, out32):  # pragma: no cover - compiled
    """As :func:`_cast_worlds_serial` on ``threads`` threads, each taking ``chunk`` robots at a
    time from a shared counter."""
    grids, robot_world = _prepare_worlds(worlds, params[0])
    next_robot = np.zeros(1, np.int64)
    for _ in prange(threads):
        _cast_worlds_share(worlds, params, grids, robot_world, next_robot, chunk, out64, out32)


@maybe_jit
def _ideal_readings_impl(distances, range_min, range_max, no_return):  # pragma: no cover
    out = np.empty(distances.shape, np.float32)
    flat_in = distances.ravel()
    flat_out = out.ravel()
    for k in range(flat_in.shape[0]):
        t = flat_in[k]
        flat_out[k] = t if range_min <= t <= range_max else no_return
    return out


def ideal_readings(distances: np.ndarray, range_min: float, range_max: float, no_return: float) -> np.ndarray:
    """float32 readings of an ideal sensor: ``distances`` inside the range, else ``no_return``."""
    return _ideal_readings_impl(
        np.ascontiguousarray(distances, dtype=np.float64),
        float(range_min),
        float(range_max),
        float(no_return),
    )


_NO_JITTER = np.zeros((0, 0))

#: The compiled entry points (``None`` without numba); tests replace them to prove that the
#: numpy backend runs nothing compiled.
_compiled = _cast_impl if AVAILABLE else None
_compiled_worlds = _cast_worlds_serial if AVAILABLE else None
_compiled_worlds_parallel = _cast_worlds_parallel if AVAILABLE else None

#: From this many robots in one call on, the scan runs on several threads when more than one
#: is asked for. Below, one thread is as fast: a parallel call costs 30-50 us more (packing
#: and launch). Measured on 2 cores (lattice, 360 rays): a single ``cast`` breaks even at
#: about 64 robots and is 1.2-1.4x faster at 96; ``env.step`` is 1.07x faster at 64 robots,
#: 1.13x at 96, 1.2x at 128, 1.28x at 200.
PARALLEL_MIN_ROBOTS = 64

#: Largest run of robots a thread takes from the shared counter at a time (at most an eighth
#: of a thread's fair share), about 0.3 ms of work at 1000 robots and 12 m range.
_CHUNK_MAX = 16


class KernelWorld(NamedTuple):
    """One world's input to :func:`cast_many_compiled` (arrays as in ``WorldGeometry``).

    Attributes:
        origins: (n, 2) scan origins, m.
        headings: (n,) headings, rad.
        rotated: False when every heading is 0.
        jitter: (n, rays) bearing jitter, rad, or None.
        centers: (c, 2) circle centres, m.
        radii: (c,) circle radii, m.
        owner: (c,) owning robot row (0..n-1), -1 for statics.
        seg_a: (s, 2) segment first ends, m.
        seg_b: (s, 2) segment second ends, m.
        margin: widening of every target's angular extent, in rays.
    """

    origins: np.ndarray
    headings: np.ndarray
    rotated: bool
    jitter: np.ndarray | None
    centers: np.ndarray
    radii: np.ndarray
    owner: np.ndarray
    seg_a: np.ndarray
    seg_b: np.ndarray
    margin: float


def _f64(a: np.ndarray, ndim: int, columns: int = 2) -> np.ndarray:
    """``a`` as writable C-contiguous float64 with ``ndim`` dimensions (rows of ``columns``
    when 2); no copy when it already is. Read-only arrays are copied: numba would compile them
    as a separate type."""
    if a.dtype == np.float64 and a.flags.c_contiguous and a.ndim == ndim and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C").reshape((-1, columns) if ndim == 2 else (-1,))


def _i64(a: np.ndarray) -> np.ndarray:
    """``a`` as writable C-contiguous int64 (see :func:`_f64`)."""
    if a.dtype == np.int64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.int64, order="C")


def cast_compiled(
    origins: np.ndarray,
    headings: np.ndarray,
    rotated: bool,
    cos_table: np.ndarray,
    sin_table: np.ndarray,
    jitter: np.ndarray | None,
    centers: np.ndarray,
    radii: np.ndarray,
    owner: np.ndarray,
    seg_a: np.ndarray,
    seg_b: np.ndarray,
    range_max: float,
    reach_pad: float,
    margin: float,
    threads: int = 1,
) -> np.ndarray:
    """First-hit distances, float64 (N, rays), ``inf`` for no hit (see :func:`lidar.cast`).

    With ``threads`` > 1 and at least :data:`PARALLEL_MIN_ROBOTS` robots the robots are cast
    on ``threads`` threads (:func:`cast_many_compiled` with one world); the result is the same
    bit for bit.
    """
    if _compiled is None:
        raise RuntimeError("numba is not installed; use the numpy LIDAR kernel")
    n, rays = len(origins), len(cos_table)
    if threads > 1 and n >= PARALLEL_MIN_ROBOTS and parallel_usable():
        world = KernelWorld(origins, headings, rotated, jitter, centers, radii, owner, seg_a, seg_b, margin)
        return cast_many_compiled([world], cos_table, sin_table, range_max, reach_pad, threads)[0]
    out = np.full((n, rays), np.inf)
    jit = _NO_JITTER if jitter is None else _f64(jitter, 2, rays)
    _compiled(
        _f64(origins, 2),
        _f64(headings, 1),
        bool(rotated),
        cos_table,
        sin_table,
        jit,
        _f64(centers, 2),
        _f64(radii, 1),
        _i64(owner),
        _f64(seg_a, 2),
        _f64(seg_b, 2),
        float(range_max),
        float(reach_pad),
        float(margin),
        out,
    )
    return out


def _stack(parts: list[np.ndarray], empty: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """The parts stacked into one fresh writable C-contiguous array (one compiled signature
    whatever the inputs' flags: numba compiles read-only arrays as a separate type)."""
    if not parts:
        return empty
    return np.concatenate(parts).astype(dtype, copy=False)


def _offsets(sizes: list[int]) -> np.ndarray:
    """(len(sizes) + 1,) int64 running sums starting at 0."""
    return np.fromiter(itertools.accumulate(sizes, initial=0), np.int64, len(sizes) + 1)


def pack_worlds(worlds: Sequence[KernelWorld], cos_table: np.ndarray, sin_table: np.ndarray) -> tuple:
    """The worlds' arrays concatenated into the tuple the compiled many-world kernel reads.

    Element 0 is the (N, 2) scan origins and element 8 the (C, 2) circle centres of every
    world; a caller whose robots only moved may swap those two for new arrays of the same
    shapes (float64, C-contiguous) and pass the tuple to :func:`cast_packed` again. Element 3
    is the (W + 1,) robot offsets of the worlds.
    """
    if _compiled_worlds is None:
        raise RuntimeError("numba is not installed; use the numpy LIDAR kernel")
    rays = len(cos_table)
    count = len(worlds)
    if count:
        origins, headings, rotated, jitters, centers, radii, owner, seg_a, seg_b, margins = zip(
            *worlds, strict=True
        )
    else:
        origins = headings = rotated = jitters = centers = radii = owner = seg_a = seg_b = margins = ()
    robot_off = _offsets([len(o) for o in origins])
    jitter_off = np.full(count, -1, np.int64)
    if any(j is not None for j in jitters):
        jitter_rows = []
        rows = 0
        for m, j in enumerate(jitters):
            if j is not None:
                jitter_off[m] = rows
                jitter_rows.append(j)
                rows += len(j)
        jitter = _stack(jitter_rows, _NO_JITTER).reshape(-1, rays)
    else:
        jitter = _NO_JITTER
    no_points = np.zeros((0, 2))
    if count and all(a is seg_a[0] for a in seg_a) and all(b is seg_b[0] for b in seg_b):
        shared_a = _stack([seg_a[0]], no_points)
        shared_b = _stack([seg_b[0]], no_points)
        seg_start = np.zeros(count, np.int64)
        seg_stop = np.full(count, len(shared_a), np.int64)
    else:
        seg_off = _offsets([len(a) for a in seg_a])
        shared_a = _stack(list(seg_a), no_points)
        shared_b = _stack(list(seg_b), no_points)
        seg_start, seg_stop = seg_off[:-1].copy(), seg_off[1:].copy()
    return (
        _stack(list(origins), no_points),
        _stack(list(headings), np.zeros(0)),
        np.array(rotated, dtype=np.bool_).reshape(count),
        robot_off,
        cos_table,
        sin_table,
        jitter,
        jitter_off,
        _stack(list(centers), no_points),
        _stack(list(radii), np.zeros(0)),
        _stack(list(owner), np.zeros(0, np.int64), np.int64),
        _offsets([len(r) for r in radii]),
        shared_a,
        shared_b,
        seg_start,
        seg_stop,
        np.array(margins, dtype=np.float64).reshape(count),
    )


def cast_packed(
    packed: tuple,
    range_max: float,
    reach_pad: float,
    threads: int = 1,
    readings: tuple[float, float] | None = None,
) -> np.ndarray:
    """:func:`cast_many_compiled` of packed worlds (:func:`pack_worlds`): one (N, rays) array,
    the worlds' rows one after another (float64 distances, or float32 readings)."""
    if _compiled_worlds is None:
        raise RuntimeError("numba is not installed; use the numpy LIDAR kernel")
    robot_off = packed[3]
    total = int(robot_off[-1])
    rays = len(packed[4])
    if readings is None:
        out64 = np.empty((total, rays))  # rows filled with inf by the kernel
        out32 = np.empty((0, rays), np.float32)
        params = (float(range_max), float(reach_pad), False, 0.0, 0.0)
    else:
        range_min, no_return = readings
        out64 = np.empty((0, rays))
        out32 = np.empty((total, rays), np.float32)
        params = (float(range_max), float(reach_pad), True, float(range_min), float(no_return))
    if total:
        if threads > 1 and total >= PARALLEL_MIN_ROBOTS and parallel_usable():
            chunk = min(max(total // (8 * threads), 1), _CHUNK_MAX)
            run_parallel(_compiled_worlds_parallel, threads, packed, params, threads, chunk, out64, out32)
        else:
            _compiled_worlds(packed, params, out64, out32)
    return out32 if readings is not None else out64


def cast_many_compiled(
    worlds: Sequence[KernelWorld],
    cos_table: np.ndarray,
    sin_table: np.ndarray,
    range_max: float,
    reach_pad: float,
    threads: int = 1,
    readings: tuple[float, float] | None = None,
) -> list[np.ndarray]:
    """Every world's scan in one compiled call; element ``m`` is (n_m, rays).

    Without ``readings``: float64 first-hit distances, ``inf`` for no hit, each equal bit for
    bit to :func:`cast_compiled` on that world alone. With ``readings = (range_min,
    no_return)``: float32 ideal readings, equal to :func:`ideal_readings` of those distances
    (``range_max`` being the cast's). The robots of all worlds are dealt round-robin to
    ``threads`` threads when ``threads`` > 1 and there are at least
    :data:`PARALLEL_MIN_ROBOTS` of them. Worlds keep their own circles and segments
    (concatenated, with offsets); segment arrays shared by every world, as the walls of copies
    of one scenario are, are passed once.
    """
    packed = pack_worlds(worlds, cos_table, sin_table)
    out = cast_packed(packed, range_max, reach_pad, threads, readings)
    robot_off = packed[3]
    return [out[robot_off[m] : robot_off[m + 1]] for m in range(len(worlds))]
