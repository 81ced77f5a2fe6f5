"""``make bench``: every benchmark, printed as tables and written to JSON atomically.

Usage: ``python -m benchmarks.run [--out benchmarks/results.json] [--quick]``

Sections: world + LIDAR scans, ``env.step``, VMAS as an optional reference (skipped with a note
without the ``bench`` extra), the compiled kernel's ray-disc tests/s against the core's limit,
the vector env (skipped while ``formation_env.vector`` does not exist) with Chipmunk's own
step beside it, the default thread count with another process burning one core, the SB3
adapter, the thesis controller (Python against compiled, ``benchmarks/controller.py``) and the
learner env (``SingleAgentEnv`` vs ``LearnerVectorEnv``, PPO on each). ``--quick`` keeps
each section to about 20 s.

Shared machines drift in speed from hour to hour, so besides raw throughputs the
``*_at_reference`` columns rescale each throughput by this run's own naive-pymunk scan cost to
a reference machine on which that naive scan costs 0.6 ms per robot (:data:`REFERENCE_NAIVE_US`).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

from benchmarks import (
    busy,
    controller,
    env_step,
    kernel_throughput,
    learner_env,
    sb3_adapter,
    threads,
    vector_env,
    vmas_reference,
    world_lidar,
)
from benchmarks.timing import write_json_atomic

#: Naive pymunk scan cost per robot (us) on the reference machine ``*_at_reference`` scales to.
REFERENCE_NAIVE_US = 600.0


def _machine() -> dict:
    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "date": time.strftime("%Y-%m-%d"),
    }


def _table(rows: list[dict]) -> str:
    keys = list(dict.fromkeys(k for row in rows for k in row))
    lines = [" | ".join(keys), " | ".join("---" for _ in keys)]
    for row in rows:
        cells = []
        for k in keys:
            v = row.get(k, "")
            cells.append(f"{v:.3g}" if isinstance(v, float) else str(v))
        lines.append(" | ".join(cells))
    return "\n".join(lines)


def _section(results: dict, name: str, title: str, fn):
    """Print ``title``, run ``fn``, store its result as ``results[name]`` and its wall time."""
    print(f"\n## {title}", flush=True)
    start = time.perf_counter()
    results[name] = fn()
    results["section_seconds"][name] = round(time.perf_counter() - start, 1)
    return results[name]


def _took(results: dict, name: str) -> None:
    print(f"({name}: {results['section_seconds'][name]:.0f} s)", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results.json"))
    parser.add_argument("--quick", action="store_true", help="fewer rounds (smoke run)")
    args = parser.parse_args(argv)
    results: dict = {"machine": _machine(), "section_seconds": {}}
    _section(results, "world_lidar", "world + lidar (one core)", lambda: world_lidar.run(quick=args.quick))
    print(_table(results["world_lidar"]))
    _took(results, "world_lidar")
    _section(results, "env_step", "env.step (one core)", lambda: env_step.run(quick=args.quick))
    # Scale to the reference machine by the naive scan measured in this same run (module docstring).
    naive7 = next(r for r in results["world_lidar"] if r["robots"] == 7 and "naive_scan_ms" in r)
    factor = naive7["naive_scan_ms"] * 1e3 / 7 / REFERENCE_NAIVE_US
    results["speed_factor"] = {"naive_us_per_robot": naive7["naive_scan_ms"] * 1e3 / 7, "factor": factor}
    for row in results["world_lidar"]:
        if "scan_step_per_s" in row:
            row["scan_step_per_s_at_reference"] = row["scan_step_per_s"] * factor
    for row in results["env_step"]:
        row["agent_steps_per_s_at_reference"] = row["agent_steps_per_s"] * factor
        row["steps_per_s_at_reference"] = row["steps_per_s"] * factor
    print(_table(results["env_step"]))
    print(f"\n## one core vs all ({threads.max_threads()} threads)")
    results["threads"] = threads.run(quick=args.quick)
    print(_table(results["threads"]))
    print(
        f"\nnaive pymunk scan here: {naive7['naive_scan_ms'] * 1e3 / 7:.0f} us/robot; "
        f"'at_reference' columns scale by {factor:.2f} to the {REFERENCE_NAIVE_US:.0f} us/robot machine"
    )
    _took(results, "env_step")

    vmas = _section(
        results,
        "vmas_reference",
        "VMAS reference (torch threads = 1, CPU)",
        lambda: vmas_reference.run(quick=args.quick),
    )
    if "skipped" in vmas:
        print(vmas["skipped"])
    else:
        print(_table(vmas["rows"]))
        s = vmas["summary"]
        print(
            f"\nvmas {s['vmas_version']} (torch {s['torch_version']}, 1 thread): best CPU batch "
            f"{s['vmas_best_batch']} at {s['vmas_best_agent_steps_per_s']:.3g} agent-steps/s; ours / VMAS = "
            f"{s['ours_vs_vmas_batch1']:.3g}x at batch 1, {s['ours_vs_vmas_best']:.3g}x at its best batch"
        )
    _took(results, "vmas_reference")

    kernel = _section(
        results,
        "kernel_throughput",
        "compiled kernel: ray-disc tests/s on one core",
        lambda: kernel_throughput.run(quick=args.quick),
    )
    if "skipped" in kernel:
        print(kernel["skipped"])
    else:
        print(_table(kernel["rows"]))
        limit = kernel["limit"]
        print(f"\ncore limit {limit['tests_per_s_limit']:.3g} tests/s: {limit['assumption']}")
    _took(results, "kernel_throughput")

    best = None if "skipped" in vmas else vmas["summary"]["vmas_best_agent_steps_per_s"]
    vector = _section(
        results,
        "vector_env",
        "vector env (7-robot lattice worlds, lean infos)",
        lambda: vector_env.run(quick=args.quick, vmas_best=best),
    )
    if "skipped" in vector:
        print(vector["skipped"])
    else:
        print(_table(vector["rows"]))
        print()
        print(_table(vector["targets"]))
        print()
        print(_table([vector["floor"]]))
        print()
        print(_table([vector["memory"]]))
    _took(results, "vector_env")

    busy_result = _section(
        results,
        "busy",
        "busy machine: a process burns one core (default threads vs one)",
        lambda: {"skipped": busy.QUICK_NOTE} if args.quick else busy.run(),
    )
    if "skipped" in busy_result:
        print(busy_result["skipped"])
    else:
        print(_table(busy_result["rows"]))
        print()
        print(_table(busy_result["targets"]))
    _took(results, "busy")

    _section(
        results,
        "sb3_adapter",
        "SB3 adapter (rows per (world, slot))",
        lambda: sb3_adapter.run(quick=args.quick),
    )
    print(_table(results["sb3_adapter"]))
    _took(results, "sb3_adapter")

    ctrl = _section(
        results,
        "controller",
        "thesis controller: Python vs compiled (one core, us per robot-act)",
        lambda: controller.run(quick=args.quick),
    )
    print(_table(ctrl["per_robot"]))
    print()
    print(_table(ctrl["variants"]))
    print()
    print(_table([ctrl["closed_loop"]]))
    print()
    print(_table(ctrl["targets"]))
    _took(results, "controller")

    learner = _section(
        results,
        "learner_env",
        "learner env: SingleAgentEnv vs LearnerVectorEnv on join_near (one core), and PPO on each",
        lambda: learner_env.run(quick=args.quick),
    )
    print(_table(learner["steps"]))
    print()
    print(_table(learner["training"]))
    _took(results, "learner_env")

    write_json_atomic(args.out, results)
    print(f"\nwritten {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
