"""Train configs: what ``formation-env train`` trains, on which task, how long, how it is judged.

A train config (``configs/train/*.yaml``) is one of two kinds, told apart by ``task`` (the
discriminator: ``formation`` or anything else) and loaded once by :func:`load_train_config`:

========================  ====================================================================
kind                      model
========================  ====================================================================
a learner task            :class:`LearnerTrainConfig`: ``task`` names a learner task (shipped
                          name, YAML path or inline mapping) with ``task_overrides``; one
                          learner per world, ``n_envs`` envs, or ``num_worlds`` worlds in one
``task: formation``       :class:`FormationTrainConfig`: one shared policy for every robot of
                          a churn ``scenario`` in ``num_worlds`` worlds (``masked_ppo``)
========================  ====================================================================

Both extend :class:`TrainBase` (``name``, ``algorithm``, ``hyperparameters``, ``network``,
``normalize``, ``total_timesteps``, ``seed``, ``torch_threads``, ``action``, ``checkpoint``, and
the start phases ``imitation``, ``init_from``, ``critic_warmup``), and both
``evaluation`` sections extend :class:`EvaluationBase`, whose seed ranges get the same checks
for every kind: ``[start, stop)`` with ``0 <= start < stop``, validation and test disjoint.
Unknown keys are errors naming the field, scalar types are strict, dotted ``key=value``
overrides (``--set``) are applied before validation::

    name: join_near
    task: join_near                 # a learner task (or: formation)
    task_overrides: [max_time=30]
    algorithm: ppo                  # ppo | sac | masked_ppo (baselines.learned.algorithms)
    hyperparameters: {n_steps: 2048, batch_size: 256, learning_rate: lin_3.0e-4}
    network: {net_arch: [128, 128], activation: tanh}
    n_envs: 1
    num_worlds: 1                   # > 1: that many worlds in one process (needs n_envs: 1)
    vec_env: auto                   # auto (subproc when n_envs > 1) | subproc | dummy
    normalize: {observations: true, rewards: true, clip_obs: 10.0}
    total_timesteps: 1200000
    seed: 0
    evaluation: {every: 50000, validation_seeds: [10000, 10010], test_seeds: [20000, 20020]}
    checkpoint: {every: 100000, keep: 3}

``hyperparameters`` are keyword arguments of the algorithm's constructor (names and value
types checked against its signature); ``learning_rate`` (and ``clip_range`` of PPO) may be a
schedule ``lin_X`` as rl-zoo writes it: ``X * progress_remaining``, from X to 0 over the run.

Seeding (:func:`training_seed`): training env ``rank`` starts from the episode seed
``SeedSequence([seed, rank, TRAINING_SEED_TAG, start_step]).generate_state(...)``, a 64-bit
number never inside an evaluation range, and draws every later episode from its own
generator; ``start_step`` is the step the envs are built at (0, or a resumed checkpoint's).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
import yaml
from pydantic import Field, field_validator, model_validator

from baselines.learned.algorithms import (
    ALGORITHMS,
    algorithm_problems,
    hyperparameter_problems,
    network_problems,
)
from formation_env.config import ConfigError, load_config
from formation_env.config.errors import ConfigProblems
from formation_env.config.learner import LearnerTaskConfig
from formation_env.config.loader import CONFIG_DIR, load_yaml_model
from formation_env.sim.specs import Bool, Float, Int, StrictModel
from formation_env.wrappers import SingleAgentEnv, load_task

__all__ = [
    "FORMATION",
    "TRAINING_SEED_TAG",
    "FormationTrainConfig",
    "LearnerTrainConfig",
    "TrainConfig",
    "config_yaml",
    "load_train_config",
    "resolve",
    "scenario_source",
    "training_seed",
]

#: Third word of every training env's seed sequence (``"trai"`` in ASCII).
TRAINING_SEED_TAG = 0x74726169
#: Folder of ``configs/`` holding the shipped train configs.
TRAIN_CONFIG_FOLDER = "train"
#: The ``task`` of the shared-policy kind.
FORMATION = "formation"

SeedRange = tuple[Int, Int]
Layers = list[Int]


class NetworkConfig(StrictModel):
    """The policy and value networks (``network``): hidden layer sizes and activation."""

    net_arch: Layers | dict[str, Layers] = Field(
        default_factory=lambda: [128, 128],
        description="hidden layer sizes of actor and critic, or {pi: [...], vf|qf: [...]}",
    )
    activation: Literal["tanh", "relu"] = Field("tanh", description="activation of the hidden layers")
    log_std_init: Float | None = Field(
        None, description="ppo: initial log std of the Gaussian actions (normalised units)"
    )
    extractor: Literal["flatten", "object_set"] = Field(
        "flatten",
        description="flatten: the observation as it is; object_set: one MLP per object, summed (task formation)",
    )
    object_layers: Layers = Field(
        default_factory=lambda: [64, 64],
        description="hidden layers of the per-object MLP (extractor object_set)",
    )
    critic: Literal["local", "state"] = Field(
        "local",
        description=(
            "local: the critic reads what the actor reads; state: also the world's state from the "
            "robot's point of view (task formation, MAPPO-style; baselines/learned/central_critic.py)"
        ),
    )

    @field_validator("net_arch")
    @classmethod
    def _check_layers(cls, value: Any) -> Any:
        layers = value if isinstance(value, list) else [n for v in value.values() for n in v]
        if any(n < 1 for n in layers):
            raise ValueError("net_arch: every layer needs at least 1 unit")
        return value


class NormalizeConfig(StrictModel):
    """Running normalisation of observations and rewards (SB3 ``VecNormalize``)."""

    observations: Bool = Field(True, description="normalise observations by running mean and std")
    rewards: Bool = Field(True, description="scale rewards by the std of the discounted return")
    clip_obs: Float = Field(10.0, gt=0, description="normalised observations are clipped to +-clip_obs")


class CheckpointConfig(StrictModel):
    """Resumable snapshots (``checkpoint``)."""

    every: Int = Field(100_000, ge=1, description="steps between checkpoints")
    keep: Int = Field(3, ge=1, description="number of newest checkpoints kept")


class EvaluationBase(StrictModel):
    """Seed ranges of every kind: ``[start, stop)``, non-empty, validation and test apart."""

    every: Int = Field(50_000, ge=1, description="steps between learning-curve evaluations")
    validation_seeds: SeedRange = Field((10_000, 10_010), description="[start, stop) of the curve")
    test_seeds: SeedRange = Field((20_000, 20_020), description="[start, stop) of the final report")

    @field_validator("validation_seeds", "test_seeds")
    @classmethod
    def _check_range(cls, value: tuple[int, int]) -> tuple[int, int]:
        start, stop = value
        if start < 0:
            raise ValueError(f"seeds must be >= 0, got start {start}")
        if stop <= start:
            raise ValueError(f"[start, stop) must hold at least one seed, got [{start}, {stop})")
        return value

    @model_validator(mode="after")
    def _check_disjoint(self) -> EvaluationBase:
        (a, b), (c, d) = self.validation_seeds, self.test_seeds
        if a < d and c < b:
            raise ConfigProblems(
                [
                    (
                        "test_seeds",
                        f"[{c}, {d}) overlaps validation_seeds [{a}, {b}); the final report must use unseen episodes",
                    )
                ]
            )
        return self


class FormationEvaluation(EvaluationBase):
    """Held-out churn episodes and the thesis scenarios (task ``formation``)."""

    every: Int = Field(2_000_000, ge=1, description="rows between learning-curve evaluations")
    churn: str | dict[str, Any] = Field(
        "train/scenarios/churn_eval.yaml", description="evaluation churn scenario"
    )
    validation_seeds: SeedRange = (10_000, 10_003)
    scenarios: list[str] = Field(
        default_factory=lambda: ["thesis/basic_4", "thesis/addition", "thesis/extraction"],
        description="scenarios of the final report (one episode each)",
    )


class ObservationConfig(StrictModel):
    """How each robot's scan is encoded for the shared policy (one frame)."""

    encoding: Literal["scan", "objects", "objects_range"] = "objects"
    objects: Int = Field(6, ge=1, description="nearest objects per scan (object encodings)")


