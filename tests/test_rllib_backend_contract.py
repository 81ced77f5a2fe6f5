"""The rllib backend's pure parts, without a running Ray (``baselines/learned/rllib_backend.py``):

* the PPO settings of the module docstring's mapping table (SB3 names -> RLlib names, SB3's
  defaults where a config is silent), hidden layers, envs per runner;
* the refusals of :meth:`RLlibBackend.problems`, each naming its field;
* what ``learn`` counts from RLlib's result dicts (rows = env steps x slots), the critic
  warm-up's freezing of the real RLlib module's actor parameters, and ``return_mean``,
  driven by a stand-in algorithm that returns RLlib-shaped results;
* ``predict`` (deterministic Gaussian means, clipped to [-1, 1]) of a real RLlib PPO module,
  and ``export_module``'s ``model.zip`` acting as that module through the project's loader.
"""

from __future__ import annotations

import json
import math
import zipfile
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("ray")

from baselines.learned.config import load_train_config, resolve
from baselines.learned.rllib_backend import (
    SB3_PPO_DEFAULTS,
    RLlibBackend,
    _envs_per_runner,
    _hidden_layers,
    export_module,
    ppo_settings,
    train_actor,
)
from baselines.learned.signals import StopFlag


def _config(*overrides: str):
    return resolve(load_train_config("formation_rllib", overrides=list(overrides)))


# --------------------------------------------------------------------------- settings
def test_ppo_settings_map_the_config_onto_rllib_names_with_sb3_defaults() -> None:
    config, _ = (
        _config()
    )  # n_steps 128, batch 1024, 5 epochs, lr 3e-4, 8 worlds; vf_coef, max_grad_norm unset
    settings, problems = ppo_settings(config)
    assert problems == []
    assert settings == {
        "lr": 3e-4,
        "gamma": 0.99,
        "lambda_": 0.95,
        "clip_param": 0.2,
        "num_epochs": 5,
        "minibatch_size": 1024,
        "entropy_coeff": 0.0,
        "vf_loss_coeff": 0.5,  # SB3's default
        "grad_clip": 0.5,  # SB3's default max_grad_norm
        "train_batch_size_per_learner": 128 * 8,
        "grad_clip_by": "global_norm",
        "use_kl_loss": False,
        "vf_clip_param": math.inf,
    }
    assert type(settings["num_epochs"]) is int and type(settings["minibatch_size"]) is int


def test_ppo_settings_of_an_empty_section_are_sb3_ppo_defaults() -> None:
    settings, _ = ppo_settings(SimpleNamespace(hyperparameters={}, num_worlds=3))
    assert settings["train_batch_size_per_learner"] == 2048 * 3
    assert (settings["num_epochs"], settings["minibatch_size"], settings["lr"]) == (10, 64, 3e-4)
    assert SB3_PPO_DEFAULTS["n_steps"] == 2048 and SB3_PPO_DEFAULTS["batch_size"] == 64


def test_ppo_settings_refuse_unmapped_names_and_non_numbers() -> None:
    settings, problems = ppo_settings(
        SimpleNamespace(hyperparameters={"target_kl": 0.01, "gamma": True, "lr": "x"}, num_worlds=1)
    )
    mapped = ", ".join(sorted(SB3_PPO_DEFAULTS))
    assert settings == {}
    assert problems == [
        ("hyperparameters.lr", f"no counterpart in the rllib backend (it maps {mapped})"),
        ("hyperparameters.target_kl", f"no counterpart in the rllib backend (it maps {mapped})"),
        ("hyperparameters.gamma", "the rllib backend takes a number, got True"),
    ]


@pytest.mark.parametrize(
    ("net_arch", "hidden"),
    [
        ([64, 32], [64, 32]),
        ({"pi": [16, 8], "vf": [16, 8]}, [16, 8]),
        ({"pi": [16]}, [16]),
        ({"pi": [16], "vf": [8]}, None),
        ({"vf": [8]}, None),
    ],
)
def test_hidden_layers_are_one_list_for_actor_and_critic(net_arch, hidden) -> None:
    assert _hidden_layers(SimpleNamespace(network=SimpleNamespace(net_arch=net_arch))) == hidden


