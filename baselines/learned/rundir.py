"""The run directory ``--out``: what may be written where, decided before anything is.

==============================  =============================================================
``--out`` is                    then
==============================  =============================================================
missing, or an empty directory  a new run
a run, no flag                  refused: use ``--resume`` to continue it, ``--force`` to replace
a run, ``--force``              deleted and replaced by a new run (after validation)
a run, ``--resume``             continued from its newest checkpoint (refused without one)
non-empty, not a run            refused, with or without ``--force`` (never deleted)
a file                          refused
==============================  =============================================================

A directory is a run when it holds one of :data:`RUN_ENTRIES`. Refusals raise
:class:`RunDirError` with a one-line message naming ``--out``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from baselines.learned.checkpoints import CHECKPOINTS, Checkpoint, list_checkpoints

__all__ = ["RUN_ENTRIES", "RunDirError", "check_out", "holds_run", "remove_run"]

#: Entries a trainer writes into ``--out``; any of them marks a run.
RUN_ENTRIES = (
    "config.yaml",
    CHECKPOINTS,
    "model.zip",
    "eval.json",
    "learning_curve.csv",
    "learning_curve.png",
    "tensorboard",
    "vecnormalize.pkl",
    "rllib.json",
)


class RunDirError(ValueError):
    """``--out`` cannot be used as asked (one line)."""


def holds_run(out: Path) -> bool:
    """Whether ``out`` holds a training run (any of :data:`RUN_ENTRIES`)."""
    return any((out / name).exists() for name in RUN_ENTRIES)


def check_out(out: str | Path, *, resume: bool, force: bool) -> Checkpoint | None:
    """Check that ``out`` may be used (module docstring); returns the checkpoint to resume
    from with ``resume``, else None. Nothing is written.

    Raises:
        RunDirError: the table's refusals, ``resume`` with ``force``, ``resume`` without a
            checkpoint.
    """
    out = Path(out)
    if resume and force:
        raise RunDirError("--resume and --force exclude each other (continue the run, or replace it)")
    if out.exists() and not out.is_dir():
        raise RunDirError(f"--out {out} is a file, not a directory")
    busy = out.is_dir() and any(out.iterdir())
    if resume:
        if not (out / "config.yaml").is_file():
            raise RunDirError(f"--resume: {out} holds no run to resume (no config.yaml)")
        checkpoints = list_checkpoints(out)
        if not checkpoints:
            raise RunDirError(f"--resume: no checkpoint in {out / CHECKPOINTS} to resume from")
        return checkpoints[-1]
    if busy and not holds_run(out):
        raise RunDirError(f"--out {out} is not empty and holds no training run; choose another directory")
    if busy and not force:
        raise RunDirError(
            f"--out {out} holds another run; use --resume to continue it or --force to replace it"
        )
    return None


def remove_run(out: str | Path) -> None:
    """Delete the run in ``out`` (only a directory :func:`holds_run` accepts)."""
    out = Path(out)
    if out.is_dir() and holds_run(out):
        shutil.rmtree(out)
