"""Compiled thesis controller (numba): one robot's scan -> command, row by row.

The same arithmetic as the reference per-agent path (:mod:`baselines.thesis.perception`,
:mod:`~baselines.thesis.gradient`, :mod:`~baselines.thesis.estimator`), operation for
operation, so that commands agree bit for bit (tested against it over whole episodes):

* thesis-mode bearings come from integer ray indices, so their cosines and sines are looked up
  in tables computed by numpy (``tables``); arbitrary angles (the robust fit) use libm, which
  numpy uses too on CPUs without AVX-512;
* sums follow numpy's order: ``(n, 2).sum(axis=0)`` adds row after row; the robust fit's
  ``einsum("ij,ij->i")`` is modelled by :func:`_einsum_dot` (two lanes, blocks of eight);
  the appendix estimator's 2x2 matrix-vector product (BLAS in numpy) by :func:`_matvec2`,
  whose rounding (``mode``) the caller calibrates against numpy once per process.

Layout. Rows ``i`` are (world, slot) pairs flattened (``M * K`` of them). Per row:
``scans[i]`` (rays,) float32 or float64, m, ray ``j`` at ``-pi + j 2 pi / rays`` rad in the
robot frame; ``active[i]``, ``fresh[i]`` (clear the row's memory first) and ``d[i]`` (desired
distance, m); ``sf[i]`` (:data:`N_SF`,) float64 memory: dead zone ``u_prev``, ``u_prev2``
(m/s), appendix ``mu_hat`` (m), last estimator compensation (m/s), at the ``S_*`` offsets;
``si[i]`` (2,) int64: appendix slots in use, corrected tracks in use; ``tbear[i]``, ``tmu[i]``
(tracks,) float64: the corrected estimator's tracked bearings (rad) and ``mu_hat`` (m);
``out[i]`` (2,) float32: the command, m/s, robot frame (0 for an inactive row, whose memory is
left alone).

Parameters are packed: ``lim = (min_range, max_range, no_return)`` in the scan's dtype,
``fp`` (float64) and ``ip`` (int64) at the ``F_*`` and ``I_*`` offsets, ``tables`` (4,
4 rays) the cosines and sines of :func:`~baselines.thesis.perception.thesis_index_bearing`
at the unwrapped ray indices ``-rays .. rays - 1`` (``T_COS``, ``T_SIN``, entry ``index +
rays``) and at the half indices ``-rays .. rays - 1/2`` (``T_COS_HALF``, ``T_SIN_HALF``,
entry ``2 index + 2 rays``). Without numba these functions are plain Python (correct, slow);
:mod:`baselines.thesis.batched` then runs the reference path instead.
"""

from __future__ import annotations

import math

import numpy as np

from baselines.thesis.perception import thesis_index_bearing
from formation_env.sim.compiled import AVAILABLE, maybe_jit, prange

__all__ = [
    "AVAILABLE",
    "COMPILED",
    "act_rows",
    "act_rows_parallel",
    "first_nonfinite",
    "fma",
    "matvec2",
    "matvec_modes",
    "tables",
]

# fp: float parameters
F_C, F_VMAX, F_VMIN, F_C2, F_RATE, F_DT, F_MATCH_TOL, F_MAX_SPEED, F_RADIUS, F_OUTLIER_TOL = range(10)
N_FP = 10
# ip: integer parameters
(
    I_GAP,
    I_MIN_CLUSTER,
    I_ROBUST,
    I_ESTIMATOR,
    I_RESET_EACH_SCAN,
    I_TRANSPOSE_BUG,
    I_LINE19_BUG,
    I_HAS_MAX_SPEED,
    I_MATVEC_ROWS,
    I_MATVEC_COLS,
    I_TRACKS,
) = range(11)
N_IP = 11
#: ``ip[I_ESTIMATOR]`` values.
EST_NONE, EST_APPENDIX, EST_CORRECTED = 0, 1, 2
_GN_ITERATIONS = 12  # as baselines.thesis.perception._GN_ITERATIONS
# sf: per-row float memory
S_PREV, S_PREV2, S_MU0, S_COMP = 0, 2, 4, 6
N_SF = 8
# si: per-row integer memory
L_SLOTS, L_TRACKS = 0, 1
# tables rows
T_COS, T_SIN, T_COS_HALF, T_SIN_HALF = range(4)
# work: float64 scratch rows (rays,) each
(
    W_PX, W_PY, W_W, W_PHI0, W_CX, W_CY, W_RMIN, W_RMAX, W_JX, W_JY, W_F,
    W_DIST, W_BEAR, W_BX, W_BY, W_ERR, W_MU,
) = range(17)  # fmt: skip
N_WORK = 17
# iwork: int64 scratch rows (rays,) each
(
    J_KEPT, J_UNWRAPPED, J_CSTART, J_CLEN, J_INLIERS, J_OK, J_INDEX, J_ORDER,
    J_CHOSEN, J_MATCH, J_USED,
) = range(11)  # fmt: skip
N_IWORK = 11


