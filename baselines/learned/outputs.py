"""The files of a finished run, and ``config.yaml``.

:func:`write_final_files` writes ``model.zip`` (the inference archive, through
:func:`baselines.learned.model_io.save_model` with :func:`manifest_of`), ``vecnormalize.pkl``
(SB3's pickle, with normalisation), ``config.yaml``, ``learning_curve.csv`` and
``learning_curve.png``; then :func:`write_eval_json` writes ``eval.json``
(:func:`eval_report`), last, so that its presence marks a complete run. Each file is written
atomically.

``eval.json``::

    {"name", "task", "algorithm", "total_timesteps", "wall_seconds", "samples_per_second",
     "env_steps_per_second", "time_split": {env, policy, update, evaluation, checkpoint,
     wall, other}, "sessions", "seed", "test_seeds", "validation_seeds", "command",
     "summaries": {driver: summary}, "episodes": {driver: [episode row, ...]},
     "validation_baselines": {driver: summary}}

Drivers are ``learned``, ``thesis`` and, for leave tasks, ``scripted-exit``; summaries and
episode rows are those of :mod:`formation_env.experiments.learner_eval` (NaN written as
``null``). The time split stops just before ``eval.json`` is written (the figure and the
archive included).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from baselines.learned.config import TrainConfig, config_yaml
from baselines.learned.curve import plot_learning_curve, write_curve
from baselines.learned.evaluation import json_ready
from baselines.learned.model_io import save_model
from baselines.learned.timing import TimeSplit
from formation_env.config.learner import LearnerTaskConfig
from formation_env.experiments.learner_eval import EpisodeResult
from formation_env.util.atomic import atomic_path, write_text_atomic
from formation_env.wrappers import SingleAgentEnv

__all__ = ["eval_report", "manifest_of", "write_config", "write_eval_json", "write_final_files"]

#: ``{driver: (episodes, summary)}``, as :func:`baselines.learned.evaluation.evaluate_drivers` returns.
Results = dict[str, tuple[list[EpisodeResult], dict[str, Any]]]


def manifest_of(
    config: TrainConfig, task: LearnerTaskConfig, env: SingleAgentEnv, timesteps: int
) -> dict[str, Any]:
    """The manifest of the inference archive: observation layout, action scale, task; plus
    the trainer's notes ``timesteps`` and ``seed``."""
    return {
        "format": 1,
        "algorithm": config.algorithm,
        "observation": env.observation_layout(),
        "action": {"size": 2, "max_speed": float(env.max_speed)},
        "task": task.name,
        "learner": task.learner,
        "normalizer": bool(config.normalize.observations),
        "timesteps": int(timesteps),
        "seed": config.seed,
    }


def write_config(out: Path, config: TrainConfig) -> Path:
    """``out/config.yaml``: the resolved config, with a comment saying how to train it again."""
    header = (
        f"Resolved train config of the run in {out} (task inline, overrides applied).\n"
        f"Train it again: python train.py --config {out / 'config.yaml'} --out DIR"
    )
    return write_text_atomic(out / "config.yaml", config_yaml(config, header))


def write_final_files(
    out: Path,
    *,
    model: BaseAlgorithm,
    normalizer: VecNormalize | None,
    manifest: dict[str, Any],
    config: TrainConfig,
    curve: list[dict[str, float]],
    baselines: dict[str, dict[str, Any]],
    title: str,
) -> None:
    """Everything but ``eval.json`` (module docstring)."""
    save_model(model, out / "model.zip", manifest, normalizer)
    if normalizer is not None:
        with atomic_path(out / "vecnormalize.pkl", suffix=".pkl") as tmp:
            normalizer.save(str(tmp))
    write_config(out, config)
    write_curve(out / "learning_curve.csv", curve)
    plot_learning_curve(out / "learning_curve.png", curve, baselines, title)


def eval_report(
    config: TrainConfig,
    task: LearnerTaskConfig,
    *,
    timesteps: int,
    split: TimeSplit,
    sessions: int,
    command: str,
    test: Results,
    baselines: dict[str, dict[str, Any]],
) -> dict[str, Any]:
    """The content of ``eval.json`` (module docstring), JSON-ready."""
    report = {
        "name": config.name,
        "task": task.name,
        "algorithm": config.algorithm,
        "total_timesteps": int(timesteps),
        "wall_seconds": split.wall,
        "samples_per_second": timesteps / split.wall if split.wall > 0 else None,
        "env_steps_per_second": timesteps / split.env if split.env > 0 else None,
        "time_split": split.to_dict(),
        "sessions": sessions,
        "seed": config.seed,
        "test_seeds": list(config.evaluation.test_seeds),
        "validation_seeds": list(config.evaluation.validation_seeds),
        "command": command,
        "summaries": {name: summary for name, (_, summary) in test.items()},
        "episodes": {name: [r.to_dict() for r in results] for name, (results, _) in test.items()},
        "validation_baselines": baselines,
    }
    return json_ready(report)


def write_eval_json(out: Path, report: dict[str, Any]) -> Path:
    """``out/eval.json`` (strict JSON: no NaN)."""
    return write_text_atomic(out / "eval.json", json.dumps(report, indent=2, allow_nan=False) + "\n")
