"""Training a learner policy: :func:`train` (``python train.py`` is its command line).

``train(config, out)`` trains the train config's algorithm on its task and writes the run
into ``out``:

==========================  ====================================================================
``config.yaml``             the resolved train config with the resolved task inline (written at
                            the start and again at the end): ``train.py --config`` on it trains
                            the same run again
``tensorboard/``            SB3's scalars, ``eval/*`` (validation), ``baseline_thesis/*`` and,
                            for leave tasks, ``baseline_scripted_exit/*`` (the same seeds)
``checkpoints/step_<N>/``   every ``checkpoint.every`` steps, the newest ``checkpoint.keep``
                            (:mod:`baselines.learned.checkpoints`)
``learning_curve.csv``      one row per validation evaluation (:mod:`baselines.learned.curve`),
                            rewritten atomically after each
``model.zip``               the inference archive (:func:`baselines.learned.model_io.save_model`:
                            SB3's zip, the manifest, the observation statistics)
``vecnormalize.pkl``        SB3's ``VecNormalize`` pickle (with normalisation), for SB3 users
``learning_curve.png``      success rate and peak displacement vs timesteps, with the
                            comparison controllers' levels
``eval.json``               the final evaluation on the **test** seeds (learned, thesis,
                            scripted-exit for leave tasks: summaries and per-episode rows),
                            the time split (:mod:`baselines.learned.timing`), samples/s,
                            timesteps, wall time, the command line; written last
                            (:mod:`baselines.learned.outputs`)
==========================  ====================================================================

Order of work: everything is validated first (:func:`baselines.learned.preflight.prepare`:
``out``, the config, the task, the hyperparameters by building the model on a throwaway env),
and only then is ``out`` created (or, with ``force``, the old run deleted), so a bad request
leaves no directory behind. Then the comparison controllers are evaluated once on the
validation seeds, the untrained policy once (row 0), and ``learn`` runs with evaluation and
checkpoint callbacks; after it a final validation row (unless one was just taken), a final
checkpoint and the final files.

``resume=True`` continues from the newest checkpoint (``reset_num_timesteps=False``: the step
count, the optimiser, the ``VecNormalize`` statistics, SAC's replay buffer and the learning
curve up to the checkpoint's step come back; tensorboard continues in the same folder). The
config must be the run's own, except ``total_timesteps``; ``config=None`` takes the run's.

SIGINT / SIGTERM (:mod:`baselines.learned.signals`): ``learn`` stops at the next step, a
checkpoint is written and :class:`TrainingInterrupted` raised (``exit_status`` 130 / 143).
A signal after the last step lets the run finish (a second one stops it at once).

Seeds: the global generators (``random``, NumPy, torch) get ``seed`` (a resumed session a
number derived from ``seed`` and its start step), the training envs their own episode seeds
(:func:`baselines.learned.config.training_seed`), disjoint from the evaluation seeds.
"""

from __future__ import annotations

import math
import shlex
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecNormalize

from baselines.learned.algorithms import build_model
from baselines.learned.callbacks import EveryNSteps, StopOnFlag, TimingCallback
from baselines.learned.checkpoints import Checkpoint, load_checkpoint, write_checkpoint
from baselines.learned.config import TrainConfig
from baselines.learned.curve import curve_row, write_curve
from baselines.learned.envs import TimedVecEnv, make_normalizer, make_vec_env
from baselines.learned.evaluation import (
    LEARNED,
    TENSORBOARD_PREFIXES,
    ModelDriver,
    comparison_drivers,
    evaluate_drivers,
)
from baselines.learned.outputs import (
    eval_report,
    manifest_of,
    write_config,
    write_eval_json,
    write_final_files,
)
from baselines.learned.preflight import prepare
from baselines.learned.rundir import remove_run
from baselines.learned.signals import StopFlag, stop_on_signals
from baselines.learned.timing import TimeSplit
from formation_env.config.learner import LearnerTaskConfig
from formation_env.util.atomic import make_directories
from formation_env.wrappers import SingleAgentEnv

