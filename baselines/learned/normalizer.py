"""Observation statistics of a ``VecNormalize``, stored as plain arrays (``normalizer.npz``).

A model trained behind stable-baselines3's ``VecNormalize`` sees normalised observations::

    clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)      (float64, then float32)

:class:`ObservationNormalizer` holds ``mean`` and ``var`` (float64, shape ``(size,)``, in the
units of the observation: m for readings, 1 for the action part), ``count`` (observations
averaged), ``clip_obs`` and ``epsilon``, and computes exactly that expression, so a loaded
model acts bit for bit as the trained one. The statistics are written with ``numpy.savez``
and read with ``numpy.load(allow_pickle=False)``: the file holds numbers only, never a pickle.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["ObservationNormalizer"]

_ARRAYS = ("mean", "var", "count", "clip_obs", "epsilon")


@dataclass(frozen=True)
class ObservationNormalizer:
    """Running mean/variance normalisation of observation vectors (module docstring).

    Attributes:
        mean: float64 ``(size,)``.
        var: float64 ``(size,)``, >= 0.
        count: number of observations the statistics average (> 0).
        clip_obs: normalised values are clipped to ``[-clip_obs, clip_obs]``.
        epsilon: added to ``var`` before the square root.
    """

    mean: np.ndarray
    var: np.ndarray
    count: float
    clip_obs: float
    epsilon: float

    @classmethod
    def from_vec_normalize(cls, vec_normalize: Any) -> ObservationNormalizer:
        """The observation statistics of an SB3 ``VecNormalize`` (its ``obs_rms``)."""
        rms = vec_normalize.obs_rms
        if isinstance(rms, dict):
            raise ValueError("normalizer: dict observations are not supported (one Box vector expected)")
        return cls(
            np.array(rms.mean, dtype=np.float64),
            np.array(rms.var, dtype=np.float64),
            float(rms.count),
            float(vec_normalize.clip_obs),
            float(vec_normalize.epsilon),
        )

    @property
    def size(self) -> int:
        """Length of the vectors this normaliser takes."""
        return len(self.mean)

    def normalize(self, observations: np.ndarray) -> np.ndarray:
        """Normalised ``observations`` (``(..., size)``), float32, as ``VecNormalize.normalize_obs``."""
        scaled = (observations - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(scaled, -self.clip_obs, self.clip_obs).astype(np.float32)

    def to_bytes(self) -> bytes:
        """The ``.npz`` file (uncompressed, no pickles) of the statistics."""
        buffer = io.BytesIO()
        np.savez(
            buffer,
            mean=self.mean,
            var=self.var,
            count=np.float64(self.count),
            clip_obs=np.float64(self.clip_obs),
            epsilon=np.float64(self.epsilon),
        )
        return buffer.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes, size: int) -> ObservationNormalizer:
        """Read :meth:`to_bytes` output for vectors of length ``size``.

        Raises:
            ValueError: not an ``.npz`` of numbers, a missing array, a wrong shape, values
                that are not finite, a negative variance (the message names the array).
        """
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                missing = [name for name in _ARRAYS if name not in npz.files]
                if missing:
                    raise ValueError(f"missing array {missing[0]!r}")
                arrays = {name: np.asarray(npz[name], dtype=np.float64) for name in _ARRAYS}
        except ValueError:
            raise
        except Exception as exc:  # a corrupt file: zipfile, OSError, ... from numpy
            raise ValueError(f"not a readable .npz file ({type(exc).__name__}: {exc})") from None
        for name in ("mean", "var"):
            if arrays[name].shape != (size,):
                raise ValueError(f"{name}: expected shape ({size},), got {arrays[name].shape}")
        for name in ("count", "clip_obs", "epsilon"):
            if arrays[name].shape != ():
                raise ValueError(f"{name}: expected a scalar, got shape {arrays[name].shape}")
        for name, values in arrays.items():
            if not np.isfinite(values).all():
                raise ValueError(f"{name}: not finite")
        if (arrays["var"] < 0).any():
            raise ValueError("var: negative variance")
        scalars = {name: float(arrays[name]) for name in ("count", "clip_obs", "epsilon")}
        if not (scalars["count"] > 0 and scalars["clip_obs"] > 0 and scalars["epsilon"] >= 0):
            raise ValueError("count and clip_obs must be > 0 and epsilon >= 0")
        return cls(arrays["mean"], arrays["var"], **scalars)
