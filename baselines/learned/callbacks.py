"""SB3 callbacks of the trainer: time accounting, periodic work, stopping on a signal.

- :class:`TimingCallback` splits the time of ``learn`` into rollouts and updates with
  ``on_rollout_start`` / ``on_rollout_end`` and charges the parts of a
  :class:`~baselines.learned.timing.TimeSplit` (``env`` is measured by the
  :class:`~baselines.learned.envs.TimedVecEnv` itself);
- :class:`EveryNSteps` calls a function each time ``num_timesteps`` reaches the next multiple
  of ``every`` (evaluation, checkpoints);
- :class:`StopOnFlag` ends ``learn`` at the next env step once a flag is set (the SIGINT /
  SIGTERM handler of :mod:`baselines.learned.signals` sets it).

A rollout stopped by :class:`StopOnFlag` never reaches ``on_rollout_end`` (SB3 returns at
once); :meth:`TimingCallback.on_training_end` charges its partial time.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

from stable_baselines3.common.callbacks import BaseCallback

from baselines.learned.envs import TimedVecEnv
from baselines.learned.timing import TimeSplit

__all__ = ["EveryNSteps", "Flag", "StopOnFlag", "TimingCallback"]


class Flag(Protocol):
    """Anything with ``is_set()`` (a ``threading.Event``, :class:`~baselines.learned.signals.StopFlag`)."""

    def is_set(self) -> bool: ...


class TimingCallback(BaseCallback):
    """Charges ``split.policy`` and ``split.update`` (module docstring).

    Args:
        split: the session's time split (``evaluation`` and ``checkpoint`` are charged by
            their own code, ``env`` is read from ``venv``, and copied into ``split.env``).
        venv: the timed training env.
    """

    def __init__(self, split: TimeSplit, venv: TimedVecEnv) -> None:
        super().__init__()
        self.split, self.venv = split, venv
        self._rollout_start: float | None = None
        self._rollout_end: float | None = None
        self._env_at_start = 0.0
        self._side_at_start = 0.0

    def _side(self) -> float:
        return self.split.evaluation + self.split.checkpoint

    def _on_rollout_start(self) -> None:
        now = time.perf_counter()
        if self._rollout_end is not None:
            self.split.update += now - self._rollout_end - (self._side() - self._side_at_start)
        self._rollout_start, self._rollout_end = now, None
        self._env_at_start, self._side_at_start = self.venv.seconds, self._side()

    def _on_rollout_end(self) -> None:
        now = time.perf_counter()
        self._charge_rollout(now)
        self._rollout_start, self._rollout_end = None, now
        self._side_at_start = self._side()

    def _charge_rollout(self, now: float) -> None:
        if self._rollout_start is None:
            return
        env = self.venv.seconds - self._env_at_start
        side = self._side() - self._side_at_start
        self.split.policy += now - self._rollout_start - env - side

    def _on_training_end(self) -> None:
        now = time.perf_counter()
        if self._rollout_start is not None:  # stopped inside a rollout
            self._charge_rollout(now)
        elif self._rollout_end is not None:  # the last update
            self.split.update += now - self._rollout_end - (self._side() - self._side_at_start)
        self._rollout_start = self._rollout_end = None
        self.split.env = self.venv.seconds

    def _on_step(self) -> bool:
        return True


class EveryNSteps(BaseCallback):
    """Calls ``action()`` whenever ``num_timesteps`` reaches the next multiple of ``every``.

    Args:
        every: env steps between calls.
        action: what to do (the model is the trainer's).
        start: ``num_timesteps`` at the start of this ``learn`` (a resumed run's step): the
            first call is at the first multiple of ``every`` above it.
        stop: skip the work once this flag is set (the run is about to stop anyway).
    """

    def __init__(
        self, every: int, action: Callable[[], None], start: int = 0, stop: Flag | None = None
    ) -> None:
        super().__init__()
        self.every, self.action, self.stop = int(every), action, stop
        self._next = (start // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next and not (self.stop is not None and self.stop.is_set()):
            self.action()
            self._next = (self.num_timesteps // self.every + 1) * self.every
        return True


class StopOnFlag(BaseCallback):
    """Returns False from the first step after ``flag`` is set, which ends ``learn``."""

    def __init__(self, flag: Flag) -> None:
        super().__init__()
        self.flag = flag

    def _on_step(self) -> bool:
        return not self.flag.is_set()
