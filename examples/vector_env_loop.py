"""The vector env in a custom training loop: one shared network, robots coming and going.

Shows: :class:`formation_env.vector.FormationVectorEnv` stepping M worlds of a churn scenario
in one call (arrays ``(M, K, ...)`` over fixed slots), the ``info["active"]`` mask that says
which slots hold a robot, and a hand-written policy-gradient loop (REINFORCE with a mean
baseline, in torch) whose loss counts only the active slots. Each robot sees the 6 nearest
objects of its own scan (:func:`formation_env.wrappers.observation.encode_objects_batch`); the
reward is the env's ``formation`` reward (edge errors, effort, collisions).

    python examples/vector_env_loop.py                 # 30 updates of 16 worlds x 50 steps
    python examples/vector_env_loop.py --updates 200   # longer
    python examples/vector_env_loop.py --quick         # 2 updates of 4 worlds (the tests)

This is a loop to copy and change, not a tuned learner: the shipped shared policy was trained
with MaskedPPO (``docs/shared-policy.md``).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from formation_env.vector import FormationVectorEnv
from formation_env.wrappers.observation import encode_objects_batch

OBJECTS = 6  # nearest objects per scan: [present, x, y] each, robot frame, m


def features(obs: np.ndarray) -> torch.Tensor:
    """(M, K, rays) scans -> (M, K, 3 * OBJECTS) float32 features."""
    m, k, rays = obs.shape
    return torch.from_numpy(encode_objects_batch(obs.reshape(m * k, rays), OBJECTS).reshape(m, k, -1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=30, help="policy updates (default 30)")
    parser.add_argument("--worlds", type=int, default=16, help="worlds stepped together (default 16)")
    parser.add_argument("--steps", type=int, default=50, help="steps per update (default 50)")
    parser.add_argument("--quick", action="store_true", help="2 updates of 4 worlds x 20 steps (the tests)")
    args = parser.parse_args()
    if args.quick:
        args.updates, args.worlds, args.steps = 2, 4, 20
    torch.manual_seed(0)
    torch.set_num_threads(1)

    env = FormationVectorEnv("examples/random_churn", num_worlds=args.worlds, seed=0)
    net = torch.nn.Sequential(torch.nn.Linear(3 * OBJECTS, 64), torch.nn.Tanh(), torch.nn.Linear(64, 2))
    log_std = torch.nn.Parameter(torch.full((2,), -2.0))  # initial spread 0.14 m/s
    optimizer = torch.optim.Adam([*net.parameters(), log_std], lr=1e-3)
    speed = float(env.max_speed)

    obs, info = env.reset()
    for update in range(args.updates):
        log_probs, rewards, masks = [], [], []
        for _ in range(args.steps):
            x = features(obs)
            active = torch.from_numpy(info["active"])  # (M, K): slots that hold a robot now
            dist = torch.distributions.Normal(net(x), log_std.exp())
            action = dist.sample()
            log_probs.append(dist.log_prob(action).sum(-1))  # (M, K)
            commands = (speed * torch.tanh(action)).numpy()  # idle slots' rows are ignored
            obs, reward, _terminated, _truncated, info = env.step(commands)
            rewards.append(torch.from_numpy(reward.astype(np.float32)))
            masks.append(active)
        # Reward-to-go per slot over this batch (a slot's owner may change inside it: a toy).
        returns = torch.stack(rewards).flip(0).cumsum(0).flip(0)  # (T, M, K)
        mask = torch.stack(masks).float()
        baseline = (returns * mask).sum() / mask.sum().clamp(min=1)
        loss = -((torch.stack(log_probs) * (returns - baseline) * mask).sum() / mask.sum().clamp(min=1))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        mean_reward = float((torch.stack(rewards) * mask).sum() / mask.sum().clamp(min=1))
        print(
            f"update {update + 1:3d}: {int(mask.sum())} robot-steps, mean reward {mean_reward:.4f} per robot-step"
        )


if __name__ == "__main__":
    main()
