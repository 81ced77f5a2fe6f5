"""Your policy against the thesis controller in a benchmark sweep.

Shows: building a sweep from Python (:func:`formation_env.experiments.benchmark.run_sweep`, the
body of ``formation-env benchmark``): every policy on the same scenarios and seeds, one cell per
episode, then the summary with 95 % intervals and each policy paired with the first one.

``--policy`` takes any spec the command line takes: a registered name (``zero``, or ``cautious``
once ``examples/my_policy`` is installed), a trained model (``runs/x/model.zip``), or a role
mapping that gives the scenario's newcomer to a model and everyone else to the thesis controller:

    python examples/train_joiner.py                      # writes runs/examples/joiner/model.zip
    python examples/benchmark_my_policy.py --policy runs/examples/joiner/model.zip@learner+thesis
    python examples/benchmark_my_policy.py               # the shipped joiner, learned:join_near
    python examples/benchmark_my_policy.py --quick       # one scenario, two seeds (the tests)

The same sweep from the shell: ``formation-env benchmark --policies thesis,SPEC --scenarios
thesis/addition,bench/join_from_far,bench/triple_join --seeds 0-4 --out runs/examples/bench``.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from formation_env.experiments.benchmark import (
    SweepPlan,
    parse_policies,
    parse_scenarios,
    parse_seeds,
    run_sweep,
)


def _percent(text: str) -> str:
    return f"{float(text):.0%}" if text else "-"


def _metres(text: str) -> str:
    return f"{float(text):.3f} m" if text else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--policy", default="learned:join_near@learner+thesis", help="the policy spec to compare"
    )
    parser.add_argument("--out", type=Path, default=Path("runs/examples/bench"), help="sweep folder")
    parser.add_argument("--jobs", type=int, default=None, help="worker processes (default: every core)")
    parser.add_argument("--quick", action="store_true", help="thesis/addition with seeds 0-1 (the tests)")
    args = parser.parse_args()

    scenarios = "thesis/addition" if args.quick else "thesis/addition,bench/join_from_far,bench/triple_join"
    plan = SweepPlan(
        parse_policies(f"thesis,{args.policy}"),  # the first policy is the one the others are paired with
        parse_scenarios(scenarios),
        parse_seeds("0-1" if args.quick else "0-4"),
    )
    result = run_sweep(plan, args.out, jobs=args.jobs, progress=False, figures=not args.quick)
    print(
        f"{result.total} cells ({result.ran} run, {result.reused} reused) in {result.wall_time:.1f} s; wrote {args.out}"
    )

    # summary.csv: one row per (policy, scenario), each metric's mean with its interval.
    with open(args.out / "summary.csv", newline="") as file:
        for row in csv.DictReader(file):
            print(
                f"{row['policy']:<40} {row['scenario']:<16} success {_percent(row['success_rate'])} "
                f"[{_percent(row['success_low'])}, {_percent(row['success_high'])}], peak displacement "
                f"of the others {_metres(row['peak_displacement_mean'])} "
                f"[{_metres(row['peak_displacement_low'])}, {_metres(row['peak_displacement_high'])}]"
            )
    print(f"the full report, with the paired tests: {args.out / 'summary.md'}")


if __name__ == "__main__":
    main()
