"""``FormationVectorEnv`` throughput and memory beside the ``FormationParallelEnv``.

Each world is the 7-robot lattice of :func:`benchmarks.env_step.make_env` (spacing 0.85 m,
``lean_infos=True``, zero actions). For ``M`` = 1, 16, 64, 256 worlds, once with
``num_threads=1`` and once with all cores (``num_threads=None``):

* agent-steps/s = ``M x 7 / step time``, and its ratio to the ParallelEnv's 7-robot step measured
  in the same interleaved rounds;
* cost per world-step = ``step time / M`` (us), and its flatness = max / min over M = 16..256
  (target <= 1.3: the per-world cost should not grow with the batch).

Targets at ``M = 64``: >= 5x the ParallelEnv and >= 15x VMAS's best CPU batch (from
:mod:`benchmarks.vmas_reference` in the same run, when VMAS is installed).

Chipmunk's own step (:func:`measure_floor`, one thread): for the ``M = 64`` worlds of the
vector env (a second env in the same state: seed 0, robots holding still), the
``world.physics_substeps`` ``cpSpaceStep`` calls of every world alone, and pymunk's public
``Space.step`` for the same calls, beside the vector env's step and its packed scan (the
kernel call alone), in the same interleaved rounds; per world-step in us. What is left of the
vector env's step after Chipmunk and the scan is its Python and pymunk-call overhead.

Memory (:func:`measure_memory`): in a fresh subprocess, after a warm-up that compiles the
kernels, the tracemalloc peak and the RSS growth of constructing ``M = 1024`` worlds, resetting
them and stepping 5 times; bytes per world, and whether the whole process peaks under 2 GiB.
"""

from __future__ import annotations

import importlib
import inspect
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from benchmarks.env_step import make_env
from benchmarks.timing import interleaved_medians

#: The note of a run where :mod:`formation_env.vector` does not exist yet.
SKIP_NOTE = "formation_env.vector not available: the vector env benchmark was skipped"

ROBOTS = 7
WORLDS = (1, 16, 64, 256)
FLAT_WORLDS = (16, 64, 256)
TARGET_WORLDS = 64
TARGET_VS_PARALLEL = 5.0
TARGET_VS_VMAS = 15.0
TARGET_FLATNESS = 1.3
MEMORY_WORLDS = 1024
MEMORY_BUDGET = 2 * 1024**3


def config(n: int = ROBOTS) -> dict:
    """The scenario of :func:`benchmarks.env_step.make_env`: a lattice of ``n`` robots, long episode."""
    return {
        "name": f"bench_{n}",
        "world": {"max_time": 1e6},
        "agents": {"lattice": {"n": n, "spacing": 0.85}},
    }


def _import_vector():
    """``FormationVectorEnv``, or ``None`` while :mod:`formation_env.vector` cannot be imported."""
    try:
        return importlib.import_module("formation_env.vector").FormationVectorEnv
    except (ImportError, AttributeError):
        return None


def _numba_threads():
    """(get, set) of numba's thread count, or ``None`` without numba's threading layer."""
    try:
        import numba

        numba.get_num_threads()
    except (ImportError, AttributeError, ValueError, RuntimeError):
        return None
    return numba.get_num_threads, numba.set_num_threads


def make_vector_env(cls, worlds: int, threads: int | None):
    """A reset ``cls`` of ``worlds`` 7-robot lattices and its zero actions.

    ``lean_infos=True`` is passed when the constructor takes it (the vector env's infos are
    lean by construction otherwise); ``num_threads`` only when it is not None (all cores).
    """
    kwargs: dict = {"num_worlds": worlds}
    if "lean_infos" in inspect.signature(cls).parameters:
        kwargs["lean_infos"] = True
    if threads is not None:
        kwargs["num_threads"] = threads
    env = cls(config(), **kwargs)
    env.reset(seed=0)
    return env, np.zeros((worlds, env.num_slots, 2), np.float32)


