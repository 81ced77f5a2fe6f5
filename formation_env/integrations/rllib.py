"""RLlib ``MultiAgentEnv`` over the formation env: robots join and leave mid-episode.

===================== =============================================================
Import                ``from formation_env.integrations.rllib import FormationMultiAgentEnv``
Construct             ``FormationMultiAgentEnv("random_churn", lidar={"noise_std": 0.01})``
Registered name       ``"formation_env"`` after :func:`register` (``ray.tune.registry``)
Agents                ``nexus_1, nexus_2, ...``: the ParallelEnv's ids, never reused
``possible_agents``   every id the scenario can put under policy control
Observation spaces    ``observation="scan"`` (default): ``Box(min(0, no_return), range_max,
                      (rays,), float32)``, the own scan in m; ``"objects"``: ``(3 * objects,)``,
                      the nearest objects' ``[present, x, y]`` (robot frame, m);
                      ``"objects_range"``: ``(4 * objects,)``, ``[present, x, y, range]``
                      (range m). The object encodings are the SB3 formation task's rows,
                      by the same code (``encode_frames``) and in the same Box
                      (``observation_space``: presence in [0, 1], x and y in [-h, h], range
                      in [0, h], ``h = max(range_max, no_return)``)
Action spaces         ``Box(-max_speed, max_speed, (2,), float32)``: body-frame (vx, vy), m/s
Rewards               the scenario's task reward per robot and step (``formation``: edge
                      errors, effort, collisions; see ``formation_env/env.py``)
Policy mappings       :func:`shared_policy_mapping` (every robot -> ``"shared"``, the default),
                      :func:`role_policy_mapping` (``"learner"`` / ``"others"``)
API stack             RLlib's current one (``EnvRunner``, ``RLModule``, ``ConnectorV2``)
===================== =============================================================

RLlib 2.x's ``ParallelPettingZooEnv`` fixes the agent ids at the first reset and fails with a
``KeyError`` for the first robot that joins; this class follows the agent set of
:class:`~formation_env.env.FormationParallelEnv` step by step instead.

Episode semantics (what RLlib's ``MultiAgentEpisode`` sees):

* ``reset`` returns an observation for every robot present at ``t = 0`` (``env.agents``).
* A robot that **joins** at step ``t`` is in the observation dict of step ``t`` (its first
  observation) and in the reward, termination, truncation and info dicts; RLlib starts its
  agent episode there and asks for its first action in the next step. Its reward in the join
  step comes before any action of its own (RLlib keeps it out of the agent's returns).
* A robot that **leaves** (despawn, or the hand-over to an exit script) is in every dict of
  its leaving step once more, with its last observation and ``terminated=True``, and never
  appears again: ids are not reused within an episode.
* ``terminateds["__all__"]`` is True when no robot is left (every one has left);
  ``truncateds["__all__"]`` and every robot's ``truncated`` are True when simulated time
  reaches ``world.max_time``. Both dicts always carry ``"__all__"``.
* **Time-outs stay truncations in RLlib's episodes** only with the callback
  :func:`keep_time_outs_truncated` (``config.callbacks(on_episode_step=keep_time_outs_truncated)``;
  the rllib training backend sets it). Without it RLlib's ``MultiAgentEpisode`` marks an
  episode whose robots are all done, one of them by termination, as terminated, and passes
  that on to every robot still present: a churn episode in which one robot left earlier and
  which then times out would end *terminated* for every survivor, and PPO would not
  bootstrap their last values. The callback puts back the env's own flags of the last step.
* Actions are the ParallelEnv's: clipped to the box, non-finite ones raise ``ValueError``
  naming the robot, a robot missing from ``action_dict`` commands zero.
* Infos are the ParallelEnv's; by default ``lean_infos=True`` keeps only ``collision``
  (bool), so episodes stay small (``lean_infos=False`` gives positions, neighbours, events).
* ``reset(seed=s)`` gives the ParallelEnv's episode for seed ``s`` bit for bit;
  ``reset(seed=None)`` continues the env's generator (RLlib seeds only the first reset of each
  env runner, with ``seed + worker_index``, when ``config.debugging(seed=...)`` is set).

Example (no Ray cluster needed to step the env; training: ``train.py --backend rllib``)::

    from ray.rllib.algorithms.ppo import PPOConfig
    from formation_env.integrations.rllib import (
        ENV_NAME, keep_time_outs_truncated, register, shared_policy_mapping
    )

    register()                                  # ray.tune name "formation_env"
    config = (
        PPOConfig()
        .environment(ENV_NAME, env_config={"config": "random_churn", "observation": "objects"})
        .multi_agent(policies={"shared"}, policy_mapping_fn=shared_policy_mapping)
        .callbacks(on_episode_step=keep_time_outs_truncated)
    )
    algo = config.build_algo()
    algo.train()

>>> from formation_env.integrations.rllib import FormationMultiAgentEnv
>>> env = FormationMultiAgentEnv("random_churn")
>>> obs, infos = env.reset(seed=0)
>>> sorted(obs), obs["nexus_1"].shape, len(env.possible_agents)
(['nexus_1', 'nexus_2', 'nexus_3', 'nexus_4', 'nexus_5', 'nexus_6'], (360,), 10)
>>> obs, rewards, terminateds, truncateds, infos = env.step({a: [0.0, 0.0] for a in obs})
>>> terminateds["__all__"], truncateds["__all__"]
(False, False)

Ray is imported by this module only (``import formation_env`` and
``formation_env.integrations`` import none of it); :func:`register` imports ``ray.tune`` when
called. Needs the ``ray`` extra (``pip install -e ".[ray]"``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from ray.rllib.env.multi_agent_env import MultiAgentEnv

from formation_env.config import load_config
from formation_env.config.loader import CONFIG_DIR
from formation_env.env import FormationParallelEnv
from formation_env.wrappers.observation import ENCODINGS, encode_frames, observation_space

__all__ = [
    "ENV_NAME",
    "ENV_OPTIONS",
    "FormationMultiAgentEnv",
    "RolePolicyMapping",
    "encode_observations",
    "keep_time_outs_truncated",
    "learner_agents",
    "make_env",
    "register",
    "role_policy_mapping",
    "shared_policy_mapping",
]

#: The name :func:`register` gives the env in ``ray.tune.registry``.
ENV_NAME = "formation_env"
#: Keys of an ``env_config`` that are options of this class, not config sections.
ENV_OPTIONS = ("config", "observation", "objects", "lean_infos", "lidar_backend", "num_threads")

#: Policy ids of the mappings.
SHARED, LEARNER, OTHERS = "shared", "learner", "others"


class FormationMultiAgentEnv(MultiAgentEnv):
    """The formation env as an RLlib ``MultiAgentEnv`` (see the module docstring).

    Args:
        config: scenario: a path, a shipped config name, a dict or a config object.
        observation: ``"scan"`` (the raw scan, m), ``"objects"`` or ``"objects_range"`` (the
            nearest objects, as the SB3 formation task's ``observation: {encoding: ...}``); a mapping
            ``{"encoding": ..., "objects": n}`` (a train config's ``observation`` section) is
            accepted too.
        objects: nearest objects per scan with an object encoding.
        lean_infos: keep only ``collision`` in the infos (the ParallelEnv's argument).
        lidar_backend: the ParallelEnv's argument.
        num_threads: threads of the compiled scan of a big world (the ParallelEnv's argument);
            1 by default here, since Ray runs many envs side by side.
        **sections: top-level config sections deep-merged over ``config``.

    Raises:
        formation_env.ConfigError: a bad scenario.
        ValueError: an unknown ``observation`` encoding or ``objects < 1``.
    """

    def __init__(
        self,
        config: Any = None,
        *,
        observation: str | Mapping[str, Any] = "scan",
        objects: int = 6,
        lean_infos: bool = True,
        lidar_backend: str = "auto",
        num_threads: int | None = 1,
        **sections: Any,
    ) -> None:
        if isinstance(observation, Mapping):
            objects = int(observation.get("objects", objects))
            observation = str(observation.get("encoding", "scan"))
        if observation not in ENCODINGS:
            raise ValueError(f"observation: {observation!r} is not one of {', '.join(ENCODINGS)}")
        if observation != "scan" and objects < 1:
            raise ValueError(f"objects: must be >= 1, got {objects}")
        super().__init__()
        self.par_env = FormationParallelEnv(
            config, lean_infos=lean_infos, lidar_backend=lidar_backend, num_threads=num_threads, **sections
        )
        cfg = self.par_env.config
        self.config = cfg
        self.encoding, self.objects = observation, int(objects)
        self.no_return = float(cfg.lidar.no_return)
        self.possible_agents = list(self.par_env.possible_agents)
        self.agents = []
        #: ``(terminateds, truncateds)`` of the last step (:func:`keep_time_outs_truncated`).
        self.last_dones: tuple[dict[str, bool], dict[str, bool]] = ({}, {})
        if observation == "scan":
            self.observation_spaces = dict(self.par_env.observation_spaces)
        else:
            lidar = cfg.lidar
            low, high = min(0.0, lidar.no_return), max(lidar.range_max, lidar.no_return)
            space = observation_space(lidar.rays, 1, False, low, high, observation, self.objects)
            self.observation_spaces = {a: space for a in self.possible_agents}
        self.action_spaces = dict(self.par_env.action_spaces)

    # ------------------------------------------------------------------ MultiAgentEnv API
    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode: ``({agent: obs}, {agent: info})`` for the robots at ``t = 0``."""
        observations, infos = self.par_env.reset(seed=seed, options=options)
        self.agents = list(self.par_env.agents)
        self.last_dones = ({}, {})
        return self._encode(observations), dict(infos)

    def step(self, action_dict: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """One control period (``world.control_dt`` s); dicts as in the module docstring."""
        observations, rewards, terminated, truncated, infos = self.par_env.step(dict(action_dict))
        self.agents = list(self.par_env.agents)
        over = not self.agents
        timed_out = over and any(truncated.values())
        terminateds: dict[str, bool] = {a: bool(v) for a, v in terminated.items()}
        truncateds: dict[str, bool] = {a: bool(v) for a, v in truncated.items()}
        terminateds["__all__"] = over and not timed_out
        truncateds["__all__"] = timed_out
        self.last_dones = (dict(terminateds), dict(truncateds))
        return (
            self._encode(observations),
            {a: float(r) for a, r in rewards.items()},
            terminateds,
            truncateds,
            dict(infos),
        )

    def render(self) -> None:
        """No render modes here (``env.par_env`` renders with ``render_mode``)."""

    def close(self) -> None:
        self.par_env.close()

    # ------------------------------------------------------------------ helpers
    def _encode(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return encode_observations(observations, self.encoding, self.objects, self.no_return)


def encode_observations(
    observations: Mapping[str, np.ndarray], encoding: str = "scan", objects: int = 6, no_return: float = 0.0
) -> dict[str, np.ndarray]:
    """Scans (m, ``(rays,)`` each) -> the observations of ``encoding``, in the same key order:
    ``"scan"`` the float32 scans themselves, ``"objects"`` ``(3 * objects,)`` (or
    ``"objects_range"`` ``(4 * objects,)``) rows of
    :func:`formation_env.wrappers.observation.encode_frames` (one batch over agents)."""
    if encoding == "scan" or not observations:
        return {a: np.asarray(o, np.float32) for a, o in observations.items()}
    names = list(observations)
    rows = encode_frames(np.stack([observations[a] for a in names]), encoding, objects, no_return)
    return {a: rows[k] for k, a in enumerate(names)}


# --------------------------------------------------------------------------- time-outs
def keep_time_outs_truncated(*, episode: Any, env: Any = None, env_index: int = 0, **kwargs: Any) -> None:
    """RLlib ``on_episode_step`` callback: an episode that ended by time-out stays truncated.

    After the step in which ``truncateds["__all__"]`` was True (and ``terminateds["__all__"]``
    False), the ``MultiAgentEpisode`` is set truncated and not terminated, and every robot
    reported in that step gets the env's flags (a robot that left in that very step stays
    terminated); robots that left earlier keep theirs. Any other step is left alone. ``env``
    is the env runner's vector env (``env.envs[env_index]``) or the env itself; an env that is
    not a :class:`FormationMultiAgentEnv` is left alone too.
    """
    envs = getattr(env, "envs", None)
    single = envs[env_index] if envs is not None else env
    formation = getattr(single, "unwrapped", single)
    if not isinstance(formation, FormationMultiAgentEnv):
        return
    terminateds, truncateds = formation.last_dones
    if not truncateds.get("__all__") or terminateds.get("__all__"):
        return
    episode.is_terminated, episode.is_truncated = False, True
    for agent, truncated in truncateds.items():
        agent_episode = episode.agent_episodes.get(agent)
        if agent == "__all__" or agent_episode is None:
            continue
        terminated = bool(terminateds.get(agent, False))
        agent_episode.is_terminated, agent_episode.is_truncated = (
            terminated,
            bool(truncated) and not terminated,
        )


# --------------------------------------------------------------------------- policy mappings
def shared_policy_mapping(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """Every robot -> policy ``"shared"`` (parameter sharing), RLlib's
    ``policy_mapping_fn(agent_id, episode, **kwargs)`` signature."""
    return SHARED


def learner_agents(config: Any) -> frozenset[str]:
    """The robots of role ``learner`` in a scenario (a config, or anything ``parallel_env``
    takes): the one ``policy.learner`` names or, when none is named, every robot that joins
    through an event (``possible_agents`` minus the initial robots)."""
    cfg = config if hasattr(config, "possible_agents") and hasattr(config, "policy") else None
    if cfg is None:
        cfg = load_config(config)
    learner = cfg.policy.learner
    if learner is not None:
        return frozenset({str(learner)})
    return frozenset(cfg.possible_agents()) - frozenset(cfg.initial_names())


class RolePolicyMapping:
    """``policy_mapping_fn`` of the per-role mapping: robots in ``learners`` -> ``"learner"``,
    every other robot -> ``"others"``. A picklable object, so remote env runners get it."""

    def __init__(self, learners: frozenset[str] | set[str]) -> None:
        self.learners = frozenset(learners)

    def __call__(self, agent_id: str, episode: Any = None, **kwargs: Any) -> str:
        return LEARNER if agent_id in self.learners else OTHERS

    def __repr__(self) -> str:
        return f"RolePolicyMapping({sorted(self.learners)})"


def role_policy_mapping(config: Any) -> RolePolicyMapping:
    """The per-role mapping of a scenario (:func:`learner_agents`); use it with
    ``.multi_agent(policies={"learner", "others"}, policy_mapping_fn=role_policy_mapping(cfg),
    policies_to_train=["learner"])``."""
    return RolePolicyMapping(learner_agents(config))


# --------------------------------------------------------------------------- registration
def make_env(
    env_config: Mapping[str, Any] | None = None, env_class: type[FormationMultiAgentEnv] | None = None
) -> FormationMultiAgentEnv:
    """The env creator :func:`register` installs: ``env_config`` holds ``config`` (a shipped
    name, a path, a path under ``configs/`` or a config mapping; default ``basic_4``), the options of :class:`FormationMultiAgentEnv`
    (:data:`ENV_OPTIONS`) and any top-level config sections to merge over it
    (``{"config": "random_churn", "lidar": {"noise_std": 0.01}}``). RLlib's ``EnvContext``
    (a dict) works as is. ``env_class``: a subclass of :class:`FormationMultiAgentEnv` to build
    instead (its own keyword options come through ``env_config`` as the sections do)."""
    env_config = dict(env_config or {})
    config = env_config.pop("config", None)
    if isinstance(config, str) and not Path(config).is_file() and (CONFIG_DIR / config).is_file():
        config = CONFIG_DIR / config  # a path under configs/, e.g. train/scenarios/churn_train.yaml
    options = {k: env_config.pop(k) for k in ENV_OPTIONS[1:] if k in env_config}
    return (env_class or FormationMultiAgentEnv)(config, **options, **env_config)


def register(name: str = ENV_NAME, creator: Callable[[Any], Any] = make_env) -> str:
    """Register the env with ``ray.tune.registry.register_env`` under ``name`` (so that
    ``PPOConfig().environment("formation_env", env_config={...})`` finds it); returns
    ``name``. Call it in the driver: Ray ships the registration to its workers."""
    from ray.tune.registry import register_env

    register_env(name, creator)
    return name
