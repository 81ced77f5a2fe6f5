"""Fixed slots as PettingZoo agents: the formation for libraries that assume a fixed agent set.

===================== =============================================================
Import                ``from formation_env.wrappers import SlotParallelEnv``
Construct             ``SlotParallelEnv("random_churn")`` (or a ``FormationVectorEnv``
                      with one world)
Agents                ``slot_0 .. slot_{K-1}``, every one present from ``reset`` until
                      the episode ends (``K = num_slots``)
Observation space     the robots' scan ``Box``, ``(rays,)`` float32, m; zeros when idle
Action space          ``Box(-max_speed, max_speed, (2,), float32)``: body-frame (vx, vy), m/s
Reward                the robot's reward (:mod:`formation_env.env`); 0 when idle
Infos                 ``active`` (bool), ``agent_id`` (int: n of ``nexus_n``, 0 idle) and
                      ``left`` (bool: the slot's robot left this step), every slot,
                      numbers only
Parallel API          yes
===================== =============================================================

Robots join and leave underneath; the slots stay. A robot that joins takes the lowest free
slot and is active from that step; a robot that leaves reports its final observation and
reward in its slot that step with ``infos[slot]["left"]`` True, after which the slot is idle
(zero observation, reward 0, ``active`` False) until a later joiner takes it. The slot itself is
not ``terminated`` then: PettingZoo's API (and ``parallel_api_test``) forbids an agent to come
back after it terminated, and a slot does come back. Per-robot episodes are the business of
the array views (:class:`~formation_env.vector.FormationVectorEnv`, and the SB3 adapter built
on it), where a leaving robot's row is ``terminated``. When the episode ends every slot is
``truncated`` (time ran out) or ``terminated`` (no robot left under policy control) and
``agents`` becomes empty; call ``reset``. Actions for idle slots are ignored, as are missing
ones (zero command).

This is world 0 of a :class:`~formation_env.vector.FormationVectorEnv` with one world: world
by world bit-identical to the ParallelEnv (same config and seed, same episode).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv

from formation_env.util.actions import real_array
from formation_env.vector import FormationVectorEnv

__all__ = ["SlotParallelEnv"]


class SlotParallelEnv(ParallelEnv, EzPickle):
    """The formation as a ParallelEnv over fixed slots (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "formation_slots_v0",
        "render_modes": [],
        "is_parallelizable": True,
    }

    def __init__(self, env: Any = None, slots: int | None = None, **kwargs: Any) -> None:
        EzPickle.__init__(self, env, slots, **kwargs)  # pickled as its arguments (copies rebuild the world)
        if isinstance(env, FormationVectorEnv):
            if env.num_worlds != 1 or slots is not None or kwargs:
                raise ValueError(
                    "SlotParallelEnv: pass a FormationVectorEnv with num_worlds=1 and nothing else"
                )
            self.vector = env
        else:
            self.vector = FormationVectorEnv(
                env, num_worlds=1, slots=slots, autoreset_mode="next-step", **kwargs
            )
        self.config = self.vector.config
        k = self.vector.num_slots
        self.possible_agents = [f"slot_{s}" for s in range(k)]
        self.observation_spaces = {a: self.vector.single_observation_space for a in self.possible_agents}
        self.action_spaces = {
            a: spaces.Box(-self.vector.max_speed, self.vector.max_speed, (2,), np.float32)
            for a in self.possible_agents
        }
        self.agents: list[str] = []
        self.render_mode = None
        self._actions = np.zeros((1, k, 2), np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        """A slot's scan: ``(rays,)`` float32, m."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """A slot's body-frame velocity command ``(vx, vy)``, m/s."""
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; returns ``(observations, infos)`` for every slot."""
        obs, info = self.vector.reset(seed=None if seed is None else [seed], options=options)
        for k, a in enumerate(self.possible_agents):
            self.action_spaces[a].seed(None if seed is None else seed + k)
        self.agents = list(self.possible_agents)
        return self._observations(obs), self._infos(info)

    def step(self, actions: Mapping[str, Any]):
        """Apply ``{slot: (vx, vy)}`` (m/s, body frame); returns PettingZoo's five dicts."""
        if not self.agents:
            raise RuntimeError("the episode has ended: call reset()")
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict {{slot: (vx, vy)}}, got {type(actions).__name__}")
        batch = self._actions
        batch[:] = 0.0
        for agent, action in actions.items():
            if agent not in self.observation_spaces:
                raise ValueError(
                    f"action for unknown agent {agent!r} (agents: slot_0 .. slot_{len(self.possible_agents) - 1})"
                )
            arr = real_array(action, f"action for {agent!r}")
            if arr.shape != (2,):
                raise ValueError(
                    f"action for {agent!r}: expected shape (2,) (vx, vy) in m/s, got {arr.shape}"
                )
            batch[0, int(agent[5:])] = arr
        obs, rewards, terminated, truncated, info = self.vector.step(batch)
        ended = bool(self.vector._done[0])
        timed_out = ended and bool(truncated[0].any())
        observations = self._observations(obs)
        reward = {a: float(rewards[0, k]) for k, a in enumerate(self.possible_agents)}
        terms = {a: ended and not timed_out for a in self.possible_agents}
        truncs = {a: timed_out for a in self.possible_agents}
        infos = self._infos(info, left=terminated[0])
        if ended:
            self.agents = []
        return observations, reward, terms, truncs, infos

    def close(self) -> None:
        """Release the world."""
        self.vector.close()

    def state(self) -> np.ndarray:
        """The underlying world's ``state()`` (``[present, x, y, vx, vy]`` per possible robot)."""
        return self.vector.worlds[0].state()

    def _observations(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {a: obs[0, k] for k, a in enumerate(self.possible_agents)}

    def _infos(self, info: dict[str, Any], left: np.ndarray | None = None) -> dict[str, dict[str, Any]]:
        active, ids = info["active"][0], info["agent_id"][0]
        gone = np.zeros(len(self.possible_agents), dtype=bool) if left is None else left
        return {
            a: {"active": bool(active[k]), "agent_id": int(ids[k]), "left": bool(gone[k])}
            for k, a in enumerate(self.possible_agents)
        }
