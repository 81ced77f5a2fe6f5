"""The SB3 backends' training envs, each built through one function.

Learner tasks (:func:`make_vec_env`), innermost first::

    SingleAgentEnv(task)            the learner's view; the incumbents' controller runs inside
    FirstResetSeed(seed_rank)       the first reset uses the rank's training seed
    Monitor(info_keywords=("is_success",))
    DummyVecEnv | SubprocVecEnv     in-process, or one worker process per env
    TimedVecEnv                     wall time spent in step_async + step_wait + reset, s

Task ``formation`` (:func:`make_rows_env`): :class:`formation_env.integrations.sb3.SB3VecEnv`
(one row per (world, slot)) under :class:`EncodedRows` (each row's scan encoded as one
:class:`~formation_env.wrappers.ObservationHistory` frame, actions scaled from ``[-1, 1]``
to m/s), then :class:`TimedVecEnv`. ``VecNormalize`` goes on top (:func:`make_normalizer`).

Subprocess workers ignore SIGINT and SIGTERM, so Ctrl-C reaches only the trainer, which
writes a checkpoint and closes the workers itself. They run their scans and torch on one
thread each (the workers share the cores; ``FORMATION_ENV_THREADS`` asks for more scan
threads), so that ``n_envs`` processes do not oversubscribe the cores.

:func:`probe_spaces` gives the spaces of either without building a world, for the model
probe of the preflight.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper, VecNormalize

from baselines.learned.central_critic import CRITIC_WIDTH, critic_state
from baselines.learned.config import FormationTrainConfig, LearnerTrainConfig, TrainConfig, training_seed
from baselines.learned.dead_zone import OutputDeadZone
from baselines.learned.evaluation import row_encoder
from baselines.learned.residual import ResidualLearner
from baselines.thesis import ThesisController
from formation_env.env import FormationParallelEnv
from formation_env.integrations.sb3 import SB3VecEnv
from formation_env.integrations.sb3_learner import make_learner_vec_env
from formation_env.sim.compiled import set_thread_limit
from formation_env.wrappers import SingleAgentEnv
from formation_env.wrappers.observation import ObservationHistory, encode_frames, observation_space

__all__ = ["EncodedRows", "TimedVecEnv", "make_normalizer", "make_rows_env", "make_vec_env", "probe_spaces"]


class FirstResetSeed(gymnasium.Wrapper):
    """Passes ``seed`` to the first ``reset()`` that has none; later resets continue the env's
    generator (each episode a new draw)."""

    def __init__(self, env: gymnasium.Env, seed: int) -> None:
        super().__init__(env)
        self._pending: int | None = int(seed)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        seed, self._pending = (self._pending if seed is None else seed), None
        return self.env.reset(seed=seed, options=options)


class EnvFactory:
    """Builds training env ``rank`` (picklable, for SB3's vector envs)."""

    def __init__(self, task: Any, seed: int, in_worker: bool, residual_scale: float | None = None) -> None:
        self.task, self.seed, self.in_worker = task, int(seed), in_worker
        self.residual_scale = residual_scale

    def __call__(self) -> gymnasium.Env:
        if self.in_worker:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            if not os.environ.get("FORMATION_ENV_THREADS"):
                set_thread_limit(1)
            torch.set_num_threads(1)
        env: gymnasium.Env = SingleAgentEnv(self.task)
        if self.residual_scale is not None:
            env = ResidualLearner(env, self.residual_scale)
        return Monitor(FirstResetSeed(env, self.seed), info_keywords=("is_success",))


class TimedVecEnv(VecEnvWrapper):
    """Adds up the wall time spent inside the wrapped vector env (``seconds``)."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.seconds = 0.0

    def _timed(self, call: Callable[..., Any], *args: Any) -> Any:
        start = time.perf_counter()
        try:
            return call(*args)
        finally:
            self.seconds += time.perf_counter() - start

    def reset(self):
        return self._timed(self.venv.reset)

    def step_async(self, actions) -> None:
        self._timed(self.venv.step_async, actions)

    def step_wait(self):
        return self._timed(self.venv.step_wait)


def make_vec_env(
    config: LearnerTrainConfig, task: Any, start_step: int = 0, avoid: Sequence[tuple[int, int]] = ()
) -> TimedVecEnv:
    """The learner backend's training env: ``config.n_envs`` envs of ``task``, env ``rank``
    seeded with ``training_seed(config.seed, rank, start_step, avoid)``; or, with
    ``config.num_worlds > 1``, one :class:`~formation_env.integrations.sb3_learner.LearnerSB3VecEnv`
    of that many worlds in this process (world m seeded as rank m would be, so the worlds draw
    the episodes of as many ranks; the incumbents of all worlds act in one batched call)."""
    if config.num_worlds > 1:
        seeds = [training_seed(config.seed, rank, start_step, avoid) for rank in range(config.num_worlds)]
        return TimedVecEnv(make_learner_vec_env(task, config.num_worlds, seeds))
    subproc = config.vec_env_kind == "subproc"
    residual = config.action_scale(task) if config.action.residual != "none" else None
    factories = [
        EnvFactory(task, training_seed(config.seed, rank, start_step, avoid), subproc, residual)
        for rank in range(config.n_envs)
    ]
    return TimedVecEnv(SubprocVecEnv(factories) if subproc else DummyVecEnv(factories))


class EncodedRows(VecEnvWrapper):
    """Encodes every row's scan (one frame) and scales actions from ``[-1, 1]`` to m/s
    (``scale`` m/s per unit, default the robot's ``max_speed``); idle rows stay zero.

    With a ``controller`` (a thesis controller with ``act_batch``) every row's command is the
    controller's on the row's current scan plus the scaled action (a residual policy); the
    controller's slots follow the rows' owners and the worlds' restarts; with a ``dead_zone``
    (m/s) the commands then pass :class:`~baselines.learned.dead_zone.OutputDeadZone`, whose
    ``dead_zone_memory`` follows each row's robot (a row's past is forgotten when its owner
    changes or its world restarts). :attr:`scans` holds
    the raw scans of the last returned observation, ``(M * K, rays)`` m, for a labeller.
    """

    def __init__(
        self,
        venv: SB3VecEnv,
        encoder: ObservationHistory,
        scale: float | None = None,
        controller: Any = None,
        dead_zone: float = 0.0,
        dead_zone_memory: int = 0,
        critic_state: bool = False,
    ) -> None:
        cfg = venv.vector.config
        self.encoder = encoder
        self.critic_state = bool(critic_state)
        self.dead_zone = OutputDeadZone(dead_zone, dead_zone_memory)
        #: Episodes each world has started, (M,): a row's robot is (row, episode, agent id).
        self.world_episodes = np.zeros(venv.num_worlds, np.int64)
        self.max_speed = float(cfg.robot.max_speed if scale is None else scale)
        self.controller = controller
        obs_space = _row_space(cfg, encoder, self.critic_state)
        super().__init__(
            venv, observation_space=obs_space, action_space=spaces.Box(-1.0, 1.0, (2,), np.float32)
        )
        self.scans = np.zeros((venv.num_envs, cfg.lidar.rays), np.float32)
        #: The critic's part of every row in the last returned observation, ``(M * K, 5 * K)``
        #: (``critic_state`` only; :mod:`baselines.learned.central_critic`).
        self.critic = np.zeros(
            (venv.num_envs, CRITIC_WIDTH * venv.num_slots if self.critic_state else 0), np.float32
        )

    def encode(self, obs: np.ndarray) -> np.ndarray:
        """(n, rays) scans -> (n, frame) rows; an all-zero (idle) row encodes to zeros."""
        return encode_frames(obs, self.encoder.encoding, self.encoder.objects, self.encoder.no_return)

    def world_critic_state(self) -> np.ndarray:
        """:func:`~baselines.learned.central_critic.critic_state` of every world as it stands,
        ``(M * K, 5 * K)`` float32, rows in the vector env's slot order."""
        vector, k = self.venv.vector, self.venv.num_slots
        out = []
        for w, env in enumerate(vector.worlds):
            slots = vector.slot_agents(w)
            present = np.array([name is not None for name in slots])
            positions, velocities, headings = np.zeros((k, 2)), np.zeros((k, 2)), np.zeros(k)
            world = env.world
            if world is not None and len(world):
                index = {name: i for i, name in enumerate(world.names)}
                rows = [index.get(name) if name is not None else None for name in slots]
                present &= np.array([r is not None for r in rows])
                taken = [i for i, r in enumerate(rows) if r is not None]
                at = [r for r in rows if r is not None]
                positions[taken] = np.asarray(world.positions())[at]
                velocities[taken] = np.asarray(world.velocities())[at]
                headings[taken] = np.asarray(world.headings())[at]
            out.append(critic_state(positions, velocities, headings, present))
        return np.concatenate(out).astype(np.float32)

    def rows(self, obs: np.ndarray) -> np.ndarray:
        """The training rows of ``(n, rays)`` scans: encoded, and with ``critic_state`` the
        critic's part (:attr:`critic`) appended."""
        encoded = self.encode(obs)
        return np.concatenate([encoded, self.critic], 1) if self.critic_state else encoded

    def commands_of(self, controller: Any) -> np.ndarray:
        """``controller.act_batch`` on every row's current scan, owner and world restart:
        (M * K, 2) float32 m/s (the residual's base, the DAgger labeller's labels)."""
        m, k = self.venv.num_worlds, self.venv.num_slots
        commands = controller.act_batch(
            self.scans.reshape(m, k, -1),
            self.venv.active.reshape(m, k),
            self.venv.agent_id.reshape(m, k),
            episode_start=self.venv.world_reset,
        )
        return commands.reshape(m * k, 2)

    def base_commands(self) -> np.ndarray:
        """The controller's commands on the current scans, (M * K, 2) m/s (zeros without one)."""
        if self.controller is None:
            return np.zeros((self.venv.num_envs, 2), np.float32)
        return self.commands_of(self.controller)

    def row_owners(self) -> list[tuple[int, int, int]]:
        """Each row's robot in the last returned observation: ``(row, world episode, n of
        nexus_n)``, the keys of the dead zone's memory."""
        episodes = np.repeat(self.world_episodes, self.venv.num_slots)
        return list(
            zip(range(self.venv.num_envs), episodes.tolist(), self.venv.agent_id.tolist(), strict=True)
        )

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.world_episodes += 1
        self.dead_zone.reset()
        self.scans = np.asarray(obs, np.float32).copy()
        if self.critic_state:
            self.critic = self.world_critic_state()
        return self.rows(obs)

    def step_async(self, actions: np.ndarray) -> None:
        commands = np.clip(np.asarray(actions, np.float32), -1.0, 1.0) * np.float32(self.max_speed)
        if self.controller is not None:
            commands = commands + self.base_commands()
        owners = self.row_owners() if self.dead_zone.memory else []  # memoryless: no owner needed
        self.venv.step_async(self.dead_zone(owners, commands.astype(np.float32)))

    def step_wait(self):
        before = self.critic
        obs, rewards, dones, infos = self.venv.step_wait()
        self.world_episodes += self.venv.world_reset
        self.scans = np.asarray(obs, np.float32).copy()
        if self.critic_state:
            self.critic = self.world_critic_state()
        for row, info in enumerate(infos):
            if "terminal_observation" in info:
                terminal = self.encode(info["terminal_observation"][None])[0]
                if self.critic_state:  # the world has moved on (or restarted): the state one step earlier
                    terminal = np.concatenate([terminal, before[row]])
                info["terminal_observation"] = terminal
        return self.rows(obs), rewards, dones, infos


def _row_space(scenario: Any, encoder: ObservationHistory, critic_state: bool = False) -> spaces.Box:
    lidar = scenario.lidar
    low, high = min(0.0, lidar.no_return), max(lidar.range_max, lidar.no_return)
    local = observation_space(lidar.rays, 1, False, low, high, encoder.encoding, encoder.objects)
    if not critic_state:
        return local
    extra = CRITIC_WIDTH * len(scenario.possible_agents())
    lo = np.concatenate([local.low, np.full(extra, -np.inf, np.float32)])
    hi = np.concatenate([local.high, np.full(extra, np.inf, np.float32)])
    return spaces.Box(lo, hi, (len(lo),), np.float32)


def actor_size(config: FormationTrainConfig, scenario: Any) -> int | None:
    """The actor's share of each training row with ``network.critic: state`` (the encoded
    frame's size), else None."""
    if config.network.critic != "state":
        return None
    return int(_row_space(scenario, row_encoder(scenario, config)).shape[0])


def make_rows_env(config: FormationTrainConfig, scenario: Any, start_step: int = 0) -> TimedVecEnv:
    """The masked backend's training env: ``config.num_worlds`` worlds of ``scenario``."""
    seed = training_seed(config.seed, 0, start_step) % 2**32
    venv = SB3VecEnv(scenario, num_worlds=config.num_worlds, seed=seed, num_threads=1)
    controller = thesis_controller(scenario) if config.action.residual == "thesis" else None
    encoded = EncodedRows(
        venv,
        row_encoder(scenario, config),
        config.action_scale(scenario),
        controller,
        config.action.dead_zone,
        config.action.dead_zone_memory,
        config.network.critic == "state",
    )
    return TimedVecEnv(encoded)


def thesis_controller(scenario: Any) -> Any:
    """The thesis controller (the ``thesis`` policy's defaults) for the robots of ``scenario``."""
    return ThesisController.from_env(FormationParallelEnv(scenario))


def probe_spaces(config: TrainConfig, target: Any) -> tuple[spaces.Box, spaces.Box]:
    """``(observation space, action space)`` of the training env, no world built."""
    actions = spaces.Box(-1.0, 1.0, (2,), np.float32)
    if isinstance(config, FormationTrainConfig):
        return _row_space(target, row_encoder(target, config), config.network.critic == "state"), actions
    return SingleAgentEnv(target).observation_space, actions


def make_normalizer(config: TrainConfig, venv: VecEnv) -> VecNormalize | None:
    """A new ``VecNormalize`` over ``venv`` as ``config.normalize`` asks, or None."""
    spec = config.normalize
    if not (spec.observations or spec.rewards):
        return None
    return VecNormalize(
        venv, norm_obs=spec.observations, norm_reward=spec.rewards, clip_obs=spec.clip_obs, gamma=config.gamma
    )
