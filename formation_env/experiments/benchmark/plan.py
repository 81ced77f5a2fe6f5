"""What a sweep runs: policy specs, scenarios and seeds, parsed and checked before any cell runs.

A :class:`SweepPlan` is the cross product ``policies x scenarios x seeds``; every part is parsed
here and every bad part raises a :class:`PlanError` whose one-line message names the option
(``--policies``, ``--scenarios``, ``--seeds``) and the offending item, before anything is
written.

* **Policies** (:func:`parse_policies`): a comma-separated list of specs of
  :mod:`formation_env.policies` (a registered name, a model path, ``learned:NAME``,
  ``MODEL@ROLE+REST``), each optionally ending in ``:KEY=VALUE,...``; plus ``scenario``, each
  scenario's own ``policy`` section (name and options). A spec's text, as given, is its label
  in every output.
* **Scenarios** (:func:`parse_scenarios`): comma-separated config files, shipped names
  (``thesis/addition``) or folders (``configs/bench``, or a shipped folder name such as
  ``bench``: every ``*.yaml`` in it, sorted). Scenario names must be unique.
* **Seeds** (:func:`parse_seeds`): ``0-19`` (inclusive), ``3``, ``0-4,10,12-13``; sorted,
  duplicates dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_env.config import CONFIG_DIR, ConfigError, ScenarioConfig, load_config
from formation_env.policies import split_options, split_spec_list

__all__ = [
    "SCENARIO_POLICY",
    "PlanError",
    "PolicyEntry",
    "ScenarioEntry",
    "SweepPlan",
    "parse_policies",
    "parse_scenarios",
    "parse_seeds",
]

#: The policy spec that means "the scenario's own ``policy`` section".
SCENARIO_POLICY = "scenario"


class PlanError(ValueError):
    """A bad ``--policies``, ``--scenarios`` or ``--seeds``; ``str()`` is one line."""


@dataclass(frozen=True)
class PolicyEntry:
    """One policy of a sweep.

    Attributes:
        label: the spec as given (``thesis:perception=robust``): its name in every output.
        base: the spec without options (``thesis``), or :data:`SCENARIO_POLICY`.
        options: the spec's options (``{"perception": "robust"}``).
    """

    label: str
    base: str
    options: dict[str, Any] = field(default_factory=dict)

    def resolved(self, config: ScenarioConfig) -> tuple[str, dict[str, Any]]:
        """(spec, options) this policy runs with on ``config``."""
        if self.base == SCENARIO_POLICY:
            return config.policy.name, {**config.policy.options, **self.options}
        return self.base, dict(self.options)


@dataclass(frozen=True)
class ScenarioEntry:
    """One scenario of a sweep: its name (``config.name``), where it came from, the config."""

    name: str
    source: str
    config: ScenarioConfig


@dataclass(frozen=True)
class SweepPlan:
    """The cells of a sweep: every policy on every scenario with every seed."""

    policies: tuple[PolicyEntry, ...]
    scenarios: tuple[ScenarioEntry, ...]
    seeds: tuple[int, ...]

    @property
    def size(self) -> int:
        """Number of cells."""
        return len(self.policies) * len(self.scenarios) * len(self.seeds)


def parse_policies(text: str | list[str]) -> tuple[PolicyEntry, ...]:
    """Policy entries of ``--policies`` (one string or several, each comma-separated).

    Raises:
        PlanError: no policy, a repeated one, or malformed options.
    """
    items = [text] if isinstance(text, str) else list(text)
    specs = [spec for item in items for spec in split_spec_list(item)]
    if not specs:
        raise PlanError("--policies: no policy given")
    entries = []
    for spec in specs:
        try:
            base, options = split_options(spec)
        except ValueError as exc:
            raise PlanError(f"--policies: {exc}") from None
        entries.append(PolicyEntry(spec, base, options))
    labels = [e.label for e in entries]
    repeated = sorted({label for label in labels if labels.count(label) > 1})
    if repeated:
        raise PlanError(f"--policies: {', '.join(repeated)} given more than once")
    return tuple(entries)


def _folder(item: str) -> Path | None:
    path = Path(item)
    if path.is_dir():
        return path
    shipped = CONFIG_DIR / item
    return shipped if item and shipped.is_dir() else None


def parse_scenarios(text: str | list[str]) -> tuple[ScenarioEntry, ...]:
    """Scenario entries of ``--scenarios`` (files, shipped names, folders; comma-separated).

    Raises:
        PlanError: no scenario, an empty folder, a config that does not load (the message
            names the item and the config's first problem), two scenarios with one name.
    """
    items = [text] if isinstance(text, str) else list(text)
    sources: list[str] = []
    for item in (part.strip() for chunk in items for part in chunk.split(",")):
        if not item:
            continue
        folder = _folder(item)
        if folder is None:
            sources.append(item)
            continue
        files = sorted(p for p in folder.iterdir() if p.suffix in (".yaml", ".yml") and p.is_file())
        if not files:
            raise PlanError(f"--scenarios: folder {item} holds no .yaml scenario")
        sources.extend(str(p) for p in files)
    if not sources:
        raise PlanError("--scenarios: no scenario given")
    entries, where = [], {}
    for source in sources:
        try:
            config = load_config(source)
        except ConfigError as exc:
            first = exc.format().splitlines()
            raise PlanError(f"--scenarios: {source}: {'; '.join(first)}") from None
        if config.name in where:
            raise PlanError(f"--scenarios: {source} and {where[config.name]} are both named {config.name!r}")
        where[config.name] = source
        entries.append(ScenarioEntry(config.name, source, config))
    return tuple(entries)


def _seed(text: str, item: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise PlanError(f"--seeds: {item!r} is not a seed, a range A-B or a list of them") from None
    if value < 0:
        raise PlanError(f"--seeds: {item!r}: seeds are integers >= 0")
    return value


def parse_seeds(text: str) -> tuple[int, ...]:
    """Seeds of ``--seeds``: ``0-19``, ``7``, ``0-4,10`` (ranges inclusive), sorted.

    Raises:
        PlanError: an item that is not an integer >= 0 or a range ``A-B`` with ``A <= B``.
    """
    seeds: set[int] = set()
    for item in (part.strip() for part in str(text).split(",")):
        if not item:
            continue
        low, dash, high = item.partition("-")
        if dash:
            a, b = _seed(low, item), _seed(high, item)
            if a > b:
                raise PlanError(f"--seeds: range {item!r} is empty (write it low-high)")
            seeds.update(range(a, b + 1))
        else:
            seeds.add(_seed(item, item))
    if not seeds:
        raise PlanError("--seeds: no seed given")
    return tuple(sorted(seeds))
