"""PPO that trains only on rows that held a robot: idle slots never enter the loss.

With :class:`formation_env.integrations.sb3.SB3VecEnv` a rollout has one row per (world,
slot), and slots are idle while no robot holds them (zero observation, reward 0). Plain PPO
would fit the value function to those rows and push the policy on their actions.
:class:`MaskedPPO` is stable-baselines3's PPO with one change, the rollout buffer
(:class:`MaskedRolloutBuffer`):

* each stored step records whether its row held a robot when the action was taken (the
  env's ``acted`` mask; every row counts for an env without one);
* advantages and returns are computed by SB3's GAE over all rows, and an idle row never feeds
  an active one: a robot that leaves ends its row's episode with ``done=True``, so no value is
  bootstrapped across a slot's change of owner, and steps of different robots in one row are
  separated by that boundary;
* :meth:`MaskedRolloutBuffer.get` yields minibatches of active samples only (shuffled with
  numpy's global generator, as SB3's buffer does), so the policy, value and entropy losses,
  the advantage normalisation and the gradients see active rows only;
* episode statistics come from the env's per-robot ``infos["episode"]``, which idle rows
  never write.

``tests/test_masked_ppo.py`` proves the masking: changing everything idle rows contain leaves
the advantages of active rows, the minibatches, the PPO loss and its gradients bit-identical.
SB3's ``explained_variance`` log line is computed over all rows (a diagnostic only).
"""

from __future__ import annotations

from collections.abc import Generator
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.type_aliases import RolloutBufferSamples
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

__all__ = ["MaskedPPO", "MaskedRolloutBuffer", "slot_source"]


def slot_source(env: VecEnv) -> Any:
    """The innermost vector env if it publishes an ``acted`` row mask, else ``None``."""
    base = env.unwrapped if isinstance(env, VecEnvWrapper) else env
    return base if hasattr(base, "acted") else None


class MaskedRolloutBuffer(RolloutBuffer):
    """SB3's rollout buffer plus an ``active`` mask (buffer_size, n_envs) per stored step."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        #: The env whose ``acted`` mask is read at every :meth:`add` (set by MaskedPPO).
        self.mask_source: Any = None
        super().__init__(*args, **kwargs)

    def reset(self) -> None:
        self.active = np.ones((self.buffer_size, self.n_envs), dtype=bool)
        self.last_values: th.Tensor | None = None
        self.last_dones: np.ndarray | None = None
        super().reset()

    def add(self, *args: Any, **kwargs: Any) -> None:
        if self.mask_source is not None:
            self.active[self.pos] = np.asarray(self.mask_source.acted, dtype=bool)
        super().add(*args, **kwargs)

    def compute_returns_and_advantage(self, last_values: th.Tensor, dones: np.ndarray) -> None:
        self.last_values, self.last_dones = last_values.clone(), np.array(dones, copy=True)
        super().compute_returns_and_advantage(last_values, dones)

    def get(self, batch_size: int | None = None) -> Generator[RolloutBufferSamples, None, None]:
        """Shuffled minibatches of the active samples only (all of them when ``batch_size`` is None)."""
        assert self.full, "the rollout buffer is not full"
        active = self.active.swapaxes(0, 1).reshape(-1)
        if not self.generator_ready:
            for name in ("observations", "actions", "values", "log_probs", "advantages", "returns"):
                self.__dict__[name] = self.swap_and_flatten(self.__dict__[name])
            self.generator_ready = True
        indices = np.flatnonzero(active)
        indices = indices[np.random.permutation(len(indices))]  # noqa: NPY002 - SB3 seeds the global generator
        if batch_size is None:
            batch_size = len(indices)
        for start in range(0, len(indices), batch_size):
            yield self._get_samples(indices[start : start + batch_size])

    @property
    def active_count(self) -> int:
        """Active samples in the buffer."""
        return int(self.active.sum())


class MaskedPPO(PPO):
    """stable-baselines3 PPO with :class:`MaskedRolloutBuffer` (see the module docstring)."""

    def _setup_model(self) -> None:
        if self.rollout_buffer_class is None:  # PPO's constructor arguments stay PPO's own
            self.rollout_buffer_class = MaskedRolloutBuffer
        super()._setup_model()

    def collect_rollouts(self, env, callback, rollout_buffer, n_rollout_steps) -> bool:
        if isinstance(rollout_buffer, MaskedRolloutBuffer):
            rollout_buffer.mask_source = slot_source(env)
        continued = super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        if isinstance(rollout_buffer, MaskedRolloutBuffer):
            self.logger.record(
                "rollout/active_fraction", rollout_buffer.active_count / rollout_buffer.active.size
            )
        return continued
