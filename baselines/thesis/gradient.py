"""The thesis's gradient formation law with saturation and anti-shake dead zone (Algorithm 7).

For one robot, per scan, with its neighbors ``k`` (from :mod:`baselines.thesis.perception`; robot
frame, parallel to the world frame):

* error ``e_k = distance_k - d`` (m), ``d`` the robot's own desired distance;
* unit vector ``unit_k = (x_k, y_k) / distance_k`` towards neighbor ``k``;
* raw command ``u = c * sum_k unit_k * e_k`` (m/s): it moves towards a neighbor that is too far
  (Section 5.2.2, ``u = c1 B D_z D_z~ e`` in the neighbor-vector convention, ``c = 0.5``);
* saturation per component to ``[-v_max, v_max]`` (0.2 m/s);
* anti-shake dead zone per component: a component that is not clipped (``-v_max <= u_i <=
  v_max``) is set to 0 when ``-v_min < u_i + u_prev_i + u_prev2_i < v_min`` (``v_min`` 0.02
  m/s, strict inequalities, as the appendix code), where ``u_prev`` and ``u_prev2`` are the
  robot's last two *output* commands (after this rule). ``v_min = 0`` disables it.

No neighbor gives a zero raw command (the thesis code fails there); that zero still passes
through the limiter and enters the dead-zone memory, since it is the command the robot sent.

The memory lives in a small per-robot :class:`DeadZoneMemory`; :class:`GradientLaw` holds the
constants and is stateless.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from baselines.thesis.perception import Neighbors

__all__ = ["DeadZoneMemory", "GradientLaw", "formation_errors", "gradient_velocity", "limit"]


@dataclass
class DeadZoneMemory:
    """A robot's last two output commands ``u_prev``, ``u_prev2`` (m/s, shape ``(2,)``)."""

    u_prev: np.ndarray = field(default_factory=lambda: np.zeros(2))
    u_prev2: np.ndarray = field(default_factory=lambda: np.zeros(2))


def formation_errors(neighbors: Neighbors, d: float) -> np.ndarray:
    """Errors ``e_k = distance_k - d`` (m), shape ``(n,)``."""
    return np.asarray(neighbors.distance, dtype=np.float64) - float(d)


def gradient_velocity(neighbors: Neighbors, errors: np.ndarray, c: float = 0.5) -> np.ndarray:
    """Raw gradient command ``c * sum_k unit_k * e_k`` (m/s, shape ``(2,)``); zero if none."""
    if len(neighbors) == 0:
        return np.zeros(2)
    return c * (neighbors.unit * np.asarray(errors, dtype=np.float64)[:, None]).sum(axis=0)


def limit(u: np.ndarray, memory: DeadZoneMemory, v_max: float = 0.2, v_min: float = 0.02) -> np.ndarray:
    """Saturate and dead-zone a raw command (m/s, shape ``(2,)``), then update ``memory``.

    Per component: clip when ``|u_i| > v_max``; otherwise zero it when
    ``-v_min < u_i + u_prev_i + u_prev2_i < v_min``. Returns a new array.
    """
    u = np.array(u, dtype=np.float64).reshape(2)
    total = u + memory.u_prev + memory.u_prev2
    out = np.where(
        u > v_max,
        v_max,
        np.where(u < -v_max, -v_max, np.where((total > -v_min) & (total < v_min), 0.0, u)),
    )
    memory.u_prev2 = memory.u_prev
    memory.u_prev = out.copy()
    return out


@dataclass(frozen=True)
class GradientLaw:
    """Algorithm 7 constants: gain ``c`` (1/s), bound ``v_max`` and dead zone ``v_min`` (m/s)."""

    c: float = 0.5
    v_max: float = 0.2
    v_min: float = 0.02

    def __post_init__(self) -> None:
        if self.v_max <= 0:
            raise ValueError(f"v_max must be > 0 m/s, got {self.v_max}")
        if self.v_min < 0:
            raise ValueError(f"v_min must be >= 0 m/s (0 disables the dead zone), got {self.v_min}")

    def raw(self, neighbors: Neighbors, d: float) -> tuple[np.ndarray, np.ndarray]:
        """Raw command ``(2,)`` m/s and errors ``(n,)`` m for desired distance ``d`` (m)."""
        errors = formation_errors(neighbors, d)
        return gradient_velocity(neighbors, errors, self.c), errors

    def limit(self, u: np.ndarray, memory: DeadZoneMemory) -> np.ndarray:
        """Saturation and dead zone (see :func:`limit`); updates ``memory``."""
        return limit(u, memory, self.v_max, self.v_min)

    def __call__(
        self, neighbors: Neighbors, d: float, memory: DeadZoneMemory
    ) -> tuple[np.ndarray, np.ndarray]:
        """Output command ``(2,)`` m/s and errors ``(n,)`` m; updates ``memory``."""
        u, errors = self.raw(neighbors, d)
        return self.limit(u, memory), errors
