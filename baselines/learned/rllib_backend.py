"""The RLlib backend (``--backend rllib``): task ``formation`` with RLlib's PPO on Ray.

One shared policy (every robot -> RLlib module ``"shared"``) on the config's training
scenario through :class:`formation_env.integrations.rllib.FormationMultiAgentEnv`, on RLlib's
current API stack. The train config maps onto ``PPOConfig`` so:

======================================  ==============================================================
train config                            RLlib
======================================  ==============================================================
``hyperparameters.learning_rate``       ``lr``; ``gamma``, ``gae_lambda`` -> ``gamma``, ``lambda_``
``clip_range``                          ``clip_param`` (``vf_clip_param`` off, as SB3's default)
``n_epochs``, ``batch_size``            ``num_epochs``, ``minibatch_size`` (agent steps)
``n_steps``                             ``train_batch_size_per_learner = n_steps * num_worlds`` env
                                        steps: one SB3 rollout's world-steps (one iteration)
``ent_coef``, ``vf_coef``,              ``entropy_coeff``, ``vf_loss_coeff``, ``grad_clip``
``max_grad_norm``                       (global norm); ``use_kl_loss=False`` (SB3 has no KL term)
missing hyperparameters                 SB3's PPO defaults (one config means one setting)
``network.net_arch``, ``activation``    ``DefaultModelConfig(fcnet_hiddens, fcnet_activation)``,
                                        separate actor and critic, state-independent log-std
``network.log_std_init``                written into the module's log-std (after ``init_from`` too)
``observation``                         the env's ``observation`` option (``scan``, ``objects``,
                                        ``objects_range``): the SB3 rows' encoding, by its code
``action.scale``, ``dead_zone``,        the training env's ``action`` option
``dead_zone_memory``                    (:mod:`baselines.learned.rllib_env`): the action in
                                        ``[-1, 1]`` times the scale (m/s; the robot's max_speed
                                        when unset), then ``OutputDeadZone`` per robot;
                                        ``normalize_actions`` off (no rescaling by RLlib); the
                                        exported manifest carries them, as SB3's does
``init_from``                           the model file's actor and critic mapped into the module,
                                        its observation statistics folded into their first layers
                                        (:mod:`baselines.learned.rllib_start`; no clip at
                                        ``clip_obs``, statistics fixed); a manifest that does not
                                        match the config (encoding, objects, rays, net_arch,
                                        activation, action scale, normaliser) is refused, naming
                                        the file and the field
``critic_warmup``                       iterations that start before that many rows train the
                                        critic only: the actor's parameters and log-std take no
                                        gradient (:func:`train_actor`, SB3's ``freeze_actor``)
``normalize.observations``              with ``init_from``: folded (above); without it refused
                                        (no statistics to fold; RLlib's filters are not SB3's)
``normalize.rewards``                   the env's ``reward_scaling`` option: SB3 ``VecNormalize``'s
                                        reward scaling (``clip_reward`` 10), one scaler per world
                                        (:class:`~baselines.learned.rllib_env.ReturnScaler`); its
                                        statistics go into checkpoints (:data:`REWARD_STATS`)
``num_worlds``                          envs per step: ``ceil(num_worlds / max(N, 1))`` on each of
                                        ``N = --num-env-runners`` runners (0: the driver samples)
``--resources NAME=AMOUNT``             ``custom_resources_per_env_runner``: custom Ray resources each
                                        env runner needs besides its CPU, so runners start only on nodes
                                        that have them (needs ``N >= 1``; default none)
``total_timesteps``                     rows, as SB3 counts them: ``env steps * K``
``seed``                                ``debugging(seed=...)``
time-outs                               ``callbacks(on_episode_step=keep_time_outs_truncated)``: an
                                        episode that times out stays truncated for every robot
                                        (:mod:`formation_env.integrations.rllib`)
``imitation``, ``action.residual``,     refused: DAgger runs with SB3 (start from its model with
``network.critic: state``               ``init_from``); no residual policy; no state critic
======================================  ==============================================================

Other hyperparameters, a learning-rate schedule and other algorithms are refused before
anything starts. Checkpoints hold RLlib's ``Algorithm.save_to_path`` tree (``rllib/``) and
the reward scalers' statistics; the exported ``model.zip`` holds the module as the weights of
the project's PPO network (:func:`export_module`; a folded normaliser is part of the first
layer, so the manifest says ``normalizer: false``), so ``formation-env run --policy`` and
``benchmark --policies`` take it and act as training did. Ray:
:mod:`formation_env.integrations.ray_session`.
"""

