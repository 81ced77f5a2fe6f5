"""One training pipeline for every backend: :func:`run_training`.

``run_training(config, out, backend)`` owns everything but the learning itself: the run
folder (:mod:`baselines.learned.rundir`), the preflight, seeding, SIGINT/SIGTERM, the
evaluation and checkpoint cadence, the learning curve, the exported model and ``eval.json``.
A backend (:class:`Backend`: :class:`~baselines.learned.sb3_backend.SB3Backend`,
:class:`~baselines.learned.rllib_backend.RLlibBackend`) only checks, builds, learns, saves,
restores, predicts and exports.

Order of work:

1. **Preflight** (:func:`prepare`), nothing built or written: ``--out`` (another run there, a
   file, a non-run folder, ``--resume`` without a checkpoint), the config (every schema
   problem), its task or scenario, the backend's own problems (every one:
   hyperparameters on a probe model built on the env's spaces, a setting the backend cannot
   map), with ``--resume`` that the config is the run's own but for ``total_timesteps`` (and
   ``evaluation.test_seeds``, which only the final report uses) and
   that there is something left to do (steps to train, or a run whose budget is reached but
   whose end was never written). Problems raise :class:`~formation_env.config.ConfigError`
   (one line per problem) or :class:`~baselines.learned.rundir.RunDirError`.
2. ``backend.start``: envs and model, or the checkpoint's; a checkpoint that does not load
   raises :class:`~baselines.learned.checkpoints.CheckpointLoadError` and the run folder is left as it was.
3. Only then is ``out`` written: with ``force`` the old run deleted (only a folder that holds a
   run), ``config.yaml``; the comparison controllers judged once, the untrained policy once
   (curve row 0), then ``learn`` in chunks up to the next evaluation, checkpoint or the
   budget. A chunk ends at the backend's first rollout boundary at or past its target, so a run
   trains ``total_timesteps`` rounded up to whole rollouts (SB3: ``n_steps * n_envs``; RLlib:
   one iteration), and says so before it starts (:mod:`baselines.learned.budget`); a resumed
   session says ``resuming from step N (of M)``.
4. The end: a final curve row and checkpoint (unless just taken), ``model.zip`` (the
   inference archive, the same manifest for every backend), the test evaluation,
   ``learning_curve.csv``/``.png``, and ``eval.json`` last, so its presence marks a complete run.

SIGINT / SIGTERM (:mod:`baselines.learned.signals`): learning stops at the next step, a
checkpoint is written and :class:`TrainingInterrupted` raised (``exit_status`` 130 / 143).
``resume=True`` continues from the newest checkpoint (step count, optimiser, normaliser,
curve up to its step, the comparison controllers' validation figures); ``config=None`` takes
the run's own ``config.yaml``. A checkpoint at or past ``total_timesteps`` whose run has no
``eval.json`` of that step (stopped while finishing) is finished without training and
without evaluating what the curve holds already.

Seeds: the global generators get ``seed`` (a resumed session a number derived from ``seed``
and its start step), the training envs their own episode seeds
(:func:`baselines.learned.config.training_seed`).
"""

from __future__ import annotations

import json
import math
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from baselines.learned.algorithms import ALGORITHMS
from baselines.learned.budget import Rollout, budget_lines
from baselines.learned.checkpoints import Checkpoint, write_checkpoint
from baselines.learned.config import (
    FormationTrainConfig,
    TrainConfig,
    config_yaml,
    load_train_config,
    resolve,
)
from baselines.learned.curve import read_curve, write_curve
from baselines.learned.evaluation import LEARNED, evaluator, json_ready
from baselines.learned.rundir import RunDirError, check_out, remove_run
from baselines.learned.signals import StopFlag, stop_on_signals
from baselines.learned.timing import TimeSplit
from formation_env.config import ConfigError
from formation_env.util.atomic import make_directories, write_text_atomic
from formation_env.wrappers import SingleAgentEnv
from formation_env.wrappers.observation import frame_size

__all__ = ["Backend", "TrainResult", "TrainingInterrupted", "manifest_of", "prepare", "run_training"]


