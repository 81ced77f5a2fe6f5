"""The shared policy's output dead zone (``action.dead_zone`` of a train config, m/s).

A command component whose magnitude is below the dead zone is sent as 0, the others pass
unchanged::

    u_i <- 0 if |u_i| < dead_zone else u_i           (per component, m/s)

It is the memoryless form of the thesis controller's anti-shake rule (which zeroes a
component while it and the robot's last two commands sum to less than ``v_min``): without it
a network that puts out a few mm/s where the controller stands still makes a settled
formation creep. Applied after the action scale (and a residual's controller command), in
training (:class:`~baselines.learned.envs.EncodedRows`), in evaluation and in the deployed
policy (:class:`~baselines.learned.policy.SB3Policy`, from the manifest's
``action.dead_zone``), so the three act alike.
"""

from __future__ import annotations

import numpy as np

__all__ = ["apply_dead_zone"]


def apply_dead_zone(commands: np.ndarray, dead_zone: float) -> np.ndarray:
    """``commands`` (``(..., 2)`` m/s) with every component below ``dead_zone`` (m/s) set to 0;
    the same array type and dtype; ``dead_zone`` 0 returns ``commands`` itself."""
    if not dead_zone:
        return commands
    return np.where(np.abs(commands) < dead_zone, 0, commands).astype(commands.dtype, copy=False)