@pytest.mark.parametrize(
    ("worlds", "runners", "envs"), [(8, 0, 8), (8, 1, 8), (8, 3, 3), (8, 4, 2), (8, 16, 1), (1, 0, 1)]
)
def test_envs_per_runner_spread_the_worlds(worlds, runners, envs) -> None:
    assert _envs_per_runner(SimpleNamespace(num_worlds=worlds), runners) == envs


# --------------------------------------------------------------------------- construction, problems
def test_a_new_backend_holds_its_options_and_has_counted_nothing() -> None:
    backend = RLlibBackend()
    assert (backend.address, backend.num_env_runners, backend.num_cpus, backend.env_runner_resources) == (
        None,
        0,
        None,
        {},
    )
    backend = RLlibBackend("10.0.0.1:6379", num_env_runners="2", num_cpus=4, env_runner_resources={"sim": 1})
    assert (backend.address, backend.num_env_runners, backend.num_cpus) == ("10.0.0.1:6379", 2, 4)
    assert backend.env_runner_resources == {"sim": 1.0}
    assert backend.counters() == {"env_steps": 0, "agent_steps": 0, "rows": 0, "iterations": 0}
    assert backend.step == 0 and math.isnan(backend.rollout()["return_mean"])


def test_bad_env_runner_resources_name_the_option() -> None:
    with pytest.raises(ValueError, match=r"^--resources: GPU is Ray's own resource, not a custom one$"):
        RLlibBackend(env_runner_resources={"GPU": 1})


def test_the_shipped_rllib_config_has_no_problems() -> None:
    config, scenario = _config()
    assert RLlibBackend().problems(config, scenario) == []


def test_problems_name_every_field_the_backend_cannot_map() -> None:
    config, scenario = _config(
        "action.residual=thesis",
        "network.critic=state",
        "network.net_arch={pi: [8], vf: [4]}",
        "normalize.observations=true",
    )
    problems = RLlibBackend(num_env_runners=-1).problems(config, scenario)
    assert problems == [
        ("action.residual", "the rllib backend trains no residual policy; use --backend sb3"),
        ("network.critic", "the rllib backend has no state critic; use --backend sb3"),
        ("network.net_arch", "the rllib backend takes one list of layer sizes for actor and critic"),
        (
            "normalize.observations",
            "the rllib backend normalises observations only with init_from (the start's statistics, "
            "folded into the first layers); set it false (--set normalize.observations=false)",
        ),
        ("--num-env-runners", "must be >= 0, got -1"),
    ]


def test_resources_without_env_runners_are_a_problem() -> None:
    config, scenario = _config()
    problems = RLlibBackend(env_runner_resources={"sim": 1}).problems(config, scenario)
    assert problems == [
        ("--resources", "places env runners; with --num-env-runners 0 the driver samples (give N >= 1)")
    ]
    assert RLlibBackend(num_env_runners=2, env_runner_resources={"sim": 1}).problems(config, scenario) == []


def test_rollout_size_is_n_steps_times_worlds_times_slots() -> None:
    config, scenario = _config()
    backend = RLlibBackend()
    backend.config, backend.k = config, len(scenario.possible_agents())  # what start() sets
    assert backend.k == 12
    assert backend.rollout_size() == (128 * 8 * 12, "n_steps 128 x 8 worlds x 12 slots")
    config, _ = _config("hyperparameters={}", "num_worlds=2")
    backend.config = config
    assert backend.rollout_size() == (2048 * 2 * 12, "n_steps 2048 x 2 worlds x 12 slots")


# --------------------------------------------------------------------------- an RLlib module
def _module(obs_size: int = 3, hidden=(4,)):
    """A real RLlib PPO module as the backend's ``DefaultModelConfig`` builds it (no Ray needed)."""
    import gymnasium as gym
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    spec = RLModuleSpec(
        module_class=DefaultPPOTorchRLModule,
        observation_space=gym.spaces.Box(-10.0, 10.0, (obs_size,), np.float32),
        action_space=gym.spaces.Box(-1.0, 1.0, (2,), np.float32),
        model_config={
            "fcnet_hiddens": list(hidden),
            "fcnet_activation": "tanh",
            "vf_share_layers": False,
            "free_log_std": True,
        },
    )
    return spec.build()