__all__ = ["TrainResult", "TrainingInterrupted", "train"]

#: Summary figures logged to tensorboard and printed, by their key in ``summarize``'s dict.
_LOGGED = (
    "success_rate",
    "time_to_success_median",
    "peak_displacement_mean",
    "peak_edge_error_mean",
    "collision_rate",
    "return_mean",
)


class TrainingInterrupted(Exception):
    """A signal stopped the run; a checkpoint was written.

    Attributes:
        signal_name: ``SIGINT`` or ``SIGTERM``.
        exit_status: 130 or 143.
        checkpoint: the checkpoint written on the way out.
        out: the run directory.
    """

    def __init__(self, signal_name: str, exit_status: int, checkpoint: Checkpoint, out: Path) -> None:
        self.signal_name, self.exit_status = signal_name, exit_status
        self.checkpoint, self.out = checkpoint, out
        super().__init__(
            f"{signal_name}: stopped at step {checkpoint.step}; checkpoint {checkpoint.path}; "
            f"resume with: python train.py --out {shlex.quote(str(out))} --resume"
        )


@dataclass(frozen=True)
class TrainResult:
    """What a finished run reports (``eval.json`` has the rest).

    Attributes:
        out: the run directory.
        timesteps: env steps trained in total.
        time_split: seconds per part, all sessions (:class:`~baselines.learned.timing.TimeSplit`).
        test: ``{driver: summary}`` on the test seeds.
    """

    out: Path
    timesteps: int
    time_split: TimeSplit
    test: dict[str, dict[str, Any]]

    @property
    def samples_per_second(self) -> float:
        """Env steps trained per second of wall time."""
        return self.timesteps / self.time_split.wall if self.time_split.wall > 0 else math.nan

    def summary_line(self) -> str:
        """One line: steps, wall time, samples/s, the time split, test success of each driver."""
        success = ", ".join(f"{name} {s['success_rate']:.2f}" for name, s in self.test.items())
        return (
            f"trained {self.timesteps} steps in {self.time_split.wall:.1f} s "
            f"({self.samples_per_second:.0f} samples/s; {self.time_split.summary()}); "
            f"test success: {success}; wrote {self.out}"
        )


def _rollout_figures(model: BaseAlgorithm) -> dict[str, float]:
    """SB3's rollout means over its last episodes (nan before the first)."""
    episodes = list(model.ep_info_buffer or [])
    successes = list(model.ep_success_buffer or [])
    return {
        "return_mean": float(np.mean([e["r"] for e in episodes])) if episodes else math.nan,
        "success_rate": float(np.mean(successes)) if successes else math.nan,
    }


def _log_summary(model: BaseAlgorithm, prefix: str, summary: Mapping[str, Any]) -> None:
    for key in _LOGGED:
        model.logger.record(f"{prefix}/{key}", float(summary[key]))


def _describe(name: str, summary: Mapping[str, Any]) -> str:
    return (
        f"{name} success {summary['success_rate']:.2f}, peak displacement "
        f"{summary['peak_displacement_mean']:.3f} m, return {summary['return_mean']:.1f}"
    )


