"""A tiny saved model and zip-member helpers that the model-file test files share.

A helper module, not a test file: the mutation record counts a change here as a change of
each test file that imports it (``benchmarks/mutation_sample.py``)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import gymnasium
import numpy as np
from gymnasium import spaces
from stable_baselines3 import PPO

#: Rays of the tiny model's scan (its whole observation).
RAYS = 4

#: The tiny model's manifest: a 4-ray scan without history or last action, 0.5 m/s top speed.
MANIFEST = {
    "observation": {"rays": RAYS, "history": 1, "last_action": False},
    "action": {"max_speed": 0.5},
    "task": "tiny",
    "learner": "nexus_1",
}


class Scans(gymnasium.Env):
    """Spaces only: a ``size``-ray scan in [0, 5] m in, a planar command in [-1, 1] out."""

    def __init__(self, size: int = RAYS) -> None:
        self.observation_space = spaces.Box(0.0, 5.0, (size,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


def tiny_ppo(size: int = RAYS) -> PPO:
    """An untrained PPO on :class:`Scans` with one hidden layer of 8, on the CPU."""
    return PPO(
        "MlpPolicy", Scans(size), policy_kwargs={"net_arch": [8]}, n_steps=16, batch_size=16, device="cpu"
    )


def zip_members(path: Path) -> dict[str, bytes]:
    """Every member of the zip at ``path``, by name."""
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def write_zip(path: Path, contents: dict[str, bytes]) -> Path:
    """A deflated zip at ``path`` holding ``contents``; returns ``path``."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, data in contents.items():
            archive.writestr(name, data)
    return path
