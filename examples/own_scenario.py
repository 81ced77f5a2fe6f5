"""Your own scenario with the thesis controller.

Shows: writing a scenario as YAML (``join_and_leave.yaml`` beside this file: five robots, one
joining from 2 m out, one leaving), loading it with overrides, running the thesis's gradient
controller on it through the plain PettingZoo loop, reading the ground truth the env reports
in ``infos``, and scoring the episode with the reproduction metrics (``docs/metrics.md``).

    python examples/own_scenario.py              # the whole 36 s episode
    python examples/own_scenario.py --quick      # the first 26 s (what the tests run)

``formation-env run examples/join_and_leave.yaml --out runs/mine`` does the same from the
command line and also writes the figures and a GIF replay.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import formation_env
from baselines import ThesisController
from formation_env.analysis.metrics import compute_metrics
from formation_env.experiments.rollout import run_episode

SCENARIO = Path(__file__).with_name("join_and_leave.yaml")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="stop after 26 s of simulated time (just after the leave)"
    )
    args = parser.parse_args()
    overrides = ["world.max_time=26"] if args.quick else []

    # 1. The plain loop: every robot runs the controller on its own scan only.
    env = formation_env.parallel_env(str(SCENARIO), overrides=overrides)
    policy = ThesisController.from_env(env)
    observations, infos = env.reset(seed=0)
    policy.reset(seed=0)
    while env.agents:
        observations, _rewards, _terminations, _truncations, infos = env.step(policy.act(observations))
        for record in next(iter(infos.values()), {}).get("events", []):
            print(f"t = {env.time:5.1f} s  {record['type']:<12} {record.get('agent', '')}")
    print(f"episode over at t = {env.time:.1f} s; possible agents {env.possible_agents}")

    # 2. The same episode, recorded and scored as `formation-env run` scores it.
    env = formation_env.parallel_env(str(SCENARIO), overrides=overrides)
    recording = run_episode(env, ThesisController.from_env(env), seed=0)
    metrics = compute_metrics(recording)
    steady = metrics["steady_state"]
    print(
        f"settled within 0.05 m after {metrics['settling_time']} s; last 10 s: RMS edge error "
        f"{steady['rms_error']:.4f} m, max |e| {steady['max_abs_error']:.4f} m"
    )
    for event in metrics["events"]:
        moved = max(event["incumbent_max_displacement"].values(), default=0.0)
        print(
            f"{event['type']:<10} {event['agent']} at {event['time']:4.1f} s: the others moved up to "
            f"{moved:.3f} m, re-settled after {event['resettling_time']} s"
        )
    print(f"final sensing graph rigid: {metrics['rigidity']['rigid']}")


if __name__ == "__main__":
    main()
