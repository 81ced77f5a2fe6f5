"""The stable-baselines3 backend: learner tasks (PPO, SAC) and task ``formation`` (MaskedPPO).

It builds the training env (:func:`baselines.learned.envs.make_vec_env` or
:func:`~baselines.learned.envs.make_rows_env`), an optional ``VecNormalize`` and the model
(:func:`baselines.learned.algorithms.build_model`), learns in chunks the pipeline asks for
(``learn(until)``: SB3's ``learn`` with ``reset_num_timesteps=False``, so a chunk ends at the
first rollout boundary at or past ``until``; :meth:`SB3Backend.rollout_size` says how long a
rollout is), saves and restores checkpoints (SB3's full
``model.zip``, ``vecnormalize.pkl``, SAC's ``replay_buffer.pkl``) and exports the inference
archive (:func:`baselines.learned.model_io.save_model`, plus SB3's ``vecnormalize.pkl``).

Schedules run over the whole run: the progress SB3 feeds a schedule is ``1 - step /
planned`` of the run, not of the current chunk, where ``planned`` is ``total_timesteps``
rounded up to whole rollouts (:func:`baselines.learned.budget.planned_steps`), so the last
rollout is not trained at a learning rate of 0.

A stop (SIGINT / SIGTERM) ends ``learn`` at the next step, in the middle of a rollout that
PPO never trains on; the step count goes back to the end of the last trained rollout, so the
checkpoint says what was learned and a resumed run stays on whole rollouts of its budget.

A run may start otherwise than from a fresh network (:mod:`baselines.learned.imitation`):
``init_from`` loads a trained actor and its normaliser; ``imitation`` runs DAgger rounds before
PPO (``learn`` runs whole rounds while the step count is inside the imitation budget), labelled
by the thesis controller on every row (task ``formation``) or by each env's teacher (a learner
task: the controller on the learner's scan, or the privileged slot teacher of a join); ``critic_warmup`` trains only the
critic for that many PPO steps after the imitation phase; ``action.residual`` zeroes the
output layer, so the untrained policy adds nothing to the controller.
"""

from __future__ import annotations

import contextlib
import math
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.type_aliases import TrainFrequencyUnit
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from baselines.learned.algorithms import ALGORITHMS, build_model
from baselines.learned.budget import Rollout, planned_steps
from baselines.learned.central_critic import CentralCriticPolicy, actor_only_model
from baselines.learned.checkpoints import CheckpointLoadError
from baselines.learned.envs import (
    actor_size,
    make_normalizer,
    make_rows_env,
    make_vec_env,
    probe_spaces,
    thesis_controller,
)
from baselines.learned.imitation import (
    Dagger,
    EnvLabeller,
    RowsLabeller,
    freeze_actor,
    gradient_labeller,
    warm_start,
)
from baselines.learned.model_io import save_model
from baselines.learned.signals import StopFlag
from formation_env.experiments.learner_eval import TEACHER_DRIVERS
from formation_env.util.atomic import atomic_path

__all__ = ["SB3Backend"]

#: Replay buffer of the throwaway SAC model of :meth:`SB3Backend.problems`.
_PROBE_BUFFER = 1000


class _SpacesEnv(gymnasium.Env):
    """Spaces only, never stepped: what the model probe is built on."""

    def __init__(self, observation_space: Any, action_space: Any) -> None:
        self.observation_space, self.action_space = observation_space, action_space


class _Timing(BaseCallback):
    """Splits ``learn`` into rollouts (``policy`` = rollout minus env time) and updates."""

    def __init__(self, backend: SB3Backend) -> None:
        super().__init__()
        self.backend, self._mark, self._env = backend, time.perf_counter(), backend.venv.seconds

    def _charge(self, part: str) -> None:
        now, env = time.perf_counter(), self.backend.venv.seconds
        extra = (now - self._mark) - (env - self._env if part == "policy" else 0.0)
        self.backend.split[part] += extra
        self._mark, self._env = now, env

    def _on_rollout_start(self) -> None:
        self._charge("update")

    def _on_rollout_end(self) -> None:
        self._charge("policy")
        self.backend.trained = int(self.model.num_timesteps)  # PPO trains on this rollout next

    def _on_training_end(self) -> None:
        self._charge("update")

    def _on_step(self) -> bool:
        return True


