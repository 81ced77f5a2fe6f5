"""Train configs: what ``train.py`` trains, on which task, how long, and how it is judged.

A train config (``configs/train/*.yaml``, :class:`TrainConfig`) is validated like a scenario:
unknown keys are errors naming the field, scalar types are strict, and dotted ``key=value``
overrides (the CLI's ``--set``) are applied before validation::

    name: join_near                 # run name (default: the file stem)
    description: PPO on join_near
    task: join_near                 # a learner task: shipped name, YAML path or inline mapping
    task_overrides: [max_time=30]   # dotted key=value applied to the task
    algorithm: ppo                  # ppo | sac
    hyperparameters: {n_steps: 2048, batch_size: 256, learning_rate: 3.0e-4}   # SB3 kwargs
    network: {net_arch: [128, 128], activation: tanh}                         # tanh | relu
    n_envs: 1                       # training envs
    vec_env: auto                   # auto (subproc when n_envs > 1) | subproc | dummy
    num_worlds: 1                   # > 1: one in-process vector env of that many worlds
    normalize: {observations: true, rewards: true, clip_obs: 10.0}           # VecNormalize
    total_timesteps: 1200000        # env steps (summed over the envs)
    seed: 0
    torch_threads: 1                # torch threads: one is fastest for these small networks
    evaluation: {every: 50000, validation_seeds: [10000, 10010], test_seeds: [20000, 20020]}
    checkpoint: {every: 100000, keep: 3}

``hyperparameters`` are keyword arguments of the algorithm's constructor
(:mod:`baselines.learned.algorithms` checks names and value types against its signature);
``network`` is JSON only (no classes). Seed ranges are ``[start, stop)`` of
``SingleAgentEnv.reset`` episode seeds: the validation seeds judge the policy during training
(the learning curve), the test seeds only the final model (``eval.json``); the two must not
overlap.

Seeding (:func:`training_seed`): training env ``rank`` starts from the episode seed
``SeedSequence([seed, rank, TRAINING_SEED_TAG, start_step]).generate_state(1, uint64)``, a
64-bit number, and draws every later episode from its own generator (``reset()`` without a
seed). ``start_step`` is the step the envs are built at (0, or a resumed checkpoint's), so a
resumed run draws new episodes rather than replaying the first ones. Evaluation resets with
the small seeds of the ranges above; a training seed that falls in one of them is replaced by
the next number of the sequence, so no training episode starts from an evaluation seed (and
the episodes drawn later come from 64-bit generator draws, which meet the evaluation
episodes' with probability about ``2**-60`` each).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import Field, field_validator, model_validator

from baselines.learned.algorithms import ALGORITHMS, hyperparameter_problems
from formation_env.config import ConfigError
from formation_env.config.errors import ConfigProblems
from formation_env.config.learner import LearnerTaskConfig
from formation_env.config.loader import CONFIG_DIR, load_yaml_model
from formation_env.sim.specs import Bool, Float, Int, StrictModel
from formation_env.wrappers import load_task

__all__ = [
    "TRAINING_SEED_TAG",
    "TRAIN_CONFIG_FOLDER",
    "CheckpointConfig",
    "EvaluationConfig",
    "NetworkConfig",
    "NormalizeConfig",
    "TrainConfig",
    "config_yaml",
    "load_train_config",
    "resolve_task",
    "resolved_config",
    "training_seed",
]

#: Third word of every training env's seed sequence (``"trai"`` in ASCII): keeps training
#: seeds apart from any other use of ``SeedSequence([seed, rank])``.
TRAINING_SEED_TAG = 0x74726169

#: Folder of ``configs/`` holding the shipped train configs.
TRAIN_CONFIG_FOLDER = "train"

SeedRange = tuple[Int, Int]
Layers = list[Int]


def _check_range(value: tuple[int, int], name: str) -> tuple[int, int]:
    start, stop = value
    if start < 0:
        raise ValueError(f"{name}: seeds must be >= 0, got start {start}")
    if stop <= start:
        raise ValueError(f"{name}: [start, stop) must hold at least one seed, got [{start}, {stop})")
    return value


class NetworkConfig(StrictModel):
    """The policy and value networks (``network``): hidden layer sizes and activation."""

    net_arch: Layers | dict[str, Layers] = Field(
        default_factory=lambda: [128, 128],
        description="hidden layer sizes, shared by actor and critic, or {pi: [...], vf|qf: [...]}",
    )
    activation: Literal["tanh", "relu"] = Field("tanh", description="activation of the hidden layers")
    log_std_init: Float | None = Field(
        None,
        description="ppo: initial log standard deviation of the Gaussian actions (normalised units; "
        "SB3's default 0 is a 0.6 m/s spread); null = SB3's default",
    )

    @field_validator("net_arch")
    @classmethod
    def _check_layers(cls, value: Any) -> Any:
        layers = value if isinstance(value, list) else [n for v in value.values() for n in v]
        if any(n < 1 for n in layers):
            raise ValueError("net_arch: every layer needs at least 1 unit")
        if isinstance(value, dict):
            unknown = [k for k in value if k not in ("pi", "vf", "qf")]
            if unknown:
                raise ValueError(f"net_arch: keys are pi, vf (ppo) and qf (sac), got {unknown}")
        return value


class NormalizeConfig(StrictModel):
    """Running normalisation of observations and rewards (``normalize``, SB3 ``VecNormalize``)."""

    observations: Bool = Field(True, description="normalise observations by running mean and std")
    rewards: Bool = Field(True, description="scale rewards by the std of the discounted return")
    clip_obs: Float = Field(10.0, gt=0, description="normalised observations are clipped to +-clip_obs")


class EvaluationConfig(StrictModel):
    """When and on which episodes the policy is judged (``evaluation``)."""

    every: Int = Field(50_000, ge=1, description="env steps between validation evaluations")
    validation_seeds: SeedRange = Field(
        (10_000, 10_010), description="[start, stop) episode seeds of the learning curve"
    )
    test_seeds: SeedRange = Field(
        (20_000, 20_020), description="[start, stop) episode seeds of the final report only"
    )

    @field_validator("validation_seeds", "test_seeds")
    @classmethod
    def _check_seeds(cls, value: tuple[int, int], info: Any) -> tuple[int, int]:
        return _check_range(value, info.field_name)

    @model_validator(mode="after")
    def _check_disjoint(self) -> EvaluationConfig:
        (a, b), (c, d) = self.validation_seeds, self.test_seeds
        if a < d and c < b:
            raise ValueError(
                f"test_seeds: [{c}, {d}) overlaps validation_seeds [{a}, {b}); the final report "
                "must use episodes the run was never judged on"
            )
        return self


class CheckpointConfig(StrictModel):
    """Resumable snapshots (``checkpoint``)."""

    every: Int = Field(100_000, ge=1, description="env steps between checkpoints")
    keep: Int = Field(3, ge=1, description="number of newest checkpoints kept")


class TrainConfig(StrictModel):
    """One training run (module docstring)."""

    name: str = Field("custom", min_length=1, description="run name (default: the file stem)")
    description: str = Field("", description="free text")
    task: str | dict[str, Any] = Field(description="learner task: shipped name, YAML path or mapping")
    task_overrides: list[str] = Field(default_factory=list, description="dotted key=value on the task")
    algorithm: str = Field("ppo", description=f"SB3 algorithm: {' | '.join(ALGORITHMS)}")
    hyperparameters: dict[str, Any] = Field(
        default_factory=dict, description="keyword arguments of the algorithm's constructor"
    )
    network: NetworkConfig = Field(default_factory=NetworkConfig, description="hidden layers")
    n_envs: Int = Field(1, ge=1, description="training envs")
    vec_env: Literal["auto", "subproc", "dummy"] = Field(
        "auto", description="auto: subprocesses when n_envs > 1"
    )
    num_worlds: Int = Field(
        1, ge=1, description="worlds of one in-process vector env (LearnerSB3VecEnv); needs n_envs 1"
    )
    normalize: NormalizeConfig = Field(default_factory=NormalizeConfig, description="VecNormalize")
    total_timesteps: Int = Field(1_000_000, ge=1, description="env steps, summed over the envs")
    seed: Int = Field(0, ge=0, description="seeds the networks, the sampling and the training envs")
    torch_threads: Int = Field(
        1, ge=1, description="torch intra-op threads (small networks run fastest on one)"
    )
    evaluation: EvaluationConfig = Field(default_factory=EvaluationConfig, description="evaluation")
    checkpoint: CheckpointConfig = Field(default_factory=CheckpointConfig, description="checkpoints")

    @field_validator("algorithm")
    @classmethod
    def _check_algorithm(cls, value: str) -> str:
        if value not in ALGORITHMS:
            raise ValueError(f"unknown algorithm; supported: {', '.join(ALGORITHMS)}")
        return value

    @model_validator(mode="after")
    def _check_hyperparameters(self) -> TrainConfig:
        problems = hyperparameter_problems(self.algorithm, self.hyperparameters)
        arch = self.network.net_arch
        if isinstance(arch, dict):
            critic = {"ppo": "vf", "sac": "qf"}[self.algorithm]
            wrong = [k for k in arch if k not in ("pi", critic)]
            if wrong:
                problems.append(("network.net_arch", f"{self.algorithm} takes pi and {critic}, got {wrong}"))
        if self.num_worlds > 1 and self.n_envs > 1:
            problems.append(("num_worlds", f"{self.num_worlds} worlds need n_envs 1, got {self.n_envs}"))
        if problems:
            raise ConfigProblems(problems)
        return self

    @property
    def vec_env_kind(self) -> str:
        """``subproc`` or ``dummy``: ``vec_env`` with ``auto`` resolved."""
        if self.vec_env == "auto":
            return "subproc" if self.n_envs > 1 else "dummy"
        return self.vec_env

    @property
    def gamma(self) -> float:
        """The discount factor (the algorithm's default 0.99 unless set), for VecNormalize."""
        return float(self.hyperparameters.get("gamma", 0.99))


def load_train_config(config: str | Path | dict | TrainConfig, overrides: Sequence[str] = ()) -> TrainConfig:
    """A train config from a path, a name shipped under ``configs/train/`` (``"join_near"``:
    ``configs/train/join_near.yaml``, not the task of that name in ``train/tasks/``), a dict
    or a :class:`TrainConfig`; ``overrides`` are dotted ``key=value``.

    Raises:
        ConfigError: unreadable or unknown file, unknown keys, bad values (every problem with
            its field path, ``hyperparameters.NAME`` for hyperparameters).
    """
    if isinstance(config, str) and "/" not in config and Path(config).suffix not in (".yaml", ".yml"):
        shipped = CONFIG_DIR / TRAIN_CONFIG_FOLDER / f"{config}.yaml"
        if shipped.is_file() and not Path(config).exists():  # not the task of the same name
            config = shipped
    return load_yaml_model(
        TrainConfig, config, overrides=overrides, folder=TRAIN_CONFIG_FOLDER, kind="train config"
    )


def resolve_task(config: TrainConfig) -> LearnerTaskConfig:
    """The learner task of ``config`` with its ``task_overrides`` applied.

    Raises:
        ConfigError: the task is unknown or invalid; a problem caused by an override names it
            as ``task override KEY=VALUE``.
    """
    task: Any = config.task
    try:
        return load_task(copy.deepcopy(task) if isinstance(task, dict) else task, config.task_overrides)
    except ConfigError as exc:
        origins = [tuple(("task override", text) for _, text in o) for o in exc.origins]
        raise ConfigError(exc.problems, source=exc.source, origins=origins, kind=exc.kind) from None


def resolved_config(config: TrainConfig, task: LearnerTaskConfig) -> TrainConfig:
    """``config`` with ``task`` inline and no task overrides: the run written to
    ``OUT/config.yaml``, which ``train.py --config OUT/config.yaml`` trains again."""
    return config.model_copy(update={"task": task.model_dump(mode="json"), "task_overrides": []})


def config_yaml(config: TrainConfig, header: str = "") -> str:
    """``config`` as YAML (fields in schema order), after ``header`` comment lines."""
    comment = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return comment + yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False, allow_unicode=True)


def _excluded(seed: int, ranges: Sequence[tuple[int, int]]) -> bool:
    return any(start <= seed < stop for start, stop in ranges)


def training_seed(seed: int, rank: int, start_step: int = 0, avoid: Sequence[tuple[int, int]] = ()) -> int:
    """The first episode seed of training env ``rank`` (module docstring): a 64-bit number
    from ``SeedSequence([seed, rank, TRAINING_SEED_TAG, start_step])``, never inside one of
    the ``avoid`` ranges (``[start, stop)``).

    >>> training_seed(0, 0) == training_seed(0, 0) != training_seed(0, 1)
    True
    >>> training_seed(0, 0) > 2**32
    True
    """
    sequence = np.random.SeedSequence([seed, rank, TRAINING_SEED_TAG, start_step])
    count = 4
    while True:
        for value in sequence.generate_state(count, np.uint64):
            if not _excluded(int(value), avoid):
                return int(value)
        count *= 2