def _numba_jit_disabled() -> bool:
    """``NUMBA_DISABLE_JIT`` is set (numba's decorators then return plain Python)."""
    import numba

    return bool(numba.config.DISABLE_JIT)


#: Whether these functions are compiled (numba installed and its JIT not disabled).
COMPILED: bool = AVAILABLE and not _numba_jit_disabled()

try:  # an exact fused multiply-add in compiled code
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def _fma_intrinsic(typingctx, a, b, c):
        """``a * b + c`` rounded once (``llvm.fma.f64``)."""
        if not (a == types.float64 and b == types.float64 and c == types.float64):
            return None

        def codegen(context, builder, signature, args):
            double = args[0].type
            fnty = ir.FunctionType(double, [double, double, double])
            fn = builder.module.declare_intrinsic("llvm.fma", [double], fnty)
            return builder.call(fn, args)

        return types.float64(types.float64, types.float64, types.float64), codegen

except ImportError:  # pragma: no cover - exercised only without numba
    _fma_intrinsic = None

if COMPILED:

    @maybe_jit(inline=True)
    def fma(a, b, c):  # pragma: no cover - compiled
        """``a * b + c`` rounded once."""
        return _fma_intrinsic(a, b, c)

else:  # pragma: no cover - exercised only without numba

    def fma(a: float, b: float, c: float) -> float:
        """``a * b + c`` rounded once (exact rational arithmetic)."""
        from fractions import Fraction

        return float(Fraction(a) * Fraction(b) + Fraction(c))


@maybe_jit(inline=True)
def matvec2(mode, a0, a1, m0, m1):  # pragma: no cover - compiled
    """One entry ``a0 * m0 + a1 * m1`` of a 2x2 matrix-vector product, rounded as ``mode``
    says: 0 two products and a sum, 1 ``fma(a0, m0, a1 * m1)``, 2 ``fma(a1, m1, a0 * m0)``."""
    if mode == 1:
        return fma(a0, m0, a1 * m1)
    if mode == 2:
        return fma(a1, m1, a0 * m0)
    return a0 * m0 + a1 * m1


def tables(rays: int) -> np.ndarray:
    """Cosines and sines of the thesis bearings of unwrapped and half ray indices, computed by
    numpy as the reference computes them: float64, shape (4, 4 rays) (module docstring)."""
    whole = thesis_index_bearing(np.arange(-rays, rays), rays)
    half = thesis_index_bearing(np.arange(-2 * rays, 2 * rays) * 0.5, rays)
    out = np.zeros((4, 4 * rays))
    out[T_COS, : 2 * rays] = np.cos(whole)
    out[T_SIN, : 2 * rays] = np.sin(whole)
    out[T_COS_HALF] = np.cos(half)
    out[T_SIN_HALF] = np.sin(half)
    return out


def matvec_modes(probes: int = 64, seed: int = 0) -> tuple[int, int]:
    """The :func:`matvec2` modes that reproduce numpy's ``A @ mu`` and ``A.T @ mu`` for a
    C-ordered 2x2 ``A`` on this machine (BLAS may fuse a multiply-add), found on random probes;
    0 (two products and a sum) when no mode matches every probe."""
    rng = np.random.default_rng(seed)
    found = []
    for transpose in (False, True):
        agree = [True, True, True]
        for _ in range(probes):
            a = rng.normal(size=(2, 2))
            mu = rng.normal(size=2)
            want = a.T @ mu if transpose else a @ mu
            rows = a.T if transpose else a
            for mode in range(3):
                got = [matvec2(mode, rows[r, 0], rows[r, 1], mu[0], mu[1]) for r in range(2)]
                agree[mode] = agree[mode] and got[0] == want[0] and got[1] == want[1]
        found.append(next((mode for mode in range(3) if agree[mode]), 0))
    return found[0], found[1]


