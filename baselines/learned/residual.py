"""Residual learners: the thesis controller drives the learner and a policy adds a correction.

A learner task trained with ``action: {residual: thesis, scale: S}`` does not send the policy's
action to the robot; it sends ``thesis(scan) + S * action`` (m/s, the learner's body frame),
clipped to the robot's speed bound, where ``thesis(scan)`` is the command the registered
``thesis`` policy gives the learner on its own latest scan (built per episode on the
episode's env, so it knows the learner's desired distance, and reset with it).

:class:`ResidualLearner` is that env (a Gymnasium wrapper of
:class:`~formation_env.wrappers.SingleAgentEnv`, same spaces), :class:`ResidualDriver` the
evaluation driver of a ``predict`` function on it, and
:class:`~baselines.learned.policy.SB3Policy` does the same for a model whose manifest says
``action.residual``. With the output layer zeroed at the start
(:class:`~baselines.learned.sb3_backend.SB3Backend`), an untrained residual learner acts as
the thesis controller exactly.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from formation_env.policies import make_policy

__all__ = ["ResidualDriver", "ResidualLearner", "residual_action"]


def residual_action(base: np.ndarray, action: np.ndarray, scale: float, max_speed: float) -> np.ndarray:
    """The env's normalised action (float32 ``(2,)`` in ``[-1, 1]``) of a controller command
    ``base`` (m/s) plus the correction ``action`` (normalised, clipped to ``[-1, 1]``) times
    ``scale`` (m/s)."""
    correction = np.clip(np.asarray(action, np.float32), -1.0, 1.0) * np.float32(scale)
    total = np.asarray(base, np.float32) + correction  # a zero correction leaves base bit for bit
    return np.clip(total / max_speed, -1.0, 1.0).astype(np.float32)


class _Controller:
    """The thesis controller of the learner of one episode."""

    def __init__(self) -> None:
        self.policy: Any = None

    def start(self, env: Any, seed: int | None) -> None:
        self.policy = make_policy("thesis", env.parallel_env)
        self.policy.reset(seed)

    def command(self, env: Any) -> np.ndarray:
        return np.asarray(self.policy.act({env.learner: env.learner_scan})[env.learner], np.float32)


class ResidualLearner(gymnasium.Wrapper):
    """A :class:`~formation_env.wrappers.SingleAgentEnv` whose action is a correction of
    ``scale`` m/s per unit to the thesis controller's command (module docstring)."""

    def __init__(self, env: Any, scale: float) -> None:
        super().__init__(env)
        self.scale = float(scale)
        self._controller = _Controller()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        observation, info = self.env.reset(seed=seed, options=options)
        self._controller.start(self.env.unwrapped, seed)
        return observation, info

    def step(self, action: Any):
        base = self.env.unwrapped
        normalised = residual_action(self._controller.command(base), action, self.scale, base.max_speed)
        return self.env.step(normalised)


class ResidualDriver:
    """A learner-task evaluation driver: the controller's command plus ``predict``'s
    correction (``scale`` m/s per unit)."""

    def __init__(self, predict: Any, scale: float) -> None:
        self.predict, self.scale = predict, float(scale)
        self._controller = _Controller()

    def begin(self, env: Any, seed: int) -> None:
        self._controller.start(env, seed)

    def action(self, env: Any, observation: np.ndarray) -> np.ndarray:
        correction = self.predict(np.asarray(observation, np.float32)[None])[0]
        return residual_action(self._controller.command(env), correction, self.scale, env.max_speed)