from __future__ import annotations

import io
import json
import logging
import math
import zipfile
from collections import deque
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from baselines.learned.checkpoints import CheckpointLoadError
from baselines.learned.manifest import MANIFEST_MEMBER, WEIGHTS_MEMBER, check_manifest
from baselines.learned.rllib_start import init_problems, sb3_name, start_state
from baselines.learned.signals import StopFlag
from formation_env.integrations.ray_session import (
    check_address,
    check_resources,
    import_ray,
    require_resources,
    start_ray,
    stop_ray,
)
from formation_env.util.atomic import atomic_path, write_text_atomic

__all__ = ["SB3_PPO_DEFAULTS", "RLlibBackend", "env_config", "export_module", "ppo_settings", "train_actor"]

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
#: SB3 ``VecNormalize``'s defaults of the reward scaling (``clip_reward``, ``epsilon``), which
#: :func:`baselines.learned.envs.make_normalizer` keeps.
REWARD_CLIP, REWARD_EPSILON = 10.0, 1e-8
#: The reward scaler's statistics in a checkpoint folder (one entry per env runner and env).
REWARD_STATS = "reward_scaling.json"


def ppo_settings(config: Any) -> tuple[dict[str, Any], list[tuple[str, str]]]:
    """``(PPOConfig.training keywords, problems)`` of ``config`` (module docstring)."""
    hp = {**SB3_PPO_DEFAULTS, **config.hyperparameters}
    problems = [
        (
            f"hyperparameters.{name}",
            f"no counterpart in the rllib backend (it maps {', '.join(sorted(SB3_PPO_DEFAULTS))})",
        )
        for name in sorted(set(hp) - set(SB3_PPO_DEFAULTS))
    ]
    problems += [
        (f"hyperparameters.{name}", f"the rllib backend takes a number, got {hp[name]!r}")
        for name in SB3_PPO_DEFAULTS
        if name in hp and (isinstance(hp[name], bool) or not isinstance(hp[name], (int, float)))
    ]
    if problems:
        return {}, problems
    settings: dict[str, Any] = {_RLLIB_NAMES[k]: float(v) for k, v in hp.items() if k in _RLLIB_NAMES}
    settings["num_epochs"], settings["minibatch_size"] = int(hp["n_epochs"]), int(hp["batch_size"])
    settings["train_batch_size_per_learner"] = int(hp["n_steps"]) * config.num_worlds
    settings.update(grad_clip_by="global_norm", use_kl_loss=False, vf_clip_param=float("inf"))
    return settings, []


def _hidden_layers(config: Any) -> list[int] | None:
    arch = config.network.net_arch
    if isinstance(arch, dict):
        pi, vf = arch.get("pi"), arch.get("vf")
        return [int(n) for n in pi] if pi is not None and (vf is None or list(vf) == list(pi)) else None
    return [int(n) for n in arch]


