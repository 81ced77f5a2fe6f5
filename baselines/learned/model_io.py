"""Saving trained models, and loading them for acting without unpickling anything.

A model file is stable-baselines3's own zip archive (``model.save``: the cloudpickled
``data``, the weights ``policy.pth``, optimiser states, version files) with two more members:

=======================  ==================================================================
member                   contents
=======================  ==================================================================
``formation_env.json``   the manifest (:mod:`baselines.learned.manifest`): observation
                         layout, action scale, network shape, task, learner
``normalizer.npz``       only when trained behind a ``VecNormalize`` that normalises
                         observations: its statistics (:mod:`baselines.learned.normalizer`)
=======================  ==================================================================

so ``PPO.load(path)`` / ``SAC.load(path)`` still open it (trusted files only: SB3 unpickles
``data``), while :func:`load_model` reads the manifest as JSON, rebuilds the network from it,
loads ``policy.pth`` with ``torch.load(weights_only=True)`` and the statistics with
``numpy.load(allow_pickle=False)``. Nothing in ``data`` is ever read, so an archive from an
untrusted source cannot run code on load; the worst it can do is fail with a
:class:`ModelLoadError`.

:func:`save_model` writes to a temporary file in the target's folder and renames it into place
(``os.replace``): a reader sees the old model or the new one, never half of one.

Bad input: every problem of :func:`load_model` is a :class:`ModelLoadError` (a
``ValueError``) whose one-line message starts with the file's path: no such file, not a zip
archive, a damaged archive (cut short or corrupt: its directory is not at the end of the file,
a member fails its CRC, a member the manifest promises is missing; "retrain it or download it
again"), a whole zip archive without a manifest ("not written by formation_env's trainer"),
a bad manifest field (named),
weights that the weights-only loader refuses (pickled code or objects, which are not loaded),
weights that do not fit the network the manifest describes, bad normaliser statistics.
"""

from __future__ import annotations

import copy
import io
import json
import pickle
import re
import warnings
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.torch_layers import FlattenExtractor, get_actor_critic_arch
from stable_baselines3.sac.policies import Actor, SACPolicy
from torch import nn

from baselines.learned.algorithms import MANIFEST_FAMILIES, algorithm_of
from baselines.learned.extractors import EXTRACTORS, extractor_kwargs
from baselines.learned.manifest import (
    _MANIFEST_LIMIT,
    FORMAT,
    MANIFEST_MEMBER,
    NORMALIZER_MEMBER,
    WEIGHTS_MEMBER,
    ManifestError,
    check_manifest,
    observation_size,
)
from baselines.learned.normalizer import ObservationNormalizer
from formation_env.policies import ModelFileError
from formation_env.util.atomic import atomic_path
from formation_env.wrappers.observation import observation_space

__all__ = [
    "MANIFEST_MEMBER",
    "NORMALIZER_MEMBER",
    "WEIGHTS_MEMBER",
    "LoadedModel",
    "ModelLoadError",
    "load_model",
    "network_of",
    "save_model",
]

_ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}


class ModelLoadError(ModelFileError):
    """A model file cannot be loaded; ``str()`` is one line ``"PATH: PROBLEM"``.

    Attributes:
        path: the model file.
        problem: what is wrong, without the path (one line, whatever torch or zipfile said).
    """


# --------------------------------------------------------------------------- saving


def _algorithm_of(model: Any) -> str:
    """The manifest family (``ppo``, ``sac``) of an SB3 model, from the algorithm registry."""
    return algorithm_of(model).manifest


