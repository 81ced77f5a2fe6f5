"""Diagnostics of the shared policy's learning problem, before any tuning.

Three questions, answered on the training worlds of ``configs/train/formation.yaml``
(``train/scenarios/churn_train.yaml``, the vector env every trainer uses):

1. **Does the reward rank a good controller above zero commands?** Mean reward per active
   robot-step of the thesis controller, of zero commands, and of the controller with
   Gaussian noise added to every command component.
2. **Is the exploration noise below the precision the task needs?** The same rows at the
   noise levels PPO starts with: ``exp(log_std_init) * scale`` m/s per component
   (the shipped recipe: ``exp(-1) * 0.6 = 0.22`` m/s; the residual recipe ``exp(-1.5) * 0.05``).
3. **Can a network cloned from the controller act well on the same observation?** Answered by
   ``configs/train/formation_bc.yaml`` (its ``eval.json``), not here.
4. **Is common drift free?** Under the shared policy's recipe reward (the root error term on,
   ``configs/train/formation_dagger_ppo_hysteresis.yaml``), the controller against the same
   controller with a steady common velocity added to every robot's command (every training
   robot faces +x, so a body-frame bias is one world-frame drift), without and with the speed
   term ``task.effort_root_weight`` (``drift`` in the JSON).

Run: ``python -m benchmarks.learning_diagnostics --out benchmarks/learning_diagnostics.json``
(~4 min on one core; one world-seed, the numbers are means over every active robot-step).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from baselines.learned.config import FormationTrainConfig, resolve
from baselines.learned.envs import make_rows_env, thesis_controller
from formation_env.util.atomic import write_text_atomic

#: Noise levels (m/s per command component) added to the controller's commands.
NOISE = {"shipped start, exp(-1) x 0.6": 0.6 * math.exp(-1.0), "residual start, exp(-1.5) x 0.05": 0.05 * math.exp(-1.5),
         "shipped final (0.027)": 0.027}  # fmt: skip


#: Common drift speeds added to every command, m/s (question 4).
DRIFT = (0.01, 0.02)
#: Weights of the speed term ``|a_i|`` tried against them.
SPEED_WEIGHTS = (0.0, 0.25, 0.5)


def mean_reward(
    drive: str,
    sigma: float,
    steps: int,
    worlds: int,
    seed: int,
    bias: float = 0.0,
    task: tuple[str, ...] = (),
) -> dict[str, float]:
    """Mean reward per active row-step when every robot runs ``drive`` (thesis | zero), plus
    noise of ``sigma`` m/s and a common ``bias`` m/s along each robot's x axis, under the
    training scenario with ``task`` overrides (``task.error_root_weight=1.0``); and the RMS
    command, m/s."""
    config, scenario = resolve(FormationTrainConfig.model_validate({"task": "formation", "num_worlds": worlds,
                                                                     "seed": seed, "action": {"scale": 1.0},
                                                                     "scenario_overrides": list(task)}))  # fmt: skip
    venv = make_rows_env(config, scenario)
    rows, expert = venv.venv, thesis_controller(scenario)
    rng = np.random.default_rng(seed)
    rows.reset()
    total, count, command_sq = 0.0, 0, 0.0
    for _ in range(steps):
        acted = rows.venv.active.copy()
        commands = rows.commands_of(expert)
        if drive == "zero":
            commands = np.zeros_like(commands)
        commands = commands + rng.normal(0.0, sigma, commands.shape).astype(np.float32)
        commands[:, 0] += bias
        _, rewards, _, _ = venv.step(commands)  # scale 1: actions are m/s
        total += float(rewards[acted].sum())
        count += int(acted.sum())
        command_sq += float((commands[acted] ** 2).sum())
    venv.close()
    return {
        "reward_per_robot_step": total / count,
        "rms_command": math.sqrt(command_sq / (2 * count)),
        "robot_steps": count,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/learning_diagnostics.json"))
    parser.add_argument("--steps", type=int, default=400, help="control steps (0.1 s) per drive")
    parser.add_argument("--worlds", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rows = {"thesis": mean_reward("thesis", 0.0, args.steps, args.worlds, args.seed),
            "zero": mean_reward("zero", 0.0, args.steps, args.worlds, args.seed)}  # fmt: skip
    for name, sigma in NOISE.items():
        rows[f"thesis + noise {sigma:.3f} m/s ({name})"] = mean_reward(
            "thesis", sigma, args.steps, args.worlds, args.seed
        )
    drift: dict[str, dict[str, float]] = {}
    for weight in SPEED_WEIGHTS:
        task = ("task.error_root_weight=1.0", f"task.effort_root_weight={weight}")
        row = {
            "thesis": mean_reward("thesis", 0.0, args.steps, args.worlds, args.seed, task=task)[
                "reward_per_robot_step"
            ]
        }
        for bias in DRIFT:
            row[f"thesis + drift {bias} m/s"] = mean_reward(
                "thesis", 0.0, args.steps, args.worlds, args.seed, bias, task
            )["reward_per_robot_step"]
        drift[f"effort_root_weight {weight}"] = row
    rows["drift"] = drift
    write_text_atomic(args.out, json.dumps(rows, indent=2) + "\n")
    print("| drive | reward per robot-step | RMS command, m/s |\n|---|---|---|")
    for name, row in rows.items():
        if name != "drift":
            print(f"| {name} | {row['reward_per_robot_step']:.4f} | {row['rms_command']:.4f} |")
    print("\n| recipe reward | " + " | ".join(drift[next(iter(drift))]) + " |")
    print("|---|" + "---|" * len(drift[next(iter(drift))]))
    for name, row in drift.items():
        print(f"| {name} | " + " | ".join(f"{v:.5f}" for v in row.values()) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