class ImitationConfig(StrictModel):
    """Behaviour cloning with DAgger (``imitation``, :mod:`baselines.learned.imitation`),
    before any PPO step.

    Round ``r`` (0-based) runs the training envs for ``samples_per_round`` active rows,
    acting with the teacher with probability ``beta ** r`` per row and step and with the
    current policy otherwise (round 0 is plain behaviour cloning), labels every visited row
    with the teacher's action, adds the rows to the data set and fits the policy's mean
    action to the labels (mean squared error in normalised units) for ``epochs`` passes.
    The rows count as training steps: PPO follows for ``total_timesteps`` minus them.

    ``teacher``: ``thesis``, the gradient controller on the robot's own scan (every task);
    ``gradient`` (task ``formation``), the thesis's gradient law on the robot's own nearest
    objects without the controller's dead-zone memory
    (:class:`~baselines.learned.imitation.GradientLawLabeller`: a function of what the robot
    observes, which the thesis controller's commands are not); ``slot``, the privileged slot
    teacher of the join tasks; ``gap``, the privileged gap teacher of the leave tasks
    (:mod:`formation_env.scenario.tasks.teacher`: they read true positions; the student
    still sees only its scan).
    """

    teacher: Literal["thesis", "gradient", "slot", "gap"] = Field(
        "thesis",
        description="thesis (the controller on the scan) | gradient (its law, memoryless) | slot (joins) | gap (leaves)",
    )
    gain: Float | None = Field(
        None,
        gt=0,
        description="the gradient / slot / gap teacher's gain, 1/s (null: the teacher's default, 0.5 / 5 / 8)",
    )
    speed: Float | None = Field(None, gt=0, description="the gap teacher's exit speed, m/s (null: 0.55)")

    rounds: Int = Field(4, ge=1, description="DAgger rounds (1: behaviour cloning only)")
    samples_per_round: Int = Field(200_000, ge=1, description="active rows collected per round")
    beta: Float = Field(0.5, ge=0, le=1, description="expert probability decay per round")
    epochs: Int = Field(10, ge=1, description="passes over the data set after each round")
    batch_size: Int = Field(4096, ge=1, description="minibatch of the regression")
    learning_rate: Float = Field(1.0e-3, gt=0, description="Adam step size of the regression")
    max_samples: Int = Field(2_000_000, ge=1, description="data set cap (oldest rows dropped)")

    @property
    def timesteps(self) -> int:
        """Rows the imitation phase counts as trained."""
        return self.rounds * self.samples_per_round


