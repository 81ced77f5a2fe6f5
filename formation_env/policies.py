"""Policies by name, found through the ``formation_env.policies`` entry-point group.

The environment package never imports a policy package: policies register themselves in
their own ``pyproject.toml``::

    [project.entry-points."formation_env.policies"]
    thesis = "baselines.thesis.controller:thesis_factory"

Each entry is a factory ``factory(env, **options) -> policy`` where the policy has
``reset(seed)`` and ``act(observations) -> actions``. The shipped ``baselines`` package
registers ``thesis``, ``thesis-estimator``, ``zero``, ``random`` and ``learned``.

Policy specs
------------
:func:`make_policy` takes a **spec**, one of:

=============================  ===============================================================
spec                           policy
=============================  ===============================================================
``thesis``                     the registered policy of that name, with ``options``
``runs/x/model.zip``           a trained model (an existing file, or any name ending in
                               ``.zip``): the ``learned`` entry, ``learned(env, path=spec)``;
                               needs the ``train`` extra (``formation-env[train]``)
``learned:NAME``               a model that ships with the project (``learned:join_near``,
                               ``learned:formation``; :func:`pretrained_models` lists them)
``MODEL@ROLE+REST``            :class:`RoleMappedPolicy`: ``MODEL`` (a model path, or a
                               registered name) drives one robot, ``REST`` (a registered name
                               or model path) every other one, with ``options``
=============================  ===============================================================

A spec may end in ``:KEY=VALUE[,KEY=VALUE...]``, options for the policy it builds (for a role
mapping, for its ``REST``): ``thesis:perception=robust,v_min=0``. Values are read as YAML
scalars (``0`` an int, ``robust`` a string, ``null`` None). :func:`split_options` separates
them; :func:`split_spec_list` splits a comma-separated list of specs whose options also use
commas (``thesis:perception=robust,v_min=0,zero`` is two specs).

``ROLE`` is ``learner``, the robot the scenario's ``policy.learner`` names (an error when it
names none), or an agent id among the scenario's possible agents:
``runs/join_near/model.zip@learner+thesis``, ``model.zip@nexus_2+thesis``. A spec that is an
existing file is always a model path, even if it contains ``@``. Malformed specs raise a
``ValueError`` with a one-line message naming the problem.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = [
    "ENTRY_POINT_GROUP",
    "LEARNED",
    "ModelFileError",
    "PolicyPart",
    "RoleMappedPolicy",
    "RoleSpec",
    "make_policy",
    "parse_role_spec",
    "policy_names",
    "policy_parts",
    "pretrained_models",
    "registered_policies",
    "split_options",
    "split_spec_list",
]

ENTRY_POINT_GROUP = "formation_env.policies"
#: Entry points holding ``{name: model path}`` dicts of shipped models (``learned:NAME``).
PRETRAINED_GROUP = "formation_env.pretrained"
PRETRAINED_PREFIX = "learned:"
#: The entry that loads trained models (``baselines.learned.policy:sb3_factory``).
LEARNED = "learned"
#: The role that names the scenario's ``policy.learner``.
LEARNER_ROLE = "learner"
_ROLE_FORMAT = "a role mapping is MODEL@ROLE+POLICY, e.g. model.zip@learner+thesis"


@cache
def _entry_table(group: str) -> tuple[Any, ...]:
    """The entry points of ``group``, read once per process (``entry_points()`` reads the
    metadata of every installed distribution: about 15 ms, which a sweep's plan check paid
    hundreds of times)."""
    return tuple(entry_points(group=group))


def _entries() -> dict[str, Any]:
    return {ep.name: ep for ep in _entry_table(ENTRY_POINT_GROUP)}


def registered_policies() -> dict[str, Any]:
    """``{name: entry point}`` of every registered policy (read once per process)."""
    return _entries()


def policy_names() -> list[str]:
    """Names of every registered policy, sorted."""
    return sorted(_entries())


def pretrained_models() -> dict[str, Path]:
    """``{name: model file}`` of every shipped model (``learned:NAME``), from every package
    that registers a ``formation_env.pretrained`` entry point; sorted by name."""
    models: dict[str, Path] = {}
    for entry in _entry_table(PRETRAINED_GROUP):
        models.update({str(k): Path(v) for k, v in dict(entry.load()).items()})
    return dict(sorted(models.items()))


def _pretrained(spec: str) -> Path | None:
    """The file of ``learned:NAME``; None for any other spec.

    Raises:
        ValueError: no shipped model has that name (the message lists the shipped ones).
    """
    if not spec.startswith(PRETRAINED_PREFIX):
        return None
    name = spec[len(PRETRAINED_PREFIX) :]
    models = pretrained_models()
    if name not in models:
        shipped = ", ".join(PRETRAINED_PREFIX + n for n in models) or "none (install baselines)"
        raise ValueError(f"policy {spec!r}: no shipped model {name!r}; shipped models: {shipped}")
    return models[name]


_OPTION = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*=")


def _option_value(text: str) -> Any:
    try:
        return yaml.safe_load(text) if text else ""
    except yaml.YAMLError:
        return text


def split_options(spec: str) -> tuple[str, dict[str, Any]]:
    """``"thesis:perception=robust,v_min=0"`` -> ``("thesis", {"perception": "robust", "v_min": 0})``.

    The options are the text after the last ``:`` when it is ``KEY=VALUE`` pairs; anything
    else (``learned:formation``, a plain name, an existing file) has none.

    Raises:
        ValueError: an option without ``=`` or with an empty or repeated key.
    """
    base, colon, tail = spec.rpartition(":")
    if not colon or not base or "=" not in tail or Path(spec).exists():
        return spec, {}
    options: dict[str, Any] = {}
    for item in tail.split(","):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ValueError(f"policy {spec!r}: options are KEY=VALUE[,KEY=VALUE...], got {item!r}")
        if key in options:
            raise ValueError(f"policy {spec!r}: option {key!r} is given twice")
        options[key] = _option_value(value.strip())
    return base, options


def split_spec_list(text: str) -> list[str]:
    """Split ``"a,b:k=1,j=2,c"`` into specs (``["a", "b:k=1,j=2", "c"]``): an item that is a
    bare ``KEY=VALUE`` continues the options of the spec before it."""
    specs: list[str] = []
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        if specs and _OPTION.match(item) and ":" not in item and "=" in specs[-1].rpartition(":")[2]:
            specs[-1] += "," + item
        else:
            specs.append(item)
    return specs


def _unknown(name: str) -> ValueError:
    return ValueError(f"unknown policy {name!r}; known policies: {', '.join(policy_names())}")


@dataclass(frozen=True)
class RoleSpec:
    """A parsed ``MODEL@ROLE+REST`` spec (module docstring)."""

    model: str
    role: str
    rest: str


def parse_role_spec(spec: str) -> RoleSpec | None:
    """The parts of a role-mapping spec; None when ``spec`` has no ``@`` (a plain spec).

    Raises:
        ValueError: an ``@`` with MODEL, ROLE or ``+REST`` missing (one line naming which).
    """
    if "@" not in spec:
        return None
    model, _, tail = spec.rpartition("@")
    role, plus, rest = tail.partition("+")
    missing = "MODEL" if not model else "ROLE" if not role else "+POLICY" if not (plus and rest) else None
    if missing:
        raise ValueError(f"policy {spec!r}: {_ROLE_FORMAT}; {missing} is missing")
    return RoleSpec(model, role, rest)


class ModelFileError(ValueError):
    """A model file cannot be used; ``str()`` is one line ``"PATH: PROBLEM"``.

    Raised here for a model path that names no file (before anything heavy is imported);
    ``baselines.learned.model_io.ModelLoadError``, for files that cannot be loaded, is a
    subclass.

    Attributes:
        path: the model file.
        problem: what is wrong, without the path.
    """

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = " ".join(str(problem).split())
        super().__init__(f"{self.path}: {self.problem}")


def _is_model_path(spec: str) -> bool:
    """A plain spec that names a model file (or a shipped model) rather than a registered policy."""
    if spec.startswith(PRETRAINED_PREFIX) and spec not in _entries():
        return True
    return spec not in _entries() and (Path(spec).exists() or spec.endswith(".zip"))


@dataclass(frozen=True)
class PolicyPart:
    """One registered policy a spec builds: its entry name, the model file it loads, and the
    name the model goes by in result keys (the spec's own text: ``learned:formation``, or the
    path as given)."""

    entry: str
    model: Path | None = None
    label: str | None = None

    @property
    def model_label(self) -> str:
        """How result keys name the model (``label``, else the path as given)."""
        return self.label if self.label is not None else str(self.model)


def _plain_part(spec: str, options: dict[str, Any]) -> PolicyPart:
    if spec in _entries():
        path = options.get("path") if spec == LEARNED else None
        return PolicyPart(spec, None if path is None else Path(path))
    shipped = _pretrained(spec) if spec not in _entries() else None
    if shipped is not None:
        return PolicyPart(LEARNED, shipped, spec)
    if _is_model_path(spec):
        return PolicyPart(LEARNED, Path(spec))
    raise _unknown(spec)


def policy_parts(spec: str, options: dict[str, Any] | None = None) -> list[PolicyPart]:
    """The registered policies ``spec`` is made of (nothing is loaded; for result keys).

    Raises:
        ValueError: an unknown name or a malformed role mapping.
    """
    options = dict(options or {})
    if spec in _entries() or Path(spec).is_file():
        return [_plain_part(spec, options)]
    roles = parse_role_spec(spec)
    if roles is None:
        return [_plain_part(spec, options)]
    return [_plain_part(roles.model, {}), _plain_part(roles.rest, options)]


def _learned_factory(spec: str) -> Any:
    """The ``learned`` factory, or a ValueError saying to install the ``train`` extra."""
    hint = "loading a trained model is provided by baselines.learned: install formation-env[train] (the 'train' extra)"
    entry = _entries().get(LEARNED)
    if entry is None:
        raise ValueError(f"policy {spec!r}: {hint}; registered policies: {', '.join(policy_names())}")
    try:
        return entry.load()
    except ImportError as exc:
        raise ValueError(f"policy {spec!r}: {hint} ({exc})") from None


def _role_agent(spec: str, role: str, env: Any) -> str:
    """The agent id ``role`` names in ``env``'s scenario."""
    config = getattr(env, "config", None)
    scenario = getattr(config, "name", "of this env")
    possible = list(getattr(env, "possible_agents", []) or [])
    if role == LEARNER_ROLE:
        learner = getattr(getattr(config, "policy", None), "learner", None)
        if learner is None:
            raise ValueError(f"policy {spec!r}: scenario {scenario} names no learner (policy.learner)")
        return str(learner)
    if role not in possible:
        raise ValueError(
            f"policy {spec!r}: role {role!r} is neither {LEARNER_ROLE!r} nor a robot of scenario "
            f"{scenario} (possible agents: {', '.join(possible)})"
        )
    return role


