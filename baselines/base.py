"""The policy interface shared by every controller in the project.

A policy maps the observations of the live agents to their actions, one dict in, one dict out:

====

Trivial policies (:class:`~baselines.trivial.ZeroPolicy`, :class:`~baselines.trivial.RandomPolicy`)
live in :mod:`baselines.trivial`; policies are built by name through the one registry,
:func:`formation_env.policies.make_policy`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from types import MappingProxyType
from typing import Generic, Protocol, TypeVar, runtime_checkable

import numpy as np

__all__ = ["PerAgentPolicy", "Policy"]

StateT = TypeVar("StateT")


@runtime_checkable
class Policy(Protocol):
    """Anything with ``reset(seed)`` and ``act(observations) -> actions`` (module docstring)."""

    def reset(self, seed: int | None = None) -> None:
        """Forget all per-agent state and reseed."""
        ...

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Actions (float32 ``(2,)``, m/s, body frame) for the agents in ``observations``."""
        ...


class PerAgentPolicy(ABC, Generic[StateT]):
    """Base class doing the per-agent state bookkeeping of a :class:`Policy`.

    ``act`` drops the state of ids absent from the observations, creates state for new ids
    with :meth:`initial_state`, and calls :meth:`act_agent` for each agent in dict order.
    Actions are returned as float32 arrays of shape ``(2,)``.
    """

    def __init__(self) -> None:
        self._states: dict[str, StateT] = {}
        self._seed: int | None = None

    @property
    def seed(self) -> int | None:
        """The seed of the last :meth:`reset` (None if unseeded)."""
        return self._seed

    @property
    def states(self) -> Mapping[str, StateT]:
        """Read-only view of the per-agent states, keyed by agent id."""
        return MappingProxyType(self._states)

    def reset(self, seed: int | None = None) -> None:
        """Forget every agent; remember ``seed`` for :meth:`initial_state`."""
        self._states.clear()
        self._seed = seed

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Actions for the agents in ``observations`` (see the module docstring)."""
        for agent_id in [a for a in self._states if a not in observations]:
            del self._states[agent_id]
        actions: dict[str, np.ndarray] = {}
        for agent_id, observation in observations.items():
            state = self._states.get(agent_id)
            if state is None:
                state = self._states[agent_id] = self.initial_state(agent_id)
            action = np.asarray(self.act_agent(agent_id, observation, state), dtype=np.float32)
            actions[agent_id] = action.reshape(2)
        return actions

    @abstractmethod
    def initial_state(self, agent_id: str) -> StateT:
        """Fresh state of an agent seen for the first time since :meth:`reset`."""

    @abstractmethod
    def act_agent(self, agent_id: str, observation: np.ndarray, state: StateT) -> np.ndarray:
        """Action ``(2,)`` m/s of one agent; may update ``state`` in place."""