class ActionConfig(StrictModel):
    """What a normalised action of the shared policy means (``action``).

    ``scale`` is the speed (m/s) of a normalised action of 1 in each component (default: the
    robot's ``max_speed``); the thesis controller's commands are ~0.015 m/s RMS while holding a
    formation, so a policy that must be precise to the centimetre does better with a scale of
    the controller's command range than with the robot's top speed. ``residual: thesis`` adds
    the thesis controller's command to the scaled action (a learned correction; its output
    layer starts at zero, so the untrained policy is the controller exactly). ``dead_zone``
    (m/s, task ``formation``) then sends every command component below it as 0;
    ``dead_zone_memory`` past output commands are summed with the current one before that
    comparison (0: memoryless; 2: the thesis controller's anti-shake rule), so a robot that
    moves keeps moving until it is nearly in place (:mod:`baselines.learned.dead_zone`; the
    manifest records both).
    """

    scale: Float | None = Field(
        None, gt=0, description="m/s of a normalised action of 1 (default: max_speed)"
    )
    residual: Literal["none", "thesis"] = Field(
        "none", description="thesis: the policy's action is added to the thesis controller's command"
    )
    dead_zone: Float = Field(
        0.0,
        ge=0,
        description="task formation: command components below this speed (m/s) are sent as 0 (0: off)",
    )
    dead_zone_memory: Int = Field(
        0,
        ge=0,
        le=10,
        description="past output commands summed with the current one before the dead zone (2: the thesis's rule)",
    )

    @model_validator(mode="after")
    def _check_memory(self) -> ActionConfig:
        if self.dead_zone_memory and not self.dead_zone:
            raise ValueError("dead_zone_memory needs a dead zone: set action.dead_zone (m/s) too")
        return self


