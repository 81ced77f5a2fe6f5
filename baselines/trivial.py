"""Trivial policies: the do-nothing and the uniformly random baselines.

=============  ========================================================================
policy         action
=============  ========================================================================
ZeroPolicy     ``(0, 0)`` for every agent
RandomPolicy   uniform in ``[-max_speed, max_speed]^2``; each agent draws from its own
               stream derived from ``(seed, agent_id)``, so actions do not depend on
               which other agents are present or on dict order
=============  ========================================================================

Registered as ``zero`` and ``random`` in the ``formation_env.policies`` entry-point group.
"""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np

from baselines.base import PerAgentPolicy

__all__ = ["RandomPolicy", "ZeroPolicy"]


class ZeroPolicy(PerAgentPolicy[None]):
    """Commands zero velocity to every agent (the do-nothing baseline)."""

    @classmethod
    def from_env(cls, env: Any, **kw: Any) -> ZeroPolicy:
        """Zero policy for ``env`` (reads nothing from it)."""
        return cls(**kw)

    def initial_state(self, agent_id: str) -> None:
        return None

    def act_agent(self, agent_id: str, observation: np.ndarray, state: None) -> np.ndarray:
        return np.zeros(2, dtype=np.float32)


def _agent_key(agent_id: str) -> int:
    """A stable (process-independent) integer for an agent id."""
    return zlib.crc32(agent_id.encode("utf-8"))


class RandomPolicy(PerAgentPolicy[np.random.Generator]):
    """Uniform random velocities in ``[-max_speed, max_speed]^2`` m/s.

    After ``reset(seed)`` agent ``a``'s actions come from a generator seeded by
    ``SeedSequence(seed, spawn_key=(crc32(a),))``: the same seed gives the same actions per
    agent, and an agent's actions do not depend on the others. ``reset(None)`` (or no reset)
    draws fresh OS entropy once.
    """

    def __init__(self, max_speed: float) -> None:
        super().__init__()
        if not max_speed > 0:
            raise ValueError(f"max_speed must be > 0 m/s, got {max_speed}")
        self.max_speed = float(max_speed)
        self._entropy = np.random.SeedSequence().entropy

    @classmethod
    def from_env(cls, env: Any, **kw: Any) -> RandomPolicy:
        """Random policy bounded by ``env.max_speed`` (overridable with ``max_speed=``)."""
        kw.setdefault("max_speed", float(env.max_speed))
        return cls(**kw)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._entropy = seed if seed is not None else np.random.SeedSequence().entropy

    def initial_state(self, agent_id: str) -> np.random.Generator:
        sequence = np.random.SeedSequence(self._entropy, spawn_key=(_agent_key(agent_id),))
        return np.random.default_rng(sequence)

    def act_agent(self, agent_id: str, observation: np.ndarray, state: np.random.Generator) -> np.ndarray:
        return state.uniform(-self.max_speed, self.max_speed, size=2).astype(np.float32)