class _Algo:
    """A stand-in RLlib ``Algorithm``: scripted ``train()`` results, one learner holding
    ``module``, env runners whose envs gather ``life_returns``."""

    def __init__(self, results, module=None, lives=()) -> None:
        self.results = list(results)
        self.module = module
        self.learner = SimpleNamespace(module={"shared": module})
        self.trainable: list[bool] = []
        env = SimpleNamespace(life_returns=[])
        self.env = env
        self.lives = [list(x) for x in lives]
        runner = SimpleNamespace(worker_index=0, env=SimpleNamespace(envs=[SimpleNamespace(unwrapped=env)]))
        self.env_runner_group = SimpleNamespace(foreach_env_runner=lambda f: [f(runner)])
        self.learner_group = SimpleNamespace(foreach_learner=self._foreach_learner)

    def _foreach_learner(self, func):
        self.trainable.append(func.keywords["trainable"])
        if self.module is not None:
            func(self.learner)
        return []

    def train(self):
        if self.lives:
            self.env.life_returns.extend(self.lives.pop(0))
        return self.results.pop(0)

    def get_module(self, name):
        assert name == "shared"
        return self.module


def _started(algo, k: int, warmup: int = 0) -> RLlibBackend:
    backend = RLlibBackend()
    backend.config, backend.k, backend.algo = (
        SimpleNamespace(critic_warmup=warmup),
        k,
        algo,
    )  # as start() sets them
    return backend


def test_learn_counts_rows_as_env_steps_times_slots_from_rllibs_results() -> None:
    results = [
        {
            "env_runners": {
                "num_env_steps_sampled": 40,
                "num_agent_steps_sampled": {"nexus_1": 30, "nexus_2": 25},
            }
        },
        {"env_runners": {"num_env_steps_sampled": 41.0, "num_agent_steps_sampled": 70}},
        {
            "env_runners": {
                "num_env_steps_sampled": float("nan"),
                "num_agent_steps_sampled": {"nexus_1": None},
            }
        },
        {},  # an iteration that reports no sampling adds no steps
    ]
    backend = _started(_Algo(results), k=3)
    backend.learn(10**9, _StopAfter(4))
    assert backend.counters() == {"env_steps": 81, "agent_steps": 125, "rows": 243, "iterations": 4}
    assert backend.step == 243


class _StopAfter(StopFlag):
    """A stop flag that is set after ``n`` checks (iterations)."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.left = n

    def is_set(self) -> bool:
        self.left -= 1
        return self.left < 0


def test_learn_stops_at_the_budget_and_at_the_flag() -> None:
    results = [{"env_runners": {"num_env_steps_sampled": 10}} for _ in range(5)]
    backend = _started(_Algo(results), k=2)
    backend.learn(40, StopFlag())  # 20 rows an iteration: two iterations reach 40
    assert backend.counters()["iterations"] == 2 and backend.step == 40
    flag = StopFlag()
    flag.set(2)
    backend.learn(10**6, flag)
    assert backend.counters()["iterations"] == 2


def test_return_mean_is_rllibs_until_a_life_ends_then_the_last_lives() -> None:
    results = [
        {
            "env_runners": {
                "num_env_steps_sampled": 5,
                "agent_episode_returns_mean": {"nexus_1": 1.0, "nexus_2": 4.0},
            }
        },
        {"env_runners": {"num_env_steps_sampled": 5, "agent_episode_returns_mean": {"nexus_1": 9.0}}},
    ]
    algo = _Algo(results, lives=[[], [2.0, 3.0]])
    backend = _started(algo, k=1)
    backend.learn(5, StopFlag())
    assert backend.rollout() == {"return_mean": 2.5}  # RLlib's mean over agents; no life ended yet
    backend.learn(10, StopFlag())
    assert backend.rollout() == {"return_mean": 2.5}  # the lives that ended: (2 + 3) / 2
    assert algo.env.life_returns == []  # drained


def test_the_critic_warmup_freezes_the_actor_of_the_rllib_module_until_it_ends() -> None:
    module = _module()
    results = [{"env_runners": {"num_env_steps_sampled": 40}} for _ in range(4)]
    algo = _Algo(results, module)
    backend = _started(algo, k=2, warmup=100)  # 80 rows an iteration: steps 0, 80 warm up
    backend.learn(160, StopFlag())
    assert algo.trainable == [False]  # asked once, at the first iteration
    frozen = {n for n, p in module.named_parameters() if not p.requires_grad}
    assert frozen == {
        "encoder.actor_encoder.net.mlp.0.weight",
        "encoder.actor_encoder.net.mlp.0.bias",
        "pi.net.mlp.0.weight",
        "pi.net.mlp.0.bias",
        "pi.log_std",
    }
    backend.learn(320, StopFlag())
    assert algo.trainable == [False, True]  # and once more when the warm-up is over
    assert all(p.requires_grad for p in module.parameters())


def test_train_actor_leaves_the_critic_trainable() -> None:
    module = _module()
    train_actor(SimpleNamespace(module={"shared": module}), trainable=False)
    critic = [n for n, p in module.named_parameters() if n.startswith(("encoder.critic_encoder.", "vf."))]
    assert critic and all(dict(module.named_parameters())[n].requires_grad for n in critic)


def _set_weights(module, seed: int = 0, action_bias=(0.0, 0.0)) -> None:
    import torch

    rng = np.random.default_rng(seed)
    state = module.state_dict()
    with torch.no_grad():
        for name, value in state.items():
            if name.endswith(("weight", "bias", "log_std")):
                value.copy_(torch.as_tensor(rng.uniform(-1.0, 1.0, tuple(value.shape))))
        state["pi.net.mlp.0.bias"].copy_(torch.as_tensor(action_bias))


def _by_hand(module, observations: np.ndarray) -> np.ndarray:
    """The actor's mean: tanh hidden layer, then the linear action layer (float64)."""
    s = {k: v.detach().numpy().astype(np.float64) for k, v in module.state_dict().items()}
    h = np.tanh(
        observations @ s["encoder.actor_encoder.net.mlp.0.weight"].T
        + s["encoder.actor_encoder.net.mlp.0.bias"]
    )
    return h @ s["pi.net.mlp.0.weight"].T + s["pi.net.mlp.0.bias"]


