"""stable-baselines3 ``VecEnv`` over the vector env: one row per (world, slot), one shared policy.

===================== =============================================================
Import                ``from formation_env.integrations.sb3 import SB3VecEnv``
Construct             ``SB3VecEnv("random_churn", num_worlds=8, seed=0)``
``num_envs``          ``M * K``: row ``m * K + s`` is slot ``s`` of world ``m``
Observation space     one robot's scan, ``Box((rays,), float32)`` in m (zeros when idle)
Action space          ``Box(-max_speed, max_speed, (2,), float32)``, body-frame m/s
Rewards, dones        per row; a row's episode is one robot's life in that slot
===================== =============================================================

Every robot is driven by the same policy from its own scan (parameter sharing). Rows follow
the slots of :class:`~formation_env.vector.FormationVectorEnv` (run with
``autoreset_mode="same-step"``):

* a robot that joins appears in the lowest free slot: its first observation is that row's
  observation, and the row's previous step was ``done`` (or the row was idle), so SB3 starts a
  new episode there; its first reward is the one after its first action (a row that held no
  robot when the actions were taken gets reward 0);
* a robot that leaves ends its row's episode: ``done=True``, ``infos[i]["terminal_observation"]``
  its last scan, ``infos[i]["TimeLimit.truncated"]`` False; afterwards the row is idle;
* when a world's time runs out every robot in it ends with ``done=True`` and
  ``TimeLimit.truncated`` True (its terminal observation is the final scan), and the row's
  next observation is the first of the world's next episode;
* ``infos[i]["episode"] = {"r": return, "l": steps, "t": wall s}`` at the end of each
  robot-life, as SB3's ``Monitor`` would write it (so ``VecMonitor`` is not needed);
* idle rows observe zeros, get reward 0 and are never ``done``; ``infos[i]["active"]`` says
  whether row i held a robot in the returned observation, and :attr:`acted` whether it held
  one when the last actions were taken. Masked learners
  (:class:`baselines.learned.masked.MaskedPPO`) read :attr:`acted` to drop idle rows.

The full SB3 ``VecEnv`` contract holds: ``reset``, ``step_async``/``step_wait``, ``seed``,
``env_method``, ``get_attr``, ``set_attr``, ``env_is_wrapped``, ``render`` (no render
modes: returns ``None``), ``close``; ``VecNormalize`` and ``VecMonitor`` wrap it.

Seeding: ``seed(s)`` (or the constructor's ``seed``) seeds the next ``reset``: world seeds
derive from it as in the vector env, so a run is reproducible bit for bit.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from formation_env.util.actions import real_array
from formation_env.vector import FormationVectorEnv

__all__ = ["SB3VecEnv"]


class RowsOfOneVectorEnv(VecEnv):
    """A stable-baselines3 ``VecEnv`` whose rows all live in one vector env, ``self.vector``:
    attributes and methods are the vector env's, shared by every row."""

    vector: Any

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """An attribute of the vector env, once per selected row."""
        value = getattr(self.vector, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute of the vector env (shared by every row)."""
        setattr(self.vector, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the vector env once per selected row."""
        method = getattr(self.vector, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]


class SB3VecEnv(RowsOfOneVectorEnv):
    """``M * K`` SB3 rows over a :class:`FormationVectorEnv` (see the module docstring)."""

    def __init__(
        self, config: Any = None, num_worlds: int = 1, seed: int | None = None, **kwargs: Any
    ) -> None:
        self.vector = FormationVectorEnv(
            config, num_worlds=num_worlds, seed=seed, autoreset_mode="same-step", **kwargs
        )
        m, k = self.vector.num_worlds, self.vector.num_slots
        action_space = spaces.Box(-self.vector.max_speed, self.vector.max_speed, (2,), np.float32)
        self.render_mode = None
        super().__init__(m * k, self.vector.single_observation_space, action_space)
        self.num_worlds, self.num_slots = m, k
        self._actions = np.zeros((m * k, 2), np.float32)
        self._seed: int | None = seed
        #: Rows holding a robot in the last returned observation, (M * K,) bool.
        self.active = np.zeros(m * k, dtype=bool)
        #: Rows that held a robot when the last actions were taken (what a learner trains on).
        self.acted = np.zeros(m * k, dtype=bool)
        #: The n of ``nexus_n`` in each row of the last returned observation, (M * K,) int64.
        self.agent_id = np.zeros(m * k, dtype=np.int64)
        #: Worlds whose episode starts with the last returned observation, (M,) bool.
        self.world_reset = np.ones(m, dtype=bool)
        self._returns = np.zeros(m * k)
        self._lengths = np.zeros(m * k, dtype=np.int64)
        self._starts = np.zeros(m * k)

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        """Reset every world; returns ``(M * K, rays)`` observations."""
        obs, info = self.vector.reset(seed=self._seed)
        self._seed = None
        self.active = info["active"].reshape(-1).copy()
        self.agent_id = info["agent_id"].reshape(-1).copy()
        self.world_reset = np.ones(self.num_worlds, dtype=bool)
        self._returns[:] = 0.0
        self._lengths[:] = 0
        self._starts[:] = time.time()
        self.reset_infos = [{"active": bool(a)} for a in self.active]
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        """Take ``(num_envs, 2)`` actions of a real dtype (float or integer, as the vector env)."""
        actions = real_array(actions, f"actions (shape ({self.num_envs}, 2), one (vx, vy) per row)")
        if actions.shape != (self.num_envs, 2):
            raise ValueError(
                f"actions: expected shape ({self.num_envs}, 2) (one (vx, vy) per row: "
                f"{self.num_worlds} worlds x {self.num_slots} slots), got {actions.shape}"
            )
        self._actions = actions

    def step_wait(self):
        m, k = self.num_worlds, self.num_slots
        self.acted = self.active
        obs, rewards, terminated, truncated, info = self.vector.step(self._actions.reshape(m, k, 2))
        obs = obs.reshape(self.num_envs, -1).copy()
        acted = self.acted
        rewards = np.where(
            acted, rewards.reshape(-1), 0.0
        )  # a joiner's first reward follows its first action
        terminated, truncated = terminated.reshape(-1), truncated.reshape(-1)
        dones = terminated | truncated
        self._returns[acted] += rewards[acted]
        self._lengths[acted] += 1
        active = info["active"].reshape(-1).copy()
        world_ended = info.get("_final_obs", np.zeros(m, dtype=bool))
        final = info["final_obs"].reshape(self.num_envs, -1) if "final_obs" in info else None
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        now = time.time()
        for i in np.flatnonzero(dones).tolist():
            if world_ended[i // k]:  # the world starts over: obs[i] is already the new episode's
                terminal = final[i].copy()
            else:  # the robot left: its row shows its last scan now and is idle from here on
                terminal = obs[i].copy()
                obs[i] = 0.0
                active[i] = False
            infos[i]["terminal_observation"] = terminal
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            infos[i]["episode"] = {
                "r": float(self._returns[i]),
                "l": int(self._lengths[i]),
                "t": round(now - self._starts[i], 6),
            }
            self._returns[i] = 0.0
            self._lengths[i] = 0
            self._starts[i] = now
        for i, info_i in enumerate(infos):
            info_i["active"] = bool(active[i])
        self.active = active
        self.agent_id = np.where(active, info["agent_id"].reshape(-1), 0)
        self.world_reset = np.asarray(info["reset"], dtype=bool).copy()
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.vector.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next :meth:`reset` (world seeds derive from ``seed``)."""
        self._seed = seed
        return [seed] * self.num_envs

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No row is wrapped by a Gymnasium wrapper."""
        return [False for _ in self._get_indices(indices)]

    def render(self, mode: str | None = None) -> None:
        """Nothing to render (the vector env has no render modes)."""
        return None

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs
