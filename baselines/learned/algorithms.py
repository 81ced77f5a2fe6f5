"""The algorithms a train config may name: one registry read by config validation, model
building, the manifest and :mod:`baselines.learned.model_io`.

==============  ===========================================  ========  ======  ============  ===========
name            class                                        manifest  critic  actor prefix  task kinds
==============  ===========================================  ========  ======  ============  ===========
``ppo``         :class:`stable_baselines3.PPO`               ``ppo``   ``vf``  ``""``        learner
``sac``         :class:`stable_baselines3.SAC`               ``sac``   ``qf``  ``actor.``    learner
``masked_ppo``  :class:`baselines.learned.masked.MaskedPPO`  ``ppo``   ``vf``  ``""``        both
==============  ===========================================  ========  ======  ============  ===========

``manifest`` is the network family a model file records (a MaskedPPO model acts as a PPO
one), ``critic`` the critic's key in a dict ``net_arch``, ``actor prefix`` the prefix of the
acting network's entries in SB3's ``policy.pth``. Classes are imported only when asked for
(:meth:`Algorithm.load`), so this module, and the config checks, need no SB3.

A config's ``hyperparameters`` are keyword arguments of the class's constructor, checked
against its signature by :func:`hyperparameter_problems` (when SB3 is installed): an unknown
name is an error (with a did-you-mean), and so is a value its annotation does not admit among
YAML's types. ``learning_rate`` (and ``clip_range``) may be ``lin_X``: a linear schedule from
``X`` to 0 (:func:`constructor_value`). The constructor arguments the trainer sets are
:data:`RESERVED`.
"""

from __future__ import annotations

import collections.abc
import difflib
import importlib
import inspect
import re
import types
import typing
from dataclasses import dataclass
from typing import Any, Union

__all__ = [
    "ALGORITHMS",
    "RESERVED",
    "Algorithm",
    "algorithm_of",
    "algorithm_problems",
    "build_model",
    "constructor_value",
    "hyperparameter_problems",
    "network_problems",
    "policy_kwargs",
]


@dataclass(frozen=True)
class Algorithm:
    """One registry row (module docstring)."""

    name: str
    target: str  #: ``module:Class``
    manifest: str
    critic: str
    actor_prefix: str
    kinds: tuple[str, ...]

    def load(self) -> type:
        """The class (imports SB3)."""
        module, _, attr = self.target.partition(":")
        return getattr(importlib.import_module(module), attr)


ALGORITHMS: dict[str, Algorithm] = {
    a.name: a
    for a in (
        Algorithm("ppo", "stable_baselines3:PPO", "ppo", "vf", "", ("learner",)),
        Algorithm("sac", "stable_baselines3:SAC", "sac", "qf", "actor.", ("learner",)),
        Algorithm(
            "masked_ppo", "baselines.learned.masked:MaskedPPO", "ppo", "vf", "", ("learner", "formation")
        ),
    )
}
#: The families a manifest may name, with their critic key and actor prefix.
MANIFEST_FAMILIES = {a.manifest: a for a in reversed(ALGORITHMS.values())}

#: Constructor arguments the trainer sets, and where a config sets them instead.
RESERVED: dict[str, str] = {
    "policy": "set by the trainer (MlpPolicy)",
    "env": "set by the trainer (the task's envs)",
    "seed": "use the train config's seed",
    "policy_kwargs": "use the network section (net_arch, activation)",
    "tensorboard_log": "set by the trainer (OUT/tensorboard)",
    "verbose": "set by the trainer",
    "_init_setup_model": "set by the trainer",
}
#: Hyperparameters that take a schedule ``lin_X``.
SCHEDULED = ("learning_rate", "clip_range")
_LINEAR = re.compile(r"^lin_([0-9.eE+-]+)$")
_YAML_TYPES: dict[Any, tuple[type, ...]] = {
    int: (int,),
    float: (int, float),
    bool: (bool,),
    str: (str,),
    type(None): (type(None),),
    tuple: (list, tuple),
    dict: (dict,),
}


def algorithm_of(model: Any) -> Algorithm:
    """The registry row of an SB3 model (the most specific class it is an instance of)."""
    rows = [a for a in ALGORITHMS.values() if isinstance(model, a.load())]
    if not rows:
        raise ValueError(f"model: expected one of {', '.join(ALGORITHMS)}, got {type(model).__name__}")
    return max(rows, key=lambda a: len(a.load().__mro__))


def _linear(text: Any) -> float | None:
    match = _LINEAR.match(text) if isinstance(text, str) else None
    try:
        return float(match.group(1)) if match else None
    except ValueError:
        return None


def _leaves(annotation: Any) -> list[Any]:
    origin = typing.get_origin(annotation)
    if origin is Union or origin is types.UnionType:
        return [leaf for arg in typing.get_args(annotation) for leaf in _leaves(arg)]
    return [origin if origin is not None else annotation]


def _accepted(annotation: Any) -> tuple[list[str], tuple[type, ...]]:
    names: list[str] = []
    accepted: tuple[type, ...] = ()
    for leaf in _leaves(annotation):
        if leaf is collections.abc.Callable or leaf not in _YAML_TYPES:
            continue
        names.append("null" if leaf is type(None) else "list" if leaf is tuple else leaf.__name__)
        accepted += _YAML_TYPES[leaf]
    return names, accepted


def hyperparameter_problems(algorithm: str, hyperparameters: dict[str, Any]) -> list[tuple[str, str]]:
    """``(name, message)`` for every hyperparameter the constructor does not take, that the
    trainer sets, or whose value its annotation does not admit (none without SB3)."""
    try:
        cls = ALGORITHMS[algorithm].load()
    except ImportError:  # no SB3 (the rllib backend): its own mapping checks the names
        return []
    parameters = inspect.signature(cls.__init__).parameters
    known = [n for n in parameters if n != "self" and n not in RESERVED]
    problems = []
    for name, value in hyperparameters.items():
        path = name
        if name in RESERVED:
            problems.append((path, f"cannot be set here: {RESERVED[name]}"))
        elif name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            problems.append(
                (path, f"not a hyperparameter of {cls.__name__}{hint}; it takes {', '.join(known)}")
            )
        elif name in SCHEDULED and isinstance(value, str):
            if _linear(value) is None or _linear(value) <= 0:
                problems.append((path, f"expected a number or a schedule lin_X (X > 0), got {value!r}"))
        else:
            names, accepted = _accepted(parameters[name].annotation)
            ok = (bool in accepted) if isinstance(value, bool) else isinstance(value, accepted)
            if not accepted or (accepted == (type(None),) and value is not None):
                problems.append((path, "cannot be set from a config (it takes a Python object)"))
            elif not ok:
                problems.append((path, f"expected {' or '.join(names)}, got {value!r}"))
    return problems


def algorithm_problems(algorithm: str, kind: str) -> list[str]:
    """Why ``algorithm`` cannot train a task of ``kind`` (empty: it can)."""
    if algorithm not in ALGORITHMS:
        return [f"unknown algorithm {algorithm!r}; supported: {', '.join(ALGORITHMS)}"]
    if kind not in ALGORITHMS[algorithm].kinds:
        takes = [a.name for a in ALGORITHMS.values() if kind in a.kinds]
        return [f"{algorithm} does not train task kind {kind}; use {' or '.join(takes)}"]
    return []


def network_problems(algorithm: str, net_arch: Any) -> list[tuple[str, str]]:
    """``(field, message)`` of a dict ``net_arch`` whose keys ``algorithm`` does not take."""
    critic = ALGORITHMS[algorithm].critic
    wrong = sorted(set(net_arch) - {"pi", critic}) if isinstance(net_arch, dict) else []
    return [("net_arch", f"{algorithm} takes the keys pi and {critic}, got {wrong}")] if wrong else []


def constructor_value(name: str, value: Any) -> Any:
    """A config value as the constructor takes it: ``lin_X`` a schedule, lists as tuples."""
    rate = _linear(value) if name in SCHEDULED else None
    if rate is not None:
        return lambda progress_remaining: progress_remaining * rate
    return tuple(value) if isinstance(value, list) else value


def policy_kwargs(network: Any, observation: Any = None) -> dict[str, Any]:
    """SB3's ``policy_kwargs`` for a ``network`` section (and, for ``extractor: object_set``,
    the shared policy's ``observation`` section: objects per frame and the encoding)."""
    import torch

    arch = network.net_arch
    arch = list(arch) if isinstance(arch, list) else {k: list(v) for k, v in arch.items()}
    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[network.activation]
    kwargs: dict[str, Any] = {"net_arch": arch, "activation_fn": activation}
    if network.log_std_init is not None:
        kwargs["log_std_init"] = float(network.log_std_init)
    if getattr(network, "extractor", "flatten") == "object_set":
        from baselines.learned.extractors import ObjectSetExtractor

        if observation is None or observation.encoding == "scan":
            raise ValueError("network.extractor object_set needs an object encoding (observation.encoding)")
        kwargs["features_extractor_class"] = ObjectSetExtractor
        kwargs["features_extractor_kwargs"] = {
            "objects": int(observation.objects),
            "width": 4 if observation.encoding == "objects_range" else 3,
            "hidden": list(network.object_layers),
            "activation": network.activation,
        }
    return kwargs


def build_model(
    algorithm: str,
    env: Any,
    hyperparameters: dict[str, Any],
    network: Any,
    observation: Any = None,
    actor_size: int | None = None,
) -> Any:
    """A new ``algorithm`` model on ``env`` (``MlpPolicy``, verbose 0; seed the global
    generators before). With ``actor_size`` (``network.critic: state``) the policy is a
    :class:`~baselines.learned.central_critic.CentralCriticPolicy` whose actor reads the first
    ``actor_size`` numbers of each observation and whose critic reads them all.

    Raises:
        TypeError, ValueError, AssertionError: what SB3's constructor raises for bad values.
    """
    kwargs = {name: constructor_value(name, value) for name, value in hyperparameters.items()}
    cls = ALGORITHMS[algorithm].load()
    options = policy_kwargs(network, observation)
    policy: Any = "MlpPolicy"
    if actor_size is not None:
        from baselines.learned.central_critic import CentralCriticPolicy

        policy, options["actor_size"] = CentralCriticPolicy, int(actor_size)
    return cls(policy, env, policy_kwargs=options, verbose=0, **kwargs)
