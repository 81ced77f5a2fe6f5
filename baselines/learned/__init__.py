"""Learned policies: trained stable-baselines3 models, saved with a manifest, loaded safely.

Needs the ``train`` extra (``pip install formation-env[train]``: stable-baselines3, torch).

==============================  ==========================================================
module                          contents
==============================  ==========================================================
``baselines.learned.manifest``  the manifest ``formation_env.json`` and its validation
``baselines.learned.normalizer``  :class:`ObservationNormalizer`, ``VecNormalize`` stats
                                as plain arrays (``normalizer.npz``)
``baselines.learned.model_io``  :func:`save_model`, :func:`load_model` (no unpickling),
                                :class:`LoadedModel`, :class:`ModelLoadError`
``baselines.learned.policy``    :class:`SB3Policy`, registered as ``learned``: any model
                                path given as a policy (``--policy runs/x/model.zip``)
``baselines.learned.trainer``   :func:`~baselines.learned.trainer.train`: what
                                ``train.py`` runs (config, envs, callbacks, outputs in
                                ``config``, ``envs``, ``callbacks``, ``checkpoints``,
                                ``evaluation``, ``timing``, ``outputs``, ``rundir``, ...)
``baselines.learned.masked``    :class:`MaskedPPO`: PPO that trains only on rows holding a
                                robot (the shared policy over slots)
``baselines.learned.formation`` task ``formation``: the shared policy's training loop
``baselines.learned.cli``       the ``train.py`` command line
==============================  ==========================================================
"""

from baselines.learned.manifest import ManifestError, check_manifest
from baselines.learned.model_io import LoadedModel, ModelLoadError, load_model, network_of, save_model
from baselines.learned.normalizer import ObservationNormalizer
from baselines.learned.policy import SB3Policy, sb3_factory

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
