"""The learner's observation vector: its last ``k`` scans and, optionally, its last action.

Layout of one observation (float32, shape ``(history * rays + 2 * last_action,)``)::

    [scan_{t-k+1} (rays,), ..., scan_t (rays,), last_action (2,)]

Scans are the robot's own LIDAR readings in m, ray ``i`` at bearing ``-pi + i * 2 pi / rays``
in the robot frame (``no_return`` where nothing was hit), oldest first. ``last_action`` is the
normalised command sent in the previous step, in ``[-1, 1]`` (multiply by ``max_speed`` for
m/s, body frame), zeros before the first step. At reset the first scan fills every history
slot. :class:`~formation_env.wrappers.single_agent.SingleAgentEnv` builds its observations with
this class and ``baselines.learned.SB3Policy`` keeps one per agent id, so a trained model sees
the same vector in training and in any scenario it is run in.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

__all__ = ["ObservationHistory", "observation_space"]


def observation_space(rays: int, history: int, last_action: bool, low: float, high: float) -> spaces.Box:
    """The Box of :class:`ObservationHistory` vectors: scans in ``[low, high]`` m, the action in ``[-1, 1]``."""
    size = history * rays + (2 if last_action else 0)
    lo = np.full(size, low, dtype=np.float32)
    hi = np.full(size, high, dtype=np.float32)
    if last_action:
        lo[-2:], hi[-2:] = -1.0, 1.0
    return spaces.Box(lo, hi, (size,), np.float32)


class ObservationHistory:
    """Rolling buffer of one robot's scans and last action (module docstring for the layout).

    Args:
        rays: readings per scan.
        history: number of scans kept, >= 1.
        last_action: append the last normalised action.
    """

    def __init__(self, rays: int, history: int = 1, last_action: bool = False) -> None:
        if history < 1:
            raise ValueError(f"history: must be >= 1 scans, got {history}")
        self.rays, self.history, self.last_action = int(rays), int(history), bool(last_action)
        self._buffer = np.zeros(self.history * self.rays + (2 if self.last_action else 0), np.float32)

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return len(self._buffer)

    def reset(self, scan: np.ndarray) -> np.ndarray:
        """Fill every history slot with ``scan`` (m, ``(rays,)``), zero the action; returns a copy."""
        scan = self._checked(scan)
        self._buffer[: self.history * self.rays] = np.tile(scan, self.history)
        if self.last_action:
            self._buffer[-2:] = 0.0
        return self._buffer.copy()

    def push(self, scan: np.ndarray, action: np.ndarray | None = None) -> np.ndarray:
        """Append ``scan`` (dropping the oldest) and record ``action`` (normalised ``(2,)``);
        returns a copy of the observation."""
        scan = self._checked(scan)
        n = self.history * self.rays
        if self.history > 1:
            self._buffer[: n - self.rays] = self._buffer[self.rays : n]
        self._buffer[n - self.rays : n] = scan
        if self.last_action:
            self._buffer[-2:] = 0.0 if action is None else np.asarray(action, np.float32).reshape(2)
        return self._buffer.copy()

    def _checked(self, scan: np.ndarray) -> np.ndarray:
        scan = np.asarray(scan, dtype=np.float32)
        if scan.shape != (self.rays,):
            raise ValueError(f"scan: expected shape ({self.rays},), got {scan.shape}")
        return scan