def test_predict_is_the_modules_mean_action_clipped_to_the_box() -> None:
    module = _module()
    _set_weights(module, seed=1, action_bias=(3.0, -3.0))  # means beyond the box
    backend = _started(_Algo([], module), k=1)
    observations = np.random.default_rng(2).uniform(-2.0, 2.0, (6, 3))
    mean = _by_hand(module, observations)
    assert (mean[:, 0] > 1).all() and (mean[:, 1] < -1).all()
    actions = backend.predict(observations)
    assert actions.dtype == np.float32 and actions.shape == (6, 2)
    np.testing.assert_array_equal(actions, np.tile(np.float32([1.0, -1.0]), (6, 1)))
    _set_weights(module, seed=3)
    inside = np.clip(_by_hand(module, observations), -1.0, 1.0)
    np.testing.assert_allclose(backend.predict(observations), inside, atol=1e-6)


def _manifest(obs_size: int, hidden) -> dict:
    from baselines.learned.pipeline import manifest_of

    config, scenario = _config(
        f"network.net_arch={list(hidden)}", "observation.objects=1", "observation.encoding=objects"
    )
    manifest = manifest_of(config, scenario, 7)
    assert manifest["observation"]["size"] == obs_size
    return manifest


def test_an_exported_module_acts_as_the_module_through_the_project_loader(tmp_path) -> None:
    from baselines.learned import load_model

    module = _module(obs_size=3, hidden=(4,))
    _set_weights(module, seed=4)
    backend = _started(_Algo([], module), k=1)
    path = export_module(module.state_dict(), tmp_path / "model.zip", _manifest(3, [4]))
    assert path == tmp_path / "model.zip"
    model = load_model(path)
    observations = np.random.default_rng(5).uniform(-1.0, 1.0, (8, 3))
    np.testing.assert_allclose(model.predict(observations), backend.predict(observations), atol=1e-6)
    assert model.manifest["timesteps"] == 7 and model.normalizer is None


def test_an_exported_archive_is_laid_out_as_the_shipped_model_files(tmp_path) -> None:
    from pathlib import Path

    from baselines.learned.manifest import MANIFEST_MEMBER, WEIGHTS_MEMBER

    module = _module()
    path = export_module(module.state_dict(), tmp_path / "model.zip", _manifest(3, [4]))
    shipped = Path(__file__).resolve().parents[1] / "results" / "train" / "formation_dagger" / "model.zip"
    for archive_path in (shipped, path):
        with zipfile.ZipFile(archive_path) as archive:
            text = archive.read(MANIFEST_MEMBER).decode()
            assert text == json.dumps(json.loads(text), indent=2, sort_keys=True) + "\n"
            assert archive.getinfo(MANIFEST_MEMBER).compress_type == zipfile.ZIP_DEFLATED
            assert WEIGHTS_MEMBER in archive.namelist()


