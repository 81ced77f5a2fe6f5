"""The shared policy's output dead zone (``action.dead_zone`` and ``action.dead_zone_memory``
of a train config; m/s and a number of steps).

A command component is sent as 0 while it and the robot's last ``memory`` *output* commands
(after this rule) sum to less than the dead zone in magnitude; the others pass unchanged::

    u_i <- 0 if |u_i + sum_{k=1..memory} out_i(t - k)| < dead_zone else u_i   (per component, m/s)

``memory`` 0 is the memoryless form (``|u_i| < dead_zone``); ``memory`` 2 is the thesis
controller's own anti-shake rule (``baselines/thesis/gradient.py``, appendix 12.2). Both
start the same way: a robot at rest moves only once a component reaches the dead zone. They
differ in how a robot stops: with memory a robot that is moving keeps moving until the sum of
three commands falls below the dead zone, i.e. until a single command is about a third of it.
A memoryless dead zone of 0.02 m/s at the gradient law's gain 0.5 1/s therefore leaves edge
errors of ~0.04 m frozen in place when the scans are ideal (``thesis/basic_4``); the thesis's
rule brings them down to the steady state the controller reaches (``docs/starting-right.md``).

Without a dead zone a network that puts out a few mm/s where the controller stands still makes
a settled formation creep. It is applied after the action scale (and a residual's controller
command), in training (:class:`~baselines.learned.envs.EncodedRows`), in evaluation and in
the deployed policy (:class:`~baselines.learned.policy.SB3Policy`, from the manifest's
``action.dead_zone`` and ``action.dead_zone_memory``), so the three act alike. The rule is an
output filter of the policy, as a squashing function is: no controller acts inside it.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable, Sequence

import numpy as np

__all__ = ["OutputDeadZone", "apply_dead_zone"]


def apply_dead_zone(commands: np.ndarray, dead_zone: float, recent: np.ndarray | None = None) -> np.ndarray:
    """``commands`` (``(..., 2)`` m/s) with every component whose sum with ``recent`` (the
    same shape, m/s: the robot's last output commands summed; None: zeros) is below
    ``dead_zone`` (m/s) in magnitude set to 0; the same array type and dtype. ``dead_zone`` 0
    returns ``commands`` itself."""
    if not dead_zone:
        return commands
    total = commands if recent is None else commands + recent
    return np.where(np.abs(total) < dead_zone, 0, commands).astype(commands.dtype, copy=False)


class OutputDeadZone:
    """The dead zone of one policy over many robots, each known by a key (an agent id, a
    training row's owner), remembering each robot's last ``memory`` output commands.

    Args:
        dead_zone: m/s; 0 turns the rule off (commands pass as they are).
        memory: past outputs summed with the current command (0: memoryless; 2: the
            thesis's rule).

    Raises:
        ValueError: a negative ``dead_zone`` or ``memory``.
    """

    def __init__(self, dead_zone: float, memory: int = 0) -> None:
        if not dead_zone >= 0:
            raise ValueError(f"dead_zone: expected a speed >= 0 m/s, got {dead_zone}")
        if int(memory) != memory or memory < 0:
            raise ValueError(f"dead_zone_memory: expected a whole number of steps >= 0, got {memory}")
        self.dead_zone, self.memory = float(dead_zone), int(memory)
        self._outputs: dict[Hashable, deque[np.ndarray]] = {}

    def reset(self) -> None:
        """Forget every robot's past outputs (a new episode)."""
        self._outputs.clear()

    def __call__(
        self, keys: Sequence[Hashable], commands: np.ndarray, forget_others: bool = True
    ) -> np.ndarray:
        """The outputs of ``commands`` (``(n, 2)`` m/s, row ``i`` the robot ``keys[i]``; a key
        not seen before starts with no past). With ``forget_others`` every robot missing
        from ``keys`` is forgotten (it left, or its row changed hands)."""
        if not self.dead_zone:
            return commands
        if not self.memory:
            return apply_dead_zone(commands, self.dead_zone)
        if len(keys) != len(commands):
            raise ValueError(f"keys: expected one per command row ({len(commands)}), got {len(keys)}")
        if forget_others:
            keep = set(keys)
            for key in [k for k in self._outputs if k not in keep]:
                del self._outputs[key]
        past = [self._outputs.setdefault(k, deque(maxlen=self.memory)) for k in keys]
        recent = np.array([sum(p, np.zeros(2)) for p in past], np.float64).reshape(np.shape(commands))
        out = apply_dead_zone(commands, self.dead_zone, recent.astype(commands.dtype))
        for p, row in zip(past, out, strict=True):
            p.append(np.asarray(row, np.float64).copy())
        return out
