"""World and LIDAR throughput on triangular lattices (spacing 0.85 m), side by side.

"World scan" = read the geometry from pymunk, cast every ray of every robot, apply the sensor
model. "Agent-step" = one robot's share of a world scan plus one control period of physics.
Kernels: ``numba`` (compiled, :mod:`formation_env.sensors.lidar_kernel`), ``numpy`` (vectorised,
:func:`formation_env.sensors.lidar.cast`) and the naive reference that casts each ray with pymunk's
``Space.segment_query_first`` (7 and 100 robots only: it is slow). One thread throughout
(``benchmarks/threads.py`` compares one core with all).
"""

from __future__ import annotations

from benchmarks.timing import interleaved_medians
from formation_env.sensors.lidar import Lidar, pymunk_cast, to_readings
from formation_env.sensors.lidar_kernel import AVAILABLE as NUMBA
from formation_env.sim.specs import LidarSpec
from formation_env.sim.world import lattice_world


def _kernels() -> tuple[str, ...]:
    return ("numba", "numpy") if NUMBA else ("numpy",)


def run(quick: bool = False) -> list[dict]:
    """Measure every case; returns one row per (robot count, range)."""
    rows = []
    spec = LidarSpec()
    for n, naive in ((7, True), (100, True), (1000, False)):
        world = lattice_world(n)
        cases = {}
        for kernel in _kernels():
            lidar = Lidar(spec, backend=kernel, threads=1)
            cases[f"scan_{kernel}"] = lambda world=world, lidar=lidar: lidar.scan(world.geometry())
        best = Lidar(spec, threads=1)

        def scan_and_step(world=world, lidar=best):
            lidar.scan(world.geometry())
            world.step()

        cases["scan_step"] = scan_and_step
        if naive:
            cases["naive"] = lambda world=world: to_readings(pymunk_cast(world, spec), spec)
        med = interleaved_medians(
            cases, rounds=3 if quick or n == 1000 else 5, min_seconds=0.1 if quick else 0.3
        )
        row: dict = {"robots": n, "range_max": spec.range_max}
        for kernel in _kernels():
            row[f"{kernel}_scan_ms"] = med[f"scan_{kernel}"] * 1e3
            row[f"{kernel}_us_per_robot"] = med[f"scan_{kernel}"] / n * 1e6
        row["scan_step_per_s"] = 1.0 / med["scan_step"]
        row["agent_steps_per_s"] = n / med["scan_step"]
        if naive:
            row["naive_scan_ms"] = med["naive"] * 1e3
            for kernel in _kernels():
                row[f"{kernel}_speedup_vs_naive"] = med["naive"] / med[f"scan_{kernel}"]
        rows.append(row)
    # Same lattice at a short range: targets in reach per robot stay constant, so this shows
    # the grid keeping the cost per robot flat when the work per robot is flat.
    short = LidarSpec(range_max=1.5)
    for n in (7, 1000):
        world = lattice_world(n)
        lidars = {k: Lidar(short, backend=k, threads=1) for k in _kernels()}
        cases = {k: (lambda w=world, s=lidar: s.scan(w.geometry())) for k, lidar in lidars.items()}
        med = interleaved_medians(cases, rounds=3, min_seconds=0.1 if quick else 0.3)
        row = {"robots": n, "range_max": 1.5}
        for kernel in _kernels():
            row[f"{kernel}_us_per_robot"] = med[kernel] / n * 1e6
        rows.append(row)
    return rows