class RoleMappedPolicy:
    """One robot driven by one policy, every other robot by another.

    Each ``act`` gives ``agent``'s observation (when present) to ``role_policy`` and all other
    observations to ``rest``, and merges the two action dicts in the order of the observations.
    Both policies are called every time (with an empty dict when they have no agent), so each
    forgets agents that are gone, as a :class:`~baselines.base.PerAgentPolicy` does.

    Args:
        agent: the id ``role_policy`` drives.
        role_policy: a policy (``reset(seed)``, ``act(observations)``).
        rest: the policy of every other agent.
    """

    def __init__(self, agent: str, role_policy: Any, rest: Any) -> None:
        self.agent = agent
        self.role_policy = role_policy
        self.rest = rest

    def reset(self, seed: int | None = None) -> None:
        """Reset both policies with ``seed``."""
        self.role_policy.reset(seed)
        self.rest.reset(seed)

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Actions (m/s, float32 ``(2,)``) of every agent in ``observations``."""
        mine = {a: o for a, o in observations.items() if a == self.agent}
        others = {a: o for a, o in observations.items() if a != self.agent}
        actions = dict(self.rest.act(others))
        actions.update(self.role_policy.act(mine))
        return {agent: actions[agent] for agent in observations}


def _make_plain(spec: str, env: Any, options: dict[str, Any]) -> Any:
    entry = _entries().get(spec)
    if entry is not None:
        return entry.load()(env, **options)
    shipped = _pretrained(spec)
    if shipped is not None:
        return _learned_factory(spec)(env, path=shipped, **options)
    if _is_model_path(spec):
        if not Path(spec).is_file():  # said at once: the learned factory imports torch first
            raise ModelFileError(spec, "no such model file")
        return _learned_factory(spec)(env, path=spec, **options)
    raise _unknown(spec)


def make_policy(name: str, env: Any, **options: Any) -> Any:
    """Build the policy ``name`` (a spec: module docstring) for ``env``.

    Options go to the registered policy; for a role mapping, to its ``REST`` policy.

    Raises:
        ValueError: an unknown name (the message lists the registered ones), a malformed role
            mapping, a role the scenario does not have, a model that cannot be loaded (a
            ``ModelLoadError`` of ``baselines.learned``), the ``train`` extra not installed.
        TypeError: options the policy does not take.
    """
    if name in _entries() or Path(name).is_file():
        return _make_plain(name, env, options)
    roles = parse_role_spec(name)
    if roles is None:
        return _make_plain(name, env, options)
    agent = _role_agent(name, roles.role, env)
    for part in (roles.model, roles.rest):
        if part not in _entries() and not _is_model_path(part):
            raise ValueError(f"policy {name!r}: {_unknown(part)}")
    return RoleMappedPolicy(agent, _make_plain(roles.model, env, {}), _make_plain(roles.rest, env, options))
