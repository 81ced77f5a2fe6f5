"""One core against all: the compiled LIDAR and ``env.step`` of a 1000-robot world, and many
small worlds scanned in one call.

Rows (medians of interleaved rounds, :func:`benchmarks.timing.interleaved_medians`, so that
each ratio compares runs made side by side on the same, possibly busy, machine):

* ``kernel``: ``Lidar.scan`` (float32 readings straight from the kernel) and ``cast``
  (float64 distances) of a 1000-robot lattice (spacing 0.85 m, range 12 m, ideal sensor)
  with ``threads=1`` and with all cores.
* ``env_step``: ``env.step`` of the same lattice holding still (``lean_infos=True``, as
  ``benchmarks/env_step.py``) with ``num_threads=1`` and all cores. ``serial_ms`` is what is
  left of a one-thread step without its scan (physics, events, rewards, Python glue), which
  more threads do not shorten.
* ``vector_env_step``: the same 1000-robot world as a ``FormationVectorEnv`` with one world
  (arrays in and out: no per-agent dicts), ``num_threads=1`` and all cores.
* ``cast_many``: 64 worlds of 7 robots, ``cast_many`` (one compiled call) against 64
  ``cast`` calls, on one thread and on all cores.
* ``env_step_full_infos``: ``env.step`` of the 1000-robot lattice with the default (full)
  infos, ``num_threads=1``, ``2`` and the default (``None``: parallel where measured to win);
  target: 2 threads no slower than 1.
* ``crossover``: ``Lidar.scan`` (ideal) of one lattice of n robots on one thread and on all,
  n = 32 .. 256: where two threads start to win, the measurement behind
  ``lidar.AUTO_MIN_ROBOTS`` (below it ``threads=None`` never tries threads).
"""

from __future__ import annotations

import numpy as np

from benchmarks.env_step import make_env
from benchmarks.timing import interleaved_medians
from formation_env.sensors.lidar import Lidar, cast, cast_many
from formation_env.sim.compiled import max_threads
from formation_env.sim.specs import LidarSpec
from formation_env.sim.world import lattice_world


def _rounds(quick: bool) -> dict:
    return {"rounds": 3 if quick else 7, "min_seconds": 0.1 if quick else 0.3}


def run(quick: bool = False) -> list[dict]:
    """Measure every case; returns one row per case."""
    every = max_threads()
    rows = []
    world = lattice_world(1000)
    geometry = world.geometry()
    spec = LidarSpec()
    lidars = {1: Lidar(spec, threads=1), every: Lidar(spec, threads=every)}
    cases = {}
    for t, lidar in lidars.items():
        cases[f"scan_{t}"] = lambda lidar=lidar: lidar.scan(geometry)
        cases[f"cast_{t}"] = lambda t=t: cast(geometry, spec, threads=t)
    med = interleaved_medians(cases, **_rounds(quick))
    for kind in ("scan", "cast"):
        one, all_ = med[f"{kind}_1"], med[f"{kind}_{every}"]
        rows.append(
            {
                "case": f"kernel ({'Lidar.scan, float32' if kind == 'scan' else 'cast, float64'})",
                "robots": 1000,
                "threads": every,
                "one_thread_ms": one * 1e3,
                "all_threads_ms": all_ * 1e3,
                "speedup": one / all_,
            }
        )

    envs = {t: make_env(1000, True, num_threads=t) for t in (1, every)}
    zeros = {a: np.zeros(2, np.float32) for a in envs[1].agents}
    cases = {f"step_{t}": (lambda env=env: env.step(zeros)) for t, env in envs.items()}
    scan_env = envs[1]
    cases["scan_1"] = lambda: scan_env.lidar.scan(scan_env.world.geometry(), scan_env._sensor_rng)
    med = interleaved_medians(cases, **_rounds(quick))
    step_1, step_all = med["step_1"], med[f"step_{every}"]
    serial = step_1 - med["scan_1"]
    rows.append(
        {
            "case": "env_step",
            "robots": 1000,
            "threads": every,
            "one_thread_steps_per_s": 1.0 / step_1,
            "all_threads_steps_per_s": 1.0 / step_all,
            "speedup": step_1 / step_all,
            "one_thread_ms": step_1 * 1e3,
            "all_threads_ms": step_all * 1e3,
            "scan_ms": med["scan_1"] * 1e3,
            "serial_ms": serial * 1e3,
            "serial_fraction": serial / step_1,
        }
    )

    from benchmarks.vector_env import config as lattice_config
    from formation_env.vector import FormationVectorEnv

    vectors = {
        t: FormationVectorEnv(lattice_config(1000), num_worlds=1, seed=0, num_threads=t) for t in (1, every)
    }
    for vec in vectors.values():
        vec.reset()
    still = np.zeros(vectors[1].action_space.shape, np.float32)
    cases = {f"vec_{t}": (lambda vec=vec: vec.step(still)) for t, vec in vectors.items()}
    med = interleaved_medians(cases, **_rounds(quick))
    one, all_ = med["vec_1"], med[f"vec_{every}"]
    rows.append(
        {
            "case": "vector_env_step",
            "robots": 1000,
            "threads": every,
            "one_thread_steps_per_s": 1.0 / one,
            "all_threads_steps_per_s": 1.0 / all_,
            "speedup": one / all_,
            "one_thread_ms": one * 1e3,
            "all_threads_ms": all_ * 1e3,
        }
    )

    full = {t: make_env(1000, False, num_threads=t) for t in (1, every, None)}
    cases = {f"full_{t}": (lambda env=env: env.step(zeros)) for t, env in full.items()}
    med = interleaved_medians(cases, **_rounds(quick))
    one, many, auto = med["full_1"], med[f"full_{every}"], med["full_None"]
    rows.append(
        {
            "case": "env_step_full_infos",
            "robots": 1000,
            "threads": every,
            "one_thread_ms": one * 1e3,
            "all_threads_ms": many * 1e3,
            "default_ms": auto * 1e3,
            "speedup": one / many,
            "default_speedup": one / auto,
            "two_no_slower_ok": many <= one * 1.02,
        }
    )
    del full

    cases = {}
    sizes = (32, 64, 96, 128, 256)
    for n in sizes:
        g = lattice_world(n).geometry()
        for t, lidar in lidars.items():
            cases[f"x{n}_{t}"] = lambda g=g, lidar=lidar: lidar.scan(g)
    med = interleaved_medians(cases, **_rounds(quick))
    for n in sizes:
        rows.append(
            {
                "case": "crossover",
                "robots": n,
                "threads": every,
                "one_thread_ms": med[f"x{n}_1"] * 1e3,
                "all_threads_ms": med[f"x{n}_{every}"] * 1e3,
                "speedup": med[f"x{n}_1"] / med[f"x{n}_{every}"],
            }
        )

    small = [lattice_world(7).geometry() for _ in range(64)]
    cases = {}
    for t in (1, every):
        cases[f"many_{t}"] = lambda t=t: cast_many(small, spec, threads=t)
        cases[f"loop_{t}"] = lambda t=t: [cast(g, spec, threads=t) for g in small]
    med = interleaved_medians(cases, **_rounds(quick))
    for t in (1, every):
        rows.append(
            {
                "case": "cast_many",
                "robots": "64 x 7",
                "threads": t,
                "cast_many_ms": med[f"many_{t}"] * 1e3,
                "separate_casts_ms": med[f"loop_{t}"] * 1e3,
                "speedup": med[f"loop_{t}"] / med[f"many_{t}"],
            }
        )
    return rows