class _Session:
    """One call of :func:`train`: the model, its envs, its clocks and the writers."""

    def __init__(
        self,
        config: TrainConfig,
        task: LearnerTaskConfig,
        out: Path,
        checkpoint: Checkpoint | None,
        echo: Callable[[str], None],
        started: float,
    ) -> None:
        self.config, self.task, self.out, self.echo = config, task, out, echo
        self.started = started
        self.split = TimeSplit()
        state = checkpoint.state if checkpoint is not None else {}
        self.previous = TimeSplit.from_dict(state.get("time_split", {}))
        self.sessions = int(state.get("sessions", 0)) + 1
        self.start_step = checkpoint.step if checkpoint is not None else 0
        self.last_checkpoint = checkpoint.step if checkpoint is not None else None
        ev = config.evaluation
        seed = config.seed if checkpoint is None else _session_seed(config.seed, self.start_step)
        set_random_seed(seed)
        torch.set_num_threads(config.torch_threads)
        self.venv: TimedVecEnv = make_vec_env(
            config, task, self.start_step, (ev.validation_seeds, ev.test_seeds)
        )
        self.eval_env = SingleAgentEnv(task)
        try:
            self._build(checkpoint, seed)
        except BaseException:
            self.close()
            raise
        self.learned = ModelDriver(self.model, self.normalizer)
        self.baselines: dict[str, dict[str, Any]] = {}

    def _build(self, checkpoint: Checkpoint | None, seed: int) -> None:
        """A new model, or the checkpoint's, with its tensorboard logger."""
        config, out = self.config, self.out
        self.model: BaseAlgorithm
        self.normalizer: VecNormalize | None
        if checkpoint is None:
            self.normalizer = make_normalizer(config, self.venv)
            net = config.network
            self.model = build_model(
                config.algorithm,
                self.normalizer if self.normalizer is not None else self.venv,
                config.hyperparameters,
                net.net_arch,
                net.activation,
                net.log_std_init,
            )
            self.curve: list[dict[str, float]] = []
        else:
            device = str(config.hyperparameters.get("device", "auto"))
            self.model, self.normalizer, self.curve = load_checkpoint(
                checkpoint, config.algorithm, self.venv, config.normalize.rewards, device
            )
        self.model.action_space.seed(seed)
        self.model.set_logger(configure(str(out / "tensorboard"), ["tensorboard"]))

    # ------------------------------------------------------------------ clocks
    def total_split(self) -> TimeSplit:
        """The run's split so far (previous sessions plus this one up to now)."""
        now = TimeSplit(**{**self.split.__dict__, "env": self.venv.seconds})
        now.wall = time.perf_counter() - self.started
        return self.previous.plus(now)

    # ------------------------------------------------------------------ work
    def evaluate_baselines(self) -> None:
        """The comparison controllers on the validation seeds, once."""
        with self.split.measure("evaluation"):
            drivers = comparison_drivers(self.task)
            results = evaluate_drivers(self.eval_env, drivers, self.config.evaluation.validation_seeds)
            self.baselines = {name: summary for name, (_, summary) in results.items()}
        for name, summary in self.baselines.items():
            self.echo(f"validation baseline: {_describe(name, summary)}")

    def validate(self) -> None:
        """One learning-curve row on the validation seeds, logged and written."""
        with self.split.measure("evaluation"):
            seeds = self.config.evaluation.validation_seeds
            _, summary = evaluate_drivers(self.eval_env, {LEARNED: self.learned}, seeds)[LEARNED]
            step = int(self.model.num_timesteps)
            row = curve_row(step, self.total_split().wall, summary, _rollout_figures(self.model))
            self.curve.append(row)
            _log_summary(self.model, TENSORBOARD_PREFIXES[LEARNED], summary)
            for name, base in self.baselines.items():
                _log_summary(self.model, TENSORBOARD_PREFIXES[name], base)
            self.model.logger.dump(step)
            write_curve(self.out / "learning_curve.csv", self.curve)
        self.echo(f"step {step}: {_describe(LEARNED, summary)}")

    def checkpoint(self) -> Checkpoint:
        """A checkpoint at the current step."""
        with self.split.measure("checkpoint"):
            state = {
                "sessions": self.sessions,
                "time_split": self.total_split().to_dict(),
                "seed": self.config.seed,
            }
            written = write_checkpoint(
                self.out, self.model, self.normalizer, self.curve, state, self.config.checkpoint.keep
            )
        self.last_checkpoint = written.step
        return written

    def learn(self, flag: StopFlag, progress: bool) -> None:
        """``model.learn`` up to ``total_timesteps`` with the callbacks."""
        cfg = self.config
        if cfg.total_timesteps <= self.start_step:  # stopped at the last step: only finish
            return
        callbacks = CallbackList(
            [
                TimingCallback(self.split, self.venv),
                StopOnFlag(flag),
                EveryNSteps(cfg.evaluation.every, self.validate, self.start_step, flag),
                EveryNSteps(cfg.checkpoint.every, self.checkpoint, self.start_step, flag),
            ]
        )
        self.model.learn(
            total_timesteps=cfg.total_timesteps - self.start_step,
            callback=callbacks,
            reset_num_timesteps=self.start_step == 0,
            progress_bar=progress,
        )

    def finish(self, command: str) -> TrainResult:
        """The final validation row, checkpoint, test evaluation and files."""
        step = int(self.model.num_timesteps)
        if not self.curve or self.curve[-1]["timesteps"] != step:
            self.validate()
        if self.last_checkpoint != step:
            self.checkpoint()
        with self.split.measure("evaluation"):
            drivers = {LEARNED: self.learned, **comparison_drivers(self.task)}
            test = evaluate_drivers(self.eval_env, drivers, self.config.evaluation.test_seeds)
        with self.split.measure("checkpoint"):
            self._write_outputs(test, command, step)
        return TrainResult(self.out, step, self.total_split(), {n: s for n, (_, s) in test.items()})

    def _write_outputs(self, test: dict, command: str, step: int) -> None:
        cfg, task = self.config, self.task
        write_final_files(
            self.out,
            model=self.model,
            normalizer=self.normalizer,
            manifest=manifest_of(cfg, task, self.eval_env, step),
            config=cfg,
            curve=self.curve,
            baselines=self.baselines,
            title=f"{cfg.name}: {cfg.algorithm.upper()} on task {task.name} (validation seeds)",
        )
        report = eval_report(
            cfg,
            task,
            timesteps=step,
            split=self.total_split(),
            sessions=self.sessions,
            command=command,
            test=test,
            baselines=self.baselines,
        )
        write_eval_json(self.out, report)

    def close(self) -> None:
        """Close the training envs (and their workers) and the evaluation env."""
        self.venv.close()
        self.eval_env.close()


