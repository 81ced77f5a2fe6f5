"""A centralised critic for the shared policy (``network.critic: state``), as in MAPPO.

In training every row's observation is the robot's own encoded scan (``actor_size`` numbers:
all the actor sees, and all a deployed robot has) followed by the world's state from that
robot's point of view (:func:`critic_state`, ``5 * slots`` numbers)::

    row = [ own encoded scan (actor_size) | per slot: present, dx, dy, vx, vy (5 * slots) ]

``dx, dy`` are the slot's robot's position minus the row's robot's (m) and ``vx, vy`` its
velocity (m/s), both rotated into the row's robot's body frame (the frame of its scan); an idle
slot is zeros. This is the env's ``state()`` (``[present, x, y, vx, vy]`` per robot, world
frame) made agent-specific, which is what the MAPPO paper (Yu et al., 2022) found to work
better than the bare global state.

:class:`CentralCriticPolicy` is SB3's ``ActorCriticPolicy`` whose actor reads only the first
``actor_size`` numbers (:class:`ActorSlice`) and whose critic reads the whole row
(:class:`SplitMlpExtractor`: two MLPs of different input widths). The parameter names of the
actor are those of the usual policy (``mlp_extractor.policy_net.*``, ``action_net.*``,
``log_std``), so a warm start from any shared-policy model fits, and :func:`actor_only_model`
writes the actor as an ordinary model on the actor's observation, the form every deployed
policy and ``init_from`` read: the critic exists only in training.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor
from torch import nn

__all__ = [
    "CRITIC_WIDTH",
    "ActorSlice",
    "CentralCriticPolicy",
    "SplitMlpExtractor",
    "actor_only_model",
    "critic_state",
]

#: Numbers per slot of the critic's state: present, dx, dy (m), vx, vy (m/s).
CRITIC_WIDTH = 5


def critic_state(
    positions: np.ndarray, velocities: np.ndarray, headings: np.ndarray, present: np.ndarray
) -> np.ndarray:
    """The critic's part of every slot's row in one world (module docstring).

    Args:
        positions: ``(K, 2)`` world-frame positions of the slots' robots, m.
        velocities: ``(K, 2)`` world-frame velocities, m/s.
        headings: ``(K,)`` body headings, rad.
        present: ``(K,)`` bool, slots holding a robot (the others' inputs are ignored).

    Returns:
        ``(K, 5 * K)`` float32: row ``i`` is every slot ``j`` seen from slot ``i``'s robot;
        rows of idle slots, and the columns of idle slots, are zeros.
    """
    present = np.asarray(present, bool)
    k = len(present)
    offsets = positions[None, :, :] - positions[:, None, :]  # (i, j, 2): j relative to i
    cos, sin = np.cos(headings)[:, None], np.sin(headings)[:, None]

    def body(v: np.ndarray) -> np.ndarray:  # world -> robot i's body frame, (i, j, 2)
        return np.stack([cos * v[..., 0] + sin * v[..., 1], -sin * v[..., 0] + cos * v[..., 1]], -1)

    rel = body(offsets)
    vel = body(np.broadcast_to(velocities[None, :, :], (k, k, 2)))
    mask = (present[:, None] & present[None, :]).astype(np.float64)
    out = np.concatenate([mask[..., None], rel * mask[..., None], vel * mask[..., None]], -1)
    return out.reshape(k, CRITIC_WIDTH * k).astype(np.float32)


class ActorSlice(BaseFeaturesExtractor):
    """The first ``actor_size`` numbers of a row: what the actor reads."""

    def __init__(self, observation_space: spaces.Box, actor_size: int) -> None:
        if not 0 < actor_size < int(observation_space.shape[0]):
            raise ValueError(
                f"actor_size: expected 1..{int(observation_space.shape[0]) - 1}, got {actor_size}"
            )
        super().__init__(observation_space, features_dim=int(actor_size))

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return observations[:, : self.features_dim]


def _mlp(width: int, layers: list[int], activation: type[nn.Module]) -> nn.Sequential:
    modules: list[nn.Module] = []
    for size in layers:
        modules += [nn.Linear(width, size), activation()]
        width = size
    return nn.Sequential(*modules)


class SplitMlpExtractor(nn.Module):
    """SB3's ``MlpExtractor`` with separate input widths for the actor and the critic (SB3
    calls only ``forward_actor`` / ``forward_critic`` when the extractors are not shared)."""

    def __init__(
        self, actor_width: int, critic_width: int, net_arch: Any, activation_fn: type[nn.Module]
    ) -> None:
        super().__init__()
        pi = list(net_arch.get("pi", [])) if isinstance(net_arch, dict) else list(net_arch)
        vf = list(net_arch.get("vf", [])) if isinstance(net_arch, dict) else list(net_arch)
        self.policy_net = _mlp(actor_width, pi, activation_fn)
        self.value_net = _mlp(critic_width, vf, activation_fn)
        self.latent_dim_pi = pi[-1] if pi else actor_width
        self.latent_dim_vf = vf[-1] if vf else critic_width

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        return self.policy_net(features)

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        return self.value_net(features)


class CentralCriticPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` with a local actor and a centralised critic (module docstring).

    Takes ``actor_size`` (the actor's share of each row) besides SB3's own arguments; its
    features extractors are fixed (:class:`ActorSlice` for the actor, the whole row for the
    critic).
    """

    def __init__(
        self, observation_space: spaces.Box, action_space: spaces.Space, lr_schedule: Any, **kwargs: Any
    ) -> None:
        actor_size = int(kwargs.pop("actor_size"))
        for name in ("features_extractor_class", "features_extractor_kwargs", "share_features_extractor"):
            if name in kwargs:
                raise TypeError(f"CentralCriticPolicy sets {name} itself")
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            features_extractor_class=ActorSlice,
            features_extractor_kwargs={"actor_size": actor_size},
            share_features_extractor=False,
            **kwargs,
        )

    @property
    def actor_size(self) -> int:
        return int(self.pi_features_extractor.features_dim)

    def _build_mlp_extractor(self) -> None:
        self.vf_features_extractor = FlattenExtractor(self.observation_space)
        self.mlp_extractor = SplitMlpExtractor(
            self.features_dim, int(self.observation_space.shape[0]), self.net_arch, self.activation_fn
        )


