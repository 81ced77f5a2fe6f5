"""Resumable checkpoints: ``OUT/checkpoints/step_<N>/``, written atomically.

A checkpoint holds everything ``--resume`` needs to continue the run as if it had not stopped:

======================  ======================================================================
file                    contents
======================  ======================================================================
``model.zip``           SB3's full save of the model (weights, optimiser, step count); loads
                        with ``PPO.load`` / ``SAC.load``
``vecnormalize.pkl``    the ``VecNormalize`` statistics (with normalisation)
``replay_buffer.pkl``   the replay buffer (SAC)
``learning_curve.csv``  the learning curve up to this step (:mod:`baselines.learned.curve`)
``state.json``          ``timesteps``, ``sessions`` and the run's time split so far
======================  ======================================================================

A checkpoint is assembled in a hidden temporary sibling (``.step_<N>.*``) and renamed into
place, so ``step_<N>`` is complete whenever it exists; only the newest ``keep`` are kept.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from baselines.learned.algorithms import ALGORITHMS
from baselines.learned.curve import read_curve, write_curve
from formation_env.util.atomic import new_directory_mode

__all__ = ["CHECKPOINTS", "Checkpoint", "list_checkpoints", "load_checkpoint", "write_checkpoint"]

#: Folder of ``OUT`` holding the checkpoints.
CHECKPOINTS = "checkpoints"
_NAME = re.compile(r"^step_(\d+)$")


@dataclass(frozen=True)
class Checkpoint:
    """A complete checkpoint directory and the step it was taken at."""

    path: Path
    step: int

    @property
    def state(self) -> dict[str, Any]:
        """``state.json``."""
        return json.loads((self.path / "state.json").read_text(encoding="utf-8"))


def list_checkpoints(out: str | Path, marker: str = "model.zip") -> list[Checkpoint]:
    """The complete checkpoints of run ``out``, oldest first: ``step_<n>`` folders holding
    ``state.json`` and ``marker`` (``rllib_checkpoint.json`` for the RLlib backend's)."""
    folder = Path(out) / CHECKPOINTS
    if not folder.is_dir():
        return []
    found = []
    for path in folder.iterdir():
        match = _NAME.match(path.name)
        if match and (path / marker).is_file() and (path / "state.json").is_file():
            found.append(Checkpoint(path, int(match.group(1))))
    return sorted(found, key=lambda c: c.step)


def write_checkpoint(
    out: str | Path,
    model: BaseAlgorithm,
    normalizer: VecNormalize | None,
    curve: list[dict[str, float]],
    state: dict[str, Any],
    keep: int,
) -> Checkpoint:
    """Write a checkpoint of ``model`` at ``model.num_timesteps`` (module docstring), then
    delete all but the newest ``keep``; returns it.

    Args:
        out: the run directory.
        model: the model being trained.
        normalizer: its ``VecNormalize``, or None.
        curve: the learning curve so far.
        state: JSON-ready notes (``timesteps`` is added).
        keep: number of checkpoints kept.
    """
    step = int(model.num_timesteps)
    folder = Path(out) / CHECKPOINTS
    folder.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".step_{step}.", dir=folder))
    target = folder / f"step_{step}"
    try:
        model.save(tmp / "model.zip")
        if normalizer is not None:
            normalizer.save(str(tmp / "vecnormalize.pkl"))
        if isinstance(model, OffPolicyAlgorithm):
            model.save_replay_buffer(tmp / "replay_buffer.pkl")
        write_curve(tmp / "learning_curve.csv", curve)
        (tmp / "state.json").write_text(json.dumps({**state, "timesteps": step}, indent=2), encoding="utf-8")
        os.chmod(tmp, new_directory_mode())  # mkdtemp makes it 0o700
        if target.exists():  # a stop right after a periodic checkpoint of the same step
            old = Path(tempfile.mkdtemp(prefix=f".old_step_{step}.", dir=folder))
            os.replace(target, old / target.name)
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    for stale in list_checkpoints(out)[:-keep]:
        shutil.rmtree(stale.path, ignore_errors=True)
    return Checkpoint(target, step)


def load_checkpoint(
    checkpoint: Checkpoint, algorithm: str, venv: VecEnv, norm_reward: bool, device: str = "auto"
) -> tuple[BaseAlgorithm, VecNormalize | None, list[dict[str, float]]]:
    """The model (on ``venv``, wrapped in the restored ``VecNormalize`` when the checkpoint
    has one), that normaliser and the learning curve up to the checkpoint's step.

    Raises:
        ValueError: the checkpoint's files cannot be loaded as an ``algorithm`` model.
    """
    normalizer = None
    pkl = checkpoint.path / "vecnormalize.pkl"
    if pkl.is_file():
        normalizer = VecNormalize.load(str(pkl), venv)
        normalizer.training, normalizer.norm_reward = True, norm_reward
    try:
        model = ALGORITHMS[algorithm].load(
            checkpoint.path / "model.zip", env=venv if normalizer is None else normalizer, device=device
        )
    except (ValueError, KeyError, RuntimeError, OSError) as exc:
        raise ValueError(f"checkpoint {checkpoint.path} is not a loadable {algorithm} model: {exc}") from None
    buffer = checkpoint.path / "replay_buffer.pkl"
    if isinstance(model, OffPolicyAlgorithm) and buffer.is_file():
        model.load_replay_buffer(buffer)
    rows = [
        row
        for row in read_curve(checkpoint.path / "learning_curve.csv")
        if row["timesteps"] <= checkpoint.step
    ]
    return model, normalizer, rows
