"""End-to-end ``env.step`` throughput (scan + physics + events + rewards + infos).

Robots on a triangular lattice (spacing 0.85 m) holding still (zero actions): the cost of the
environment itself, without a policy. 1000 robots are measured with ``lean_infos=True`` as in
training; 7 robots both ways.

The 7-robot rows also stand beside two references measured in the same rounds: the env
scanning with one pymunk ray query per ray (``speedup_vs_pymunk_scan_env``), and a naive
pymunk-ray world (``speedup_vs_naive_world``, target 20x for the full-infos step): the same
lattice as a bare :class:`~formation_env.sim.world.World`, each step one pymunk ray query per
ray of every robot turned into readings, and one control period of physics; no events,
rewards or infos.
"""

from __future__ import annotations

import numpy as np

import formation_env
from benchmarks.timing import interleaved_medians
from formation_env.sensors.lidar import pymunk_cast, resolve_backend, to_readings
from formation_env.sim.specs import LidarSpec
from formation_env.sim.world import lattice_world

#: Target of the 7-robot full-infos step against the naive pymunk-ray world.
TARGET_VS_NAIVE_WORLD = 20.0


def make_env(
    n: int, lean: bool, backend: str = "auto", num_threads: int | None = 1
) -> formation_env.FormationParallelEnv:
    """A lattice of ``n`` robots with a long episode, its scan on ``num_threads`` threads
    (1 by default: the rows here are one core; ``benchmarks/threads.py`` compares)."""
    config = {
        "name": f"bench_{n}",
        "world": {"max_time": 1e6},
        "agents": {"lattice": {"n": n, "spacing": 0.85}},
    }
    env = formation_env.parallel_env(config, lean_infos=lean, lidar_backend=backend, num_threads=num_threads)
    env.reset(seed=0)
    return env


def naive_world_step(n: int):
    """One step of the naive pymunk-ray world of ``n`` lattice robots (module docstring)."""
    world = lattice_world(n)
    spec = LidarSpec()

    def step() -> None:
        to_readings(pymunk_cast(world, spec), spec)
        world.step()

    return step


def run(quick: bool = False) -> list[dict]:
    """One row per (robots, infos, kernel) case; 7 robots also beside the pymunk-scan env."""
    rows = []
    for n, lean, backends in (
        (7, False, ("auto", "numpy", "pymunk")),
        (7, True, ("auto",)),
        (1000, True, ("auto", "numpy")),
    ):
        cases = {}
        for backend in backends:
            env = make_env(n, lean, backend)
            zeros = {a: np.zeros(2, np.float32) for a in env.agents}
            cases[backend] = lambda env=env, zeros=zeros: env.step(zeros)
        if n == 7:
            cases["naive_world"] = naive_world_step(n)
        med = interleaved_medians(cases, rounds=3 if quick else 5, min_seconds=0.1 if quick else 0.3)
        for backend in backends:
            row = {
                "robots": n,
                "lean_infos": lean,
                "lidar": resolve_backend(backend) if backend != "pymunk" else "pymunk",
                "step_ms": med[backend] * 1e3,
                "steps_per_s": 1.0 / med[backend],
                "agent_steps_per_s": n / med[backend],
            }
            if "pymunk" in med and backend != "pymunk":
                row["speedup_vs_pymunk_scan_env"] = med["pymunk"] / med[backend]
            if "naive_world" in med:
                row["naive_world_step_ms"] = med["naive_world"] * 1e3
                row["speedup_vs_naive_world"] = med["naive_world"] / med[backend]
                if backend == "auto" and not lean:
                    row["naive_world_target_ok"] = row["speedup_vs_naive_world"] >= TARGET_VS_NAIVE_WORLD
            rows.append(row)
    return rows
