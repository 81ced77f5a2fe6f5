"""Judging a model during and after training, beside the scripted controllers.

Every driver runs through :func:`formation_env.experiments.learner_eval.evaluate` on the same
:class:`~formation_env.wrappers.SingleAgentEnv` and seeds, so the learned policy and its
comparisons meet the same episodes and rules:

- ``learned``: :class:`ModelDriver`, ``model.predict(normalizer.normalize_obs(obs),
  deterministic=True)`` (the statistics are read, never updated);
- ``thesis``: the thesis controller on the learner's own scan (``ScanPolicyDriver("thesis")``);
- ``scripted-exit``: for ``kind: leave`` tasks, the exit script
  (``ScanPolicyDriver("scripted-exit")``).

:data:`TENSORBOARD_PREFIXES` names their tensorboard sections (``eval/*``,
``baseline_thesis/*``, ``baseline_scripted_exit/*``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from formation_env.config.learner import LearnerTaskConfig
from formation_env.experiments.learner_eval import EpisodeResult, ScanPolicyDriver, evaluate, summarize
from formation_env.wrappers import SingleAgentEnv

__all__ = [
    "LEARNED",
    "TENSORBOARD_PREFIXES",
    "ModelDriver",
    "comparison_drivers",
    "evaluate_drivers",
    "json_ready",
    "seed_range",
]

#: Name of the trained policy among the drivers.
LEARNED = "learned"

#: Tensorboard section of each driver's figures.
TENSORBOARD_PREFIXES = {
    LEARNED: "eval",
    "thesis": "baseline_thesis",
    "scripted-exit": "baseline_scripted_exit",
}


class ModelDriver:
    """Drives the learner with a trained model, deterministically.

    Args:
        model: an SB3 algorithm (its policy is used as it is at each call).
        normalizer: the training ``VecNormalize`` (its observation statistics), or None.
    """

    def __init__(self, model: BaseAlgorithm, normalizer: VecNormalize | None) -> None:
        self.model, self.normalizer = model, normalizer

    def begin(self, env: SingleAgentEnv, seed: int) -> None:
        """Nothing to reset: the policy is feed-forward (the history is in the observation)."""

    def action(self, env: SingleAgentEnv, observation: np.ndarray) -> np.ndarray:
        """The model's deterministic action, ``(2,)`` in ``[-1, 1]``."""
        if self.normalizer is not None:
            observation = self.normalizer.normalize_obs(observation)
        action, _ = self.model.predict(observation, deterministic=True)
        return np.clip(np.asarray(action, np.float32).reshape(2), -1.0, 1.0)


def comparison_drivers(task: LearnerTaskConfig) -> dict[str, ScanPolicyDriver]:
    """The scripted comparisons of ``task``: ``thesis``, plus ``scripted-exit`` for leave tasks."""
    drivers = {"thesis": ScanPolicyDriver("thesis")}
    if task.kind == "leave":
        drivers["scripted-exit"] = ScanPolicyDriver("scripted-exit")
    return drivers


def seed_range(seeds: tuple[int, int]) -> range:
    """``[start, stop)`` as a range."""
    return range(int(seeds[0]), int(seeds[1]))


def evaluate_drivers(
    env: SingleAgentEnv, drivers: dict[str, Any], seeds: tuple[int, int]
) -> dict[str, tuple[list[EpisodeResult], dict[str, Any]]]:
    """``{name: (episodes, summary)}`` of each driver on the seeds ``[start, stop)``."""
    out = {}
    for name, driver in drivers.items():
        results = evaluate(env, driver, seed_range(seeds))
        out[name] = (results, summarize(results))
    return out


def json_ready(value: Any) -> Any:
    """``value`` with NaN and infinities as None and tuples as lists (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.generic):
        return json_ready(value.item())
    return value
