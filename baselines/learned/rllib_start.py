"""The rllib backend's ``init_from``: an SB3-trained model file as the start of an RLlib PPO module.

The model file (:func:`baselines.learned.model_io.save_model`, read without unpickling, as
:func:`~baselines.learned.model_io.load_model` reads it) holds the project's PPO network
(SB3's ``ActorCriticPolicy``: ``mlp_extractor.policy_net`` / ``value_net``, ``action_net``,
``value_net``) and, when it was trained behind ``VecNormalize``, the observation statistics
``mean``, ``var`` (per number of the observation), ``epsilon`` and ``clip_obs``. The RLlib
module (``DefaultModelConfig``, separate actor and critic encoders, free log-std) gets:

=====================================  ============================================================
model file                             RLlib module
=====================================  ============================================================
``mlp_extractor.policy_net.N.*``       ``encoder.actor_encoder.net.mlp.N.*`` (:data:`PARAMETER_NAMES`,
                                       both directions)
``mlp_extractor.value_net.N.*``        ``encoder.critic_encoder.net.mlp.N.*``
``action_net.*``, ``value_net.*``      ``pi.net.mlp.0.*``, ``vf.net.mlp.0.*``
``log_std``                            not loaded: ``network.log_std_init`` sets it, as SB3's
                                       :func:`~baselines.learned.imitation.warm_start` leaves
                                       it to the new model
the normaliser                         folded into the first layer of the actor and of the
                                       critic: ``W' = W / sqrt(var + epsilon)`` (column by
                                       column), ``b' = b - W' @ mean`` (float64, then float32),
                                       so the module takes raw observations
=====================================  ============================================================

The critic is loaded too (SB3's ``warm_start`` keeps its new model's own fresh critic): the
DAgger models' critics are SB3's untrained initialisation (DAgger fits the actor only), so this
gives the RLlib critic the initial distribution the SB3 recipe's critic has, on inputs
normalised the same way.

**What folding does not carry over.** ``VecNormalize`` clips normalised observations to
``[-clip_obs, clip_obs]``; a linear layer cannot, so the module sees them unclipped. On the
DAgger policy's own churn_train episodes (3 episodes, 8490 rows) no number of
``results/train/formation_dagger``'s observations passes the clip of 10 (the largest is 3.8
standard deviations), so the start acts as the model there; an observation beyond the clip
(an object far out, a presence the statistics never saw vary) gets a different action.
The statistics are fixed at the start's: SB3's recipe keeps updating them during PPO, and
here the first layers learn on raw inputs (their gradients scale with the raw numbers, not
the normalised ones).
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from baselines.learned.manifest import NORMALIZER_MEMBER, WEIGHTS_MEMBER
from baselines.learned.model_io import ModelLoadError, _read_weights, load_model
from baselines.learned.normalizer import ObservationNormalizer

__all__ = ["PARAMETER_NAMES", "fold_normalizer", "init_problems", "rllib_name", "sb3_name", "start_state"]

#: ``(SB3 ActorCriticPolicy prefix, RLlib PPO module prefix)`` of every parameter of the
#: project's PPO network: a layer maps by its prefix (ending in ``.``), ``log_std`` by its whole
#: name, in both directions (the export and the start).
PARAMETER_NAMES = (
    ("mlp_extractor.policy_net.", "encoder.actor_encoder.net.mlp."),
    ("mlp_extractor.value_net.", "encoder.critic_encoder.net.mlp."),
    ("action_net.", "pi.net.mlp.0."),
    ("value_net.", "vf.net.mlp.0."),
    ("log_std", "pi.log_std"),
)
#: The first layer of the actor and of the critic (where the normaliser is folded in).
_FIRST_LAYERS = ("encoder.actor_encoder.net.mlp.0.", "encoder.critic_encoder.net.mlp.0.")


def _arch(net_arch: Any) -> tuple[list[int], list[int]]:
    """``(actor layers, critic layers)`` of an SB3 ``net_arch`` (a list, or ``{pi, vf}``)."""
    if isinstance(net_arch, dict):
        return [int(n) for n in net_arch.get("pi", [])], [int(n) for n in net_arch.get("vf", [])]
    return [int(n) for n in net_arch], [int(n) for n in net_arch]


def init_problems(config: Any, scenario: Any) -> list[tuple[str, str]]:
    """What keeps ``config.init_from`` from starting this run: a file that does not load, or
    a manifest that does not match the config (each problem names the file and the field)."""
    path = Path(config.init_from)
    try:
        manifest = load_model(path).manifest
    except ModelLoadError as exc:
        return [("init_from", str(exc))]
    obs, action, network = manifest["observation"], manifest["action"], manifest["network"]
    wanted = config.observation
    checks = [
        ("algorithm", manifest["algorithm"], "ppo", "the rllib backend starts PPO"),
        ("observation.history", obs["history"], 1, "the rows are one frame"),
        ("observation.last_action", obs["last_action"], False, "the rows carry no last action"),
        ("observation.rays", obs["rays"], int(scenario.lidar.rays), "the scenario's lidar.rays"),
        ("observation.encoding", obs["encoding"], wanted.encoding, "the config's observation.encoding"),
        ("network.net_arch", _arch(network["net_arch"]), _arch(config.network.net_arch),
         "the config's network.net_arch (actor, critic)"),
        ("network.activation", network["activation"], config.network.activation,
         "the config's network.activation"),
        ("action.scale", float(action.get("scale", action["max_speed"])), config.action_scale(scenario),
         "the config's action.scale (m/s; the robot's max_speed when unset)"),
        ("action.residual", action.get("residual", "none"), config.action.residual,
         "the config's action.residual"),
        ("normalizer", manifest["normalizer"], bool(config.normalize.observations),
         "the config's normalize.observations"),
    ]  # fmt: skip
    if wanted.encoding != "scan":
        checks.insert(
            5, ("observation.objects", obs["objects"], wanted.objects, "the config's observation.objects")
        )
    if "extractor" in network:
        checks.append(("network.extractor", network["extractor"]["kind"], None, "the rllib backend's MLP"))
    return [
        ("init_from", f"{path}: the model's {field} is {have!r}, but {what} is {want!r}")
        for field, have, want, what in checks
        if have != want
    ]


def _rename(name: str, pairs: Any) -> str | None:
    """A name ending in ``.`` is a layer's prefix; any other (``log_std``) names one parameter."""
    return next(
        (
            new + name[len(old) :]
            for old, new in pairs
            if name == old or (old.endswith(".") and name.startswith(old))
        ),
        None,
    )


