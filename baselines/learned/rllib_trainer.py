"""``train.py --backend rllib``: task ``formation`` trained with RLlib's PPO on Ray.

``python train.py --config configs/train/formation.yaml --backend rllib [--address ADDR]
[--num-env-runners N]`` trains one shared policy (every robot -> RLlib policy ``"shared"``) on
the config's training scenario through
:class:`formation_env.integrations.rllib.FormationMultiAgentEnv`, on RLlib's current API stack
(``EnvRunner``, ``RLModule``, ``Learner``). The same train config as the SB3 backend
(:class:`baselines.learned.formation.FormationTrainConfig`) maps onto ``PPOConfig`` so:

======================================  ==============================================================
train config                            RLlib
======================================  ==============================================================
``hyperparameters.learning_rate``       ``training(lr=...)``
``gamma``, ``gae_lambda``               ``gamma``, ``lambda_``
``clip_range``                          ``clip_param`` (``vf_clip_param`` off, as SB3's default)
``n_epochs``, ``batch_size``            ``num_epochs``, ``minibatch_size`` (agent steps)
``n_steps``                             ``train_batch_size_per_learner = n_steps * num_worlds`` env
                                        steps: the world-steps of one SB3 rollout
``ent_coef``, ``vf_coef``,              ``entropy_coeff``, ``vf_loss_coeff``, ``grad_clip``
``max_grad_norm``                       (global norm); ``use_kl_loss=False`` (SB3 has no KL term)
missing hyperparameters                 SB3's PPO defaults (so one config means one setting)
``network.net_arch``, ``activation``    ``DefaultModelConfig(fcnet_hiddens, fcnet_activation)``,
                                        separate actor and critic, state-independent log-std
``network.log_std_init``                written into the fresh module's log-std (normalised units)
``observation``                         the env's ``observation`` option (``scan`` or ``objects``)
``num_worlds``                          envs per step: ``ceil(num_worlds / max(N, 1))`` on each of
                                        ``N = --num-env-runners`` runners (0: the driver samples)
``total_timesteps``                     rows, as SB3 counts them: ``env steps * K`` (``K`` the
                                        scenario's possible agents); trains until reached
``seed``                                ``debugging(seed=...)``
``normalize``                           not applied (RLlib sees the raw encoded observations and
                                        rewards); ``rllib.json`` says so under ``not_mapped``
======================================  ==============================================================

Other hyperparameters have no RLlib counterpart here and are refused (exit 2, one line).

Run directory (``--out``; the same refusals as the SB3 backend: another run there without
``--resume``/``--force``, a non-run directory, ``--resume`` without a checkpoint):
``config.yaml`` (the resolved train config), ``rllib.json`` (the PPO settings, the Ray
cluster, what was not mapped), ``checkpoints/step_<rows>/`` (RLlib's own
``Algorithm.save_to_path`` checkpoint plus ``state.json``: env steps, agent steps, rows,
iterations, wall time; the newest ``checkpoint.keep`` are kept), ``learning_curve.csv``
(steady RMS edge error, collision steps, re-settled fraction on the validation churn seeds,
mean agent return, as the SB3 backend), ``eval.json`` (the trained module, deterministic, and
the thesis controller on the held-out churn seeds and the thesis scenarios, through
:func:`baselines.learned.formation.evaluate_formation` and ``aggregate``). ``--resume`` builds
the algorithm from the config and restores the newest checkpoint
(``Algorithm.restore_from_path``). The trained module loads with
``RLModule.from_checkpoint(OUT/checkpoints/step_N/learner_group/learner/rl_module/shared)``;
``formation-env run --policy`` takes SB3 archives only.

Ray: :mod:`baselines.learned.ray_session` (a local instance, or ``--address`` to join a
cluster).
"""

from __future__ import annotations

import json
import logging
import math
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from baselines.learned.checkpoints import CHECKPOINTS, Checkpoint, list_checkpoints
from baselines.learned.curve import read_curve, write_curve
from baselines.learned.evaluation import json_ready
from baselines.learned.formation import (
    FormationTrainConfig,
    aggregate,
    evaluate_formation,
    test_results,
    training_scenario,
)
from baselines.learned.ray_session import check_address, start_ray, stop_ray
from baselines.learned.rundir import RunDirError, check_out, remove_run
from baselines.learned.signals import StopFlag, stop_on_signals
from formation_env.util.atomic import make_directories, write_text_atomic