class TrainBase(StrictModel):
    """What every kind of train config has (module docstring)."""

    name: str = Field("custom", min_length=1, description="run name (default: the file stem)")
    description: str = Field("", description="free text")
    algorithm: str = Field("ppo", description=f"algorithm: {' | '.join(ALGORITHMS)}")
    hyperparameters: dict[str, Any] = Field(default_factory=dict, description="constructor kwargs")
    network: NetworkConfig = Field(default_factory=NetworkConfig)
    normalize: NormalizeConfig = Field(default_factory=NormalizeConfig)
    total_timesteps: Int = Field(1_000_000, ge=1, description="steps (rows for formation) to train")
    seed: Int = Field(0, ge=0, description="seeds the networks, the sampling and the training envs")
    torch_threads: Int = Field(1, ge=1, description="torch intra-op threads")
    action: ActionConfig = Field(default_factory=ActionConfig)
    checkpoint: CheckpointConfig = Field(default_factory=CheckpointConfig)
    imitation: ImitationConfig | None = Field(None, description="DAgger from a teacher first")
    init_from: str | None = Field(
        None, description="a trained model.zip whose actor (and normaliser) the new model starts from"
    )
    critic_warmup: Int = Field(
        0, ge=0, description="PPO steps (rows) after the start in which only the critic learns"
    )

    # Field validators, not a model validator: they run (and report) even when other fields fail.
    @field_validator("algorithm")
    @classmethod
    def _check_algorithm(cls, value: str) -> str:
        problems = algorithm_problems(value, cls.KIND)
        if problems:
            raise ValueError(problems[0])
        return value

    @field_validator("hyperparameters")
    @classmethod
    def _check_hyperparameters(cls, value: dict[str, Any], info: Any) -> dict[str, Any]:
        algorithm = info.data.get("algorithm")
        problems = hyperparameter_problems(algorithm, value) if algorithm in ALGORITHMS else []
        if problems:
            raise ConfigProblems(problems)
        return value

    @field_validator("network")
    @classmethod
    def _check_network(cls, value: NetworkConfig, info: Any) -> NetworkConfig:
        algorithm = info.data.get("algorithm")
        problems = network_problems(algorithm, value.net_arch) if algorithm in ALGORITHMS else []
        if problems:
            raise ConfigProblems(problems)
        return value

    def phase_problems(self) -> list[tuple[str, str]]:
        """``(field, message)`` of start phases that cannot go together (imitation, warm start,
        residual, budget)."""
        problems = []
        if self.imitation is not None and self.action.residual != "none":
            problems.append(
                ("imitation", "a residual policy starts as the controller; it has nothing to clone")
            )
        if self.imitation is not None and self.imitation.timesteps > self.total_timesteps:
            problems.append(
                (
                    "imitation",
                    f"{self.imitation.timesteps} rows of DAgger (rounds x samples_per_round) exceed "
                    f"total_timesteps {self.total_timesteps}",
                )
            )
        if self.init_from is not None and self.action.residual != "none":
            problems.append(("init_from", "a residual policy starts from zero corrections"))
        return problems

    #: The task kind of this model (``learner``, ``formation``).
    KIND: ClassVar[str] = ""

    @property
    def kind(self) -> str:
        """``learner`` or ``formation``."""
        return self.KIND

    @property
    def gamma(self) -> float:
        """The discount factor (0.99 unless set), for VecNormalize."""
        return float(self.hyperparameters.get("gamma", 0.99))