def rllib_name(sb3: str) -> str | None:
    """The RLlib module's name of an SB3 parameter (:data:`PARAMETER_NAMES`), None if none."""
    return _rename(sb3, PARAMETER_NAMES)


def sb3_name(rllib: str) -> str | None:
    """The SB3 network's name of an RLlib module parameter, None if none."""
    return _rename(rllib, [(new, old) for old, new in PARAMETER_NAMES])


def fold_normalizer(
    weight: np.ndarray, bias: np.ndarray, mean: np.ndarray, var: np.ndarray, epsilon: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(W', b')`` with ``W' x + b' = W (x - mean) / sqrt(var + epsilon) + b`` for every raw
    ``x``; ``weight`` ``(out, in)``, ``bias`` ``(out,)``, ``mean``/``var`` ``(in,)``; float64."""
    folded = np.asarray(weight, np.float64) / np.sqrt(np.asarray(var, np.float64) + float(epsilon))[None, :]
    return folded, np.asarray(bias, np.float64) - folded @ np.asarray(mean, np.float64)


def start_state(module_state: dict[str, Any], path: str | Path) -> dict[str, Any]:
    """``module_state`` (the RLlib module's weights, as ``learner_group.get_weights()`` gives
    them) with the model file's actor and critic in place and its normaliser folded in
    (module docstring); the log-std is left as it is.

    Raises:
        ModelLoadError: the file does not load, or its weights do not fit the module (named).
    """
    loaded = load_model(path)
    with zipfile.ZipFile(loaded.path) as archive:
        weights = _read_weights(loaded.path, archive.read(WEIGHTS_MEMBER))
        stats = archive.read(NORMALIZER_MEMBER) if NORMALIZER_MEMBER in archive.namelist() else None
    out = dict(module_state)
    mapped: dict[str, np.ndarray] = {}
    for name, tensor in weights.items():
        target = rllib_name(name)
        if target is None or name == "log_std":  # log_std_init sets the exploration
            continue
        if target not in module_state:
            raise ModelLoadError(
                loaded.path, f"init_from: {name} has no place in the RLlib module ({target})"
            )
        have, want = tuple(tensor.shape), tuple(np.shape(module_state[target]))
        if have != want:
            raise ModelLoadError(
                loaded.path, f"init_from: {name} is {have}, the RLlib module's {target} {want}"
            )
        mapped[target] = tensor.detach().cpu().numpy().astype(np.float64)
    layers = tuple(rllib for sb3, rllib in PARAMETER_NAMES if sb3 != "log_std")
    missing = [k for k in module_state if k.startswith(layers) and k not in mapped]
    if missing:
        raise ModelLoadError(
            loaded.path, f"init_from: no weights for the RLlib module's {', '.join(missing)}"
        )
    if stats is not None:
        normalizer = ObservationNormalizer.from_bytes(stats, loaded.observation_size)
        for layer in _FIRST_LAYERS:
            mapped[layer + "weight"], mapped[layer + "bias"] = fold_normalizer(
                mapped[layer + "weight"],
                mapped[layer + "bias"],
                normalizer.mean,
                normalizer.var,
                normalizer.epsilon,
            )
    for name, value in mapped.items():
        old = module_state[name]
        out[name] = _like(old, value)
    return out


def _like(old: Any, value: np.ndarray) -> Any:
    """``value`` as ``old``'s type and dtype (a numpy array or a torch tensor)."""
    if isinstance(old, np.ndarray):
        return value.astype(old.dtype)
    import torch

    return torch.as_tensor(value, dtype=old.dtype)
