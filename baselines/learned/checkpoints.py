"""Resumable checkpoints: ``OUT/checkpoints/step_<N>/``, written atomically, for every backend.

A checkpoint holds the backend's own state (``save(folder)``: SB3's ``model.zip``,
``vecnormalize.pkl``, ``replay_buffer.pkl``; RLlib's ``Algorithm.save_to_path`` tree), the
learning curve up to its step (``learning_curve.csv``) and ``state.json`` (``timesteps``,
``sessions``, the time split so far, the backend's counters), written last.

The folder is assembled in a hidden temporary sibling (``.step_<N>.*``) and renamed into
place, so ``step_<N>`` is complete whenever it exists. A checkpoint of a step that already
has one (a stop right after a periodic checkpoint) replaces it only once the new one is
complete: the old one is moved aside, the new one renamed in, the old one deleted; if
``save`` fails, the old checkpoint stays as it was. Only the newest ``keep`` are kept.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from baselines.learned.curve import write_curve
from formation_env.util.atomic import new_directory_mode

__all__ = [
    "CHECKPOINTS",
    "STATE",
    "Checkpoint",
    "CheckpointLoadError",
    "list_checkpoints",
    "write_checkpoint",
]

#: Folder of ``OUT`` holding the checkpoints.
CHECKPOINTS = "checkpoints"
#: The file written last into every checkpoint.
STATE = "state.json"
_NAME = re.compile(r"^step_(\d+)$")


class CheckpointLoadError(ValueError):
    """A checkpoint that does not load (one line); the run folder is left as it was."""


@dataclass(frozen=True)
class Checkpoint:
    """A complete checkpoint directory and the step it was taken at."""

    path: Path
    step: int

    @property
    def state(self) -> dict[str, Any]:
        """``state.json``."""
        return json.loads((self.path / STATE).read_text(encoding="utf-8"))


def list_checkpoints(out: str | Path) -> list[Checkpoint]:
    """The complete checkpoints of run ``out`` (``step_<n>`` holding ``state.json``), oldest first."""
    folder = Path(out) / CHECKPOINTS
    if not folder.is_dir():
        return []
    found = [
        Checkpoint(path, int(match.group(1)))
        for path in folder.iterdir()
        if (match := _NAME.match(path.name)) and (path / STATE).is_file()
    ]
    return sorted(found, key=lambda c: c.step)


def write_checkpoint(
    out: str | Path,
    step: int,
    save: Callable[[Path], None],
    curve: list[dict[str, float]],
    state: dict[str, Any],
    keep: int,
) -> Checkpoint:
    """Write the checkpoint of ``step`` (module docstring); returns it.

    Args:
        out: the run directory.
        step: the step count the checkpoint is taken at.
        save: writes the backend's state into the folder it is given.
        curve: the learning curve so far.
        state: JSON-ready notes (``timesteps`` is added).
        keep: number of checkpoints kept.
    """
    folder = Path(out) / CHECKPOINTS
    folder.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".step_{step}.", dir=folder))
    target = folder / f"step_{step}"
    try:
        save(tmp)
        write_curve(tmp / "learning_curve.csv", curve)
        (tmp / STATE).write_text(json.dumps({**state, "timesteps": int(step)}, indent=2), encoding="utf-8")
        os.chmod(tmp, new_directory_mode())  # mkdtemp makes it 0o700
        if target.exists():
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
    return Checkpoint(target, int(step))
