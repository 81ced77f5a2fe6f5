"""The scripted exit as a policy: drive away from what the scan shows, at a fixed speed.

The ``exit`` event of a scenario (:mod:`formation_env.scenario.events`) hands a robot to this
rule; as a policy it is the comparison for a learned ``leave``: each step the robot drives at
``speed`` (m/s, default 0.4 as in ``configs/thesis/extraction.yaml``) in its own frame, away
from the centroid of the objects its scan shows
(:func:`formation_env.sensors.scan.away_from_seen`, the same function the event uses), keeping
its last direction when it sees nothing. Registered as ``scripted-exit``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.base import PerAgentPolicy
from formation_env.sensors.scan import away_from_seen

__all__ = ["ScriptedExitPolicy"]


class ScriptedExitPolicy(PerAgentPolicy[np.ndarray]):
    """Every agent drives away from the objects it sees at ``speed`` m/s.

    Args:
        speed: m/s (clipped per component to ``max_speed`` by the env).
        no_return: the scan's no-return reading.
    """

    def __init__(self, speed: float = 0.4, no_return: float = 0.0) -> None:
        super().__init__()
        if not speed > 0:
            raise ValueError(f"speed: must be > 0 m/s, got {speed}")
        self.speed, self.no_return = float(speed), float(no_return)

    @classmethod
    def from_env(cls, env: Any, **options: Any) -> ScriptedExitPolicy:
        """For ``env`` (reads its LIDAR's ``no_return``)."""
        options.setdefault("no_return", env.lidar_spec.no_return)
        return cls(**options)

    def initial_state(self, agent_id: str) -> np.ndarray:
        """The last direction driven (robot frame), zero at first."""
        return np.zeros(2)

    def act_agent(self, agent_id: str, observation: np.ndarray, state: np.ndarray) -> np.ndarray:
        """``speed`` times the unit direction away from the seen objects (robot frame)."""
        state[:] = away_from_seen(observation, 0.0, state, self.no_return)
        return self.speed * state
