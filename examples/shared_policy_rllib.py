"""One shared policy through RLlib while robots join and leave.

Shows: :class:`formation_env.integrations.rllib.FormationMultiAgentEnv`, an RLlib
``MultiAgentEnv`` whose agents are the robots themselves (a joining robot appears in the
observation dict, a leaving one ends with its own ``terminated``), registered with Ray
under ``formation_env``; every robot mapped to the one policy ``"shared"``
(:func:`~formation_env.integrations.rllib.shared_policy_mapping`); PPO on a fresh local Ray
instance started through the project's helper; and the trained module acting for every robot
present.

    python examples/shared_policy_rllib.py              # 5 PPO iterations
    python examples/shared_policy_rllib.py --quick      # 1 small iteration (the tests)

Needs the ``ray`` extra. ``formation-env train --config configs/train/formation_rllib.yaml
--backend rllib`` is the full pipeline (checkpoints, evaluation, ``model.zip``;
``docs/ray.md``).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from formation_env.integrations.ray_session import start_ray, stop_ray
from formation_env.integrations.rllib import ENV_NAME, FormationMultiAgentEnv, register, shared_policy_mapping

#: A short churn episode: six robots, random joins and leaves over 8 s (80 steps).
CHURN = {
    "world": {"max_time": 8.0},
    "events": [
        dict(type="random", join_rate=0.5, leave_rate=0.3, max_joins=3, max_leaves=2, start=0.5, stop=6.0)
    ],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=5, help="PPO iterations (default 5)")
    parser.add_argument("--quick", action="store_true", help="1 iteration of 160 env steps (the tests)")
    args = parser.parse_args()
    iterations, batch = (1, 160) if args.quick else (args.iterations, 1000)

    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    started = start_ray(num_cpus=2)  # a fresh local instance, never an existing cluster
    register()  # the env creator under ENV_NAME, in every Ray worker
    config = (
        PPOConfig()
        .environment(
            ENV_NAME, env_config={"config": "examples/random_churn", "observation": "objects", **CHURN}
        )
        .env_runners(num_env_runners=0, rollout_fragment_length="auto")
        .learners(num_learners=0)
        .multi_agent(policies={"shared"}, policy_mapping_fn=shared_policy_mapping)
        .training(train_batch_size_per_learner=batch, minibatch_size=64, num_epochs=2, lr=3e-4)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[64, 64]))
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        for iteration in range(iterations):
            result = algo.train()
            runners = result["env_runners"]
            robots = sorted(runners["num_agent_steps_sampled_lifetime"])
            print(
                f"iteration {iteration + 1}: {runners['num_env_steps_sampled_lifetime']:.0f} env steps, "
                f"robots sampled {robots}, shared loss {result['learners']['shared']['total_loss']:.3f}"
            )

        # The trained module for every robot present, whoever joined or left.
        module = algo.get_module("shared")
        env = FormationMultiAgentEnv("examples/random_churn", observation="objects", **CHURN)
        observations, _ = env.reset(seed=1)
        steps, robots = 0, set(observations)
        while observations:
            batch_obs = torch.from_numpy(np.stack(list(observations.values())))
            with torch.no_grad():
                mean = module.forward_inference({"obs": batch_obs})["action_dist_inputs"][:, :2].numpy()
            observations, _rewards, terminateds, truncateds, _ = env.step(
                dict(zip(observations, mean, strict=True))
            )
            observations = {
                a: o for a, o in observations.items() if not (terminateds.get(a) or truncateds.get(a))
            }
            steps += 1
            robots |= set(observations)
            if terminateds["__all__"] or truncateds["__all__"]:
                break
        print(f"the shared module drove a whole episode: {steps} steps, {len(robots)} robots took part")
    finally:
        algo.stop()
        if started:
            stop_ray()


if __name__ == "__main__":
    main()
