"""A policy of your own, registered through the ``formation_env.policies`` entry point.

Shows: the package in ``examples/my_policy/`` (``spring_policy.py`` and the three lines of its
``pyproject.toml`` that register it) and what registration buys: the policy found by name by
:func:`formation_env.policies.make_policy`, with options from the spec, exactly as
``formation-env run --policy spring`` and ``formation-env benchmark --policies thesis,spring``
find it. Install the package first:

    pip install -e examples/my_policy
    python examples/register_policy.py
    python examples/register_policy.py --quick      # 20 s of simulated time (the tests)
    formation-env run thesis/basic_4 --policy spring:gain=0.8 --out runs/spring
"""

from __future__ import annotations

import argparse
import sys

import formation_env
from formation_env.analysis.metrics import compute_metrics
from formation_env.experiments.rollout import run_episode
from formation_env.policies import make_policy, policy_names, split_options


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 s episodes (the tests)")
    args = parser.parse_args()
    if "spring" not in policy_names():
        sys.exit("the policy 'spring' is not registered: run `pip install -e examples/my_policy` first")
    print(f"registered policies: {', '.join(policy_names())}")

    overrides = ["world.max_time=20"] if args.quick else []
    for spec in ("spring", "spring:gain=1.0,speed=0.1", "thesis"):
        env = formation_env.parallel_env("thesis/basic_4", overrides=overrides)
        name, options = split_options(spec)  # "spring:gain=1.0,speed=0.1" -> "spring", {...}
        policy = make_policy(name, env, **options)  # the same lookup as --policy SPEC
        metrics = compute_metrics(run_episode(env, policy, seed=0))
        steady = metrics["steady_state"]
        print(
            f"{spec:<26} settling time {metrics['settling_time']} s, last 10 s RMS edge error "
            f"{steady['rms_error']:.4f} m, collisions {metrics['collisions']['total']}"
        )


if __name__ == "__main__":
    main()
