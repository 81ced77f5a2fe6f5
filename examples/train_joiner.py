"""Train a joiner in a few minutes, then let it join the thesis's addition experiment.

Shows: the training pipeline from Python (:func:`baselines.learned.pipeline.run_training`, the
body of ``formation-env train``) on the ``join_near`` learner task with a small budget, the
run folder it writes (``model.zip``, ``eval.json``, the learning curve), and the trained model
driving the newcomer of ``thesis/addition`` while the thesis controller drives every other
robot (the policy spec ``MODEL@learner+thesis``).

    python examples/train_joiner.py                       # 60k steps: 3.5 CPU-minutes
    python examples/train_joiner.py --timesteps 300000    # longer
    python examples/train_joiner.py --quick               # a few hundred steps (the tests)

A model this short is not the shipped one (``learned:join_near``, 1.2M steps, 98 % success on
held-out episodes; ``docs/learning-results.md``). Measured once: 61,440 steps in 7.3 min on a
shared, loaded 2-core machine (3.5 CPU-minutes), 10 % success on 10 held-out episodes and 30 %
on the last validation; on ``thesis/addition`` the formation did not re-settle with it (steady
RMS edge error 0.15 m; the thesis controller's own newcomer: 0.013 m). Expect a joiner that
often stops short or pushes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import formation_env
from baselines.learned.config import load_train_config
from baselines.learned.pipeline import run_training
from baselines.learned.sb3_backend import SB3Backend
from formation_env.analysis.metrics import compute_metrics
from formation_env.experiments.rollout import run_episode
from formation_env.policies import make_policy


def train(out: Path, timesteps: int, quick: bool) -> Path:
    """Train PPO on ``join_near`` into ``out``; returns the model file."""
    overrides = [f"total_timesteps={timesteps}", f"evaluation.every={max(timesteps // 4, 1)}"]
    if quick:  # one short rollout, two evaluation episodes each way
        overrides += [
            "hyperparameters.n_steps=128",
            "hyperparameters.batch_size=64",
            "hyperparameters.n_epochs=1",
            "evaluation.validation_seeds=[10000, 10001]",
            "evaluation.test_seeds=[20000, 20001]",
        ]
    else:
        overrides += ["evaluation.test_seeds=[20000, 20010]"]
    config = load_train_config("join_near", overrides)
    result = run_training(config, out, SB3Backend(), force=out.exists())
    print(result.summary_line())
    return out / "model.zip"


def _metres(value: float | None) -> str:
    return "n/a (no edges)" if value is None else f"{value:.3f} m"


def join_the_addition(model: Path) -> None:
    """Run ``thesis/addition`` with the model as its newcomer (``nexus_2``) and report the join."""
    env = formation_env.parallel_env("thesis/addition")
    policy = make_policy(f"{model}@learner+thesis", env)
    metrics = compute_metrics(run_episode(env, policy, seed=0))
    for event in metrics["events"]:
        if event["type"] in ("spawn", "join"):
            settled = event["resettling_time"]
            print(
                f"{event['type']} {event['agent']} at {event['time']} s: neighbours {event['neighbors']}, "
                f"peak |e| on its edges {_metres(event['peak_abs_error_agent_edges'])}, "
                + (f"re-settled after {settled} s" if settled is not None else "did not re-settle")
            )
    steady = metrics["steady_state"]
    print(
        f"last 10 s: RMS edge error {steady['rms_error']:.4f} m; "
        f"final graph rigid: {metrics['rigidity']['rigid']}; collisions {metrics['collisions']['total']}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=60_000, help="PPO steps (default 60000)")
    parser.add_argument("--out", type=Path, default=Path("runs/examples/joiner"), help="run folder")
    parser.add_argument("--quick", action="store_true", help="a 256-step run (the tests)")
    args = parser.parse_args()
    timesteps = 256 if args.quick else args.timesteps
    join_the_addition(train(args.out, timesteps, args.quick))


if __name__ == "__main__":
    main()