def _vector_case(cls, worlds: int, threads: int | None):
    env, actions = make_vector_env(cls, worlds, threads)
    return lambda: env.step(actions)


def measure_threads(cls, threads: int | None, quick: bool) -> list[dict]:
    """One row per ``M`` for one ``num_threads`` setting, with the ParallelEnv interleaved.

    A setting the env rejects gives one row with the error instead.
    """
    label = "1" if threads == 1 else "all"
    try:
        cases = {f"vector_{m}": _vector_case(cls, m, threads) for m in WORLDS}
    except Exception as error:  # reported in the results; the other setting still runs
        return [{"threads": label, "error": f"{type(error).__name__}: {error}"}]
    parallel = make_env(ROBOTS, lean=True)
    zeros = {a: np.zeros(2, np.float32) for a in parallel.agents}
    cases["parallel"] = lambda: parallel.step(zeros)
    med = interleaved_medians(cases, rounds=2 if quick else 5, min_seconds=0.1 if quick else 0.3)
    parallel_rate = ROBOTS / med["parallel"]
    rows = []
    for m in WORLDS:
        t = med[f"vector_{m}"]
        rows.append(
            {
                "threads": label,
                "worlds": m,
                "step_ms": t * 1e3,
                "agent_steps_per_s": m * ROBOTS / t,
                "vs_parallel_env": m * ROBOTS / t / parallel_rate,
                "us_per_world_step": t / m * 1e6,
                "parallel_env_agent_steps_per_s": parallel_rate,
            }
        )
    return rows


def measure_floor(cls, quick: bool, worlds: int = TARGET_WORLDS) -> dict:
    """The vector env's step beside Chipmunk's own steps of the same worlds (module docstring)."""
    from pymunk._chipmunk import lib as chipmunk

    env, actions = make_vector_env(cls, worlds, 1)
    twin, _ = make_vector_env(cls, worlds, 1)  # the same state, stepped by Chipmunk alone
    env.step(actions)
    twin.step(actions)
    spaces_ = [w.world.space for w in twin.worlds]
    handles = [s._space for s in spaces_]
    substeps = twin.config.world.physics_substeps
    dt = twin.config.world.control_dt / substeps
    step = chipmunk.cpSpaceStep

    def chipmunk_only():
        for h in handles:
            for _ in range(substeps):
                step(h, dt)

    def pymunk_api():
        for space in spaces_:
            for _ in range(substeps):
                space.step(dt)

    cases = {"vector": lambda: env.step(actions), "cpSpaceStep": chipmunk_only, "Space.step": pymunk_api}
    packed = env._quiet_scan()
    if packed is not None:
        origins = env._quiet_positions.copy()
        cases["scan"] = lambda: packed.scan(origins)
    med = interleaved_medians(cases, rounds=3 if quick else 7, min_seconds=0.1 if quick else 0.3)
    per = {name: t / worlds * 1e6 for name, t in med.items()}
    out = {
        "worlds": worlds,
        "robots_per_world": ROBOTS,
        "vector_us_per_world_step": per["vector"],
        "cpSpaceStep_us_per_world_step": per["cpSpaceStep"],
        "Space.step_us_per_world_step": per["Space.step"],
        "vector_over_cpSpaceStep": per["vector"] / per["cpSpaceStep"],
    }
    if "scan" in per:
        out["packed_scan_us_per_world"] = per["scan"]
        out["rest_us_per_world_step"] = per["vector"] - per["cpSpaceStep"] - per["scan"]
    return out


def _flatness(rows: list[dict]) -> float:
    costs = [row["us_per_world_step"] for row in rows if row["worlds"] in FLAT_WORLDS]
    return max(costs) / min(costs)