__all__ = [
    "SB3_PPO_DEFAULTS",
    "RLlibPolicy",
    "RLlibRequestError",
    "build_ppo_config",
    "list_rllib_checkpoints",
    "ppo_settings",
    "train_formation_rllib",
]

#: SB3 PPO's defaults of the hyperparameters this backend maps.
SB3_PPO_DEFAULTS: dict[str, float] = {
    "learning_rate": 3e-4,
    "n_steps": 2048,
    "batch_size": 64,
    "n_epochs": 10,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
}
#: SB3 name -> ``PPOConfig.training`` keyword (``n_steps`` is converted, see the docstring).
_RLLIB_NAMES = {
    "learning_rate": "lr",
    "gamma": "gamma",
    "gae_lambda": "lambda_",
    "clip_range": "clip_param",
    "n_epochs": "num_epochs",
    "batch_size": "minibatch_size",
    "ent_coef": "entropy_coeff",
    "vf_coef": "vf_loss_coeff",
    "max_grad_norm": "grad_clip",
}


class RLlibRequestError(ValueError):
    """A formation config or run the RLlib backend cannot take (one line, exit 2)."""


# --------------------------------------------------------------------------- config mapping
def ppo_settings(config: FormationTrainConfig) -> dict[str, Any]:
    """``PPOConfig.training`` keywords of ``config`` (module docstring).

    Raises:
        RLlibRequestError: a hyperparameter this backend does not map.
    """
    hp = {**SB3_PPO_DEFAULTS, **config.hyperparameters}
    unknown = sorted(set(hp) - set(_RLLIB_NAMES) - {"n_steps"})
    if unknown:
        raise RLlibRequestError(
            f"hyperparameters.{unknown[0]}: no counterpart in the rllib backend "
            f"(it maps {', '.join(sorted([*_RLLIB_NAMES, 'n_steps']))})"
        )
    settings: dict[str, Any] = {_RLLIB_NAMES[k]: v for k, v in hp.items() if k in _RLLIB_NAMES}
    for name in ("lr", "gamma", "lambda_", "clip_param", "entropy_coeff", "vf_loss_coeff", "grad_clip"):
        settings[name] = float(settings[name])
    settings["num_epochs"] = int(settings["num_epochs"])
    settings["minibatch_size"] = int(settings["minibatch_size"])
    settings["train_batch_size_per_learner"] = int(hp["n_steps"]) * config.num_worlds
    settings["grad_clip_by"] = "global_norm"
    settings["use_kl_loss"] = False
    settings["vf_clip_param"] = float("inf")
    return settings


def _hidden_layers(config: FormationTrainConfig) -> list[int]:
    arch = config.network.net_arch
    if isinstance(arch, dict):
        pi, vf = arch.get("pi"), arch.get("vf", arch.get("qf"))
        if pi is None or (vf is not None and list(vf) != list(pi)):
            raise RLlibRequestError(
                "network.net_arch: the rllib backend takes one list of layer sizes for actor and critic"
            )
        return [int(n) for n in pi]
    return [int(n) for n in arch]


def env_config(config: FormationTrainConfig) -> dict[str, Any]:
    """The ``env_config`` of the training env: the resolved scenario as a mapping (no file
    needs to exist on the cluster's machines) and the observation encoding."""
    return {
        "config": training_scenario(config).model_dump(mode="json"),
        "observation": {"encoding": config.observation.encoding, "objects": config.observation.objects},
    }