def env_config(config: Any, scenario: Any) -> dict[str, Any]:
    """The ``env_config`` of the training env (:mod:`baselines.learned.rllib_env`): the
    scenario, the observation encoding, the action (scale m/s, dead zone m/s, memory steps)
    and, with ``normalize.rewards``, SB3 ``VecNormalize``'s reward scaling (``clip_reward``
    10, ``epsilon`` 1e-8, the run's ``gamma``)."""
    obs, action = config.observation, config.action
    out: dict[str, Any] = {
        "config": scenario.model_dump(mode="json"),
        "observation": {"encoding": obs.encoding, "objects": obs.objects},
        "action": {
            "scale": config.action_scale(scenario),
            "dead_zone": float(action.dead_zone),
            "dead_zone_memory": int(action.dead_zone_memory),
        },
    }
    if config.normalize.rewards:
        gamma = float({**SB3_PPO_DEFAULTS, **config.hyperparameters}["gamma"])
        out["reward_scaling"] = {"gamma": gamma, "clip": REWARD_CLIP, "epsilon": REWARD_EPSILON}
    return out


def _envs_per_runner(config: Any, runners: int) -> int:
    return max(1, math.ceil(config.num_worlds / max(runners, 1)))


class RLlibBackend:
    """Backend ``rllib`` of :func:`baselines.learned.pipeline.run_training` (module docstring)."""

    name = "rllib"
    kinds = ("formation",)

    def __init__(
        self,
        address: str | None = None,
        num_env_runners: int = 0,
        num_cpus: int | None = None,
        env_runner_resources: dict[str, float] | None = None,
    ) -> None:
        """``address``: a running cluster (None: a local instance of ``num_cpus`` CPUs);
        ``num_env_runners`` sampling actors (0: the driver samples), each needing
        ``env_runner_resources`` (custom Ray resources, ``{"sim": 1}``) besides one CPU.

        Raises:
            ValueError: bad ``env_runner_resources`` (names ``--resources``).
        """
        self.address, self.num_env_runners, self.num_cpus = address, int(num_env_runners), num_cpus
        self.env_runner_resources = check_resources(env_runner_resources, "--resources")
        self.algo: Any = None
        self.split = {"env": 0.0, "policy": 0.0, "update": 0.0}
        self.counters_ = {"env_steps": 0, "agent_steps": 0, "rows": 0, "iterations": 0}
        self._returns: list[float] = []
        self._lives: deque[float] = deque(maxlen=100)
        self._actor_trainable = True
        self._started_ray = False

    def problems(self, config: Any, target: Any) -> list[tuple[str, str]]:
        """What this backend cannot map (module docstring); nothing is started.

        Raises:
            RayUnavailable: no Ray, or nothing listens at ``address`` (one line, in seconds).
        """
        import_ray("--backend rllib")
        if self.address is not None:
            check_address(self.address)
        problems = []
        if config.algorithm not in ("masked_ppo", "ppo"):
            problems.append(("algorithm", f"the rllib backend trains PPO, got {config.algorithm}"))
        problems += ppo_settings(config)[1]
        if getattr(config, "imitation", None) is not None:
            problems.append(
                (
                    "imitation",
                    "the rllib backend runs no DAgger; train it with --backend sb3 and start from it (init_from)",
                )
            )
        if getattr(config, "init_from", None) is not None:
            problems += init_problems(config, target)
        if config.action.residual != "none":
            problems.append(
                ("action.residual", "the rllib backend trains no residual policy; use --backend sb3")
            )
        if config.network.critic != "local":
            problems.append(("network.critic", "the rllib backend has no state critic; use --backend sb3"))
        if _hidden_layers(config) is None:
            problems.append(
                ("network.net_arch", "the rllib backend takes one list of layer sizes for actor and critic")
            )
        if config.normalize.observations and getattr(config, "init_from", None) is None:
            problems.append(
                (
                    "normalize.observations",
                    "the rllib backend normalises observations only with init_from (the start's statistics, "
                    "folded into the first layers); set it false (--set normalize.observations=false)",
                )
            )
        if self.num_env_runners < 0:
            problems.append(("--num-env-runners", f"must be >= 0, got {self.num_env_runners}"))
        elif self.env_runner_resources and self.num_env_runners == 0:
            problems.append(
                (
                    "--resources",
                    "places env runners; with --num-env-runners 0 the driver samples (give N >= 1)",
                )
            )
        if not problems:
            try:
                self._ppo_config(config, target, config.seed).copy(copy_frozen=False).validate()
            except ValueError as exc:
                problems.append(
                    ("hyperparameters", f"RLlib refuses the PPO settings: {str(exc).strip().splitlines()[0]}")
                )
        return problems

    def _ppo_config(self, config: Any, scenario: Any, seed: int) -> Any:
        from ray.rllib.algorithms.ppo import PPOConfig
        from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

        from baselines.learned.rllib_env import RECIPE_ENV_NAME, register_recipe
        from formation_env.integrations.rllib import keep_time_outs_truncated, shared_policy_mapping

        register_recipe()
        model = DefaultModelConfig(
            fcnet_hiddens=_hidden_layers(config),
            fcnet_activation=config.network.activation,
            vf_share_layers=False,
            free_log_std=True,
        )
        return (
            PPOConfig()
            .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
            .environment(
                RECIPE_ENV_NAME,
                env_config=env_config(config, scenario),
                normalize_actions=False,
                clip_actions=False,
            )
            .env_runners(
                num_env_runners=self.num_env_runners,
                num_envs_per_env_runner=_envs_per_runner(config, self.num_env_runners),
                rollout_fragment_length="auto",
                num_cpus_per_env_runner=1,
                custom_resources_per_env_runner=dict(self.env_runner_resources),
            )
            .learners(num_learners=0)
            .training(**ppo_settings(config)[0])
            .multi_agent(policies={"shared"}, policy_mapping_fn=shared_policy_mapping)
            .rl_module(model_config=model)
            .callbacks(on_episode_step=keep_time_outs_truncated)
            .debugging(seed=int(seed) % 2**31, log_level="ERROR")
            .reporting(metrics_num_episodes_for_smoothing=20)
        )

    def start(self, config: Any, target: Any, checkpoint: Any, seed: int) -> None:
        """Start Ray, build the algorithm, restore the checkpoint or set the initial log-std."""
        import torch

        self.config, self.k = config, len(target.possible_agents())
        self.scenario = target
        torch.set_num_threads(config.torch_threads)
        for name in ("ray", "ray.rllib", "ray.tune"):
            logging.getLogger(name).setLevel(logging.ERROR)
        self._started_ray = start_ray(self.address, num_cpus=self.num_cpus)
        require_resources(import_ray(), self.env_runner_resources, self.address)
        self.algo = self._ppo_config(config, target, seed).build_algo()
        if checkpoint is not None:
            try:
                self.algo.restore_from_path(str((checkpoint.path / "rllib").resolve()))
                stats = checkpoint.path / REWARD_STATS
                if stats.is_file():
                    self._foreach_env_runner(
                        _load_scaler_states, json.loads(stats.read_text(encoding="utf-8"))
                    )
            except Exception as exc:
                raise CheckpointLoadError(
                    f"checkpoint {checkpoint.path} does not load as an RLlib PPO: {exc}"
                ) from None
            self.counters_ = {k: int(checkpoint.state.get(k, 0)) for k in self.counters_}
            return
        init_from, log_std = getattr(config, "init_from", None), config.network.log_std_init
        if init_from is None and log_std is None:
            return
        weights = self.algo.learner_group.get_weights()
        if init_from is not None:
            weights["shared"] = start_state(weights["shared"], init_from)
        if log_std is not None:
            for key in [k for k in weights["shared"] if k.endswith("log_std")]:
                weights["shared"][key] = np.full_like(np.asarray(weights["shared"][key]), log_std)
        self.algo.learner_group.set_weights(weights)
        self.algo.env_runner_group.sync_weights(from_worker_or_learner_group=self.algo.learner_group)

    def _foreach_env_runner(self, func: Any, *args: Any) -> list[Any]:
        """``func(runner, *args)`` on every env runner (the driver's included)."""
        return list(self.algo.env_runner_group.foreach_env_runner(partial(func, *args) if args else func))

    @property
    def step(self) -> int:
        return int(self.counters_["rows"])

    def rollout_size(self) -> tuple[int, str]:
        """Rows one iteration adds as asked of RLlib (``n_steps * num_worlds`` env steps times
        the slots); RLlib may sample a few more."""
        n_steps = int(self.config.hyperparameters.get("n_steps", SB3_PPO_DEFAULTS["n_steps"]))
        worlds = self.config.num_worlds
        return n_steps * worlds * self.k, f"n_steps {n_steps} x {worlds} worlds x {self.k} slots"

    def attach(self, out: Path) -> None:
        """RLlib writes nothing into the run folder but checkpoints."""

    def learn(self, until: int, flag: StopFlag) -> None:
        """``algo.train()`` iterations until ``until`` rows or ``flag``; an iteration that
        starts inside ``critic_warmup`` rows trains the critic only (:func:`train_actor`)."""
        import time

        warmup_end = int(getattr(self.config, "critic_warmup", 0) or 0)
        while self.step < until and not flag.is_set():
            self._train_actor(self.step >= warmup_end)
            tick = time.perf_counter()
            result = self.algo.train()
            self.split["update"] += time.perf_counter() - tick
            runners = result.get("env_runners", {})
            agents = runners.get("num_agent_steps_sampled", 0)
            c = self.counters_
            c["env_steps"] += _count(runners.get("num_env_steps_sampled", 0))
            c["agent_steps"] += sum(
                _count(v) for v in (agents.values() if isinstance(agents, dict) else [agents])
            )
            c["rows"], c["iterations"] = c["env_steps"] * self.k, c["iterations"] + 1
            mean = runners.get("agent_episode_returns_mean")
            if isinstance(mean, dict) and mean:
                self._returns.append(float(np.mean(list(mean.values()))))
            self._lives.extend(v for part in self._foreach_env_runner(_drain_life_returns) for v in part)

    def _train_actor(self, trainable: bool) -> None:
        if self._actor_trainable != trainable:
            self.algo.learner_group.foreach_learner(partial(train_actor, trainable=trainable))
            self._actor_trainable = trainable

    def rollout(self) -> dict[str, float]:
        """``return_mean``: the task (unscaled) return of the last 100 robot lives that ended in
        training, as SB3's episode buffer means its rows' episodes (RLlib's own mean, of
        scaled rewards with ``normalize.rewards``, when no life has ended yet; nan before)."""
        if self._lives:
            return {"return_mean": float(np.mean(self._lives))}
        return {"return_mean": self._returns[-1] if self._returns else math.nan}

    def record(self, prefix: str, figures: dict[str, Any]) -> None:
        """RLlib keeps its own metrics; nothing to log here."""

    def predict(self, observations: np.ndarray) -> np.ndarray:
        """The module's deterministic actions (its Gaussian means), clipped to ``[-1, 1]``."""
        import torch

        module = self.algo.get_module("shared")
        with torch.no_grad():
            out = module.forward_inference({"obs": torch.as_tensor(np.asarray(observations, np.float32))})
            dist = module.get_inference_action_dist_cls().from_logits(out["action_dist_inputs"])
            actions = dist.to_deterministic().sample().numpy()
        return np.clip(actions.astype(np.float32), -1.0, 1.0)

    def save(self, folder: Path) -> None:
        """RLlib's ``save_to_path`` tree (``rllib/``) and, with ``normalize.rewards``, the
        reward scalers' statistics (:data:`REWARD_STATS`; RLlib does not save env state)."""
        self.algo.save_to_path(str((folder / "rllib").resolve()))
        states = {k: v for part in self._foreach_env_runner(_scaler_states) for k, v in part.items()}
        if states:
            write_text_atomic(folder / REWARD_STATS, json.dumps(states, indent=1) + "\n")

    def counters(self) -> dict[str, Any]:
        return dict(self.counters_)

    def export(self, path: Path, manifest: dict[str, Any]) -> None:
        """``model.zip`` (:func:`export_module`); a normaliser folded into the first layer
        (``init_from``) makes it a model without one (``normalizer`` false; the manifest's
        ``observation_normalizer`` says where it went)."""
        manifest = dict(manifest)
        if manifest.get("normalizer"):
            manifest["normalizer"] = False
            manifest["observation_normalizer"] = "folded into the first layer (unclipped)"
        export_module(self.algo.learner_group.get_weights()["shared"], path, manifest)

    def close(self) -> None:
        if self.algo is not None:
            self.algo.stop()
        if self._started_ray:
            stop_ray()