@maybe_jit(inline=True)
def _einsum_dot(x, y, n):  # pragma: no cover - compiled
    """``sum x[:n] * y[:n]`` in the order of numpy's ``einsum("ij,ij->i")`` inner loop: two
    lanes (even, odd positions), blocks of eight positions added last-first, a zero-padded tail
    by pairs, then ``0 + (lane0 + lane1)``."""
    acc0 = 0.0
    acc1 = 0.0
    i = 0
    while n - i >= 8:
        a = x[i + 6] * y[i + 6] + acc0
        a = x[i + 4] * y[i + 4] + a
        a = x[i + 2] * y[i + 2] + a
        acc0 = x[i] * y[i] + a
        b = x[i + 7] * y[i + 7] + acc1
        b = x[i + 5] * y[i + 5] + b
        b = x[i + 3] * y[i + 3] + b
        acc1 = x[i + 1] * y[i + 1] + b
        i += 8
    while i < n:
        acc0 = x[i] * y[i] + acc0
        if i + 1 < n:
            acc1 = x[i + 1] * y[i + 1] + acc1
        else:
            acc1 = 0.0 + acc1
        i += 2
    return 0.0 + (acc0 + acc1)


@maybe_jit(inline=True)
def _bearing(index, rays):  # pragma: no cover - compiled
    """:func:`baselines.thesis.perception.thesis_index_bearing` of one (float) index, rad."""
    return (index - rays / 2) * 2 * math.pi / rays


@maybe_jit(inline=True)
def _wrap(angle):  # pragma: no cover - compiled
    """Angle wrapped to ``[-pi, pi)``, rad, as the reference ``_wrap``."""
    return np.remainder(angle + math.pi, 2.0 * math.pi) - math.pi


@maybe_jit
def first_nonfinite(scans, active):  # pragma: no cover - compiled
    """Index of the first active row of ``scans`` (rows, rays) holding a NaN or inf, or -1."""
    for i in range(scans.shape[0]):
        if active[i]:
            row = scans[i]
            for j in range(row.shape[0]):
                if not math.isfinite(row[j]):
                    return i
    return -1


@maybe_jit
def _keep(scan, lim, kept):  # pragma: no cover - compiled
    """Write the indices of readings with ``min_range <= r <= max_range`` and ``r != no_return``
    (compared in the scan's dtype) into ``kept``; return how many."""
    lo = lim[0]
    hi = lim[1]
    none = lim[2]
    n = 0
    for i in range(scan.shape[0]):
        r = scan[i]
        if r >= lo and r <= hi and r != none:
            kept[n] = i
            n += 1
    return n


@maybe_jit
def _thesis_neighbors(scan, kept, nk, gap, min_cluster, tables, dist, bear, bx, by):  # pragma: no cover
    """Thesis-mode perception (Algorithms 1-6) of one scan's kept indices: per cluster the
    minimum reading (m), the bearing (rad) of its rounded mean index and the (x, y) there (m,
    robot frame), into ``dist``, ``bear``, ``bx``, ``by``; returns the neighbor count."""
    rays = scan.shape[0]
    n = 0
    start = 0
    while start < nk:
        end = start + 1
        while end < nk and kept[end] - kept[end - 1] <= gap:
            end += 1
        if end - start >= min_cluster:
            total = 0
            low = np.float64(scan[kept[start]])
            for p in range(start, end):
                total += kept[p]
                low = min(low, np.float64(scan[kept[p]]))
            index = int(np.rint(total / (end - start)))  # round half to even
            dist[n] = low
            bear[n] = _bearing(np.float64(index), rays)
            bx[n] = tables[T_COS, index + rays] * low
            by[n] = tables[T_SIN, index + rays] * low
            n += 1
        start = end
    return n


@maybe_jit
def _robust_clusters(kept, nk, gap, rays, unwrapped, cstart, clen):  # pragma: no cover - compiled
    """Clusters of the kept indices merged across index 0 (``hit_clusters``): the unwrapped
    indices in cluster order into ``unwrapped``, each cluster's start and length into
    ``cstart``, ``clen``; returns the cluster count."""
    m = 0
    start = 0
    while start < nk:
        end = start + 1
        while end < nk and kept[end] - kept[end - 1] <= gap:
            end += 1
        cstart[m] = start
        clen[m] = end - start
        m += 1
        start = end
    if m >= 2 and kept[0] + rays - kept[nk - 1] <= gap:  # the last cluster goes first, unwrapped
        last = clen[m - 1]
        base = cstart[m - 1]
        for p in range(last):
            unwrapped[p] = kept[base + p] - rays
        for p in range(base):
            unwrapped[last + p] = kept[p]
        clen[0] += last
        m -= 1
        for j in range(1, m):
            cstart[j] += last
    else:
        for p in range(nk):
            unwrapped[p] = kept[p]
    return m


