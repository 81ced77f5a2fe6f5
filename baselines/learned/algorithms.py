"""The stable-baselines3 algorithms a train config may name, and their hyperparameters.

=========  =====================================  ==========================================
name       class                                  hyperparameters
=========  =====================================  ==========================================
``ppo``    :class:`stable_baselines3.PPO`         ``learning_rate``, ``n_steps``, ``batch_size``,
                                                  ``n_epochs``, ``gamma``, ``gae_lambda``, ...
``sac``    :class:`stable_baselines3.SAC`         ``learning_rate``, ``buffer_size``,
                                                  ``learning_starts``, ``batch_size``, ``tau``, ...
=========  =====================================  ==========================================

A config's ``hyperparameters`` are keyword arguments of the class's constructor, checked
against its signature by :func:`hyperparameter_problems`: an unknown name is an error (with a
did-you-mean), and so is a value whose type the annotation does not admit among the types a
YAML file can hold (an ``int`` parameter given ``"abc"``, a schedule or a class). The
constructor arguments the trainer sets itself are :data:`RESERVED`, each with where to set it
instead. Values that pass are then tried by building the model on a throwaway env
(:func:`build_model`), which catches what only the constructor checks (``batch_size: 1``).

The network (``net_arch``, ``activation``) goes through :func:`policy_kwargs`; the policy is
always ``MlpPolicy`` (the observation is a flat vector of ranges, m).
"""

from __future__ import annotations

import collections.abc
import difflib
import inspect
import types
import typing
from typing import Any, Union

import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from baselines.learned.masked import MaskedPPO

__all__ = [
    "ACTIVATIONS",
    "ALGORITHMS",
    "RESERVED",
    "build_model",
    "hyperparameter_names",
    "hyperparameter_problems",
    "policy_kwargs",
]

#: Algorithms by config name.
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "masked_ppo": MaskedPPO}

#: Activation functions of the hidden layers by config name.
ACTIVATIONS: dict[str, type[torch.nn.Module]] = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}

#: Constructor arguments the trainer sets, and where a config sets them instead.
RESERVED: dict[str, str] = {
    "policy": "set by the trainer (MlpPolicy)",
    "env": "set by the trainer (the task's envs, n_envs, vec_env)",
    "seed": "use the train config's seed",
    "policy_kwargs": "use the network section (net_arch, activation)",
    "tensorboard_log": "set by the trainer (OUT/tensorboard)",
    "verbose": "set by the trainer",
    "_init_setup_model": "set by the trainer",
}

#: What each admitted annotation type accepts from YAML (bool is never a number).
_YAML_TYPES: dict[Any, tuple[type, ...]] = {
    int: (int,),
    float: (int, float),
    bool: (bool,),
    str: (str,),
    type(None): (type(None),),
    tuple: (list, tuple),
    dict: (dict,),
}


def hyperparameter_names(algorithm: str) -> list[str]:
    """Constructor arguments of ``algorithm`` a config may set (not :data:`RESERVED`)."""
    parameters = inspect.signature(ALGORITHMS[algorithm].__init__).parameters
    return [name for name in parameters if name != "self" and name not in RESERVED]


def _leaves(annotation: Any) -> list[Any]:
    """The member types of an annotation, unions unwrapped, generics as their origin."""
    origin = typing.get_origin(annotation)
    if origin is Union or origin is types.UnionType:
        return [leaf for arg in typing.get_args(annotation) for leaf in _leaves(arg)]
    return [origin if origin is not None else annotation]


def _accepted(annotation: Any) -> tuple[list[str], tuple[type, ...]]:
    """Names and Python types of the YAML-representable members of ``annotation``."""
    names: list[str] = []
    accepted: tuple[type, ...] = ()
    for leaf in _leaves(annotation):
        if leaf is collections.abc.Callable or leaf not in _YAML_TYPES:
            continue
        names.append("null" if leaf is type(None) else "list" if leaf is tuple else leaf.__name__)
        accepted += _YAML_TYPES[leaf]
    return names, accepted


def _admits(accepted: tuple[type, ...], value: Any) -> bool:
    if isinstance(value, bool):
        return bool in accepted
    return isinstance(value, accepted)


def hyperparameter_problems(algorithm: str, hyperparameters: dict[str, Any]) -> list[tuple[str, str]]:
    """``(field_path, message)`` for every hyperparameter ``algorithm``'s constructor does not
    take, that the trainer sets, or whose value its annotation does not admit."""
    cls = ALGORITHMS[algorithm]
    parameters = inspect.signature(cls.__init__).parameters
    known = hyperparameter_names(algorithm)
    problems = []
    for name, value in hyperparameters.items():
        path = f"hyperparameters.{name}"
        if name in RESERVED:
            problems.append((path, f"cannot be set here: {RESERVED[name]}"))
            continue
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            problems.append(
                (path, f"not a hyperparameter of {cls.__name__}{hint}; it takes {', '.join(known)}")
            )
            continue
        names, accepted = _accepted(parameters[name].annotation)
        if not accepted or (accepted == (type(None),) and value is not None):
            problems.append((path, "cannot be set from a config (it takes a Python object)"))
        elif not _admits(accepted, value):
            problems.append((path, f"expected {' or '.join(names)}, got {value!r}"))
    return problems


def policy_kwargs(
    net_arch: list[int] | dict[str, list[int]], activation: str, log_std_init: float | None = None
) -> dict[str, Any]:
    """SB3's ``policy_kwargs`` for a network section."""
    arch = list(net_arch) if isinstance(net_arch, list) else {k: list(v) for k, v in net_arch.items()}
    kwargs: dict[str, Any] = {"net_arch": arch, "activation_fn": ACTIVATIONS[activation]}
    if log_std_init is not None:
        kwargs["log_std_init"] = float(log_std_init)
    return kwargs


def _constructor_value(value: Any) -> Any:
    """YAML lists as the tuples SB3 expects (``train_freq: [1, step]``)."""
    return tuple(value) if isinstance(value, list) else value


def build_model(
    algorithm: str,
    env: VecEnv,
    hyperparameters: dict[str, Any],
    net_arch: list[int] | dict[str, list[int]],
    activation: str,
    log_std_init: float | None = None,
) -> BaseAlgorithm:
    """A new ``algorithm`` model on ``env`` (``MlpPolicy``, verbose 0, no tensorboard: the
    trainer sets a logger). The global random generators should be seeded before.

    Raises:
        TypeError, ValueError, AssertionError: what SB3's constructor raises for bad values.
    """
    kwargs = {name: _constructor_value(value) for name, value in hyperparameters.items()}
    return ALGORITHMS[algorithm](
        "MlpPolicy", env, policy_kwargs=policy_kwargs(net_arch, activation, log_std_init), verbose=0, **kwargs
    )