def test_export_refuses_a_module_without_a_free_log_std(tmp_path) -> None:
    state = {k: v for k, v in _module().state_dict().items() if k != "pi.log_std"}
    with pytest.raises(ValueError) as caught:
        export_module(state, tmp_path / "model.zip", _manifest(3, [4]))
    assert str(caught.value) == (
        f"module: not an RLlib PPO module with a free log-std, got {sorted(state)[:6]}"
    )
    assert not (tmp_path / "model.zip").exists()


# --------------------------------------------------------------------------- start from a checkpoint
class _Restorable(_Algo):
    """A built algorithm that records its restores and saves; two env runners (the driver's
    and a remote one), each with a recipe env holding a real reward scaler."""

    def __init__(self, fail: bool = False) -> None:
        super().__init__([])
        from baselines.learned.rllib_env import ReturnScaler

        self.fail, self.restored, self.saved = fail, [], []
        self.envs = {}
        runners = []
        for index in (0, 1):
            env = SimpleNamespace(scaler=ReturnScaler(4), life_returns=[])
            env.scaler_state = env.scaler.state
            env.load_scaler_state = env.scaler.load_state
            self.envs[index] = env
            runners.append(SimpleNamespace(worker_index=index, env=SimpleNamespace(envs=[env])))
        self.synced = []
        self.env_runner_group = SimpleNamespace(
            foreach_env_runner=lambda f: [f(r) for r in runners],
            sync_weights=lambda from_worker_or_learner_group: self.synced.append(
                from_worker_or_learner_group
            ),
        )
        self.weights = {"shared": {k: v.numpy().copy() for k, v in _module().state_dict().items()}}
        self.learner_group = SimpleNamespace(
            get_weights=lambda: {m: dict(w) for m, w in self.weights.items()},
            set_weights=lambda weights: setattr(self, "weights", weights),
        )

    def restore_from_path(self, path: str) -> None:
        if self.fail:
            raise RuntimeError("no such tree")
        self.restored.append(path)

    def save_to_path(self, path: str) -> None:
        self.saved.append(path)


@pytest.fixture
def offline(monkeypatch):
    """``RLlibBackend.start`` with Ray's start and the algorithm's build stood in for:
    ``install(algo)`` makes ``build_algo()`` return ``algo``."""
    import logging

    from baselines.learned import rllib_backend

    for name in ("ray", "ray.rllib", "ray.tune"):
        monkeypatch.setattr(logging.getLogger(name), "level", logging.getLogger(name).level)
    monkeypatch.setattr(rllib_backend, "start_ray", lambda address, num_cpus=None: False)
    monkeypatch.setattr(rllib_backend, "require_resources", lambda ray, resources, address: None)
    monkeypatch.setattr(rllib_backend, "import_ray", lambda what="": None)

    def install(algo):
        monkeypatch.setattr(
            RLlibBackend,
            "_ppo_config",
            lambda self, config, scenario, seed: SimpleNamespace(build_algo=lambda: algo),
        )

    return install


def _checkpoint(folder, **state):
    from baselines.learned.checkpoints import STATE, Checkpoint

    folder.mkdir(parents=True, exist_ok=True)
    (folder / STATE).write_text(json.dumps(state))
    return Checkpoint(folder, int(state.get("timesteps", 0)))


