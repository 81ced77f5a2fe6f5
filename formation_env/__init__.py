"""formation_env: LIDAR-only Nexus robot formations as a PettingZoo environment.

``parallel_env(config="basic_4", render_mode=None, lean_infos=False, **sections)`` returns the
:class:`~formation_env.env.FormationParallelEnv` (its module docstring is the reference page);
``env(...)`` the AEC version. ``load_config`` reads and validates scenario YAML;
``ConfigError`` is what bad configs raise. Conventions (frames, units, scan indexing, ids,
edge errors, joining and leaving) are in ``docs/conventions.md``.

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

from formation_env.config import ConfigError, ScenarioConfig, list_configs, load_config
from formation_env.env import FormationParallelEnv

__all__ = [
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
    """The formation ParallelEnv (see :mod:`formation_env.env`)."""
    return FormationParallelEnv(config, render_mode=render_mode, **kwargs)


def env(config: Any = None, render_mode: str | None = None, **kwargs: Any):
    """The AEC version: ``parallel_to_aec`` (which adds PettingZoo's order enforcing wrapper)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(config, render_mode=render_mode, **kwargs))


def _register() -> None:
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