def network_of(model: Any) -> dict[str, Any]:
    """The manifest's ``network`` section of an SB3 PPO or SAC ``model``.

    Raises:
        ValueError: a policy this module cannot rebuild (not the MLP policy, a features
            extractor other than ``FlattenExtractor``, gSDE, an activation other than tanh/relu).
    """
    algorithm = _algorithm_of(model)
    policy = model.policy
    expected = ActorCriticPolicy if algorithm == "ppo" else SACPolicy
    if type(policy) is not expected:
        raise ValueError(f"model: only the MlpPolicy can be rebuilt, got {type(policy).__name__}")
    extractor = None
    if policy.features_extractor_class is not FlattenExtractor:
        if algorithm != "ppo" or policy.features_extractor_class not in EXTRACTORS.values():
            raise ValueError(
                f"model: features extractor {policy.features_extractor_class.__name__} is not supported"
            )
        extractor = extractor_kwargs(policy.features_extractor)
    if (policy.use_sde if algorithm == "ppo" else policy.actor.use_sde) or policy.squash_output != (
        algorithm == "sac"
    ):
        raise ValueError("model: gSDE policies are not supported")
    names = [name for name, cls in _ACTIVATIONS.items() if cls is policy.activation_fn]
    if not names:
        raise ValueError(
            f"model: activation {policy.activation_fn.__name__} is not supported ({', '.join(_ACTIVATIONS)})"
        )
    network = {"net_arch": json.loads(json.dumps(policy.net_arch)), "activation": names[0]}
    if extractor is not None:
        network["extractor"] = extractor
    return network


def _completed(model: Any, manifest: dict[str, Any], normalizer: Any) -> dict[str, Any]:
    """The trainer's manifest with ``format``, ``algorithm``, ``network``, ``normalizer`` and
    ``observation.size``/``low``/``high`` filled in from the model, validated."""
    out = copy.deepcopy(dict(manifest))
    normalises = normalizer is not None and bool(getattr(normalizer, "norm_obs", False))
    derived = {"format": FORMAT, "algorithm": _algorithm_of(model), "network": network_of(model)}
    derived["normalizer"] = normalises
    for name, value in derived.items():
        if out.setdefault(name, value) != value:
            raise ValueError(f"manifest: field {name!r} is {out[name]!r} but the model says {value!r}")
    space = model.observation_space
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"model: expected a 1-D Box observation space, got {space}")
    obs = out.get("observation")
    if isinstance(obs, dict):
        obs = out["observation"] = dict(obs)
        try:
            size = observation_size(
                int(obs["rays"]),
                int(obs["history"]),
                bool(obs["last_action"]),
                obs.get("encoding", "scan"),
                int(obs.get("objects", 6)),
            )
        except (KeyError, TypeError, ValueError):
            size = None  # check_manifest names the field
        obs.setdefault("size", size)
        obs.setdefault("low", float(space.low[0]))
        obs.setdefault("high", float(space.high[0]))
    if isinstance(out.get("action"), dict):
        out["action"] = {"size": 2, **out["action"]}
    try:
        out = check_manifest(out)
    except ManifestError as exc:
        raise ValueError(f"manifest: {exc}") from None
    if space.shape != (out["observation"]["size"],):
        raise ValueError(
            f"manifest: observation.size {out['observation']['size']} but the model observes {space.shape}"
        )
    action = model.action_space
    if not (
        isinstance(action, spaces.Box)
        and action.shape == (2,)
        and np.all(action.low == -1.0)
        and np.all(action.high == 1.0)
    ):
        raise ValueError(f"model: expected normalised actions Box(-1, 1, (2,)), got {action}")
    return out


