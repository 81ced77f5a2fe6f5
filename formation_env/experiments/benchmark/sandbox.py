"""What a benchmarked policy may see: a detached view of the env's robot facts, then scans only.

A policy factory gets a :class:`PolicyEnvView` instead of the env. It holds copies of what a
robot knows about itself and its sensor, taken when the view is made, and no reference to
the env, its world, its physics or the scenario's layout:

====================================  =====================================================
attribute                             value
====================================  =====================================================
``possible_agents``                   every robot id the scenario can have (list of str)
``observation_space(a)``,             the env's spaces (copies): scan ``(rays,)`` float32 m;
``action_space(a)``                   body-frame velocity ``(2,)`` m/s
``lidar_spec``                        the LIDAR spec (rays, range, noise; a copy)
``control_dt``, ``max_speed``,        s, m/s, m
``mast_radius``
``desired_distance(a)``               robot ``a``'s desired reading to a neighbour's mast, m
``headings``                          each robot's fixed heading, rad (from the config)
``config``                            ``name`` and the ``policy`` section only (no agents,
                                      no events, no positions)
====================================  =====================================================

During the episode :func:`observations_only` hands the policy a fresh dict of fresh arrays,
the scans and nothing else: no infos, no rewards, nothing that aliases the env's buffers.
"""

from __future__ import annotations

import copy
from types import MappingProxyType, SimpleNamespace
from typing import Any

import numpy as np

__all__ = ["PolicyEnvView", "observations_only"]


class PolicyEnvView:
    """The robot facts of ``env`` (module docstring), copied; keeps no reference to ``env``."""

    def __init__(self, env: Any) -> None:
        config = env.config
        self.possible_agents = list(env.possible_agents)
        self._observation_spaces = {a: copy.deepcopy(env.observation_space(a)) for a in self.possible_agents}
        self._action_spaces = {a: copy.deepcopy(env.action_space(a)) for a in self.possible_agents}
        self._desired = MappingProxyType({a: float(env.desired_distance(a)) for a in self.possible_agents})
        self.lidar_spec = copy.deepcopy(env.lidar_spec)
        self.control_dt = float(env.control_dt)
        self.max_speed = float(env.max_speed)
        self.mast_radius = float(env.mast_radius)
        self.headings = MappingProxyType({a: float(h) for a, h in env.headings.items()})
        self.config = SimpleNamespace(name=str(config.name), policy=config.policy.model_copy(deep=True))

    def observation_space(self, agent: str) -> Any:
        """Agent ``agent``'s scan space (``(rays,)`` float32, m)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> Any:
        """Agent ``agent``'s action space (body-frame velocity, m/s)."""
        return self._action_spaces[agent]

    def desired_distance(self, agent: str) -> float:
        """Robot ``agent``'s desired reading to a neighbour's mast, m."""
        return self._desired[agent]


def observations_only(observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A new dict of new arrays: the scans, nothing that aliases the env's buffers."""
    return {agent: np.array(scan, copy=True) for agent, scan in observations.items()}