#: Prefixes of the RLlib module's actor parameters (the mean action's layers and the log-std).
ACTOR_PARAMETERS = ("encoder.actor_encoder.", "pi.")


def train_actor(learner: Any, trainable: bool, module_id: str = "shared") -> None:
    """Let the learner's PPO update train the actor and log-std of ``module_id`` or not.

    ``trainable=False`` is the critic warm-up, SB3's ``freeze_actor``: the actor's parameters
    get no gradient (``requires_grad`` off), RLlib's ``postprocess_gradients`` drops the empty
    ones, so the global-norm clip is the critic's alone and Adam neither moves the actor nor
    keeps moments for it; the critic's loss is PPO's value loss as always.
    """
    for name, parameter in learner.module[module_id].named_parameters():
        if name.startswith(ACTOR_PARAMETERS):
            parameter.requires_grad_(trainable)


def _envs_of(runner: Any) -> list[Any]:
    vector = getattr(runner, "env", None)
    return [getattr(e, "unwrapped", e) for e in getattr(vector, "envs", None) or []]


def _drain_life_returns(runner: Any) -> list[float]:
    """The life returns the runner's envs gathered since the last call (they are cleared)."""
    out: list[float] = []
    for env in _envs_of(runner):
        lives = getattr(env, "life_returns", None)
        if lives:
            out += lives
            lives.clear()
    return out