def actor_only_model(model: Any, normalizer: Any, build: Any) -> tuple[Any, Any]:
    """``(model, normalizer)`` of the actor alone, on the actor's observation (module
    docstring): ``build(observation_space)`` makes a fresh model of the same algorithm and
    network (its critic stays freshly initialised: acting never reads it); the actor's
    weights and ``log_std`` are copied, and the observation statistics cut to the actor's
    numbers (None stays None)."""
    policy = model.policy
    size = policy.actor_size
    space = model.observation_space
    local = spaces.Box(space.low[:size], space.high[:size], (size,), space.dtype)
    plain = build(local)
    own = plain.policy.state_dict()
    actor = {
        k: v
        for k, v in policy.state_dict().items()
        if k.startswith(("mlp_extractor.policy_net.", "action_net.", "log_std"))
    }
    wrong = [k for k, v in actor.items() if k not in own or own[k].shape != v.shape]
    if wrong:
        raise ValueError(f"the actor does not fit a plain network: {', '.join(wrong)}")
    plain.policy.load_state_dict({**own, **actor})
    if normalizer is None or not getattr(normalizer, "norm_obs", False):
        return plain, None
    rms = normalizer.obs_rms
    cut = SimpleNamespace(
        mean=np.asarray(rms.mean)[:size].copy(), var=np.asarray(rms.var)[:size].copy(), count=rms.count
    )
    return plain, SimpleNamespace(
        norm_obs=True, obs_rms=cut, clip_obs=normalizer.clip_obs, epsilon=normalizer.epsilon
    )