def targets(rows: list[dict], vmas_best: float | None) -> list[dict]:
    """The target lines of each thread setting (see the module docstring)."""
    out = []
    for threads in dict.fromkeys(row["threads"] for row in rows if "error" not in row):
        mine = [row for row in rows if row["threads"] == threads]
        at = next(row for row in mine if row["worlds"] == TARGET_WORLDS)
        flat = _flatness(mine)
        line = {
            "threads": threads,
            "flatness_16_256": flat,
            "flat_ok": flat <= TARGET_FLATNESS,
            f"vs_parallel_at_{TARGET_WORLDS}": at["vs_parallel_env"],
            "parallel_ok": at["vs_parallel_env"] >= TARGET_VS_PARALLEL,
        }
        if vmas_best:
            ratio = at["agent_steps_per_s"] / vmas_best
            line[f"vs_vmas_best_at_{TARGET_WORLDS}"] = ratio
            line["vmas_ok"] = ratio >= TARGET_VS_VMAS
        else:
            line["vmas_ok"] = "no VMAS result in this run"
        out.append(line)
    return out


_MEMORY_SCRIPT = r"""
import json, sys, tracemalloc
import numpy as np
from benchmarks.vector_env import make_vector_env
from formation_env.vector import FormationVectorEnv

def status(field):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    return 0

worlds = int(sys.argv[1])
warm, actions = make_vector_env(FormationVectorEnv, 1, None)
warm.step(actions)
del warm
rss0 = status("VmRSS")
tracemalloc.start()
env, actions = make_vector_env(FormationVectorEnv, worlds, None)
for _ in range(5):
    env.step(actions)
_, peak = tracemalloc.get_traced_memory()
tracemalloc.stop()
own = env.memory_bytes() if hasattr(env, "memory_bytes") else None
print(json.dumps({"rss_before": rss0, "rss_after": status("VmRSS"), "rss_peak": status("VmHWM"),
                  "tracemalloc_peak": peak, "memory_bytes": own}))
"""


def measure_memory(worlds: int = MEMORY_WORLDS) -> dict:
    """Memory of ``worlds`` 7-robot worlds, measured in a fresh subprocess (module docstring)."""
    done = subprocess.run(
        [sys.executable, "-c", _MEMORY_SCRIPT, str(worlds)],
        capture_output=True,
        text=True,
        check=False,
        cwd=Path(__file__).resolve().parents[1],
        timeout=600,
    )
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["?"])[-1]
        return {"worlds": worlds, "error": tail}
    raw = json.loads(done.stdout.strip().splitlines()[-1])
    rss_delta = raw["rss_after"] - raw["rss_before"]
    out = {
        "worlds": worlds,
        "rss_delta_bytes": rss_delta,
        "rss_delta_per_world": rss_delta / worlds,
        "tracemalloc_peak_bytes": raw["tracemalloc_peak"],
        "tracemalloc_peak_per_world": raw["tracemalloc_peak"] / worlds,
        "process_peak_rss_bytes": raw["rss_peak"],
        "bytes_per_world": max(rss_delta, raw["tracemalloc_peak"]) / worlds,
        "fits_2_gib": raw["rss_peak"] <= MEMORY_BUDGET,
    }
    if raw["memory_bytes"] is not None:
        out["env_memory_bytes_per_world"] = raw["memory_bytes"] / worlds
    return out


def run(quick: bool = False, vmas_best: float | None = None) -> dict:
    """``{"skipped": note}`` without :mod:`formation_env.vector`, else rows, targets and memory.

    ``vmas_best``: VMAS's best CPU agent-steps/s from the same run, for the VMAS target line.
    """
    cls = _import_vector()
    if cls is None:
        return {"skipped": SKIP_NOTE}
    numba_threads = _numba_threads()
    before = numba_threads[0]() if numba_threads else None
    rows = []
    try:
        for threads in (1, None):
            rows += measure_threads(cls, threads, quick)
    finally:
        if numba_threads:
            numba_threads[1](before)
    return {
        "rows": rows,
        "targets": targets(rows, vmas_best),
        "floor": measure_floor(cls, quick),
        "memory": measure_memory(),
    }
