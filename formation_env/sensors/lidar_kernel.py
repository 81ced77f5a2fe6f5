"""Compiled LIDAR kernel (numba): the same closed-form geometry as :func:`formation_env.sensors.lidar.cast`.

The numpy kernel in :mod:`formation_env.sensors.lidar` is vectorised across all robots at once but
pays a fixed cost per numpy call and materialises every (robot, target, ray) triple. This
kernel loops robot by robot in compiled code: candidate circles come from a uniform grid
(cells of side ``cell``), each candidate in reach is rasterised onto the rays its angular extent
covers and intersected exactly, keeping the nearest hit per ray. Results agree with the numpy
kernel and with pymunk's ``segment_query_first`` to within float round-off (1e-9 m is tested).

Used automatically when numba is installed (``Lidar(backend="auto")``); without numba the
numpy kernel runs. ``FORMATION_ENV_LIDAR=numpy`` forces the numpy kernel.
"""

from __future__ import annotations

import math

import numpy as np

from formation_env.sim.compiled import AVAILABLE, maybe_jit

__all__ = ["AVAILABLE", "cast_compiled", "ideal_readings"]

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
    k, i, step, h, ch, sh, rotated, has_jitter, jitter, cos_table, sin_table
):  # pragma: no cover
    """World-frame unit direction of robot i's ray k (heading h, optional bearing jitter)."""
    if has_jitter:
        a = -math.pi + k * step + jitter[i, k] + h
        return math.cos(a), math.sin(a)
    if rotated:
        return ch * cos_table[k] - sh * sin_table[k], sh * cos_table[k] + ch * sin_table[k]
    return cos_table[k], sin_table[k]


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
    cell,
    out,
):  # pragma: no cover - compiled; covered through cast_compiled
    n = origins.shape[0]
    rays = cos_table.shape[0]
    step = _TWO_PI / rays
    inv_step = 1.0 / step
    has_jitter = jitter.shape[0] > 0
    m = centers.shape[0]

    # ---- uniform grid over the circles (counting sort by cell) ---------------------------
    if m > 0:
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
        counts = np.zeros(nx * ny + 1, np.int64)
        keys = np.empty(m, np.int64)
        for j in range(m):
            key = int((centers[j, 0] - xmin) / cell) * ny + int((centers[j, 1] - ymin) / cell)
            keys[j] = key
            counts[key + 1] += 1
        for c in range(nx * ny):
            counts[c + 1] += counts[c]
        order = np.empty(m, np.int64)
        fill = counts[:-1].copy()
        for j in range(m):
            order[fill[keys[j]]] = j
            fill[keys[j]] += 1
    else:
        xmin = ymin = 0.0
        rmax = 0.0
        nx = ny = 0
        counts = np.zeros(1, np.int64)
        order = np.empty(0, np.int64)

    cand_dx = np.empty(m)
    cand_dy = np.empty(m)
    cand_d2 = np.empty(m)
    cand_r = np.empty(m)
    cand_half = np.empty(m)
    cand_center = np.empty(m)
    cand_near = np.empty(m)
    for i in range(n):
        ox = origins[i, 0]
        oy = origins[i, 1]
        h = headings[i]
        ch = math.cos(h)
        sh = math.sin(h)
        row = out[i]

        # ---- circles ---------------------------------------------------------------------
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
                        k, i, step, h, ch, sh, rotated, has_jitter, jitter, cos_table, sin_table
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

        # ---- segments --------------------------------------------------------------------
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
                    k, i, step, h, ch, sh, rotated, has_jitter, jitter, cos_table, sin_table
                )
                denom = ux * ey - uy * ex
                if denom == 0.0:
                    continue
                t = (ax * ey - ay * ex) / denom
                u = (ax * uy - ay * ux) / denom
                if t >= 0.0 and t <= range_max and u >= 0.0 and u <= 1.0 and t < row[k]:
                    row[k] = t


_compiled = _cast_impl if AVAILABLE else None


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


def _f64(a: np.ndarray, ndim: int) -> np.ndarray:
    """``a`` as C-contiguous float64 with ``ndim`` dimensions (no copy when it already is)."""
    if a.dtype == np.float64 and a.flags.c_contiguous and a.ndim == ndim:
        return a
    return np.ascontiguousarray(a, dtype=np.float64).reshape((-1, 2) if ndim == 2 else (-1,))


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
) -> np.ndarray:
    """First-hit distances, float64 (N, rays), ``inf`` for no hit (see :func:`lidar.cast`)."""
    if _compiled is None:
        raise RuntimeError("numba is not installed; use the numpy LIDAR kernel")
    n, rays = len(origins), len(cos_table)
    out = np.full((n, rays), np.inf)
    # Cells of about two lattice spacings keep the candidate loop short at any range.
    cell = max(1.0, (range_max + float(radii.max(initial=0.0))) / 8.0)
    jit = _NO_JITTER if jitter is None else np.ascontiguousarray(jitter, dtype=np.float64)
    _compiled(
        _f64(origins, 2),
        _f64(headings, 1),
        bool(rotated),
        cos_table,
        sin_table,
        jit,
        _f64(centers, 2),
        _f64(radii, 1),
        owner
        if owner.dtype == np.int64 and owner.flags.c_contiguous
        else np.ascontiguousarray(owner, np.int64),
        _f64(seg_a, 2),
        _f64(seg_b, 2),
        float(range_max),
        float(reach_pad),
        float(margin),
        float(cell),
        out,
    )
    return out