def build_ppo_config(config: FormationTrainConfig, *, num_env_runners: int = 0) -> Any:
    """The ``PPOConfig`` of ``config`` (module docstring), shared policy ``"shared"``."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    from formation_env.integrations.rllib import ENV_NAME, register, shared_policy_mapping

    register()
    envs_per_runner = max(1, math.ceil(config.num_worlds / max(num_env_runners, 1)))
    model = DefaultModelConfig(
        fcnet_hiddens=_hidden_layers(config),
        fcnet_activation=config.network.activation,
        vf_share_layers=False,
        free_log_std=True,
    )
    return (
        PPOConfig()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        .environment(ENV_NAME, env_config=env_config(config), normalize_actions=True, clip_actions=False)
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=envs_per_runner,
            rollout_fragment_length="auto",
            num_cpus_per_env_runner=1,
        )
        .learners(num_learners=0)
        .training(**ppo_settings(config))
        .multi_agent(policies={"shared"}, policy_mapping_fn=shared_policy_mapping)
        .rl_module(model_config=model)
        .debugging(seed=config.seed, log_level="ERROR")
        .reporting(metrics_num_episodes_for_smoothing=20)
    )


def _set_log_std(algo: Any, value: float) -> None:
    """Fill the fresh shared module's state-independent log-std with ``value`` and push the
    weights to the env runners."""
    weights = algo.learner_group.get_weights()
    module = weights["shared"]
    keys = [k for k in module if k.endswith("log_std")]
    if not keys:
        raise RLlibRequestError("network.log_std_init: the RLlib module has no free log-std to set")
    for key in keys:
        module[key] = np.full_like(np.asarray(module[key]), float(value))
    algo.learner_group.set_weights(weights)
    algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group)


# --------------------------------------------------------------------------- checkpoints
#: The file RLlib's ``save_to_path`` writes into every complete checkpoint.
RLLIB_MARKER = "rllib_checkpoint.json"


def list_rllib_checkpoints(out: str | Path) -> list[Checkpoint]:
    """The complete RLlib checkpoints of run ``out`` (``rllib_checkpoint.json`` and
    ``state.json`` present), oldest first; ``step`` counts rows."""
    return list_checkpoints(out, RLLIB_MARKER)


def _write_checkpoint(out: Path, algo: Any, state: dict[str, Any], keep: int) -> Checkpoint:
    """``algo.save_to_path`` into a hidden sibling, ``state.json`` beside it, then renamed to
    ``step_<rows>`` (complete whenever it exists); only the newest ``keep`` stay."""
    folder = make_directories(out / CHECKPOINTS)
    final = folder / f"step_{int(state['rows'])}"
    tmp = folder / f".{final.name}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    algo.save_to_path(str(tmp.resolve()))
    (tmp / "state.json").write_text(json.dumps(state, indent=2), encoding="utf-8")
    shutil.rmtree(final, ignore_errors=True)
    tmp.rename(final)
    for old in list_rllib_checkpoints(out)[:-keep]:
        shutil.rmtree(old.path, ignore_errors=True)
    return Checkpoint(final, int(state["rows"]))


def _check_run_dir(out: Path, *, resume: bool, force: bool) -> Checkpoint | None:
    """The SB3 backend's ``--out`` rules (:func:`baselines.learned.rundir.check_out`), with
    RLlib checkpoints for ``--resume``."""
    if not resume:
        check_out(out, resume=False, force=force)
        return None
    if not (out / "config.yaml").is_file():
        raise RunDirError(f"--resume: {out} holds no run to resume (no config.yaml)")
    found = list_rllib_checkpoints(out)
    if not found:
        raise RunDirError(
            f"--resume: no RLlib checkpoint in {out / CHECKPOINTS} (was it trained with --backend sb3?)"
        )
    return found[-1]


# --------------------------------------------------------------------------- the policy
class RLlibPolicy:
    """An RLlib ``RLModule`` as a deterministic policy on observation dicts: each robot's scan
    is encoded as in training, the module's action distribution gives its mean, in RLlib's
    normalised action space ``[-1, 1]``, which is scaled to m/s (``max_speed``)."""

    def __init__(self, module: Any, env: Any, encoding: str = "scan", objects: int = 6) -> None:
        self.module = module
        self.max_speed = float(env.max_speed)
        self.encoding, self.objects = encoding, int(objects)
        self.no_return = float(env.config.lidar.no_return)

    def reset(self, seed: int | None = None) -> None:
        """Feed-forward: nothing to reset."""

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Actions (m/s, float32 ``(2,)``) of every agent in ``observations``."""
        import torch

        if not observations:
            return {}
        from formation_env.integrations.rllib import encode_observations

        encoded = encode_observations(observations, self.encoding, self.objects, self.no_return)
        names = list(encoded)
        batch = torch.as_tensor(np.stack([encoded[a] for a in names]))
        with torch.no_grad():
            out = self.module.forward_inference({"obs": batch})
            dist = self.module.get_inference_action_dist_cls().from_logits(out["action_dist_inputs"])
            actions = dist.to_deterministic().sample().numpy()
        actions = (np.clip(actions, -1.0, 1.0) * self.max_speed).astype(np.float32)
        return dict(zip(names, actions, strict=True))


