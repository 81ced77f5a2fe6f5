"""formation_env: LIDAR-only Nexus robot formations as a PettingZoo environment.

``parallel_env(config="basic_4", render_mode=None, lean_infos=False, **sections)`` returns the
:class:`~formation_env.env.FormationParallelEnv`; ``env(...)`` the AEC version. The
environment's reference page (agents, spaces, rewards, infos, arguments) is the docstring of
``formation_env/env.py``, and it is also the docstring of both factories and of the class, so
``help(formation_env.parallel_env)``, ``help(formation_env.env)`` and
``help(formation_env.FormationParallelEnv)`` all show it. ``load_config`` reads and validates
scenario YAML; ``ConfigError`` is what bad configs raise. Conventions (frames, units, scan
indexing, ids, edge errors, joining and leaving) are in ``docs/conventions.md``.

Registries. Importing this package registers ``formation_env/Formation-v0`` with PettingZoo
(``parallel`` and ``aec``), so ``pettingzoo.make("parallel", "formation_env/Formation-v0")``
works after ``import formation_env``, and only then: PettingZoo 1.28 neither imports a module
named in the id nor loads registrations from entry points. Gymnasium ids (single-agent envs)
follow one rule: they are registered here, under the namespace ``formation_env/``, so
``gymnasium.make("formation_env:formation_env/NAME-vN")`` works without importing this package
first (Gymnasium imports the module named before the colon), and
``gymnasium.make("formation_env/NAME-vN")`` after ``import formation_env``. The Gymnasium ids
are the learner tasks of :mod:`formation_env.wrappers.single_agent` (:data:`GYM_IDS`):
``formation_env/JoinNear-v0``, ``JoinFar-v0``, ``Leave-v0`` and ``LeaveInterior-v0``; keyword
arguments of ``gymnasium.make`` go to :class:`~formation_env.wrappers.SingleAgentEnv`.

>>> import formation_env
>>> env = formation_env.parallel_env("basic_4", lidar={"noise_std": 0.01})  # name + overrides
>>> observations, infos = env.reset(seed=0)
>>> env.agents
['nexus_1', 'nexus_2', 'nexus_3', 'nexus_4']
>>> observations["nexus_1"].shape                  # own LIDAR scan, float32, m
(360,)
>>> actions = {agent: env.action_space(agent).sample() for agent in env.agents}  # (vx, vy), m/s
>>> observations, rewards, terminations, truncations, infos = env.step(actions)
>>> round(env.time, 3)                              # one step = 0.1 s of simulated time
0.1
>>> formation_env.parallel_env("basic_4", lidar={"noise": 0.01})
Traceback (most recent call last):
formation_env.config.errors.ConfigError: invalid scenario config (...basic_4.yaml with overrides): keyword lidar: lidar.noise: unknown key (did you mean 'noise_std'?)
"""

from __future__ import annotations

from typing import Any

import formation_env.env as _env_module  # bound before ``def env`` below takes the name
from formation_env.config import ConfigError, ScenarioConfig, list_configs, load_config
from formation_env.env import FormationParallelEnv

__all__ = [
    "GYM_IDS",
    "ConfigError",
    "FormationParallelEnv",
    "ScenarioConfig",
    "env",
    "list_configs",
    "load_config",
    "parallel_env",
]

__version__ = "0.1.0"


def parallel_env(config: Any = None, render_mode: str | None = None, **kwargs: Any) -> FormationParallelEnv:
    """The formation ParallelEnv (the reference page is appended below)."""
    return FormationParallelEnv(config, render_mode=render_mode, **kwargs)


def env(config: Any = None, render_mode: str | None = None, **kwargs: Any):
    """The AEC version (the reference page is appended below)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(config, render_mode=render_mode, **kwargs))


#: The environment's reference page: the module docstring of ``formation_env/env.py``.
_REFERENCE: str = _env_module.__doc__ or ""


def _with_reference(summary: str) -> str:
    """``summary``, a blank line, then the reference page (what ``help()`` shows)."""
    return f"{summary}\n\n{_REFERENCE}"


parallel_env.__doc__ = _with_reference(
    "The formation ParallelEnv: ``FormationParallelEnv(config, render_mode=render_mode, **kwargs)``."
)
env.__doc__ = _with_reference(
    "The AEC version: ``parallel_to_aec`` of :func:`parallel_env` (which adds PettingZoo's order "
    "enforcing wrapper)."
)
FormationParallelEnv.__doc__ = _with_reference("The formation environment, a PettingZoo ``ParallelEnv``.")


#: Gymnasium id -> learner task (``configs/train/tasks/<task>.yaml``).
GYM_IDS: dict[str, str] = {
    "formation_env/JoinNear-v0": "join_near",
    "formation_env/JoinFar-v0": "join_far",
    "formation_env/Leave-v0": "leave",
    "formation_env/LeaveInterior-v0": "leave_interior",
}


def _register_gymnasium() -> None:
    import gymnasium

    for env_id, task in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="formation_env.wrappers.single_agent:SingleAgentEnv",
                kwargs={"task": task},
                disable_env_checker=False,
            )


def _register() -> None:
    _register_gymnasium()
    try:
        from pettingzoo import register
    except ImportError:  # older PettingZoo without a registry
        return
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        register("parallel", "formation_env/Formation-v0", entry_point="formation_env:parallel_env")
        register("aec", "formation_env/Formation-v0", entry_point="formation_env:env")


_register()
