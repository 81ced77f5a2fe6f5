"""The compiled LIDAR kernel's ray-disc tests per second on one core, beside the core's limit.

The kernel (:mod:`formation_env.sensors.lidar_kernel`) rasterises every circle in reach of a
robot onto the rays its angular extent (plus a margin) covers, from ray ``first`` to ray
``last``; for each such ray it first skips the ray when it already hit something nearer than
the circle's nearest point (occlusion), and otherwise runs the exact ray-circle test. The
kernel is not instrumented: the counts here are computed with numpy from the same geometry.

* **rays rasterised** (:func:`rays_rasterised`): the (robot, circle, ray) triples the kernel
  visits, from the kernel's ``first``/``last`` rule. An upper bound on the exact tests.
* **exact tests** (:func:`exact_tests`): the triples that survive the occlusion skip, found by
  replaying the kernel's candidate order (grid cells, then circle index) with each ray's running
  nearest hit. An estimate: the kernel's polynomial ``atan2``/``asin`` can move a boundary ray
  that numpy's exact functions place differently, within the 1e-7 rad margin.

Lattice worlds have no segments (walls), so every test is a ray-disc test.

Core limit: a ray-disc test is about 10 floating-point operations (two products for the
projection, two for the perpendicular distance, a compare, a square root, a subtraction and
the range checks), so one core does at most ``lanes x clock / 10`` tests per second, with
``lanes`` float64 SIMD lanes (8 with AVX-512, 4 with AVX2, 2 with SSE2, from
``/proc/cpuinfo``) and an assumed 3 GHz clock issuing one SIMD operation per cycle. It is an
order-of-magnitude yardstick (about 1.2e9 tests/s for AVX2), not a roofline: the kernel's
ray loop is branchy (occlusion skip, early outs), and its timing includes building the grid,
finding the candidates and their angular extents.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from benchmarks.timing import interleaved_medians
from formation_env.sensors import lidar, lidar_kernel
from formation_env.sensors.lidar import cast
from formation_env.sim.specs import LidarSpec
from formation_env.sim.world import WorldGeometry, lattice_world

ROBOTS = (7, 100, 1000)

#: Floating-point operations of one ray-disc test (see the module docstring).
OPS_PER_TEST = 10
#: Assumed core clock, Hz.
ASSUMED_CLOCK_HZ = 3.0e9


def _margin(spec: LidarSpec) -> float:
    """The angular margin, in rays, that :func:`formation_env.sensors.lidar.cast` gives the kernel."""
    step = 2.0 * math.pi / spec.rays
    return lidar._MARGIN_RAYS + lidar_kernel.APPROX_ERROR / step


def _candidates(geometry: WorldGeometry, spec: LidarSpec) -> dict[str, np.ndarray]:
    """Every (robot, circle) pair in reach, in the kernel's order, with its first ray and ray count.

    Order: robot, then grid cell key (the kernel's counting sort, cells of side ``cell``), then
    circle index. Returns arrays ``robot``, ``circle``, ``first`` (may be negative or past
    ``rays``: the kernel wraps), ``count``, ``nearest`` (distance to the circle's near side),
    ``dx``, ``dy`` (circle centre relative to the robot) and ``radius``.
    """
    if len(geometry.segment_a):
        raise ValueError("kernel_throughput counts ray-disc tests only: the world has segments")
    origins, centers = geometry.origins, geometry.circle_centers
    radii, owner = geometry.circle_radii, geometry.circle_owner
    rays = spec.rays
    step = 2.0 * math.pi / rays
    margin = _margin(spec)
    m = len(centers)
    if m == 0 or len(origins) == 0:
        empty = np.zeros(0, np.int64)
        return {k: empty for k in ("robot", "circle", "first", "count")} | {
            k: np.zeros(0) for k in ("nearest", "dx", "dy", "radius")
        }
    # The kernel's grid order (same cell side, same origin of the cells).
    cell = max(1.0, (spec.range_max + float(radii.max())) / 8.0)
    lo = centers.min(axis=0)
    ny = int((centers[:, 1].max() - lo[1]) / cell) + 1
    cells = ((centers - lo) / cell).astype(np.int64)
    key = cells[:, 0] * ny + cells[:, 1]
    order = np.argsort(key, kind="stable")

    dx = centers[order][None, :, 0] - origins[:, None, 0]
    dy = centers[order][None, :, 1] - origins[:, None, 1]
    d2 = dx * dx + dy * dy
    reach = spec.range_max + radii[order] + lidar._REACH_PAD
    ok = (d2 <= reach[None, :] ** 2) & (owner[order][None, :] != np.arange(len(origins))[:, None])
    robot, slot = np.nonzero(ok)  # row-major: robot, then kernel order
    circle = order[slot]
    dx, dy, d2 = dx[robot, slot], dy[robot, slot], d2[robot, slot]
    r = radii[circle]
    dist = np.sqrt(d2)
    half = np.arcsin(np.minimum(r / dist, 1.0))
    centre = np.arctan2(dy, dx) - geometry.headings[robot] + math.pi
    first = np.ceil((centre - half) / step - margin).astype(np.int64)
    last = np.floor((centre + half) / step + margin).astype(np.int64)
    count = np.clip(last - first + 1, 0, rays)
    return {
        "robot": robot,
        "circle": circle,
        "first": first,
        "count": count,
        "nearest": dist - r,
        "dx": dx,
        "dy": dy,
        "radius": r,
    }


def rays_rasterised(geometry: WorldGeometry, spec: LidarSpec) -> int:
    """How many (robot, circle, ray) triples the kernel visits in one scan of ``geometry``."""
    return int(_candidates(geometry, spec)["count"].sum())


def exact_tests(geometry: WorldGeometry, spec: LidarSpec) -> int:
    """Estimated exact ray-disc tests of one scan: the rasterised rays not skipped as occluded.

    Replays the kernel's order: a triple is tested when the ray's nearest hit so far (over the
    circles earlier in the order) is farther than the circle's near side.
    """
    c = _candidates(geometry, spec)
    count = c["count"]
    total = int(count.sum())
    if total == 0:
        return 0
    rays = spec.rays
    # Expand each pair over its rays, in the kernel's order (pair, then ray kk = first..last).
    pair = np.repeat(np.arange(len(count)), count)
    offset = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    ray = (c["first"][pair] + offset) % rays
    robot = c["robot"][pair]
    heading = geometry.headings[robot]
    angle = -math.pi + ray * (2.0 * math.pi / rays) + heading
    ux, uy = np.cos(angle), np.sin(angle)
    dx, dy, r = c["dx"][pair], c["dy"][pair], c["radius"][pair]
    proj = ux * dx + uy * dy
    perp = np.abs(ux * dy - uy * dx)
    with np.errstate(invalid="ignore"):
        t = proj - np.sqrt((r - perp) * (r + perp))
    hit = (proj > 0.0) & (perp <= r) & (t >= 0.0) & (t <= spec.range_max)
    t = np.where(hit, t, np.inf)
    nearest = c["nearest"][pair]
    # Group by (robot, ray), keeping the kernel's order inside each group; then walk the groups
    # rank by rank (the k-th circle each ray meets), carrying each ray's running nearest hit.
    group = robot * rays + ray
    by_group = np.argsort(group, kind="stable")
    group_sorted = group[by_group]
    starts = np.r_[0, np.flatnonzero(np.diff(group_sorted)) + 1]
    sizes = np.diff(np.r_[starts, len(group_sorted)])
    rank = np.arange(len(group_sorted)) - np.repeat(starts, sizes)
    dense = np.repeat(np.arange(len(starts)), sizes)
    running = np.full(len(starts), np.inf)
    tested = 0
    for k in range(int(sizes.max())):
        sel = by_group[rank == k]
        g = dense[rank == k]
        tested += int(np.count_nonzero(running[g] > nearest[sel]))
        running[g] = np.minimum(running[g], t[sel])
    return tested


def _simd_lanes(cpuinfo: Path = Path("/proc/cpuinfo")) -> tuple[int, str]:
    """float64 SIMD lanes of this core and the instruction set they come from."""
    try:
        text = cpuinfo.read_text()
    except OSError:
        return 2, "unknown (assumed SSE2)"
    flags: set[str] = set()
    for line in text.splitlines():
        if line.startswith("flags"):
            flags = set(line.split(":", 1)[1].split())
            break
    if "avx512f" in flags:
        return 8, "AVX-512"
    if "avx2" in flags:
        return 4, "AVX2"
    return 2, "SSE2"


def _reported_mhz(cpuinfo: Path = Path("/proc/cpuinfo")) -> float | None:
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("cpu MHz"):
                return float(line.split(":", 1)[1])
    except (OSError, ValueError):
        pass
    return None


def core_limit() -> dict:
    """The assumed ray-disc tests/s limit of one core (see the module docstring)."""
    lanes, isa = _simd_lanes()
    return {
        "isa": isa,
        "float64_lanes": lanes,
        "assumed_clock_ghz": ASSUMED_CLOCK_HZ / 1e9,
        "reported_mhz": _reported_mhz(),
        "ops_per_test": OPS_PER_TEST,
        "tests_per_s_limit": lanes * ASSUMED_CLOCK_HZ / OPS_PER_TEST,
        "assumption": (
            f"{lanes} float64 lanes ({isa}) x {ASSUMED_CLOCK_HZ / 1e9:.0f} GHz x 1 SIMD op/cycle"
            f" / {OPS_PER_TEST} ops per test"
        ),
    }


def _one_thread():
    """Set numba to one thread when its threading layer is available; returns a restore callable."""
    try:
        import numba

        before = numba.get_num_threads()
        numba.set_num_threads(1)
    except (ImportError, AttributeError, ValueError, RuntimeError):
        return lambda: None
    return lambda: numba.set_num_threads(before)


def run(quick: bool = False) -> dict:
    """``{"skipped": ...}`` without numba, else ``{"rows": [...], "limit": {...}}``."""
    if not lidar_kernel.AVAILABLE:
        return {"skipped": "numba not installed: the compiled kernel is not available"}
    spec = LidarSpec()
    limit = core_limit()
    restore = _one_thread()
    try:
        geometries = {n: lattice_world(n).geometry() for n in ROBOTS}
        # threads=1: cast's default (None) is every core, which run_parallel sets for the call
        # whatever numba's own thread count says
        cases = {n: (lambda g=g: cast(g, spec, backend="numba", threads=1)) for n, g in geometries.items()}
        med = interleaved_medians(cases, rounds=3 if quick else 5, min_seconds=0.1 if quick else 0.3)
    finally:
        restore()
    rows = []
    for n, geometry in geometries.items():
        pairs = len(_candidates(geometry, spec)["count"])
        rasterised = rays_rasterised(geometry, spec)
        tests = exact_tests(geometry, spec)
        seconds = med[n]
        rows.append(
            {
                "robots": n,
                "pairs_in_reach": pairs,
                "rays_rasterised": rasterised,
                "exact_tests_est": tests,
                "scan_ms": seconds * 1e3,
                "rasterised_per_s": rasterised / seconds,
                "tests_per_s": tests / seconds,
                "fraction_of_limit": tests / seconds / limit["tests_per_s_limit"],
                "ns_per_pair": seconds / max(pairs, 1) * 1e9,
            }
        )
    return {"rows": rows, "limit": limit}
