"""stable-baselines3 ``VecEnv`` of a learner task: M worlds of :class:`LearnerVectorEnv`, one row each.

===================== =============================================================
Import                ``from formation_env.integrations.sb3_learner import LearnerSB3VecEnv``
Construct             ``LearnerSB3VecEnv("join_near", num_worlds=16, seed=[...])`` or
                      :func:`make_learner_vec_env` (what training calls)
``num_envs``          ``M``: row m is world m's learner
Observation space     the learner's observation vector (as ``SingleAgentEnv``'s)
Action space          ``Box(-1, 1, (2,), float32)``, normalised body-frame (vx, vy)
===================== =============================================================

A drop-in for ``DummyVecEnv([Monitor(SingleAgentEnv(task), info_keywords=("is_success",))] *
M)`` with each env's first reset seeded (the training stack of ``baselines.learned.envs``):
row m returns bit for bit the observations, rewards and dones of that stack's env m, and the
infos SB3 reads: every step ``TimeLimit.truncated`` (truncated and not terminated); at an
episode's end ``terminal_observation`` (its last observation; the row's observation is
already the next episode's first) and ``episode = {"r", "l", "t", "is_success"}`` as
``Monitor`` writes it (``r`` rounded to 1e-6, ``t`` wall s since construction); the new
episode's reset info goes to ``reset_infos[m]``. Every other key is ``SingleAgentEnv``'s.

The SB3 ``VecEnv`` API holds: ``reset``, ``step_async``/``step_wait``, ``seed`` (SB3's: the
next reset seeds row m with ``seed + m``), ``env_method``/``get_attr``/``set_attr`` (on the
:class:`LearnerVectorEnv`, once per selected row), ``env_is_wrapped`` (True for ``Monitor``:
the rows write its ``episode`` info, so ``evaluate_policy`` reads it), ``close``;
``VecNormalize`` wraps it. It runs in one process (one core); SubprocVecEnv of several is not
supported (train with ``n_envs`` subprocesses of ``SingleAgentEnv`` for that).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.monitor import Monitor

from formation_env.config.learner import LearnerTaskConfig
from formation_env.integrations.sb3 import RowsOfOneVectorEnv
from formation_env.util.actions import real_array
from formation_env.wrappers.learner_vector import LearnerVectorEnv

__all__ = ["LearnerSB3VecEnv", "make_learner_vec_env"]

#: The per-step info keys copied into ``episode`` at an episode's end (as Monitor's
#: ``info_keywords``).
INFO_KEYWORDS: tuple[str, ...] = ("is_success",)


class LearnerSB3VecEnv(RowsOfOneVectorEnv):
    """``M`` SB3 rows over a :class:`LearnerVectorEnv` (see the module docstring).

    Args:
        task: a task name, path, dict or :class:`LearnerTaskConfig`.
        num_worlds: M.
        seed: the first reset's seed (an int, a list of M ints, or None); later resets
            continue each world.
        kwargs: passed to :class:`LearnerVectorEnv` (``others``, ``overrides``,
            ``lidar_backend``, ``num_threads``).
    """

    def __init__(
        self,
        task: str | Path | dict | LearnerTaskConfig = "join_near",
        num_worlds: int = 1,
        seed: int | Sequence[int] | None = None,
        **kwargs: Any,
    ) -> None:
        self.vector = LearnerVectorEnv(task, num_worlds=num_worlds, seed=seed, **kwargs)
        self.render_mode = None
        super().__init__(self.vector.num_worlds, self.vector.observation_space, self.vector.action_space)
        self._actions = np.zeros((self.num_envs, 2), np.float32)
        self._rewards: list[list[float]] = [[] for _ in range(self.num_envs)]
        self.t_start = time.time()

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        """Reset every world (seeded by :meth:`seed` if called, else continuing); ``(M, obs)``."""
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, infos = self.vector.reset(seed=seeds)
        self._reset_seeds()
        self.reset_infos = infos
        self._rewards = [[] for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Take ``(num_envs, 2)`` actions of a real dtype (float or integer, as the learner
        vector env, which checks their shape and values when they are stepped)."""
        self._actions = real_array(
            actions, f"actions (shape ({self.num_envs}, 2), one learner action per world)"
        )

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.vector.step(self._actions)
        dones = terminated | truncated
        for m, info in enumerate(infos):
            self._rewards[m].append(float(rewards[m]))
            info["TimeLimit.truncated"] = bool(truncated[m] and not terminated[m])
            if dones[m]:
                info["terminal_observation"] = info.pop("final_observation")
                self.reset_infos[m] = info.pop("reset_info")
                episode = {
                    "r": round(sum(self._rewards[m]), 6),
                    "l": len(self._rewards[m]),
                    "t": round(time.time() - self.t_start, 6),
                }
                for key in INFO_KEYWORDS:
                    episode[key] = info[key]
                info["episode"] = episode
                self._rewards[m] = []
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.vector.close()

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """True for ``Monitor`` (the rows write its ``episode`` info), else False."""
        wrapped = isinstance(wrapper_class, type) and issubclass(Monitor, wrapper_class)
        return [wrapped for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


def make_learner_vec_env(
    task: str | Path | dict | LearnerTaskConfig,
    num_worlds: int,
    seeds: Sequence[int] | int | None,
    **kwargs: Any,
) -> LearnerSB3VecEnv:
    """The training envs of a learner task as one vector env: ``num_worlds`` worlds, world m's
    first episode seeded with ``seeds[m]`` (the rank seeds the ``n_envs`` path gives env m),
    later episodes continuing its generator. ``kwargs`` go to :class:`LearnerVectorEnv`;
    ``num_threads`` defaults to 1 there: the trainer's torch shares the process, and numba
    threads left spinning after a parallel cast were measured to slow PPO's update ~9x on
    the 2-core machine."""
    kwargs.setdefault("num_threads", 1)
    return LearnerSB3VecEnv(task, num_worlds=num_worlds, seed=seeds, **kwargs)