def _scaler_states(runner: Any) -> dict[str, Any]:
    """``{"RUNNER/ENV": statistics}`` of the reward scalers of one env runner's envs."""
    states = {}
    for k, env in enumerate(_envs_of(runner)):
        state = env.scaler_state() if hasattr(env, "scaler_state") else None
        if state is not None:
            states[f"{runner.worker_index or 0}/{k}"] = state
    return states


def _load_scaler_states(states: dict[str, Any], runner: Any) -> None:
    for k, env in enumerate(_envs_of(runner)):
        if hasattr(env, "load_scaler_state"):
            env.load_scaler_state(states.get(f"{runner.worker_index or 0}/{k}"))


def _count(value: Any) -> int:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return 0
    return int(number) if math.isfinite(number) else 0


def export_module(state: dict[str, Any], path: Path, manifest: dict[str, Any]) -> Path:
    """Write an RLlib PPO module's weights as the project's weights-only model archive.

    Args:
        state: the module's ``state_dict()`` (separate actor and critic encoders, free log-std).
        path: the ``.zip`` to write (atomically).
        manifest: a complete manifest (``algorithm`` ``ppo``, ``network``, ``observation`` with
            ``size``/``low``/``high``, ``normalizer`` false).

    Raises:
        ValueError: a bad manifest, or module weights that do not map onto the network.
    """
    import torch

    complete = check_manifest(manifest)
    weights = {}
    for name, tensor in state.items():
        target = sb3_name(name)
        if target is not None:
            weights[target] = torch.as_tensor(np.asarray(tensor)).clone()
    if "log_std" not in weights or "action_net.weight" not in weights:
        raise ValueError(f"module: not an RLlib PPO module with a free log-std, got {sorted(state)[:6]}")
    buffer = io.BytesIO()
    torch.save(weights, buffer)
    with (
        atomic_path(Path(path), suffix=".zip") as tmp,
        zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as archive,
    ):
        archive.writestr(MANIFEST_MEMBER, json.dumps(complete, indent=2, sort_keys=True) + "\n")
        archive.writestr(WEIGHTS_MEMBER, buffer.getvalue())
    return Path(path)
