"""Everything a run checks before it writes anything: :func:`prepare`.

In order: ``--out`` (:func:`baselines.learned.rundir.check_out`: another run there, a file,
``--resume`` without a checkpoint), the train config (schema, hyperparameter names and
types), the task with its overrides, with ``resume`` that the config is the run's own but for
``total_timesteps`` and that there is something left to do (steps to train, or the final
files of a run stopped at its last step), and last the
hyperparameter values, by building the model on a throwaway one-env ``DummyVecEnv``
(:func:`check_model`: what only SB3's constructor rejects, ``batch_size: 1``). A failure
raises before ``--out`` is created or changed.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

from stable_baselines3.common.vec_env import DummyVecEnv

from baselines.learned.algorithms import build_model
from baselines.learned.checkpoints import Checkpoint
from baselines.learned.config import TrainConfig, load_train_config, resolve_task, resolved_config
from baselines.learned.rundir import RunDirError, check_out
from formation_env.config import ConfigError
from formation_env.config.learner import LearnerTaskConfig
from formation_env.wrappers import SingleAgentEnv

__all__ = ["check_model", "check_same_run", "differences", "finished_at", "prepare"]

#: Replay buffer size of the throwaway SAC model (the real size is only an allocation).
_PROBE_BUFFER = 1000


def check_model(config: TrainConfig, task: LearnerTaskConfig) -> None:
    """Build ``config``'s model on a throwaway one-env ``DummyVecEnv`` of ``task``.

    Raises:
        ConfigError: the constructor refused the hyperparameters (its message, one line).
    """
    hyperparameters = dict(config.hyperparameters)
    size = hyperparameters.get("buffer_size")
    if isinstance(size, int) and not isinstance(size, bool) and size > _PROBE_BUFFER:
        hyperparameters["buffer_size"] = _PROBE_BUFFER
    env = DummyVecEnv([lambda: SingleAgentEnv(task)])
    net = config.network
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the real build warns again, where it matters
            build_model(
                config.algorithm, env, hyperparameters, net.net_arch, net.activation, net.log_std_init
            )
    except (TypeError, ValueError, AssertionError) as exc:
        message = " ".join(str(exc).split()) or type(exc).__name__
        raise ConfigError([("hyperparameters", message)], kind="train config") from None
    finally:
        env.close()


def differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted paths at which two JSON-like values differ.

    >>> differences({"seed": 0, "n": {"a": 1, "b": 2}}, {"seed": 1, "n": {"a": 1, "b": 3}})
    ['n.b', 'seed']
    """
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b), key=str):
            path = f"{prefix}.{key}" if prefix else str(key)
            out += differences(a[key], b[key], path) if key in a and key in b else [path]
        return out
    return [] if a == b else [prefix or "the config"]


def check_same_run(config: TrainConfig, out: Path) -> None:
    """``config`` (resolved) is the run's own ``out/config.yaml`` but for ``total_timesteps``.

    Raises:
        RunDirError: naming the fields that differ.
    """
    run = load_train_config(out / "config.yaml")
    stored = resolved_config(run, resolve_task(run)).model_dump(mode="json")
    mine = config.model_dump(mode="json")
    mine.pop("total_timesteps"), stored.pop("total_timesteps")
    changed = differences(mine, stored)
    if changed:
        shown = ", ".join(changed[:5]) + (", ..." if len(changed) > 5 else "")
        raise RunDirError(
            f"--resume: the config differs from the run's ({out / 'config.yaml'}) in {shown}; "
            "only total_timesteps may change"
        )


def finished_at(out: Path) -> int | None:
    """The step of the run's ``eval.json`` (written when a session finishes), or None."""
    try:
        return int(json.loads((out / "eval.json").read_text(encoding="utf-8"))["total_timesteps"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def prepare(
    config: str | Path | dict | TrainConfig | None, out: Path, *, resume: bool, force: bool
) -> tuple[TrainConfig, LearnerTaskConfig, Checkpoint | None]:
    """The resolved config (task inline), the task and, with ``resume``, the checkpoint to
    continue from; nothing is written (module docstring).

    Raises:
        ConfigError: a bad config, task or hyperparameters.
        RunDirError: ``out`` cannot be used as asked.
    """
    checkpoint = check_out(out, resume=resume, force=force)
    if config is None:
        if not resume:
            raise RunDirError("a train config is needed (only --resume can take the run's own)")
        config = out / "config.yaml"
    loaded = load_train_config(config)
    task = resolve_task(loaded)
    resolved = resolved_config(loaded, task)
    if checkpoint is not None:
        check_same_run(resolved, out)
        total = resolved.total_timesteps
        if total < checkpoint.step or (total == checkpoint.step and finished_at(out) == total):
            raise RunDirError(
                f"--resume: the run is at step {checkpoint.step} already and total_timesteps is "
                f"{total}; raise --total-timesteps to train on"
            )
    check_model(resolved, task)
    return resolved, task, checkpoint