@maybe_jit
def _fit_start(scan, unwrapped, s, size, j, radius, tol, tables, work, inliers):  # pragma: no cover
    """Initial circle of cluster ``j`` (elements ``s .. s + size - 1`` of ``unwrapped``): the
    midpoint bearing ``phi0``, the median centre distance, hit points and inlier weights."""
    rays = scan.shape[0]
    px, py, w = work[W_PX], work[W_PY], work[W_W]
    first = np.float64(unwrapped[s])
    last = np.float64(unwrapped[s + size - 1])
    phi0 = _bearing(0.5 * (first + last), rays)
    work[W_PHI0, j] = phi0
    for p in range(size):  # per-hit centre distances, sorted (into px for now)
        idx = unwrapped[s + p]
        r = np.float64(scan[idx % rays])
        delta = _bearing(np.float64(idx), rays) - phi0
        sd = r * math.sin(delta)
        v = r * math.cos(delta) + math.sqrt(max(radius * radius - sd * sd, 0.0))
        q = p - 1
        while q >= 0 and px[s + q] > v:
            px[s + q + 1] = px[s + q]
            q -= 1
        px[s + q + 1] = v
    d0 = 0.5 * (px[s + (size - 1) // 2] + px[s + size // 2])  # median
    half = unwrapped[s] + unwrapped[s + size - 1] + 2 * rays  # 2 * phi0's index, shifted
    c0x = d0 * tables[T_COS_HALF, half]
    c0y = d0 * tables[T_SIN_HALF, half]
    work[W_CX, j] = c0x
    work[W_CY, j] = c0y
    low = np.inf
    high = -np.inf
    count = 0
    for p in range(size):
        idx = unwrapped[s + p]
        r = np.float64(scan[idx % rays])
        low = min(low, r)
        high = max(high, r)
        x = r * tables[T_COS, idx + rays]
        y = r * tables[T_SIN, idx + rays]
        px[s + p] = x
        py[s + p] = y
        inlier = abs(math.hypot(x - c0x, y - c0y) - radius) <= tol  # others are spikes
        w[s + p] = 1.0 if inlier else 0.0
        if inlier:
            count += 1
    work[W_RMIN, j] = low
    work[W_RMAX, j] = high
    inliers[j] = count


@maybe_jit
def _gauss_newton(cstart, clen, m, length, radius, work, ok):  # pragma: no cover - compiled
    """``_gauss_newton`` of the reference: every cluster (padded to ``length`` positions, the
    padding repeating its last hit with weight 0) steps together until all steps are below
    1e-10 m or after ``_GN_ITERATIONS``; updates the centres and ``ok``."""
    px, py, w = work[W_PX], work[W_PY], work[W_W]
    jx, jy, f = work[W_JX], work[W_JY], work[W_F]
    cx, cy = work[W_CX], work[W_CY]
    for _ in range(_GN_ITERATIONS):
        converged = True
        for j in range(m):
            s = cstart[j]
            size = clen[j]
            for p in range(length):
                e = s + min(p, size - 1)
                weight = w[e] if p < size else 0.0
                dx = px[e] - cx[j]
                dy = py[e] - cy[j]
                rho = math.hypot(dx, dy)
                scale = weight / rho
                jx[p] = dx * scale
                jy[p] = dy * scale
                f[p] = rho - radius
            a = _einsum_dot(jx, jx, length)
            b = _einsum_dot(jx, jy, length)
            dd = _einsum_dot(jy, jy, length)
            gx = _einsum_dot(jx, f, length)
            gy = _einsum_dot(jy, f, length)
            det = a * dd - b * b
            ok[j] = ok[j] and det > 1e-12 * a * dd
            sx = (dd * gx - b * gy) / det if ok[j] else 0.0
            sy = (a * gy - b * gx) / det if ok[j] else 0.0
            cx[j] += sx
            cy[j] += sy
            if not (abs(sx) < 1e-10 and abs(sy) < 1e-10):  # m
                converged = False
        if converged:
            return


@maybe_jit
def _robust_neighbors(scan, kept, nk, ip, fp, tables, work, iwork, dist, bear, bx, by):  # pragma: no cover
    """Robust-mode perception: clusters merged across index 0, small ones dropped, a circle of
    the mast radius fitted to each (``_fit_masts``), ordered by bearing index (stable). Writes
    distance (m), bearing (rad) and (x, y) (m, robot frame) into ``dist``, ``bear``, ``bx``,
    ``by``; returns the neighbor count."""
    rays = scan.shape[0]
    radius = fp[F_RADIUS]
    tol = fp[F_OUTLIER_TOL]
    unwrapped, cstart, clen = iwork[J_UNWRAPPED], iwork[J_CSTART], iwork[J_CLEN]
    inliers, ok, index, order = iwork[J_INLIERS], iwork[J_OK], iwork[J_INDEX], iwork[J_ORDER]
    m_all = _robust_clusters(kept, nk, ip[I_GAP], rays, unwrapped, cstart, clen)
    m = 0
    for j in range(m_all):  # drop small clusters, keeping the order
        if clen[j] >= ip[I_MIN_CLUSTER]:
            cstart[m] = cstart[j]
            clen[m] = clen[j]
            m += 1
    if m == 0:
        return 0
    length = 0
    for j in range(m):
        length = max(length, clen[j])
        _fit_start(scan, unwrapped, cstart[j], clen[j], j, radius, tol, tables, work, inliers)
        ok[j] = 1
    _gauss_newton(cstart, clen, m, length, radius, work, ok)
    phi0, cx, cy, rmin, rmax = work[W_PHI0], work[W_CX], work[W_CY], work[W_RMIN], work[W_RMAX]
    fit_d, fit_b = work[W_JX], work[W_JY]  # free after the fit
    increment = 2.0 * math.pi / rays
    for j in range(m):  # accept the fit, or fall back to the midpoint bearing and min reading
        first = np.float64(unwrapped[cstart[j]])
        last = np.float64(unwrapped[cstart[j] + clen[j] - 1])
        good = ok[j] != 0 and math.isfinite(cx[j]) and math.isfinite(cy[j]) and inliers[j] >= 2
        distance = math.hypot(cx[j], cy[j]) - radius
        phi = phi0[j] + np.remainder(math.atan2(cy[j], cx[j]) - phi0[j] + math.pi, 2 * math.pi) - math.pi
        good = good and phi >= _bearing(first - 1, rays) and phi <= _bearing(last + 1, rays)
        good = good and math.isfinite(distance) and distance >= rmin[j] - tol
        good = good and distance <= rmax[j] and distance > 0.0
        fit_d[j] = distance if good else rmin[j]
        fit_b[j] = _wrap(phi if good else phi0[j])
        index[j] = int(np.rint((fit_b[j] + math.pi) / increment)) % rays
        q = j - 1  # stable insertion sort by bearing index
        while q >= 0 and index[order[q]] > index[j]:
            order[q + 1] = order[q]
            q -= 1
        order[q + 1] = j
    for p in range(m):
        j = order[p]
        dist[p] = fit_d[j]
        bear[p] = fit_b[j]
        bx[p] = math.cos(fit_b[j]) * fit_d[j]
        by[p] = math.sin(fit_b[j]) * fit_d[j]
    return m


@maybe_jit
def _appendix(n, dist, bx, by, err, ip, fp, sf, si):  # pragma: no cover - compiled
    """Appendix estimator step of one row (``AppendixEstimator.__call__``): updates ``mu_hat``
    (``sf[S_MU0:S_MU0 + 2]``), the slot count ``si[L_SLOTS]`` and the compensation."""
    slots = 0 if n < 2 else (1 if n == 2 else 2)
    if ip[I_RESET_EACH_SCAN] != 0 or slots != si[L_SLOTS]:
        sf[S_MU0] = 0.0
        sf[S_MU0 + 1] = 0.0
    si[L_SLOTS] = slots
    sf[S_COMP] = 0.0
    sf[S_COMP + 1] = 0.0
    if slots == 0:
        return
    c2, rate, dt = fp[F_C2], fp[F_RATE], fp[F_DT]
    base = bx[0] < 0 and by[0] < 0 and bx[n - 1] < 0 and by[n - 1] > 0
    k0, k1 = 0, -1
    if n == 2 and base:
        k0 = n - 1
    elif n > 2 and base and bx[n - 2] > 0:
        k0, k1 = n - 1, n - 2
    mu0 = sf[S_MU0]
    mu0 += rate * (err[k0] - mu0) * dt
    sf[S_MU0] = mu0
    r00 = bx[k0] / dist[k0]
    r01 = by[k0] / dist[k0]
    if slots == 1:
        sf[S_COMP] = -c2 * r00 * mu0
        sf[S_COMP + 1] = -c2 * r01 * mu0
        return
    mu1 = sf[S_MU0 + 1]
    r10 = 0.0
    r11 = 0.0
    if k1 >= 0:
        mu1 += rate * (err[k1] - mu1) * dt
        r10 = bx[k1] / dist[k1]
        r11 = by[k1] / dist[k1]
    elif ip[I_LINE19_BUG] != 0:
        mu1 += rate * mu1 * dt  # Algorithm 8 line 19
    else:
        mu1 = 0.0
    sf[S_MU0 + 1] = mu1
    if ip[I_TRANSPOSE_BUG] != 0:  # rows @ mu
        p0 = matvec2(ip[I_MATVEC_ROWS], r00, r01, mu0, mu1)
        p1 = matvec2(ip[I_MATVEC_ROWS], r10, r11, mu0, mu1)
    else:  # rows.T @ mu
        p0 = matvec2(ip[I_MATVEC_COLS], r00, r10, mu0, mu1)
        p1 = matvec2(ip[I_MATVEC_COLS], r01, r11, mu0, mu1)
    sf[S_COMP] = -c2 * p0
    sf[S_COMP + 1] = -c2 * p1


@maybe_jit
def _corrected(n, dist, bear, bx, by, err, fp, sf, si, tbear, tmu, work, iwork):  # pragma: no cover
    """Corrected estimator step of one row (``CorrectedEstimator.__call__``): the neighbors
    with bearing in ``[0, pi)``, greedy nearest-bearing association with the row's tracks
    (``tbear``, ``tmu``, ``si[L_TRACKS]`` of them), updated tracks and the compensation."""
    c2, rate, dt, tol = fp[F_C2], fp[F_RATE], fp[F_DT], fp[F_MATCH_TOL]
    chosen, match, used = iwork[J_CHOSEN], iwork[J_MATCH], iwork[J_USED]
    prev = si[L_TRACKS]
    m = 0
    for k in range(n):
        if by[k] > 0 or (by[k] == 0 and bx[k] > 0):
            chosen[m] = k
            match[m] = -1
            m += 1
    for j in range(prev):
        used[j] = 0
    if prev > 0:
        while True:  # the closest free pair (first in flat order on ties), while within tol
            best = np.inf
            bq = -1
            bj = -1
            for q in range(m):
                if match[q] < 0:
                    for j in range(prev):
                        if used[j] == 0:
                            diff = abs(np.remainder(bear[chosen[q]] - tbear[j] + np.pi, 2 * np.pi) - np.pi)
                            if diff < best:
                                best, bq, bj = diff, q, j
            if bq < 0 or best > tol:
                break
            match[bq] = bj
            used[bj] = 1
    mu = work[W_MU]
    for q in range(m):
        old = tmu[match[q]] if match[q] >= 0 else 0.0
        mu[q] = old + rate * (err[chosen[q]] - old) * dt
    sx = 0.0
    sy = 0.0
    for q in range(m):
        k = chosen[q]
        tbear[q] = bear[k]
        tmu[q] = mu[q]
        tx = bx[k] / dist[k] * mu[q]
        ty = by[k] / dist[k] * mu[q]
        sx = tx if q == 0 else sx + tx
        sy = ty if q == 0 else sy + ty
    si[L_TRACKS] = m
    sf[S_COMP] = -c2 * sx if m > 0 else 0.0
    sf[S_COMP + 1] = -c2 * sy if m > 0 else 0.0


@maybe_jit(inline=True)
def _limit(u, total, v_max, v_min):  # pragma: no cover - compiled
    """Saturation and dead zone of one component (``baselines.thesis.gradient.limit``), m/s."""
    if u > v_max:
        return v_max
    if u < -v_max:
        return -v_max
    if total > -v_min and total < v_min:
        return 0.0
    return u


@maybe_jit
def _act_row(scan, fresh, d, lim, fp, ip, tables, sf, si, tbear, tmu, out, work, iwork):  # pragma: no cover
    """Command of one row (module docstring): perception, gradient law, estimator, dead zone,
    saturation and the max-speed clip; updates the row's memory (``sf``, ``si``, tracks)."""
    if fresh:
        for q in range(N_SF):
            sf[q] = 0.0
        si[L_SLOTS] = 0
        si[L_TRACKS] = 0
    kept = iwork[J_KEPT]
    dist, bear, bx, by, err = work[W_DIST], work[W_BEAR], work[W_BX], work[W_BY], work[W_ERR]
    nk = _keep(scan, lim, kept)
    n = 0
    if nk > 0 and ip[I_ROBUST] != 0:
        n = _robust_neighbors(scan, kept, nk, ip, fp, tables, work, iwork, dist, bear, bx, by)
    elif nk > 0:
        n = _thesis_neighbors(scan, kept, nk, ip[I_GAP], ip[I_MIN_CLUSTER], tables, dist, bear, bx, by)
    ux = 0.0
    uy = 0.0
    for k in range(n):  # u = c * sum_k unit_k * e_k, summed row after row
        err[k] = dist[k] - d
        tx = bx[k] / dist[k] * err[k]
        ty = by[k] / dist[k] * err[k]
        ux = tx if k == 0 else ux + tx
        uy = ty if k == 0 else uy + ty
    if n > 0:
        ux = fp[F_C] * ux
        uy = fp[F_C] * uy
    est = ip[I_ESTIMATOR]
    if est != EST_NONE:
        if est == EST_APPENDIX:
            _appendix(n, dist, bx, by, err, ip, fp, sf, si)
        else:
            _corrected(n, dist, bear, bx, by, err, fp, sf, si, tbear, tmu, work, iwork)
        ux = ux + sf[S_COMP]
        uy = uy + sf[S_COMP + 1]
    v_max, v_min = fp[F_VMAX], fp[F_VMIN]
    ox = _limit(ux, ux + sf[S_PREV] + sf[S_PREV2], v_max, v_min)
    oy = _limit(uy, uy + sf[S_PREV + 1] + sf[S_PREV2 + 1], v_max, v_min)
    sf[S_PREV2] = sf[S_PREV]
    sf[S_PREV2 + 1] = sf[S_PREV + 1]
    sf[S_PREV] = ox
    sf[S_PREV + 1] = oy
    if ip[I_HAS_MAX_SPEED] != 0:
        top = fp[F_MAX_SPEED]
        ox = min(max(ox, -top), top)
        oy = min(max(oy, -top), top)
    out[0] = ox
    out[1] = oy


@maybe_jit
def _rows(
    start, stop, scans, active, fresh, d, lim, fp, ip, tables, sf, si, tbear, tmu, out
):  # pragma: no cover
    """Rows ``start .. stop - 1`` with their own scratch; inactive rows get 0 commands."""
    rays = scans.shape[1]
    work = np.empty((N_WORK, rays))
    iwork = np.empty((N_IWORK, rays), dtype=np.int64)
    for i in range(start, stop):
        if active[i]:
            _act_row(
                scans[i],
                fresh[i],
                d[i],
                lim,
                fp,
                ip,
                tables,
                sf[i],
                si[i],
                tbear[i],
                tmu[i],
                out[i],
                work,
                iwork,
            )
        else:
            out[i, 0] = 0.0
            out[i, 1] = 0.0


@maybe_jit
def act_rows(scans, active, fresh, d, lim, fp, ip, tables, sf, si, tbear, tmu, out):  # pragma: no cover
    """Commands of every row into ``out`` (rows, 2) float32, on the calling thread."""
    _rows(0, scans.shape[0], scans, active, fresh, d, lim, fp, ip, tables, sf, si, tbear, tmu, out)


@maybe_jit(parallel=True)
def act_rows_parallel(
    scans, active, fresh, d, lim, fp, ip, tables, sf, si, tbear, tmu, out, chunk
):  # pragma: no cover
    """:func:`act_rows` on numba's threads, ``chunk`` rows per task (same results)."""
    rows = scans.shape[0]
    tasks = (rows + chunk - 1) // chunk
    for t in prange(tasks):
        _rows(
            t * chunk,
            min(rows, (t + 1) * chunk),
            scans,
            active,
            fresh,
            d,
            lim,
            fp,
            ip,
            tables,
            sf,
            si,
            tbear,
            tmu,
            out,
        )