# --------------------------------------------------------------------------- training
def _iteration_counts(result: dict[str, Any]) -> tuple[int, int]:
    """Env steps and agent steps sampled in one ``algo.train()`` result."""
    runners = result.get("env_runners", {})
    agents = runners.get("num_agent_steps_sampled", 0)
    counts = agents.values() if isinstance(agents, dict) else [agents]
    return _count(runners.get("num_env_steps_sampled", 0)), sum(_count(v) for v in counts)


def _count(value: Any) -> int:
    """A step count of RLlib's metrics (NaN for an agent that did not step): 0 unless finite."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return 0
    return int(number) if math.isfinite(number) else 0


def _quiet_ray_logs() -> None:
    """Errors only from Ray's and RLlib's loggers: their notices (the new API stack is on,
    internal deprecations, no GPU monitor) are not the user's to act on."""
    for name in ("ray", "ray.rllib", "ray.tune"):
        logging.getLogger(name).setLevel(logging.ERROR)


def train_formation_rllib(
    config: FormationTrainConfig,
    out: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    address: str | None = None,
    num_env_runners: int = 0,
    command: str | None = None,
    echo: Any = print,
    quiet: bool = False,
) -> dict[str, Any]:
    """Train the shared policy with RLlib into ``out`` (module docstring); returns the report
    (``eval.json``'s content, or ``{"interrupted": True, ...}`` after SIGINT/SIGTERM).

    Raises:
        RunDirError: ``out`` cannot be used as asked (nothing written).
        RLlibRequestError: a config the backend cannot map (nothing written).
        baselines.learned.ray_session.RayAddressError: ``address`` unreachable (nothing written).
    """
    out = Path(out)
    echo = echo or (lambda line: None)
    if num_env_runners < 0:
        raise RLlibRequestError(f"--num-env-runners: must be >= 0, got {num_env_runners}")
    checkpoint = _check_run_dir(out, resume=resume, force=force)
    settings = ppo_settings(config)
    if address is not None:
        check_address(address)  # before anything slow: one line and exit 2 within seconds
    ppo = build_ppo_config(config, num_env_runners=num_env_runners)
    if quiet:
        _quiet_ray_logs()
    try:
        ppo.copy(copy_frozen=False).validate()
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0]
        raise RLlibRequestError(f"RLlib refuses the PPO settings: {first}") from None
    k = len(training_scenario(config).possible_agents())
    resources = start_ray(address, quiet=quiet)
    if quiet:
        _quiet_ray_logs()
    try:
        if force and not resume:
            remove_run(out)
        make_directories(out)
        write_text_atomic(
            out / "config.yaml", yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
        )
        return _train(
            config, out, checkpoint, ppo, settings, k, resources, address, num_env_runners, command, echo
        )
    finally:
        stop_ray()


