"""``make bench``: every benchmark, printed as tables and written to JSON atomically.

Usage: ``python -m benchmarks.run [--out benchmarks/results.json] [--quick]``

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

from benchmarks import env_step, threads, world_lidar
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results.json"))
    parser.add_argument("--quick", action="store_true", help="fewer rounds (smoke run)")
    args = parser.parse_args(argv)
    results = {"machine": _machine()}
    print("## world + lidar (one core)")
    results["world_lidar"] = world_lidar.run(quick=args.quick)
    print(_table(results["world_lidar"]))
    print("\n## env.step (one core)")
    results["env_step"] = env_step.run(quick=args.quick)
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
    write_json_atomic(args.out, results)
    print(f"\nwritten {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
