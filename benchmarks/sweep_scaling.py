"""Benchmark sweep wall time against workers: local processes and Ray tasks, 1 and 2 workers.

``python -m benchmarks.sweep_scaling [--out benchmarks/sweep_scaling.json] [--figure
docs/figures/sweep_scaling.png] [--seeds 0-11] [--rounds 2]``

One fixed sweep (the thesis controller and the shipped shared policy on ``basic_4_lab`` and
``addition_lab``, 12 seeds: 48 cells), run afresh (``force``) into temporary folders with:

* ``local``, 1 and 2 worker processes (``--jobs``);
* ``ray``, 1 and 2 workers: a local Ray instance with ``num_cpus`` 1 and 2, started and shut
  down inside the timed region, as ``formation-env benchmark --backend ray`` does.

Every configuration runs ``rounds`` times, interleaved, and the median wall time is kept;
``cells.csv`` must be byte-identical across all of them (checked). The figure plots wall
time against workers per backend, and the JSON holds every round.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from benchmarks.timing import write_json_atomic
from formation_env.experiments.benchmark import (
    SweepPlan,
    parse_policies,
    parse_scenarios,
    parse_seeds,
    run_sweep,
)

POLICIES = "thesis,learned:formation"
SCENARIOS = "thesis/basic_4_lab,thesis/addition_lab"


def _one(backend: str, workers: int, plan: SweepPlan, out: Path) -> float:
    runner = None
    if backend == "ray":
        from formation_env.integrations.ray_sweep import ray_runner

        runner = ray_runner(num_cpus=workers)
    start = time.perf_counter()
    run_sweep(plan, out, jobs=workers, force=True, progress=False, figures=False, runner=runner)
    return time.perf_counter() - start


def measure(seeds: str = "0-11", rounds: int = 2, backends: tuple[str, ...] = ("local", "ray")) -> dict:
    """``{"cells", "rows": [{backend, workers, median_s, rounds_s}]}`` (module docstring)."""
    plan = SweepPlan(parse_policies(POLICIES), parse_scenarios(SCENARIOS), parse_seeds(seeds))
    configs = [(b, w) for b in backends for w in (1, 2)]
    times: dict[tuple[str, int], list[float]] = {c: [] for c in configs}
    csv = None
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(rounds):
            for backend, workers in configs:
                out = Path(tmp) / f"{backend}-{workers}-{r}"
                times[(backend, workers)].append(_one(backend, workers, plan, out))
                text = (out / "cells.csv").read_bytes()
                if csv is not None and text != csv:
                    raise AssertionError(f"{backend} x{workers}: cells.csv differs from the first run's")
                csv = text
                print(f"{backend:5s} x{workers}: {times[(backend, workers)][-1]:.1f} s", flush=True)
    rows = [
        {
            "backend": b,
            "workers": w,
            "median_s": round(statistics.median(t), 2),
            "rounds_s": [round(x, 2) for x in t],
        }
        for (b, w), t in times.items()
    ]
    return {"cells": plan.size, "policies": POLICIES, "scenarios": SCENARIOS, "seeds": seeds, "rows": rows}


def figure(result: dict, path: Path) -> Path:
    """Wall time against workers, one line per backend."""
    from matplotlib.figure import Figure

    from formation_env.viz.figure_io import save_figure

    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    for backend in dict.fromkeys(r["backend"] for r in result["rows"]):
        rows = [r for r in result["rows"] if r["backend"] == backend]
        ax.plot([r["workers"] for r in rows], [r["median_s"] for r in rows], "o-", label=backend)
        for r in rows:
            ax.annotate(
                f"{r['median_s']:.0f} s",
                (r["workers"], r["median_s"]),
                textcoords="offset points",
                xytext=(6, 4),
            )
    ax.set_xticks([1, 2])
    ax.set_xlabel("workers (CPUs)")
    ax.set_ylabel("sweep wall time, median (s)")
    ax.set_ylim(bottom=0)
    ax.set_title(f"{result['cells']}-cell benchmark sweep on this 2-core machine")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("benchmarks/sweep_scaling.json"))
    parser.add_argument("--figure", type=Path, default=Path("docs/figures/sweep_scaling.png"))
    parser.add_argument("--seeds", default="0-11")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args(argv)
    result = measure(args.seeds, args.rounds)
    write_json_atomic(args.out, result)
    figure(result, args.figure)
    print(f"wrote {args.out} and {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
