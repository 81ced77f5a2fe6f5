"""Learned policies: trained stable-baselines3 models, saved with a manifest, loaded safely.

Needs the ``train`` extra (``pip install formation-env[train]``: stable-baselines3, torch).

===================================  ==========================================================
module                               contents
===================================  ==========================================================
``baselines.learned.manifest``       the manifest ``formation_env.json`` and its validation
``baselines.learned.normalizer``     :class:`ObservationNormalizer`, ``VecNormalize`` stats
                                     as plain arrays (``normalizer.npz``)
``baselines.learned.model_io``       :func:`save_model`, :func:`load_model` (no unpickling),
                                     :class:`LoadedModel`, :class:`ModelLoadError`
``baselines.learned.policy``         :class:`SB3Policy`, registered as ``learned``: any model
                                     path given as a policy (``--policy runs/x/model.zip``)
``baselines.learned.pipeline``       :func:`~baselines.learned.pipeline.run_training`: one
                                     pipeline (run folder, preflight, signals, evaluation,
                                     checkpoints, curve, ``eval.json``) for every backend
``baselines.learned.sb3_backend``    SB3: learner tasks (PPO, SAC) and task ``formation``
                                     (:class:`~baselines.learned.masked.MaskedPPO`)
``baselines.learned.rllib_backend``  RLlib's PPO on Ray (task ``formation``), exported to
                                     the same ``model.zip``
``baselines.learned.config``         train configs (one base, one model per task kind)
``baselines.learned.algorithms``     the algorithm registry
``baselines.learned.cli``            ``formation-env train`` / ``train.py``
===================================  ==========================================================
"""

from __future__ import annotations

import importlib
from typing import Any

#: Exported names and their modules, imported on first use: ``import baselines.learned.rllib_backend``
#: (RLlib) then needs no stable-baselines3.
_EXPORTS = {
    "LoadedModel": "model_io",
    "ModelLoadError": "model_io",
    "load_model": "model_io",
    "network_of": "model_io",
    "save_model": "model_io",
    "ManifestError": "manifest",
    "check_manifest": "manifest",
    "ObservationNormalizer": "normalizer",
    "SB3Policy": "policy",
    "sb3_factory": "policy",
}


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'baselines.learned' has no attribute {name!r}")
    return getattr(importlib.import_module(f"baselines.learned.{_EXPORTS[name]}"), name)


__all__ = [
    "LoadedModel",
    "ManifestError",
    "ModelLoadError",
    "ObservationNormalizer",
    "SB3Policy",
    "check_manifest",
    "load_model",
    "network_of",
    "save_model",
    "sb3_factory",
]
