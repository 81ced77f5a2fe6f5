"""The training envs: ``n_envs`` learner envs, seeded apart, timed, optionally normalised.

Stack, innermost first::

    SingleAgentEnv(task)            the learner's view; the incumbents' controller runs inside
    FirstResetSeed(seed_rank)       the first reset uses the rank's training seed
    Monitor(info_keywords=("is_success",))   episode return, length and success for SB3
    DummyVecEnv | SubprocVecEnv     in-process, or one worker process per env
    TimedVecEnv                     wall time spent in step_async + step_wait + reset, s
    VecNormalize (optional)         running observation / reward normalisation

Subprocess workers ignore SIGINT and SIGTERM (set inside the env factory, in the worker), so
Ctrl-C in a terminal, which signals the whole process group, reaches only the trainer, which
then writes a checkpoint and closes the workers itself; a worker whose trainer died ends when
its pipe closes. :class:`TimedVecEnv` sits directly on the vector env, so its clock measures
the simulation (and the process round trips), not the normalisation.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper, VecNormalize

from baselines.learned.config import TrainConfig, training_seed
from formation_env.config.learner import LearnerTaskConfig
from formation_env.integrations.sb3_learner import make_learner_vec_env
from formation_env.wrappers import SingleAgentEnv

__all__ = ["EnvFactory", "FirstResetSeed", "TimedVecEnv", "make_normalizer", "make_vec_env"]


class FirstResetSeed(gymnasium.Wrapper):
    """Passes ``seed`` to the first ``reset()`` that has none; later resets continue the env's
    generator (each episode a new draw)."""

    def __init__(self, env: gymnasium.Env, seed: int) -> None:
        super().__init__(env)
        self._pending: int | None = int(seed)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None:
            seed, self._pending = self._pending, None
        else:
            self._pending = None
        return self.env.reset(seed=seed, options=options)


class EnvFactory:
    """Builds training env ``rank`` (a picklable callable for SB3's vector envs).

    Args:
        task: the resolved learner task.
        seed: the rank's first episode seed (:func:`~baselines.learned.config.training_seed`).
        in_worker: the factory runs in a subprocess worker: ignore SIGINT and SIGTERM there.
    """

    def __init__(self, task: LearnerTaskConfig, seed: int, in_worker: bool) -> None:
        self.task, self.seed, self.in_worker = task, int(seed), in_worker

    def __call__(self) -> gymnasium.Env:
        if self.in_worker:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        env = FirstResetSeed(SingleAgentEnv(self.task), self.seed)
        return Monitor(env, info_keywords=("is_success",))


class TimedVecEnv(VecEnvWrapper):
    """Adds up the wall time spent inside the wrapped vector env (``seconds``)."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        #: Wall time in ``step_async``, ``step_wait`` and ``reset`` so far, s.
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
    config: TrainConfig, task: LearnerTaskConfig, start_step: int = 0, avoid: Sequence[tuple[int, int]] = ()
) -> TimedVecEnv:
    """``config.n_envs`` envs of ``task`` as a :class:`TimedVecEnv` (module docstring), env
    ``rank`` seeded with ``training_seed(config.seed, rank, start_step, avoid)``; with
    ``config.num_worlds > 1`` one :class:`LearnerSB3VecEnv` of that many worlds instead, world
    ``rank`` seeded the same way (the same episodes as that many ``SingleAgentEnv`` ranks)."""
    if config.num_worlds > 1:  # one process steps every world: LearnerSB3VecEnv
        seeds = [training_seed(config.seed, rank, start_step, avoid) for rank in range(config.num_worlds)]
        return TimedVecEnv(make_learner_vec_env(task, config.num_worlds, seeds))
    subproc = config.vec_env_kind == "subproc"
    factories = [
        EnvFactory(task, training_seed(config.seed, rank, start_step, avoid), in_worker=subproc)
        for rank in range(config.n_envs)
    ]
    venv: VecEnv = SubprocVecEnv(factories) if subproc else DummyVecEnv(factories)
    return TimedVecEnv(venv)


def make_normalizer(config: TrainConfig, venv: VecEnv) -> VecNormalize | None:
    """A new ``VecNormalize`` over ``venv`` as ``config.normalize`` asks, or None (neither
    observations nor rewards normalised)."""
    spec = config.normalize
    if not (spec.observations or spec.rewards):
        return None
    return VecNormalize(
        venv,
        norm_obs=spec.observations,
        norm_reward=spec.rewards,
        clip_obs=spec.clip_obs,
        gamma=config.gamma,
    )
