"""Why the shared policy acts through the thesis's anti-shake rule: the memoryless dead zone
against the rule with a memory of two outputs, on validation episodes only.

Four drivers, every robot running the same one: the memoryless gradient law on the robot's
encoded scan (the DAgger teacher of ``configs/train/formation_dagger.yaml``) and the PPO model
of ``results/train/experiments/formation_dagger_ppo/`` (trained with the memoryless rule),
each through the memoryless dead zone (``dead_zone_memory`` 0) and through the thesis's rule
(2); the thesis controller beside them. Scenarios: the thesis's and the benchmark's formation
scenarios on seeds 10000-10002, and the churn episodes of ``train/scenarios/churn_eval.yaml``
on seeds 10000-10005 (the test seeds 20000+ and the benchmark's 0-19 are not used). Success
is the benchmark's rule (``formation_env.experiments.benchmark.cells``).

Run: ``python -m benchmarks.dead_zone_rule --out benchmarks/dead_zone_rule.json`` (~15 min on
one core).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.shared_policy_ablation import episode_row
from formation_env.util.atomic import write_text_atomic

__all__ = ["DRIVERS", "SCENARIOS", "main"]

#: Formation scenarios (validation seeds 10000-10002 each).
SCENARIOS = (
    "thesis/basic_4",
    "thesis/basic_4_lab",
    "thesis/extended_7",
    "bench/lattice_12",
    "bench/lattice_19",
    "bench/lattice_37",
    "bench/noise_lab",
)
CHURN = "train/scenarios/churn_eval.yaml"
SCENARIO_SEEDS, CHURN_SEEDS = range(10000, 10003), range(10000, 10006)
PPO_MODEL = "results/train/experiments/formation_dagger_ppo/model.zip"
#: ``{driver: (what, dead_zone_memory)}``.
DRIVERS = {
    "thesis": ("the thesis controller", None),
    "law": ("gradient law, memoryless dead zone", 0),
    "law_thesis_rule": ("gradient law, the thesis's rule", 2),
    "ppo": ("PPO model (trained memoryless), memoryless dead zone", 0),
    "ppo_thesis_rule": ("the same model, the thesis's rule", 2),
}


def _policy(name: str, env: Any) -> Any:
    from baselines.learned.config import load_train_config, resolve
    from baselines.learned.dead_zone import OutputDeadZone
    from baselines.learned.evaluation import GradientLawPolicy
    from baselines.learned.policy import SB3Policy
    from formation_env.policies import make_policy

    if name == "thesis":
        return make_policy("thesis", env)
    memory = DRIVERS[name][1]
    if name.startswith("law"):
        config, _ = resolve(load_train_config("formation_dagger", [f"action.dead_zone_memory={memory}"]))
        return GradientLawPolicy(env, config)
    policy = SB3Policy(PPO_MODEL, env)
    policy.dead_zone = OutputDeadZone(policy.dead_zone.dead_zone, memory)
    return policy


def _episode(name: str, scenario: str, seed: int) -> dict[str, Any]:
    return episode_row(lambda env: _policy(name, env), scenario, seed)


def run(names: list[str]) -> dict[str, Any]:
    """``{driver: {scenario: {success, steady_rms}, "churn": {...}}}``."""
    out: dict[str, Any] = {}
    for name in names:
        per: dict[str, Any] = {}
        for scenario in SCENARIOS:
            rows = [_episode(name, scenario, s) for s in SCENARIO_SEEDS]
            per[scenario] = {
                "success": float(np.mean([r["success"] for r in rows])),
                "steady_rms": float(np.mean([r["steady_rms_error"] for r in rows])),
            }
        rows = [_episode(name, CHURN, s) for s in CHURN_SEEDS]
        per["churn"] = {
            "steady_rms": float(np.mean([r["steady_rms_error"] for r in rows])),
            "episodes_with_collisions": sum(r["collisions"] > 0 for r in rows),
            "resettled": sum(r["events_resettled"] for r in rows),
            "events": sum(r["events"] for r in rows),
        }
        out[name] = per
        print(name, json.dumps(per["churn"]), flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/dead_zone_rule.json"))
    parser.add_argument("--drivers", default=",".join(DRIVERS))
    args = parser.parse_args(argv)
    names = [n for n in args.drivers.split(",") if n]
    unknown = [n for n in names if n not in DRIVERS]
    if unknown:
        parser.error(f"--drivers: unknown {', '.join(unknown)} (known: {', '.join(DRIVERS)})")
    write_text_atomic(args.out, json.dumps(run(names), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