def _session_seed(seed: int, start_step: int) -> int:
    """Seed of the global generators for a session resumed at ``start_step``."""
    return int(np.random.SeedSequence([seed, start_step]).generate_state(1)[0])


def train(
    config: str | Path | dict | TrainConfig | None,
    out: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    progress: bool | None = None,
    command: str | None = None,
    echo: Callable[[str], None] | None = print,
) -> TrainResult:
    """Train a learner policy and write the run into ``out`` (module docstring).

    Args:
        config: a train config (path, shipped name, dict or :class:`TrainConfig`); ``None``
            with ``resume``: the run's own ``out/config.yaml``.
        out: the run directory.
        resume: continue the run in ``out`` from its newest checkpoint.
        force: replace the run in ``out``.
        progress: SB3's progress bar; None: only when stderr is a terminal.
        command: the command line recorded in ``eval.json`` (default: ``sys.argv``).
        echo: where progress lines go (one per evaluation), None for nowhere.

    Raises:
        ConfigError: a bad train config, task or hyperparameters (before ``out`` is touched).
        RunDirError: ``out`` cannot be used as asked (before it is touched).
        WriteError: ``out`` cannot be created.
        TrainingInterrupted: SIGINT / SIGTERM; a checkpoint was written.
    """
    started = time.perf_counter()
    out = Path(out)
    config, task, checkpoint = prepare(config, out, resume=resume, force=force)
    if force:
        remove_run(out)
    make_directories(out)
    write_config(out, config)
    progress = sys.stderr.isatty() if progress is None else progress
    session = _Session(config, task, out, checkpoint, echo or (lambda line: None), started)
    flag = StopFlag()
    try:
        with stop_on_signals(flag):
            session.evaluate_baselines()
            if checkpoint is None:
                session.validate()
            session.learn(flag, progress)
            if flag.is_set() and session.model.num_timesteps < config.total_timesteps:
                written = session.checkpoint()
                raise TrainingInterrupted(flag.name, flag.exit_status, written, out)
            return session.finish(command if command is not None else shlex.join(sys.argv))
    finally:
        session.close()
