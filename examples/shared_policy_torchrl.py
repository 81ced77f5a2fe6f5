"""One shared policy through TorchRL while robots join and leave.

Shows: :class:`formation_env.wrappers.SlotParallelEnv` (fixed agents ``slot_0 .. slot_{K-1}``,
idle slots observing zeros) under TorchRL's ``PettingZooWrapper``, which needs every agent at
reset; one torch network acting for every slot (the group ``"slot"``, shape ``(K, ...)``); a
rollout across joins, leaves and an episode end; and a REINFORCE update whose loss counts only
the slots that held a robot (``info["active"]``; TorchRL's own ``mask`` is True for every slot,
since every slot stays an agent).

    python examples/shared_policy_torchrl.py             # 10 updates of 200-step rollouts
    python examples/shared_policy_torchrl.py --quick     # 1 update of 60 steps (the tests)

Needs torchrl (the ``dev`` extra).
"""

from __future__ import annotations

import argparse

import torch
from tensordict.nn import TensorDictModule
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

from formation_env.wrappers import SlotParallelEnv

#: A short churn episode: six robots, random joins and leaves over 20 s.
CHURN = {
    "world": {"max_time": 20.0},
    "events": [
        dict(type="random", join_rate=0.3, leave_rate=0.2, max_joins=4, max_leaves=2, start=1.0, stop=15.0)
    ],
}


class Policy(torch.nn.Module):
    """Scan (K, rays) -> mean command (K, 2) in m/s, the same weights for every slot."""

    def __init__(self, rays: int, speed: float) -> None:
        super().__init__()
        self.speed = speed
        self.net = torch.nn.Sequential(torch.nn.Linear(rays, 64), torch.nn.Tanh(), torch.nn.Linear(64, 2))

    def forward(self, scan: torch.Tensor) -> torch.Tensor:
        return self.speed * torch.tanh(self.net(scan))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=10, help="policy updates (default 10)")
    parser.add_argument("--steps", type=int, default=200, help="rollout length (default 200)")
    parser.add_argument("--quick", action="store_true", help="1 update of 60 steps (the tests)")
    args = parser.parse_args()
    if args.quick:
        args.updates, args.steps = 1, 60
    torch.manual_seed(0)
    torch.set_num_threads(1)

    env = PettingZooWrapper(
        SlotParallelEnv("examples/random_churn", **CHURN), use_mask=True, categorical_actions=False
    )
    env.set_seed(0)
    rays = env.observation_spec["slot", "observation"].shape[-1]
    speed = float(env.action_spec["slot", "action"].space.high.max())
    policy = Policy(rays, speed)
    std = 0.05  # m/s, exploration noise around the network's command
    actor = TensorDictModule(
        lambda scan: (policy(scan) + std * torch.randn(*scan.shape[:-1], 2)).clamp(-speed, speed),
        in_keys=[("slot", "observation")],
        out_keys=[("slot", "action")],
    )
    optimizer = torch.optim.Adam(policy.parameters(), lr=1e-3)

    for update in range(args.updates):
        with torch.no_grad():
            rollout = env.rollout(args.steps, actor, break_when_any_done=False)
        scans = rollout["slot", "observation"]  # (T, K, rays)
        actions = rollout["slot", "action"]  # (T, K, 2)
        active = rollout["slot", "info", "active"].bool().reshape(actions.shape[:2])  # (T, K)
        reward = rollout["next", "slot", "reward"].reshape(actions.shape[:2])  # (T, K)
        returns = reward.flip(0).cumsum(0).flip(0)  # reward-to-go per slot (a toy: owners change)
        mask = active.float()
        baseline = (returns * mask).sum() / mask.sum().clamp(min=1)
        log_prob = torch.distributions.Normal(policy(scans), std).log_prob(actions).sum(-1)
        loss = -((log_prob * (returns - baseline) * mask).sum() / mask.sum().clamp(min=1))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        ids = rollout["next", "slot", "info", "agent_id"]
        print(
            f"update {update + 1}: {int(mask.sum())} robot-steps, robots up to nexus_{int(ids.max())}, "
            f"{int(rollout['next', 'done'].sum())} episode ends, mean reward "
            f"{float((reward * mask).sum() / mask.sum().clamp(min=1)):.4f} per robot-step"
        )


if __name__ == "__main__":
    main()