class LearnerTrainConfig(TrainBase):
    """A run on a learner task (module docstring)."""

    task: str | dict[str, Any] = Field(description="learner task: shipped name, YAML path or mapping")
    task_overrides: list[str] = Field(default_factory=list, description="dotted key=value on the task")
    n_envs: Int = Field(1, ge=1, description="training envs")
    num_worlds: Int = Field(
        1,
        ge=1,
        description="> 1: that many worlds stepped in one process by the learner vector env (n_envs: 1)",
    )
    vec_env: Literal["auto", "subproc", "dummy"] = Field(
        "auto", description="auto: subprocesses when n_envs > 1"
    )
    evaluation: EvaluationBase = Field(default_factory=EvaluationBase)

    KIND: ClassVar[str] = "learner"

    @field_validator("network")
    @classmethod
    def _check_extractor(cls, value: NetworkConfig) -> NetworkConfig:
        if value.extractor != "flatten":
            raise ValueError("extractor: object_set is for task formation (one frame of objects per row)")
        return value

    @model_validator(mode="after")
    def _check_worlds(self) -> LearnerTrainConfig:
        problems = self.phase_problems()
        if self.imitation is not None and self.imitation.teacher == "gradient":
            problems.append(("imitation.teacher", "gradient teaches the shared policy (task formation)"))
        if self.action.dead_zone:
            problems.append(("action.dead_zone", "a dead zone is for task formation's shared policy"))
        if self.network.critic != "local":
            problems.append(("network.critic", "a state critic is for task formation's shared policy"))
        if self.imitation is not None and self.num_worlds > 1:
            problems.append(
                ("imitation", "DAgger asks each env its teacher; set num_worlds: 1 (n_envs may grow)")
            )
        if problems:
            raise ConfigProblems(problems)
        if self.num_worlds > 1 and self.action.residual != "none":
            raise ConfigProblems(
                [("action.residual", "a residual learner runs in n_envs envs; set num_worlds: 1")]
            )
        if self.num_worlds > 1 and self.n_envs > 1:
            raise ConfigProblems(
                [
                    (
                        "num_worlds",
                        f"{self.num_worlds} worlds run in one process (the learner vector env); "
                        f"set n_envs: 1 (got {self.n_envs})",
                    )
                ]
            )
        return self

    def action_scale(self, task: Any) -> float:
        """m/s of a normalised action of 1 (``action.scale``, or the learner's ``max_speed``)."""
        if self.action.scale is not None:
            return float(self.action.scale)
        return float(SingleAgentEnv(task).max_speed)

    @property
    def vec_env_kind(self) -> str:
        """``subproc`` or ``dummy``: ``vec_env`` with ``auto`` resolved."""
        if self.vec_env == "auto":
            return "subproc" if self.n_envs > 1 else "dummy"
        return self.vec_env


class FormationTrainConfig(TrainBase):
    """A shared-policy run (``task: formation``): rows are (world, slot) pairs."""

    name: str = "formation"
    algorithm: str = "masked_ppo"
    task: Literal["formation"] = FORMATION
    scenario: str | dict[str, Any] = "train/scenarios/churn_train.yaml"
    scenario_overrides: list[str] = Field(default_factory=list)
    num_worlds: Int = Field(8, ge=1)
    observation: ObservationConfig = Field(default_factory=ObservationConfig)
    total_timesteps: Int = Field(20_000_000, ge=1)
    evaluation: FormationEvaluation = Field(default_factory=FormationEvaluation)
    checkpoint: CheckpointConfig = Field(default_factory=lambda: CheckpointConfig(every=2_000_000, keep=2))

    KIND: ClassVar[str] = FORMATION

    @model_validator(mode="after")
    def _check_phases(self) -> FormationTrainConfig:
        problems = self.phase_problems()
        if self.imitation is not None and self.imitation.teacher in ("slot", "gap"):
            problems.append(
                (
                    "imitation.teacher",
                    f"{self.imitation.teacher} teaches a learner task; task formation has none",
                )
            )
        if self.network.critic == "state" and self.network.extractor != "flatten":
            problems.append(
                ("network.critic", "a state critic reads flat rows; set network.extractor: flatten")
            )
        if self.network.extractor == "object_set":
            if self.observation.encoding == "scan":
                problems.append(
                    ("network.extractor", "object_set needs observation.encoding objects or objects_range")
                )
            if self.normalize.observations:
                problems.append(
                    (
                        "network.extractor",
                        "object_set reads raw metres; set normalize.observations: false",
                    )
                )
        if problems:
            raise ConfigProblems(problems)
        return self

    def action_scale(self, scenario: Any) -> float:
        """m/s of a normalised action of 1 (``action.scale``, or the robot's ``max_speed``)."""
        scale = self.action.scale
        return float(scenario.robot.max_speed if scale is None else scale)