class Backend(Protocol):
    """What :func:`run_training` needs of a backend."""

    name: str
    kinds: tuple[str, ...]  #: task kinds it trains (``learner``, ``formation``)
    split: dict[str, float]  #: seconds in ``env``, ``policy``, ``update`` this session

    def problems(self, config: Any, target: Any) -> list[tuple[str, str]]: ...
    def start(self, config: Any, target: Any, checkpoint: Checkpoint | None, seed: int) -> None: ...
    @property
    def step(self) -> int: ...
    def rollout_size(self) -> Rollout: ...
    def attach(self, out: Path) -> None: ...
    def learn(self, until: int, flag: StopFlag) -> None: ...
    def rollout(self) -> dict[str, float]: ...
    def record(self, prefix: str, figures: dict[str, Any]) -> None: ...
    def predict(self, observations: np.ndarray) -> np.ndarray: ...
    def save(self, folder: Path) -> None: ...
    def counters(self) -> dict[str, Any]: ...
    def export(self, path: Path, manifest: dict[str, Any]) -> None: ...
    def close(self) -> None: ...


class TrainingInterrupted(Exception):
    """A signal stopped the run after a checkpoint was written (``exit_status`` 130 / 143)."""

    def __init__(self, signal_name: str, exit_status: int, checkpoint: Checkpoint, out: Path) -> None:
        self.signal_name, self.exit_status, self.checkpoint, self.out = (
            signal_name,
            exit_status,
            checkpoint,
            out,
        )
        super().__init__(
            f"{signal_name}: stopped at step {checkpoint.step}; checkpoint {checkpoint.path}; "
            f"resume with: formation-env train --out {shlex.quote(str(out))} --resume"
        )


@dataclass(frozen=True)
class TrainResult:
    """What a finished run reports (``eval.json`` has the rest)."""

    out: Path
    timesteps: int
    time_split: TimeSplit
    report: dict[str, Any]
    requested: int | None = None  #: ``total_timesteps`` asked for (None: as trained)

    def summary_line(self) -> str:
        """One line: steps (and the budget asked for, if other), wall time, samples/s, the
        learned policy's test figures."""
        wall = self.time_split.wall
        rate = self.timesteps / wall if wall > 0 else math.nan
        learned = self.report.get("summaries", {}).get(LEARNED, {})
        figure = ", ".join(
            f"{k} {v:.3g}" for k, v in learned.items() if k in _SHOWN and isinstance(v, (int, float))
        )
        asked = ""
        if self.requested is not None and self.requested != self.timesteps:
            dagger_only = int(self.report.get("imitation_steps", 0) or 0) >= self.requested
            why = (
                "DAgger's last round ends on a whole env step"
                if dagger_only
                else "rounded up to whole rollouts"
            )
            asked = f" ({self.requested} asked, {why})"
        return f"trained {self.timesteps} steps{asked} in {wall:.1f} s ({rate:.0f} samples/s); test: {figure}; wrote {self.out}"


_SHOWN = ("success_rate", "peak_displacement_mean", "steady_rms_mean", "collision_steps_mean")


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted paths at which two JSON-like values differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b), key=str):
            path = f"{prefix}.{key}" if prefix else str(key)
            out += _differences(a[key], b[key], path) if key in a and key in b else [path]
        return out
    return [] if a == b else [prefix or "the config"]


def _check_resume(config: TrainConfig, out: Path, checkpoint: Checkpoint) -> None:
    run = resolve(load_train_config(out / "config.yaml"))[0].model_dump(mode="json")
    mine = config.model_dump(mode="json")
    for free in (mine, run):  # the budget, and the episodes of the final report only
        free.pop("total_timesteps"), free["evaluation"].pop("test_seeds")
    changed = _differences(mine, run)
    if changed:
        shown = ", ".join(changed[:5]) + (", ..." if len(changed) > 5 else "")
        raise RunDirError(
            f"--resume: the config differs from the run's ({out / 'config.yaml'}) in {shown}; "
            "only total_timesteps and evaluation.test_seeds may change"
        )
    try:
        finished = int(json.loads((out / "eval.json").read_text(encoding="utf-8"))["total_timesteps"])
    except (OSError, ValueError, KeyError, TypeError):
        finished = None
    total = config.total_timesteps
    if total <= checkpoint.step and finished == checkpoint.step:
        raise RunDirError(
            f"--resume: the run is complete at step {checkpoint.step} (eval.json) and total_timesteps "
            f"is {total}; raise --total-timesteps above {checkpoint.step} to train on"
        )