def _train(
    config: FormationTrainConfig,
    out: Path,
    checkpoint: Checkpoint | None,
    ppo: Any,
    settings: dict[str, Any],
    k: int,
    resources: dict[str, float],
    address: str | None,
    num_env_runners: int,
    command: str | None,
    echo: Any,
) -> dict[str, Any]:
    import torch

    torch.set_num_threads(config.torch_threads)
    not_mapped = [name for name in ("observations", "rewards") if getattr(config.normalize, name)]
    write_text_atomic(
        out / "rllib.json",
        json.dumps(
            json_ready(
                {
                    "backend": "rllib",
                    "address": address or "local",
                    "cluster_resources": resources,
                    "num_env_runners": num_env_runners,
                    "envs_per_env_runner": max(1, math.ceil(config.num_worlds / max(num_env_runners, 1))),
                    "slots": k,
                    "ppo": settings,
                    "not_mapped": [f"normalize.{n}" for n in not_mapped],
                }
            ),
            indent=2,
        ),
    )
    if not_mapped:
        echo(f"rllib backend: normalize.{', normalize.'.join(not_mapped)} not applied (raw encoded inputs)")
    algo = ppo.build_algo()
    if checkpoint is None:
        state: dict[str, Any] = {"env_steps": 0, "agent_steps": 0, "rows": 0, "iterations": 0, "wall_s": 0.0}
        if config.network.log_std_init is not None:
            _set_log_std(algo, config.network.log_std_init)
        curve: list[dict[str, float]] = []
    else:
        algo.restore_from_path(str(checkpoint.path.resolve()))
        state = checkpoint.state
        curve = read_curve(out / "learning_curve.csv")
        curve = [row for row in curve if row["timesteps"] <= state["rows"]]
        echo(f"resumed from {checkpoint.path} at {state['rows']} rows")
    ev = config.evaluation
    target_env_steps = math.ceil(config.total_timesteps / k)
    started = time.perf_counter() - float(state["wall_s"])
    encoding = (config.observation.encoding, config.observation.objects)
    returns: list[float] = []

    def policy_for(env: Any) -> RLlibPolicy:
        return RLlibPolicy(algo.get_module("shared"), env, *encoding)

    def validate() -> None:
        summary = aggregate(evaluate_formation(policy_for, ev.churn, range(*ev.validation_seeds)))
        row = {
            "timesteps": int(state["rows"]),
            "wall_s": round(time.perf_counter() - started, 1),
            "steady_rms": summary["steady_rms_mean"] if summary["steady_rms_mean"] is not None else math.nan,
            "collision_steps": summary["collision_steps_mean"] or 0.0,
            "resettled_fraction": summary["resettled"] / summary["events"] if summary["events"] else math.nan,
            "life_return_mean": returns[-1] if returns else math.nan,
        }
        curve.append(row)
        write_curve(out / "learning_curve.csv", curve)
        echo(
            f"rows {row['timesteps']}: steady RMS {row['steady_rms']:.4f} m, collision steps "
            f"{row['collision_steps']:.1f}, re-settled {row['resettled_fraction']:.2f}"
        )

    def save() -> Checkpoint:
        state["wall_s"] = round(time.perf_counter() - started, 1)
        return _write_checkpoint(out, algo, dict(state), config.checkpoint.keep)

    flag = StopFlag()
    iteration_s: list[float] = []
    next_eval = (state["rows"] // ev.every + 1) * ev.every
    next_save = (state["rows"] // config.checkpoint.every + 1) * config.checkpoint.every
    with stop_on_signals(flag):
        if checkpoint is None:
            validate()
        while state["env_steps"] < target_env_steps and not flag.is_set():
            tick = time.perf_counter()
            result = algo.train()
            iteration_s.append(time.perf_counter() - tick)
            env_steps, agent_steps = _iteration_counts(result)
            state["env_steps"] += env_steps
            state["agent_steps"] += agent_steps
            state["rows"] = state["env_steps"] * k
            state["iterations"] += 1
            mean_return = result.get("env_runners", {}).get("agent_episode_returns_mean")
            if isinstance(mean_return, dict) and mean_return:
                returns.append(float(np.mean(list(mean_return.values()))))
            if state["rows"] >= next_eval:
                validate()
                next_eval = (state["rows"] // ev.every + 1) * ev.every
            if state["rows"] >= next_save:
                save()
                next_save = (state["rows"] // config.checkpoint.every + 1) * config.checkpoint.every
        last = save()
        if flag.is_set() and state["env_steps"] < target_env_steps:
            echo(f"interrupted at {state['rows']} rows: checkpoint {last.path} written; --resume continues")
            algo.stop()
            return {"interrupted": True, "timesteps": int(state["rows"]), "exit_status": flag.exit_status}
    if not curve or curve[-1]["timesteps"] != state["rows"]:
        validate()
    wall = time.perf_counter() - started
    report: dict[str, Any] = {
        "task": "formation",
        "backend": "rllib",
        "timesteps": int(state["rows"]),
        "env_steps": int(state["env_steps"]),
        "agent_steps": int(state["agent_steps"]),
        "iterations": int(state["iterations"]),
        "wall_s": round(wall, 1),
        "iteration_s_mean": round(float(np.mean(iteration_s)), 3) if iteration_s else None,
        "checkpoint": str(last.path),
        "command": command if command is not None else shlex.join(sys.argv),
        "test_seeds": list(ev.test_seeds),
        "results": {},
    }
    report["results"] = test_results(policy_for, ev, echo)
    write_text_atomic(out / "eval.json", json.dumps(json_ready(report), indent=2))
    algo.stop()
    return report
