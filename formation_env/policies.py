"""Policies by name, found through the ``formation_env.policies`` entry-point group.

The environment package never imports a policy package: policies register themselves in
their own ``pyproject.toml``::

    [project.entry-points."formation_env.policies"]
    thesis = "baselines.thesis.controller:thesis_factory"

Each entry is a factory ``factory(env, **options) -> policy`` where the policy has
``reset(seed)`` and ``act(observations) -> actions``. The shipped ``baselines`` package
registers ``thesis``, ``thesis-estimator``, ``zero`` and ``random``.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

__all__ = ["ENTRY_POINT_GROUP", "make_policy", "policy_names"]

ENTRY_POINT_GROUP = "formation_env.policies"


def _entries() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def policy_names() -> list[str]:
    """Names of every registered policy, sorted."""
    return sorted(_entries())


def make_policy(name: str, env: Any, **options: Any) -> Any:
    """Build the policy registered as ``name`` for ``env``.

    Raises:
        ValueError: ``name`` is neither a registered policy nor a loadable model path (the
            message lists the registered names).
    """
    entry = _entries().get(name)
    if entry is not None:
        return entry.load()(env, **options)
    if Path(name).exists():
        raise ValueError(
            f"policy {name!r}: loading a trained model is provided by baselines.learned "
            "(install formation-env with the 'train' extra), which this version does not ship yet; "
            f"registered policies: {', '.join(policy_names())}"
        )
    raise ValueError(f"unknown policy {name!r}; known policies: {', '.join(policy_names())}")