def prepare(
    config: Any, out: Path, backend: Backend, *, resume: bool = False, force: bool = False
) -> tuple[TrainConfig, Any, Checkpoint | None]:
    """``(resolved config, task or scenario, checkpoint to resume or None)``; nothing is built
    or written (module docstring).

    Raises:
        ConfigError: the config, its task or the backend's problems (every one).
        RunDirError: ``out`` cannot be used as asked.
    """
    checkpoint = check_out(out, resume=resume, force=force)
    if config is None:
        if not resume:
            raise RunDirError("a train config is needed (only --resume can take the run's own)")
        config = out / "config.yaml"
    resolved, target = resolve(load_train_config(config))
    if resolved.kind not in backend.kinds:
        takes = " and ".join(backend.kinds)
        raise ConfigError(
            [("task", f"--backend {backend.name} trains {takes} tasks, not {resolved.kind}")],
            kind="train config",
        )
    problems = backend.problems(resolved, target)
    if problems:
        raise ConfigError(problems, kind="train config")
    if checkpoint is not None:
        trained = checkpoint.state.get("backend", backend.name)
        if trained != backend.name:
            raise RunDirError(
                f"--resume: {out} was trained with --backend {trained}; resume it with --backend {trained}"
            )
        _check_resume(resolved, out, checkpoint)
    return resolved, target, checkpoint


def manifest_of(config: TrainConfig, target: Any, timesteps: int) -> dict[str, Any]:
    """The manifest of ``model.zip``, the same for every backend."""
    net = config.network
    network: dict[str, Any] = {"net_arch": net.net_arch, "activation": net.activation}
    if getattr(net, "extractor", "flatten") == "object_set":
        obs = config.observation
        network["extractor"] = {
            "kind": "object_set",
            "objects": obs.objects,
            "width": 4 if obs.encoding == "objects_range" else 3,
            "hidden": list(net.object_layers),
            "activation": net.activation,
        }
    common = {
        "format": 1,
        "algorithm": ALGORITHMS[config.algorithm].manifest,
        "network": json.loads(json.dumps(network)),
        "normalizer": bool(config.normalize.observations),
        "timesteps": int(timesteps),
        "seed": config.seed,
    }
    if isinstance(config, FormationTrainConfig):
        lidar, obs = target.lidar, config.observation
        frame = frame_size(lidar.rays, obs.encoding, obs.objects)
        layout = {
            "rays": lidar.rays,
            "history": 1,
            "last_action": False,
            "encoding": obs.encoding,
            "objects": obs.objects,
            "no_return": float(lidar.no_return),
            "size": frame,
            "low": float(min(0.0, lidar.no_return)),
            "high": float(max(lidar.range_max, lidar.no_return)),
        }
        action = {"size": 2, "max_speed": float(target.robot.max_speed)}
        if config.action.scale is not None:
            action["scale"] = float(config.action.scale)
        if config.action.residual != "none":
            action["residual"] = config.action.residual
        if config.action.dead_zone:
            action["dead_zone"] = float(config.action.dead_zone)
        if config.action.dead_zone_memory:
            action["dead_zone_memory"] = int(config.action.dead_zone_memory)
        return {**common, "observation": layout, "action": action,
                "task": "formation", "learner": "all", "slots": len(target.possible_agents())}  # fmt: skip
    env = SingleAgentEnv(target)  # spaces and layout only: no world is built
    action = {"size": 2, "max_speed": float(env.max_speed)}
    if config.action.scale is not None:
        action["scale"] = float(config.action.scale)
    if config.action.residual != "none":
        action["residual"] = config.action.residual
    return {**common, "observation": env.observation_layout(), "action": action,
            "task": target.name, "learner": target.learner}  # fmt: skip


