"""Saving a trained model as one inference archive (placeholder of the ``issue10-train`` branch).

:func:`save_model` writes stable-baselines3's own zip of ``model`` and adds two members:
``formation_env.json`` (the manifest: algorithm, observation layout, action scale, task) and,
with a ``VecNormalize`` that normalises observations, ``vecnormalize.npz`` (its observation statistics: ``mean``, ``var``,
``count``, ``clip_obs``, ``epsilon``). The archive is written next to ``path`` and renamed
over it, so a reader sees the old file or the complete new one. SB3 ignores the extra
members: ``PPO.load(path)`` still loads it.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecNormalize

__all__ = ["MANIFEST_MEMBER", "NORMALIZER_MEMBER", "save_model"]

#: Archive member holding the manifest (JSON).
MANIFEST_MEMBER = "formation_env.json"
#: Archive member holding the observation statistics (``numpy.savez``).
NORMALIZER_MEMBER = "vecnormalize.npz"


def _normalizer_bytes(normalizer: VecNormalize) -> bytes:
    buffer = io.BytesIO()
    rms = normalizer.obs_rms
    np.savez(
        buffer,
        mean=np.asarray(rms.mean, np.float64),
        var=np.asarray(rms.var, np.float64),
        count=np.float64(rms.count),
        clip_obs=np.float64(normalizer.clip_obs),
        epsilon=np.float64(normalizer.epsilon),
    )
    return buffer.getvalue()


def save_model(model: Any, path: str | Path, manifest: dict, normalizer: VecNormalize | None) -> Path:
    """Write ``model`` (an SB3 algorithm) with ``manifest`` and ``normalizer``'s statistics to
    ``path`` atomically; returns ``path``."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".zip", dir=target.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        model.save(tmp)
        with zipfile.ZipFile(tmp, "a", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.writestr(MANIFEST_MEMBER, json.dumps(manifest, indent=2, sort_keys=True))
            if normalizer is not None and normalizer.norm_obs:
                archive.writestr(NORMALIZER_MEMBER, _normalizer_bytes(normalizer))
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    return target