def save_model(model: Any, path: str | Path, manifest: dict[str, Any], normalizer: Any = None) -> Path:
    """Write ``model`` with its manifest (and observation statistics) to ``path`` atomically.

    Args:
        model: a stable-baselines3 ``PPO`` or ``SAC`` model with the MLP policy.
        path: the ``.zip`` file to write (its folder is created).
        manifest: the trainer's manifest (:mod:`baselines.learned.manifest`); ``format``,
            ``algorithm``, ``network``, ``normalizer``, ``observation.size``, ``low``, ``high``
            and ``action.size`` may be left out: they are taken from the model (a given value
            that disagrees with the model is an error).
        normalizer: the ``VecNormalize`` the model was trained behind, or None; its
            observation statistics are stored when it normalises observations.

    Returns:
        ``path``.

    Raises:
        ValueError: an unsupported model, or a manifest field that is bad or disagrees with
            the model (named).
        WriteError: ``path`` cannot be written.
    """
    path = Path(path)
    complete = _completed(model, manifest, normalizer)
    stats = None
    if complete["normalizer"]:
        stats = ObservationNormalizer.from_vec_normalize(normalizer)
        if stats.size != complete["observation"]["size"]:
            raise ValueError(
                f"normalizer: statistics of size {stats.size}, the model observes {complete['observation']['size']}"
            )
    with atomic_path(path, suffix=".zip") as tmp:
        model.save(tmp)
        with zipfile.ZipFile(tmp, "a", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.writestr(MANIFEST_MEMBER, json.dumps(complete, indent=2, sort_keys=True) + "\n")
            if stats is not None:
                archive.writestr(NORMALIZER_MEMBER, stats.to_bytes())
    return path


# --------------------------------------------------------------------------- loading


def _build_network(manifest: dict[str, Any]) -> BasePolicy:
    """The acting network the manifest describes, with fresh weights, in evaluation mode."""
    obs = manifest["observation"]
    observations = observation_space(
        obs["rays"],
        obs["history"],
        obs["last_action"],
        obs["low"],
        obs["high"],
        obs["encoding"],
        obs["objects"],
    )
    actions = spaces.Box(-1.0, 1.0, (2,), np.float32)
    network = manifest["network"]
    activation = _ACTIVATIONS[network["activation"]]
    net_arch = copy.deepcopy(network["net_arch"])
    extra: dict[str, Any] = {}
    if "extractor" in network:
        spec = dict(network["extractor"])
        extra["features_extractor_class"] = EXTRACTORS[spec.pop("kind")]
        extra["features_extractor_kwargs"] = spec
    with torch.random.fork_rng(devices=[]):  # building draws initial weights: keep the caller's stream
        if manifest["algorithm"] == "ppo":
            policy: BasePolicy = ActorCriticPolicy(
                observations,
                actions,
                lr_schedule=lambda _progress: 0.0,
                net_arch=net_arch,
                activation_fn=activation,
                ortho_init=False,
                **extra,
            )
        else:
            actor_arch, _ = get_actor_critic_arch(net_arch)
            policy = Actor(
                observations,
                actions,
                net_arch=list(actor_arch),
                features_extractor=FlattenExtractor(observations),
                features_dim=obs["size"],
                activation_fn=activation,
            )
    policy.set_training_mode(False)
    return policy


#: What a damaged model file's message advises.
_DAMAGED = "retrain it or download it again"
#: The first bytes of a zip archive (a local file header) and of its end record.
_LOCAL_HEADER, _END_RECORD, _END_RECORD_SIZE = b"PK\x03\x04", b"PK\x05\x06", 22
#: Members of stable-baselines3's own ``model.save`` archive.
_SB3_MEMBERS = ("data", WEIGHTS_MEMBER)


def _damaged(path: Path, what: str) -> ModelLoadError:
    return ModelLoadError(path, f"damaged model file (cut short or corrupt): {what}; {_DAMAGED}")


def _starts_as_zip(path: Path) -> bool:
    with path.open("rb") as file:
        return file.read(4) == _LOCAL_HEADER


def _check_intact(path: Path, archive: zipfile.ZipFile) -> None:
    """Raise unless ``archive`` is the whole of ``path``: its first member at byte 0 and its
    end record the file's last bytes. A file cut short can still open as a zip archive: the
    torch files inside a model are stored zip archives, and zipfile then finds the end record
    of one of them and reads that inner archive instead."""
    infos = archive.infolist()
    size = path.stat().st_size
    end = _END_RECORD_SIZE + len(archive.comment)
    with path.open("rb") as file:
        file.seek(max(size - end, 0))
        tail = file.read(4)
    if tail != _END_RECORD or (infos and min(i.header_offset for i in infos) != 0):
        raise _damaged(path, "the zip archive's directory is not at the end of the file")


def _read_member(path: Path, archive: zipfile.ZipFile, name: str, limit: int | None = None) -> bytes:
    try:
        info = archive.getinfo(name)
        if limit is not None and info.file_size > limit:
            raise ModelLoadError(path, f"{name} is {info.file_size} bytes, too large to be what it claims")
        return archive.read(info)
    except (zipfile.BadZipFile, EOFError, zlib.error) as exc:  # a bad CRC-32, a cut member
        raise _damaged(path, f"archive member {name} cannot be read ({exc})") from None
    except (OSError, NotImplementedError) as exc:
        raise ModelLoadError(path, f"archive member {name} cannot be read ({exc})") from None


def _read_manifest(path: Path, archive: zipfile.ZipFile) -> dict[str, Any]:
    if MANIFEST_MEMBER not in archive.namelist():
        if all(name in archive.namelist() for name in _SB3_MEMBERS):
            raise ModelLoadError(
                path,
                f"no {MANIFEST_MEMBER}: a stable-baselines3 archive not written by formation_env's "
                "trainer; if you trust it, load it with stable_baselines3 yourself",
            )
        raise ModelLoadError(
            path, f"no {MANIFEST_MEMBER}: a zip archive, but not a model written by formation_env's trainer"
        )
    data = _read_member(path, archive, MANIFEST_MEMBER, _MANIFEST_LIMIT)
    try:
        manifest = json.loads(data.decode("utf-8"))
    except ValueError as exc:
        raise ModelLoadError(path, f"{MANIFEST_MEMBER} is not valid JSON ({exc})") from None
    try:
        return check_manifest(manifest)
    except ManifestError as exc:
        raise ModelLoadError(path, f"{MANIFEST_MEMBER}: {exc}") from None


def _refused_global(message: str) -> str:
    """The ``GLOBAL module.name`` torch's weights-only unpickler refused, if it says so."""
    found = re.search(r"Unsupported (?:global: GLOBAL [\w.]+|operand \d+|class [\w.]+)", message)
    return f": {found.group(0)}" if found else ""


def _read_weights(path: Path, data: bytes) -> dict[str, torch.Tensor]:
    try:
        with warnings.catch_warnings():  # torch warns about pickle protocols before refusing
            warnings.simplefilter("ignore")
            state = torch.load(io.BytesIO(data), weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as exc:
        raise ModelLoadError(
            path,
            f"{WEIGHTS_MEMBER} was refused by torch's weights-only loader"
            f"{_refused_global(str(exc))}: it holds pickled code or objects other than weights "
            "(or is corrupt), which were not loaded",
        ) from None
    except Exception as exc:  # a corrupt or foreign file: torch raises RuntimeError, EOFError, ...
        raise ModelLoadError(
            path, f"{WEIGHTS_MEMBER} is not a readable torch file ({type(exc).__name__}: {exc})"
        ) from None
    if not isinstance(state, dict) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise ModelLoadError(path, f"{WEIGHTS_MEMBER} does not hold a state dict of tensors")
    return state


def _load_weights(path: Path, network: BasePolicy, state: dict[str, torch.Tensor], prefix: str) -> None:
    """Load the ``prefix`` entries of ``state`` into ``network`` (strictly), or say what does not fit."""
    mine = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
    expected = network.state_dict()
    missing = [k for k in expected if k not in mine]
    unexpected = [k for k in mine if k not in expected]
    wrong = [
        f"{prefix}{k} is {tuple(v.shape)}, expected {tuple(expected[k].shape)}"
        for k, v in mine.items()
        if k in expected and v.shape != expected[k].shape
    ]
    problems = []
    if missing:
        problems.append("missing " + ", ".join(prefix + k for k in missing))
    if unexpected:
        problems.append("unexpected " + ", ".join(prefix + k for k in unexpected))
    problems += wrong
    if problems:
        raise ModelLoadError(
            path, f"{WEIGHTS_MEMBER} does not fit the network of {MANIFEST_MEMBER}: {'; '.join(problems)}"
        )
    try:
        network.load_state_dict(mine, strict=True)
    except RuntimeError as exc:
        raise ModelLoadError(
            path, f"{WEIGHTS_MEMBER} does not fit the network of {MANIFEST_MEMBER}: {exc}"
        ) from None


class LoadedModel:
    """A trained model loaded for acting (:func:`load_model`).

    Attributes:
        path: the model file.
        normalizer: the observation statistics, or None.
    """

    def __init__(
        self,
        path: Path,
        manifest: dict[str, Any],
        network: BasePolicy,
        normalizer: ObservationNormalizer | None,
    ) -> None:
        self.path = Path(path)
        self._manifest = manifest
        self._network = network
        self.normalizer = normalizer

    @property
    def manifest(self) -> dict[str, Any]:
        """A copy of the validated manifest."""
        return copy.deepcopy(self._manifest)

    @property
    def observation_size(self) -> int:
        """Length of the observation vectors :meth:`predict` takes."""
        return int(self._manifest["observation"]["size"])

    @property
    def max_speed(self) -> float:
        """m/s of a normalised action of 1 in training."""
        return float(self._manifest["action"]["max_speed"])

    def predict(self, observations: np.ndarray) -> np.ndarray:
        """Deterministic normalised actions of a batch of observation vectors.

        Args:
            observations: ``(B, size)`` (or one ``(size,)``) vectors in the layout of
                :class:`formation_env.wrappers.ObservationHistory`, unnormalised.

        Returns:
            float32 ``(B, 2)`` (or ``(2,)``) in ``[-1, 1]``: body-frame (vx, vy) in units of
            ``max_speed``. Equal bit for bit to SB3's ``model.predict(obs, deterministic=True)``
            (after ``VecNormalize.normalize_obs`` when trained with one) on the same batch.

        Raises:
            ValueError: a wrong shape or values that are not finite.
        """
        obs = np.asarray(observations, dtype=np.float32)
        if obs.ndim not in (1, 2) or obs.shape[-1] != self.observation_size:
            raise ValueError(
                f"observations: expected shape (B, {self.observation_size}) or ({self.observation_size},), got {obs.shape}"
            )
        if not np.isfinite(obs).all():
            raise ValueError("observations: not finite")
        if self.normalizer is not None:
            obs = self.normalizer.normalize(obs)
        actions, _ = self._network.predict(obs, deterministic=True)
        return np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)


def load_model(path: str | Path) -> LoadedModel:
    """Load a model file written by :func:`save_model` for acting, safely (module docstring).

    Raises:
        ModelLoadError: the file is missing or is not a usable formation_env model; the one-line
            message names the file and the problem.
    """
    path = Path(path)
    if not path.exists():
        raise ModelLoadError(path, "no such model file")
    if not path.is_file():
        raise ModelLoadError(path, "not a file (a model is a .zip file)")
    try:
        with zipfile.ZipFile(path) as archive:
            _check_intact(path, archive)
            manifest = _read_manifest(path, archive)
            if WEIGHTS_MEMBER not in archive.namelist():
                raise _damaged(
                    path, f"no {WEIGHTS_MEMBER} (the network's weights), which {MANIFEST_MEMBER} promises"
                )
            weights = _read_member(path, archive, WEIGHTS_MEMBER)
            has_stats = NORMALIZER_MEMBER in archive.namelist()
            if has_stats != manifest["normalizer"]:
                state = "has no" if manifest["normalizer"] else "has an unannounced"
                raise ModelLoadError(
                    path,
                    f"the manifest says normalizer={manifest['normalizer']} but the archive {state} {NORMALIZER_MEMBER}",
                )
            stats_data = _read_member(path, archive, NORMALIZER_MEMBER) if has_stats else None
    except zipfile.BadZipFile:
        if _starts_as_zip(path):
            raise _damaged(path, "a zip archive whose directory is missing or unreadable") from None
        raise ModelLoadError(path, "not a zip archive (a model is the .zip written by the trainer)") from None
    except OSError as exc:
        raise ModelLoadError(path, f"cannot be read ({exc.strerror or exc})") from None
    normalizer = None
    if stats_data is not None:
        try:
            normalizer = ObservationNormalizer.from_bytes(stats_data, manifest["observation"]["size"])
        except ValueError as exc:
            raise ModelLoadError(path, f"{NORMALIZER_MEMBER}: {exc}") from None
    network = _build_network(manifest)
    _load_weights(
        path, network, _read_weights(path, weights), MANIFEST_FAMILIES[manifest["algorithm"]].actor_prefix
    )
    return LoadedModel(path, manifest, network, normalizer)