class _StopOnFlag(BaseCallback):
    """Ends ``learn`` at the first step after ``flag`` is set."""

    def __init__(self, flag: StopFlag) -> None:
        super().__init__()
        self.flag = flag

    def _on_step(self) -> bool:
        return not self.flag.is_set()


class _RunProgress:
    """SB3's progress update with the run's budget instead of the current ``learn`` chunk's."""

    def __init__(self, model: Any, total: int) -> None:
        self.model, self.total = model, float(total)

    def __call__(self, step: int, _chunk_total: int) -> None:
        self.model._current_progress_remaining = max(0.0, 1.0 - float(step) / self.total)


@contextlib.contextmanager
def _saveable(model: Any) -> Iterator[None]:
    """Without the per-run progress hook while SB3 pickles the model."""
    hook = model.__dict__.pop("_update_current_progress_remaining", None)
    try:
        yield
    finally:
        if hook is not None:
            model._update_current_progress_remaining = hook


class SB3Backend:
    """Backend ``sb3`` of :func:`baselines.learned.pipeline.run_training` (module docstring)."""

    name = "sb3"
    kinds = ("learner", "formation")

    def __init__(self, progress: bool = False) -> None:
        self.progress = progress
        self.model: Any = None
        self.normalizer: VecNormalize | None = None
        self.trained = 0  #: steps at the end of the last rollout PPO trained on
        self.split = {"env": 0.0, "policy": 0.0, "update": 0.0}

    # ------------------------------------------------------------------ preflight
    def problems(self, config: Any, target: Any) -> list[tuple[str, str]]:
        """What SB3 would refuse, found on a throwaway model on the env's spaces (no world built),
        and a privileged teacher asked for a task of the other kind."""
        spec = getattr(config, "imitation", None)
        wanted = TEACHER_DRIVERS.get(spec.teacher, (None, None))[1] if spec is not None else None
        if wanted is not None and config.kind == "learner" and target.kind != wanted:
            return [
                (
                    "imitation.teacher",
                    f"{spec.teacher} teaches a {wanted}; task {target.name!r} is kind {target.kind!r}",
                )
            ]
        hyperparameters = dict(config.hyperparameters)
        size = hyperparameters.get("buffer_size")
        if isinstance(size, int) and not isinstance(size, bool) and size > _PROBE_BUFFER:
            hyperparameters["buffer_size"] = _PROBE_BUFFER
        env = DummyVecEnv([lambda: _SpacesEnv(*probe_spaces(config, target))])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                build_model(
                    config.algorithm,
                    env,
                    hyperparameters,
                    config.network,
                    getattr(config, "observation", None),
                    self._actor_size(config, target),
                )
        except (TypeError, ValueError, AssertionError) as exc:
            return [("hyperparameters", " ".join(str(exc).split()) or type(exc).__name__)]
        return []

    # ------------------------------------------------------------------ life cycle
    def start(self, config: Any, target: Any, checkpoint: Any, seed: int) -> None:
        """Build the envs and a new model, or the checkpoint's (raises ValueError if it does not load)."""
        self.config = config
        set_random_seed(seed)
        torch.set_num_threads(config.torch_threads)
        start = checkpoint.step if checkpoint is not None else 0
        if config.kind == "formation":
            self.venv = make_rows_env(config, target, start)
        else:
            ev = config.evaluation
            self.venv = make_vec_env(config, target, start, (ev.validation_seeds, ev.test_seeds))
        try:
            if checkpoint is None:
                self.normalizer = make_normalizer(config, self.venv)
                self.model = build_model(
                    config.algorithm,
                    self.normalizer or self.venv,
                    config.hyperparameters,
                    config.network,
                    getattr(config, "observation", None),
                    self._actor_size(config, target),
                )
                self._initialise(config)
            else:
                self._restore(checkpoint.path)
            self._start_imitation(config, target, checkpoint, seed)
        except BaseException:
            self.venv.close()
            raise
        self.model.action_space.seed(seed)
        size = self.rollout_size()
        planned = planned_steps(self.step, config.total_timesteps, size[0] if size else None)
        self._progress = _RunProgress(self.model, max(planned, 1))
        self.model._update_current_progress_remaining = self._progress

    @staticmethod
    def _actor_size(config: Any, target: Any) -> int | None:
        """The actor's share of each row with a state critic (``network.critic: state``)."""
        return actor_size(config, target) if config.kind == "formation" else None

    def _initialise(self, config: Any) -> None:
        """A new model's start: a warm start, or a residual's zero output layer."""
        init_from = getattr(config, "init_from", None)
        if init_from is not None:
            warm_start(self.model, self.normalizer, init_from)
        action = getattr(config, "action", None)
        if action is not None and action.residual != "none":
            policy = self.model.policy
            head = policy.action_net if hasattr(policy, "action_net") else policy.actor.mu  # PPO | SAC
            with torch.no_grad():
                head.weight.zero_()
                head.bias.zero_()

    def _start_imitation(self, config: Any, target: Any, checkpoint: Any, seed: int) -> None:
        spec = getattr(config, "imitation", None)
        self.dagger: Dagger | None = None
        self.imitation_steps = 0 if spec is None else spec.timesteps
        if spec is None:
            return
        done = int(checkpoint.state.get("imitation_rounds", 0)) if checkpoint is not None else 0
        if config.kind == "formation" and spec.teacher == "gradient":
            labeller: Any = gradient_labeller(self.venv.venv, config, target)
        elif config.kind == "formation":
            labeller = RowsLabeller(self.venv.venv, thesis_controller(target), config.action_scale(target))
        else:
            labeller = EnvLabeller(self.venv.venv, spec.teacher, spec.gain, spec.speed)
        self.dagger = Dagger(self.model, self.normalizer or self.venv, labeller, spec, seed, done)

    def _restore(self, folder: Path) -> None:
        pkl = folder / "vecnormalize.pkl"
        try:
            if pkl.is_file():
                self.normalizer = VecNormalize.load(str(pkl), self.venv)
                self.normalizer.training, self.normalizer.norm_reward = True, self.config.normalize.rewards
            cls = ALGORITHMS[self.config.algorithm].load()
            device = str(self.config.hyperparameters.get("device", "auto"))
            self.model = cls.load(folder / "model.zip", env=self.normalizer or self.venv, device=device)
            if isinstance(self.model, OffPolicyAlgorithm) and (folder / "replay_buffer.pkl").is_file():
                self.model.load_replay_buffer(folder / "replay_buffer.pkl")
        except Exception as exc:
            raise CheckpointLoadError(
                f"checkpoint {folder} does not load as a {self.config.algorithm} model: {exc}"
            ) from None

    @property
    def step(self) -> int:
        """Steps trained (rows for task ``formation``)."""
        return int(self.model.num_timesteps)

    def rollout_size(self) -> Rollout:
        """Steps one rollout adds (PPO: ``n_steps * n_envs``; SAC: ``train_freq * n_envs``),
        with how they are made up; None for SAC counting its train frequency in episodes, and
        for a run whose whole budget is DAgger (no rollout is trained: its rounds count rows)."""
        if getattr(self, "imitation_steps", 0) >= self.config.total_timesteps:
            return None
        model, rows = self.model, "rows" if self.config.kind == "formation" else "envs"
        if isinstance(model, OnPolicyAlgorithm):
            return model.n_steps * model.n_envs, f"n_steps {model.n_steps} x {model.n_envs} {rows}"
        freq = getattr(model, "train_freq", None)
        if freq is not None and freq.unit == TrainFrequencyUnit.STEP:
            return freq.frequency * model.n_envs, f"train_freq {freq.frequency} x {model.n_envs} {rows}"
        return None

    def attach(self, out: Path) -> None:
        """Log to ``out/tensorboard`` (called once ``out`` may be written)."""
        self.model.set_logger(configure(str(out / "tensorboard"), ["tensorboard"]))

    def learn(self, until: int, flag: StopFlag) -> None:
        """Train to ``until`` steps (the rollout boundary at or past it), or until ``flag``:
        whole DAgger rounds inside the imitation budget, PPO with a frozen actor inside the
        critic warm-up, else PPO (module docstring)."""
        if until <= self.step:
            return
        if self.dagger is not None and not self.dagger.done:
            start, env_before = time.perf_counter(), self.venv.seconds
            while not self.dagger.done and self.step < until and not flag.is_set():
                self.dagger.run_round()
            # the rounds' own env steps are the env's share, the rest (labels, policy, fit) update's
            self.split["update"] += time.perf_counter() - start - (self.venv.seconds - env_before)
            self.split["env"] = self.venv.seconds
            return
        warmup_end = self.imitation_steps + int(getattr(self.config, "critic_warmup", 0))
        if self.step < warmup_end:
            with freeze_actor(self.model.policy):
                self._learn(min(until, warmup_end), flag)
            return
        self._learn(until, flag)

    def _learn(self, until: int, flag: StopFlag) -> None:
        self.trained = self.step
        self.model.learn(
            total_timesteps=until - self.step,
            callback=CallbackList([_Timing(self), _StopOnFlag(flag)]),
            reset_num_timesteps=False,
            progress_bar=self.progress,
        )
        self.split["env"] = self.venv.seconds
        if flag.is_set() and isinstance(self.model, OnPolicyAlgorithm):
            self.model.num_timesteps = min(self.step, self.trained)

    def rollout(self) -> dict[str, float]:
        """SB3's means over its last training episodes (nan before the first)."""
        episodes = list(self.model.ep_info_buffer or [])
        successes = list(getattr(self.model, "ep_success_buffer", None) or [])
        return {
            "return_mean": float(np.mean([e["r"] for e in episodes])) if episodes else math.nan,
            "success_rate": float(np.mean(successes)) if successes else math.nan,
        }

    def record(self, prefix: str, figures: dict[str, Any]) -> None:
        """Numbers of ``figures`` to tensorboard under ``prefix/``, dumped at the current step."""
        for key, value in figures.items():
            if isinstance(value, (int, float)) and key != "timesteps":
                self.model.logger.record(f"{prefix}/{key}", float(value))
        self.model.logger.dump(self.step)

    def predict(self, observations: np.ndarray) -> np.ndarray:
        """Deterministic normalised actions of ``(B, size)`` observations (the actor's numbers
        only, with a state critic: the critic's part is padded with zeros, which the actor
        never reads)."""
        observations = np.asarray(observations, np.float32)
        width = int(self.model.observation_space.shape[0])
        if observations.ndim == 2 and observations.shape[1] < width:
            pad = np.zeros((len(observations), width - observations.shape[1]), np.float32)
            observations = np.concatenate([observations, pad], 1)
        obs = observations if self.normalizer is None else self.normalizer.normalize_obs(observations)
        actions, _ = self.model.predict(obs, deterministic=True)
        return np.clip(np.asarray(actions, np.float32).reshape(-1, 2), -1.0, 1.0)

    def save(self, folder: Path) -> None:
        """The checkpoint's backend files."""
        with _saveable(self.model):
            self.model.save(folder / "model.zip")
        if self.normalizer is not None:
            self.normalizer.save(str(folder / "vecnormalize.pkl"))
        if isinstance(self.model, OffPolicyAlgorithm):
            self.model.save_replay_buffer(folder / "replay_buffer.pkl")

    def counters(self) -> dict[str, Any]:
        """DAgger rounds done, their last loss and budget (a run with ``imitation``), else nothing beyond
        SB3's own step count."""
        dagger = getattr(self, "dagger", None)
        return (
            {}
            if dagger is None
            else {
                "imitation_rounds": dagger.round,
                "imitation_mse": dagger.losses[-1:],
                "imitation_steps": self.imitation_steps,
            }
        )

    def export(self, path: Path, manifest: dict[str, Any]) -> None:
        """``model.zip`` (the inference archive) and SB3's ``vecnormalize.pkl`` beside it."""
        model, normalizer = self.model, self.normalizer
        if isinstance(model.policy, CentralCriticPolicy):  # the actor alone, on its own observation
            config = self.config
            with warnings.catch_warnings():  # the throwaway model's rollout size is never used
                warnings.simplefilter("ignore")
                model, normalizer = self._actor_only(model, normalizer, config)
        with _saveable(model):
            save_model(model, path, manifest, normalizer)
        if self.normalizer is not None:
            with atomic_path(path.parent / "vecnormalize.pkl", suffix=".pkl") as tmp:
                self.normalizer.save(str(tmp))

    @staticmethod
    def _actor_only(model: Any, normalizer: Any, config: Any) -> tuple[Any, Any]:
        """:func:`~baselines.learned.central_critic.actor_only_model` of a state-critic model."""
        return actor_only_model(
            model,
            normalizer,
            lambda space: build_model(
                config.algorithm,
                DummyVecEnv([lambda: _SpacesEnv(space, model.action_space)]),
                config.hyperparameters,
                config.network.model_copy(update={"critic": "local"}),
                config.observation,
            ),
        )

    def close(self) -> None:
        if getattr(self, "venv", None) is not None:
            self.venv.close()
