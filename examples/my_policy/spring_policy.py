"""A policy written from scratch against the observation contract, registered as ``spring``.

Each robot reads only its own scan (ray ``i`` at bearing ``-pi + i * 2 pi / rays`` in its own
frame, readings in m, ``no_return`` where nothing was hit) and pulls itself along every ray
that sees something within ``reach`` m, as if a spring of rest length ``d`` (its desired
distance) joined it to each surface point: the command is ``gain * mean_i (r_i - d) u_i``
(m/s), ``u_i`` the ray's unit vector, clipped to ``speed``. It is not the thesis controller:
there is no clustering into neighbours, so a neighbour seen over more rays pulls harder.

The factory reads only what a robot knows (the sensor spec, its desired distance, the action
bound), so it also runs in the benchmark's sandbox. Options come from a spec such as
``spring:gain=0.8,speed=0.15``.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class SpringPolicy:
    """``reset(seed)`` and ``act(observations) -> actions``, dicts keyed by agent id."""

    def __init__(
        self, bearings: np.ndarray, no_return: float, desired: Any, gain: float, speed: float, reach: float
    ) -> None:
        self.directions = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)  # (rays, 2)
        self.no_return, self.desired = no_return, desired
        self.gain, self.speed, self.reach = gain, speed, reach

    @classmethod
    def from_env(cls, env: Any, gain: float = 0.5, speed: float = 0.2, reach: float = 1.2) -> SpringPolicy:
        """Build the policy for ``env`` (an env or the benchmark's read-only view of one)."""
        rays = env.lidar_spec.rays
        bearings = -np.pi + np.arange(rays) * 2 * np.pi / rays
        speed = min(float(speed), float(env.max_speed))
        return cls(
            bearings, float(env.lidar_spec.no_return), env.desired_distance, float(gain), speed, float(reach)
        )

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: the policy keeps no state between steps."""

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """One body-frame velocity command ``(vx, vy)`` in m/s per agent."""
        actions = {}
        for agent, scan in observations.items():
            scan = np.asarray(scan, dtype=np.float64)
            seen = (scan != self.no_return) & (scan <= self.reach)
            command = np.zeros(2)
            if seen.any():
                stretch = scan[seen] - self.desired(agent)  # m, > 0: too far
                command = self.gain * (stretch[:, None] * self.directions[seen]).mean(axis=0)
            norm = float(np.hypot(*command))
            if norm > self.speed:
                command *= self.speed / norm
            actions[agent] = command.astype(np.float32)
        return actions