def _session_seed(seed: int, start_step: int) -> int:
    return int(np.random.SeedSequence([seed, start_step]).generate_state(1)[0])


class _Run:
    """One call of :func:`run_training` after the preflight."""

    def __init__(
        self,
        config: Any,
        target: Any,
        out: Path,
        backend: Backend,
        checkpoint: Checkpoint | None,
        echo: Callable[[str], None],
    ) -> None:
        self.config, self.target, self.out, self.backend, self.echo = config, target, out, backend, echo
        state = checkpoint.state if checkpoint is not None else {}
        self.previous = TimeSplit.from_dict(state.get("time_split", {}))
        self.sessions = int(state.get("sessions", 0)) + 1
        self.split = TimeSplit()
        self.started = time.perf_counter()
        self.last_checkpoint = checkpoint.step if checkpoint is not None else None
        self.curve: list[dict[str, float]] = []
        if checkpoint is not None:
            self.curve = [
                r
                for r in read_curve(checkpoint.path / "learning_curve.csv")
                if r["timesteps"] <= checkpoint.step
            ]
        self.evaluator: Any = None

    def total_split(self) -> TimeSplit:
        now = TimeSplit(**{**self.split.__dict__, **self.backend.split})
        # The parts are timed by separate clocks (the backend derives ``policy`` as a rollout's
        # time minus its env time), so under load their sum can pass the wall clock by a few
        # ms; the wall is never less than the parts it contains.
        now.wall = max(time.perf_counter() - self.started, now.accounted)
        return self.previous.plus(now)

    def validate(self) -> None:
        with self.split.measure("evaluation"):
            step = self.backend.step
            row, line = self.evaluator.validate(
                self.backend.predict, step, self.total_split().wall, self.backend.rollout()
            )
            self.curve.append(row)
            self.backend.record("eval", row)
            write_curve(self.out / "learning_curve.csv", self.curve)
        self.echo(line)

    def checkpoint(self) -> Checkpoint:
        with self.split.measure("checkpoint"):
            state = {"sessions": self.sessions, "time_split": self.total_split().to_dict(), "seed": self.config.seed,
                     "backend": self.backend.name, "validation_baselines": self.evaluator.baselines}  # fmt: skip
            written = write_checkpoint(
                self.out, self.backend.step, self.backend.save, self.curve,
                {**state, **self.backend.counters()}, self.config.checkpoint.keep,
            )  # fmt: skip
        self.last_checkpoint = written.step
        return written

    def learn(self, flag: StopFlag) -> None:
        every, keep_every, total = (
            self.config.evaluation.every,
            self.config.checkpoint.every,
            self.config.total_timesteps,
        )

        def after(step: int, n: int) -> int:
            return (step // n + 1) * n

        next_eval, next_save = after(self.backend.step, every), after(self.backend.step, keep_every)
        while self.backend.step < total and not flag.is_set():
            self.backend.learn(min(next_eval, next_save, total), flag)
            step = self.backend.step
            if flag.is_set():
                return
            if step >= next_eval and step < total:
                self.validate()
                next_eval = after(step, every)
            if step >= next_save and step < total:
                self.checkpoint()
                next_save = after(step, keep_every)

    def finish(self, command: str) -> TrainResult:
        step = self.backend.step
        if not self.curve or self.curve[-1]["timesteps"] != step:
            self.validate()
        if self.last_checkpoint != step:
            self.checkpoint()
        with self.split.measure("checkpoint"):
            self.backend.export(self.out / "model.zip", manifest_of(self.config, self.target, step))
        with self.split.measure("evaluation"):
            results = self.evaluator.test(self.backend.predict)
        with self.split.measure("checkpoint"):
            write_text_atomic(self.out / "config.yaml", _config_text(self.out, self.config))
            write_curve(self.out / "learning_curve.csv", self.curve)
            try:
                self.evaluator.plot(self.out / "learning_curve.png", self.curve)
            except ImportError:  # no matplotlib (the render extra)
                pass
        split, cfg = self.total_split(), self.config
        report = {
            "name": cfg.name,
            "task": self.target.name if cfg.kind == "learner" else "formation",
            "algorithm": cfg.algorithm,
            "backend": self.backend.name,
            "total_timesteps": step,
            "timesteps": step,
            "requested_timesteps": cfg.total_timesteps,
            "wall_seconds": split.wall,
            "wall_s": round(split.wall, 1),
            "samples_per_second": step / split.wall if split.wall > 0 else None,
            "env_steps_per_second": step / split.env if split.env > 0 else None,
            "time_split": split.to_dict(),
            "sessions": self.sessions,
            "seed": cfg.seed,
            "test_seeds": list(cfg.evaluation.test_seeds),
            "validation_seeds": list(cfg.evaluation.validation_seeds),
            "command": command,
            **self.backend.counters(),
            **results,
        }
        report = json_ready(report)
        write_text_atomic(self.out / "eval.json", json.dumps(report, indent=2, allow_nan=False) + "\n")
        return TrainResult(self.out, step, split, report, cfg.total_timesteps)


def _config_text(out: Path, config: TrainConfig) -> str:
    header = (
        f"Resolved train config of the run in {out} (task inline, overrides applied).\n"
        f"Train it again: formation-env train --config {out / 'config.yaml'} --out DIR"
    )
    return config_yaml(config, header)


def run_training(
    config: Any,
    out: str | Path,
    backend: Backend,
    *,
    resume: bool = False,
    force: bool = False,
    command: str | None = None,
    echo: Callable[[str], None] | None = print,
) -> TrainResult:
    """Train ``config`` with ``backend`` into ``out`` (module docstring).

    Args:
        config: a train config (path, shipped name, dict or config object); ``None`` with
            ``resume``: the run's own ``out/config.yaml``.
        out: the run directory.
        backend: :class:`~baselines.learned.sb3_backend.SB3Backend` or
            :class:`~baselines.learned.rllib_backend.RLlibBackend`.
        resume: continue the run in ``out`` from its newest checkpoint.
        force: replace the run in ``out`` (never a folder that holds no run).
        command: the command line recorded in ``eval.json`` (default: ``sys.argv``).
        echo: where progress lines go (one per evaluation), None for nowhere.

    Raises:
        ConfigError, RunDirError: a bad request (nothing built, nothing written).
        CheckpointLoadError: the checkpoint does not load (the run folder is left as it was).
        TrainingInterrupted: SIGINT / SIGTERM; a checkpoint was written.
    """
    out = Path(out)
    config, target, checkpoint = prepare(config, out, backend, resume=resume, force=force)
    seed = config.seed if checkpoint is None else _session_seed(config.seed, checkpoint.step)
    run = _Run(config, target, out, backend, checkpoint, echo or (lambda line: None))
    try:
        backend.start(config, target, checkpoint, seed)
        if force:
            remove_run(out)
        make_directories(out)
        write_text_atomic(out / "config.yaml", _config_text(out, config))
        backend.attach(out)
        run.evaluator = evaluator(config, target)
        for line in budget_lines(backend.step, config.total_timesteps, backend.rollout_size(),
                                 resumed=checkpoint is not None):  # fmt: skip
            run.echo(line)
        flag = StopFlag()
        with stop_on_signals(flag):
            with run.split.measure("evaluation"):
                kept = checkpoint.state.get("validation_baselines") if checkpoint is not None else None
                lines = run.evaluator.evaluate_baselines(kept)
            for line in lines:
                run.echo(line)
            if checkpoint is None:
                run.validate()
            run.learn(flag)
            if flag.is_set() and backend.step < config.total_timesteps:
                raise TrainingInterrupted(flag.name, flag.exit_status, run.checkpoint(), out)
            return run.finish(command if command is not None else shlex.join(sys.argv))
    finally:
        backend.close()
        if run.evaluator is not None:
            run.evaluator.close()
