"""Task ``formation``: one shared policy for every robot while robots join and leave.

``python train.py --config configs/train/formation.yaml`` trains it. The training scenario (a
scenario YAML: jittered lattice starts, random joins and leaves) runs in ``num_worlds`` worlds
of :class:`formation_env.integrations.sb3.SB3VecEnv`, one row per (world, slot); every robot
is driven by the same network from its own scan, encoded like the learner tasks'
(:class:`formation_env.wrappers.ObservationHistory`, one frame, no last action), with actions
in ``[-1, 1]`` times ``robot.max_speed``. :class:`~baselines.learned.masked.MaskedPPO` trains
it, so idle slots never enter the loss. The reward is the env's ``formation`` reward of each
robot (``-w_e sum_j e_ij^2 - w_u |a|^2 - w_c collision``, weights from the scenario's
``task`` section). ``total_timesteps`` counts SB3 rows: ``num_worlds * K`` per env step,
idle rows included.

Config (:class:`FormationTrainConfig`, validated like every config: unknown keys are errors)::

    name: formation
    task: formation
    scenario: train/scenarios/churn_train.yaml   # shipped name or path of the training scenario
    scenario_overrides: []                     # dotted key=value on it
    num_worlds: 8
    observation: {encoding: objects, objects: 6}
    hyperparameters: {n_steps: 128, batch_size: 512, ...}   # MaskedPPO (SB3 PPO) kwargs
    network: {net_arch: [128, 128], activation: tanh, log_std_init: -1.0}
    normalize: {observations: true, rewards: true, clip_obs: 10.0}
    total_timesteps: 20000000
    seed: 0
    torch_threads: 1
    evaluation:
      every: 2000000                   # learning-curve rows
      churn: train/scenarios/churn_eval.yaml
      validation_seeds: [10000, 10003] # churn episodes during training
      test_seeds: [20000, 20020]       # held-out churn episodes, final report only
      scenarios: [thesis/basic_4, thesis/addition, thesis/extraction]
    checkpoint: {every: 2000000, keep: 2}

Outputs in the run directory: ``config.yaml`` (resolved), ``checkpoints/step_N/``,
``learning_curve.csv`` (per evaluation: steady RMS edge error, collisions, mean robot-life
return), ``model.zip`` (the inference archive: ``formation-env run CONFIG --policy
DIR/model.zip`` drives every robot with it), ``eval.json`` (the model and the thesis controller
on the test churn episodes and the thesis scenarios, with the reproduction metrics). With
``--resume`` the newest checkpoint continues (step count, optimiser, normaliser, curve).

Bad input: the model's manifest records its ``slots``; :class:`baselines.learned.SB3Policy`
refuses it on a scenario that can have more robots at once, or whose scans have other rays
(``ModelLoadError``, one line naming what differs).
"""

from __future__ import annotations

import json
import math
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
import yaml
from gymnasium import spaces
from pydantic import Field, model_validator
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

from baselines.learned.algorithms import build_model, hyperparameter_problems
from baselines.learned.callbacks import EveryNSteps, StopOnFlag
from baselines.learned.checkpoints import list_checkpoints, load_checkpoint, write_checkpoint
from baselines.learned.config import NetworkConfig, NormalizeConfig, SeedRange
from baselines.learned.curve import write_curve
from baselines.learned.evaluation import json_ready
from baselines.learned.model_io import save_model
from baselines.learned.signals import StopFlag, stop_on_signals
from formation_env import parallel_env
from formation_env.analysis.metrics import compute_metrics
from formation_env.config import load_config
from formation_env.config.errors import ConfigProblems
from formation_env.config.loader import CONFIG_DIR, load_yaml_model
from formation_env.experiments.rollout import run_episode
from formation_env.integrations.sb3 import SB3VecEnv
from formation_env.policies import make_policy
from formation_env.sim.specs import Int, StrictModel
from formation_env.util.atomic import make_directories, write_text_atomic
from formation_env.wrappers.observation import ObservationHistory, encode_objects_batch

__all__ = [
    "EncodedRows",
    "FormationTrainConfig",
    "evaluate_formation",
    "is_formation_config",
    "load_formation_config",
    "test_results",
    "train_formation",
]


class FormationObservation(StrictModel):
    """How each robot's scan is encoded (:class:`ObservationHistory`, one frame)."""

    encoding: Literal["scan", "objects"] = "objects"
    objects: Int = Field(6, ge=1, description="nearest objects per scan (objects encoding)")