TrainConfig = LearnerTrainConfig | FormationTrainConfig


def _task_of(config: Any) -> Any:
    """The ``task`` of a config source, read without validating (the discriminator)."""
    if isinstance(config, dict):
        return config.get("task")
    if isinstance(config, (LearnerTrainConfig, FormationTrainConfig)):
        return config.task
    path = Path(str(config))
    if not path.is_file():
        path = CONFIG_DIR / TRAIN_CONFIG_FOLDER / f"{config}.yaml"
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError):
        return None
    return data.get("task") if isinstance(data, dict) else None


def load_train_config(config: str | Path | dict | TrainConfig, overrides: Sequence[str] = ()) -> TrainConfig:
    """A train config from a path, a shipped name (``"join_near"``: ``configs/train/join_near.yaml``),
    a dict or a config object; ``overrides`` are dotted ``key=value`` (``task=...`` among them
    chooses the kind too).

    Raises:
        ConfigError: unreadable or unknown file, unknown keys, bad values (every problem).
    """
    if isinstance(config, str) and "/" not in config and Path(config).suffix not in (".yaml", ".yml"):
        shipped = CONFIG_DIR / TRAIN_CONFIG_FOLDER / f"{config}.yaml"
        if shipped.is_file() and not Path(config).exists():
            config = shipped
    task = _task_of(config)
    for text in overrides:
        key, _, value = text.partition("=")
        if key.strip() == "task":
            task = yaml.safe_load(value)
    model = FormationTrainConfig if task == FORMATION else LearnerTrainConfig
    return load_yaml_model(
        model, config, overrides=overrides, folder=TRAIN_CONFIG_FOLDER, kind="train config", nested=False
    )


def scenario_source(text: str | dict[str, Any]) -> str | Path | dict[str, Any]:
    """A scenario named in a formation config: a file, a path under ``configs/``, a shipped
    name (``thesis/basic_4``) or an inline mapping."""
    if isinstance(text, dict):
        return text
    if Path(text).is_file():
        return Path(text)
    return CONFIG_DIR / text if (CONFIG_DIR / text).is_file() else text


def resolve(config: TrainConfig) -> tuple[TrainConfig, Any]:
    """``(config with its task or scenario inline and no overrides, the task or scenario)``:
    the config written to ``OUT/config.yaml`` and what the envs are built from.

    Raises:
        ConfigError: the task or scenario is unknown or invalid (an override names itself).
    """
    if isinstance(config, FormationTrainConfig):
        scenario = load_config(scenario_source(config.scenario), overrides=config.scenario_overrides)
        update = {"scenario": scenario.model_dump(mode="json"), "scenario_overrides": []}
        return config.model_copy(update=update), scenario
    task: Any = config.task
    try:
        resolved: LearnerTaskConfig = load_task(
            copy.deepcopy(task) if isinstance(task, dict) else task, config.task_overrides
        )
    except ConfigError as exc:
        origins = [tuple(("task override", text) for _, text in o) for o in exc.origins]
        raise ConfigError(exc.problems, source=exc.source, origins=origins, kind=exc.kind) from None
    return config.model_copy(
        update={"task": resolved.model_dump(mode="json"), "task_overrides": []}
    ), resolved


def config_yaml(config: TrainConfig, header: str = "") -> str:
    """``config`` as YAML (fields in schema order), after ``header`` comment lines."""
    comment = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return comment + yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False, allow_unicode=True)


def training_seed(seed: int, rank: int, start_step: int = 0, avoid: Sequence[tuple[int, int]] = ()) -> int:
    """The first episode seed of training env ``rank`` (module docstring).

    >>> training_seed(0, 0) == training_seed(0, 0) != training_seed(0, 1)
    True
    >>> training_seed(0, 0) > 2**32
    True
    """
    sequence = np.random.SeedSequence([seed, rank, TRAINING_SEED_TAG, start_step])
    count = 4
    while True:
        for value in sequence.generate_state(count, np.uint64):
            if not any(start <= int(value) < stop for start, stop in avoid):
                return int(value)
        count *= 2