def test_a_checkpoint_restores_rllibs_tree_the_reward_scalers_and_the_counters(offline, tmp_path) -> None:
    import logging

    config, scenario = _config()
    first = _Restorable()
    offline(first)
    backend = RLlibBackend()
    before = first.weights["shared"]
    backend.start(config, scenario, None, seed=0)  # a fresh start: log_std_init -1 goes into the module
    np.testing.assert_array_equal(first.weights["shared"]["pi.log_std"], [-1.0, -1.0])
    for name, value in before.items():
        if name != "pi.log_std":
            np.testing.assert_array_equal(first.weights["shared"][name], value)
    assert first.synced == [first.learner_group]  # the env runners act with the new log-std
    first.envs[0].scaler.load_state({"mean": 0.5, "var": 2.0, "count": 30.0})
    first.envs[1].scaler.load_state({"mean": -1.0, "var": 4.0, "count": 7.0})
    folder = tmp_path / "checkpoints" / "step_96"
    folder.mkdir(parents=True)
    backend.save(folder)
    assert first.saved == [str((folder / "rllib").resolve())]
    assert json.loads((folder / "reward_scaling.json").read_text()) == {
        "0/0": {"mean": 0.5, "var": 2.0, "count": 30.0},
        "1/0": {"mean": -1.0, "var": 4.0, "count": 7.0},
    }

    second = _Restorable()
    offline(second)
    resumed = RLlibBackend()
    checkpoint = _checkpoint(folder, timesteps=96, env_steps=8, agent_steps=90, rows=96, iterations=2)
    resumed.start(config, scenario, checkpoint, seed=0)
    assert second.restored == [str((folder / "rllib").resolve())]
    assert second.envs[0].scaler.state() == {"mean": 0.5, "var": 2.0, "count": 30.0}
    assert second.envs[1].scaler.state() == {"mean": -1.0, "var": 4.0, "count": 7.0}
    assert resumed.counters() == {"env_steps": 8, "agent_steps": 90, "rows": 96, "iterations": 2}
    assert resumed.step == 96 and resumed.k == 12
    assert all(logging.getLogger(n).level == logging.ERROR for n in ("ray", "ray.rllib", "ray.tune"))


def test_a_checkpoint_that_does_not_load_is_named(offline, tmp_path) -> None:
    from baselines.learned.checkpoints import CheckpointLoadError

    config, scenario = _config()
    offline(_Restorable(fail=True))
    checkpoint = _checkpoint(tmp_path / "step_8", timesteps=8)
    with pytest.raises(CheckpointLoadError) as caught:
        RLlibBackend().start(config, scenario, checkpoint, seed=0)
    assert str(caught.value) == f"checkpoint {checkpoint.path} does not load as an RLlib PPO: no such tree"


def test_the_ppo_config_is_the_mapping_tables() -> None:
    from baselines.learned.rllib_backend import env_config
    from baselines.learned.rllib_env import RECIPE_ENV_NAME
    from formation_env.integrations.rllib import keep_time_outs_truncated, shared_policy_mapping

    config, scenario = _config()  # 8 worlds
    ppo = RLlibBackend(num_env_runners=3, env_runner_resources={"sim": 1})._ppo_config(
        config, scenario, 2**31 + 5
    )
    assert ppo.env == RECIPE_ENV_NAME and ppo.env_config == env_config(config, scenario)
    assert (ppo.normalize_actions, ppo.clip_actions) == (False, False)
    assert set(ppo.policies) == {"shared"} and ppo.policy_mapping_fn is shared_policy_mapping
    assert (ppo.num_env_runners, ppo.num_envs_per_env_runner, ppo.num_cpus_per_env_runner) == (3, 3, 1)
    assert ppo.custom_resources_per_env_runner == {"sim": 1.0} and ppo.num_learners == 0
    assert ppo.seed == 5  # the seed modulo 2**31
    assert (ppo.lr, ppo.train_batch_size_per_learner, ppo.minibatch_size) == (3e-4, 1024, 1024)
    model = ppo.model_config
    assert (model["fcnet_hiddens"], model["fcnet_activation"]) == ([128, 128], "tanh")
    assert (model["vf_share_layers"], model["free_log_std"]) == (False, True)
    assert ppo.callbacks_on_episode_step is keep_time_outs_truncated


def test_a_start_from_a_model_file_puts_its_actor_into_the_module(offline) -> None:
    from pathlib import Path

    from baselines.learned.rllib_start import start_state

    config, scenario = resolve(load_train_config("formation_dagger_ppo_rllib"))
    algo = _Restorable()
    fresh = {k: v.numpy().copy() for k, v in _module(24, (256, 256)).state_dict().items()}
    algo.weights = {"shared": dict(fresh)}
    offline(algo)
    RLlibBackend().start(config, scenario, None, seed=0)
    want = start_state(fresh, Path(config.init_from))
    for name in ("encoder.actor_encoder.net.mlp.0.weight", "pi.net.mlp.0.bias", "vf.net.mlp.0.weight"):
        np.testing.assert_array_equal(algo.weights["shared"][name], want[name])
        assert not np.array_equal(algo.weights["shared"][name], fresh[name])
    np.testing.assert_array_equal(algo.weights["shared"]["pi.log_std"], [-1.0, -1.0])  # log_std_init