class FormationEvaluation(StrictModel):
    """Evaluation episodes: held-out churn seeds and the thesis scenarios."""

    every: Int = Field(2_000_000, ge=1, description="rows between learning-curve evaluations")
    churn: str | dict[str, Any] = Field(
        "train/scenarios/churn_eval.yaml", description="evaluation churn scenario (name, path or mapping)"
    )
    validation_seeds: SeedRange = (10000, 10003)
    test_seeds: SeedRange = (20000, 20020)
    scenarios: list[str] = Field(
        default_factory=lambda: ["thesis/basic_4", "thesis/addition", "thesis/extraction"],
        description="scenarios of the final report",
    )


class FormationCheckpoint(StrictModel):
    every: Int = Field(2_000_000, ge=1)
    keep: Int = Field(2, ge=1)


class FormationTrainConfig(StrictModel):
    """A train config of task ``formation`` (module docstring)."""

    name: str = "formation"
    description: str = ""
    task: Literal["formation"] = "formation"
    scenario: str | dict[str, Any] = "train/scenarios/churn_train.yaml"
    scenario_overrides: list[str] = Field(default_factory=list)
    num_worlds: Int = Field(8, ge=1)
    observation: FormationObservation = FormationObservation()
    hyperparameters: dict[str, Any] = Field(default_factory=dict)
    network: NetworkConfig = NetworkConfig()
    normalize: NormalizeConfig = NormalizeConfig()
    total_timesteps: Int = Field(20_000_000, ge=1)
    seed: Int = Field(0, ge=0)
    torch_threads: Int = Field(1, ge=1)
    evaluation: FormationEvaluation = FormationEvaluation()
    checkpoint: FormationCheckpoint = FormationCheckpoint()

    @model_validator(mode="after")
    def _check_hyperparameters(self) -> FormationTrainConfig:
        problems = hyperparameter_problems("masked_ppo", dict(self.hyperparameters))
        if problems:
            raise ConfigProblems(problems)
        return self


def is_formation_config(source: Any) -> bool:
    """Whether ``source`` (a path, a shipped name under ``configs/train/`` or a dict) has
    ``task: formation``."""
    if isinstance(source, dict):
        return source.get("task") == "formation"
    if isinstance(source, FormationTrainConfig):
        return True
    path = Path(str(source))
    if not path.is_file():
        path = CONFIG_DIR / "train" / f"{source}.yaml"
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and data.get("task") == "formation"


def load_formation_config(source: Any, overrides: list[str] | None = None) -> FormationTrainConfig:
    """Read and validate a formation train config (``ConfigError`` naming the field)."""
    return load_yaml_model(
        FormationTrainConfig, source, overrides=overrides or [], folder="train", kind="train config"
    )


def scenario_source(text: str | dict[str, Any]) -> str | Path | dict[str, Any]:
    """A scenario named in a formation config: a file, a path under ``configs/`` (such as
    ``train/scenarios/churn_train.yaml``), a shipped config name (``thesis/basic_4``) or an
    inline mapping."""
    if isinstance(text, dict):
        return text
    if Path(text).is_file():
        return Path(text)
    if (CONFIG_DIR / text).is_file():
        return CONFIG_DIR / text
    return text


def training_scenario(config: FormationTrainConfig):
    """The resolved training scenario (``scenario`` with ``scenario_overrides``)."""
    return load_config(scenario_source(config.scenario), overrides=config.scenario_overrides)


# --------------------------------------------------------------------------- rows for the learner
class EncodedRows(VecEnvWrapper):
    """Encodes every row's scan (one :class:`ObservationHistory` frame) and scales actions
    from ``[-1, 1]`` to m/s; idle rows stay zero."""

    def __init__(self, venv: SB3VecEnv, observation: FormationObservation) -> None:
        cfg = venv.vector.config
        self.encoder = ObservationHistory(
            cfg.lidar.rays, 1, False, observation.encoding, observation.objects, cfg.lidar.no_return
        )
        self.max_speed = float(cfg.robot.max_speed)
        high = max(cfg.lidar.range_max, 1.0)
        obs_space = spaces.Box(-high, high, (self.encoder.size,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        super().__init__(venv, observation_space=obs_space, action_space=act_space)

    def layout(self) -> dict[str, Any]:
        """The manifest's ``observation`` entry."""
        cfg = self.venv.vector.config
        enc = self.encoder
        return {
            "rays": enc.rays,
            "history": 1,
            "last_action": False,
            "encoding": enc.encoding,
            "objects": enc.objects,
            "no_return": float(cfg.lidar.no_return),
        }

    def _encode(self, obs: np.ndarray) -> np.ndarray:
        """(n, rays) scans -> (n, frame) rows; an idle row (all zeros) encodes to zeros."""
        if self.encoder.encoding == "scan":
            return np.asarray(obs, np.float32)
        return encode_objects_batch(obs, self.encoder.objects, self.encoder.no_return)

    def reset(self) -> np.ndarray:
        return self._encode(self.venv.reset())

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(np.clip(np.asarray(actions, np.float32), -1.0, 1.0) * self.max_speed)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            if "terminal_observation" in info:
                info["terminal_observation"] = self._encode(info["terminal_observation"][None])[0]
        return self._encode(obs), rewards, dones, infos


def make_training_env(config: FormationTrainConfig) -> EncodedRows:
    venv = SB3VecEnv(training_scenario(config), num_worlds=config.num_worlds, seed=config.seed, num_threads=1)
    return EncodedRows(venv, config.observation)


# --------------------------------------------------------------------------- evaluation
class _ModelPolicy:
    """The in-training model as a policy on observation dicts (deterministic)."""

    def __init__(self, model: Any, normalizer: VecNormalize | None, rows: EncodedRows) -> None:
        self.model, self.normalizer, self.rows = model, normalizer, rows

    def reset(self, seed: int | None = None) -> None:
        """Feed-forward: nothing to reset."""

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not observations:
            return {}
        names = list(observations)
        obs = self.rows._encode(np.stack([observations[a] for a in names]))
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs)
        actions, _ = self.model.predict(obs, deterministic=True)
        actions = np.clip(actions, -1.0, 1.0) * self.rows.max_speed
        return dict(zip(names, actions.astype(np.float32), strict=True))


def _summary(metrics: dict[str, Any]) -> dict[str, Any]:
    """The figures the report keeps of one episode's reproduction metrics."""
    steady = metrics.get("steady_state") or {}
    events = metrics.get("events") or []
    resettle = [e.get("resettling_time") for e in events if isinstance(e, dict)]
    return {
        "settling_time": metrics.get("settling_time"),
        "steady_rms": steady.get("rms_error"),
        "final_max_abs_error": metrics.get("final_max_abs_error"),
        "collisions": (metrics.get("collisions") or {}).get("total"),
        "events": len(resettle),
        "resettled": sum(r is not None for r in resettle),
        "resettling_times": resettle,
    }


def evaluate_formation(policy_for: Any, scenario: Any, seeds: range) -> list[dict[str, Any]]:
    """Run ``policy_for(env)`` on ``scenario`` for each seed; one summary row per episode."""
    rows = []
    for seed in seeds:
        env = parallel_env(scenario_source(scenario))
        policy = policy_for(env)
        rec = run_episode(env, policy, seed)
        rows.append({"seed": seed, **_summary(compute_metrics(rec))})
        env.close()
    return rows


def aggregate(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Means over episodes (None where every value is None), and event counts."""

    def mean(key: str) -> float | None:
        values = [r[key] for r in rows if r.get(key) is not None]
        return float(np.mean(values)) if values else None

    times = [t for r in rows for t in r["resettling_times"] if t is not None]
    return {
        "episodes": len(rows),
        "steady_rms_mean": mean("steady_rms"),
        "settling_time_mean": mean("settling_time"),
        "collision_steps_mean": mean("collisions"),
        "episodes_with_collisions": sum(bool(r["collisions"]) for r in rows),
        "events": sum(r["events"] for r in rows),
        "resettled": sum(r["resettled"] for r in rows),
        "resettling_time_median": float(np.median(times)) if times else None,
    }


def test_results(policy_for: Any, ev: Any, echo: Any) -> dict[str, Any]:
    """``{"learned": ..., "thesis": ...}``: the trained policy (``policy_for(env)``) and the thesis
    controller on the held-out churn episodes (``ev.churn``, seeds ``ev.test_seeds``) and on each
    of ``ev.scenarios`` (one episode); ``echo`` gets one line per policy."""
    policies = {"learned": policy_for, "thesis": lambda env: make_policy("thesis", env)}
    results: dict[str, Any] = {}
    for name, factory in policies.items():
        churn_rows = evaluate_formation(factory, ev.churn, range(*ev.test_seeds))
        per: dict[str, Any] = {"churn": {"summary": aggregate(churn_rows), "episodes": churn_rows}}
        for scenario in ev.scenarios:
            per[scenario] = evaluate_formation(factory, scenario, [None])[0]
        results[name] = per
        echo(f"test {name}: churn {per['churn']['summary']}")
    return results


# --------------------------------------------------------------------------- training
def train_formation(
    config: FormationTrainConfig,
    out: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    command: str | None = None,
    echo: Any = print,
) -> dict[str, Any]:
    """Train the shared policy into ``out`` (module docstring); returns the final report."""
    out = Path(out)
    echo = echo or (lambda line: None)
    checkpoints = list_checkpoints(out) if out.exists() else []
    if out.exists() and any(out.iterdir()) and not (resume or force):
        raise FileExistsError(f"--out: {out} holds a run: --resume to continue it, --force to replace it")
    if resume and not checkpoints:
        raise FileExistsError(f"--resume: {out} holds no checkpoint")
    if force and out.exists():
        shutil.rmtree(out)
    make_directories(out)
    write_text_atomic(out / "config.yaml", yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False))
    set_random_seed(config.seed)
    torch.set_num_threads(config.torch_threads)
    rows = make_training_env(config)
    net = config.network
    checkpoint = checkpoints[-1] if resume else None
    if checkpoint is None:
        normalizer = (
            VecNormalize(
                rows,
                norm_obs=config.normalize.observations,
                norm_reward=config.normalize.rewards,
                clip_obs=config.normalize.clip_obs,
                gamma=float(config.hyperparameters.get("gamma", 0.99)),
            )
            if (config.normalize.observations or config.normalize.rewards)
            else None
        )
        model = build_model(
            "masked_ppo",
            normalizer or rows,
            dict(config.hyperparameters),
            net.net_arch,
            net.activation,
            net.log_std_init,
        )
        curve: list[dict[str, float]] = []
    else:
        model, normalizer, curve = load_checkpoint(
            checkpoint, "masked_ppo", rows, config.normalize.rewards, "cpu"
        )
    model.set_logger(configure(str(out / "tensorboard"), ["tensorboard"]))
    started = time.perf_counter()
    ev = config.evaluation

    def policy_factory(env: Any) -> _ModelPolicy:
        return _ModelPolicy(model, normalizer, rows)

    def validate() -> None:
        step = int(model.num_timesteps)
        summary = aggregate(evaluate_formation(policy_factory, ev.churn, range(*ev.validation_seeds)))
        lives = [e["r"] for e in (model.ep_info_buffer or [])]
        row = {
            "timesteps": step,
            "wall_s": round(time.perf_counter() - started, 1),
            "steady_rms": summary["steady_rms_mean"] if summary["steady_rms_mean"] is not None else math.nan,
            "collision_steps": summary["collision_steps_mean"] or 0.0,
            "resettled_fraction": summary["resettled"] / summary["events"] if summary["events"] else math.nan,
            "life_return_mean": float(np.mean(lives)) if lives else math.nan,
        }
        curve.append(row)
        write_curve(out / "learning_curve.csv", curve)
        echo(
            f"step {step}: steady RMS {row['steady_rms']:.4f} m, collision steps {row['collision_steps']:.1f}, re-settled {row['resettled_fraction']:.2f}"
        )

    def save_checkpoint() -> None:
        write_checkpoint(out, model, normalizer, curve, {"seed": config.seed}, config.checkpoint.keep)

    flag = StopFlag()
    start_step = int(model.num_timesteps) if checkpoint is not None else 0
    with stop_on_signals(flag):
        if checkpoint is None:
            validate()
        remaining = config.total_timesteps - start_step
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=CallbackList(
                    [
                        StopOnFlag(flag),
                        EveryNSteps(ev.every, validate, start_step, flag),
                        EveryNSteps(config.checkpoint.every, save_checkpoint, start_step, flag),
                    ]
                ),
                reset_num_timesteps=checkpoint is None,
            )
        save_checkpoint()
        if flag.is_set() and model.num_timesteps < config.total_timesteps:
            echo(f"interrupted at step {model.num_timesteps}: checkpoint written; --resume continues")
            return {"interrupted": True, "timesteps": int(model.num_timesteps)}
    if not curve or curve[-1]["timesteps"] != model.num_timesteps:
        validate()
    manifest = {
        "format": 1,
        "algorithm": "ppo",
        "observation": rows.layout(),
        "action": {"size": 2, "max_speed": rows.max_speed},
        "task": "formation",
        "learner": "all",
        "normalizer": normalizer is not None and normalizer.norm_obs,
        "timesteps": int(model.num_timesteps),
        "seed": config.seed,
        "slots": rows.venv.num_slots,
    }
    save_model(model, out / "model.zip", manifest, normalizer)
    report: dict[str, Any] = {
        "task": "formation",
        "timesteps": int(model.num_timesteps),
        "wall_s": round(time.perf_counter() - started, 1),
        "command": command if command is not None else shlex.join(sys.argv),
        "test_seeds": list(ev.test_seeds),
        "results": {},
    }
    report["results"] = test_results(lambda env: make_policy(str(out / "model.zip"), env), ev, echo)
    write_text_atomic(out / "eval.json", json.dumps(json_ready(report), indent=2))
    rows.close()
    return report
