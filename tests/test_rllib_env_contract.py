"""The RLlib env adapters and the ``init_from`` mapping, driven directly (no Ray instance):

* ``FormationMultiAgentEnv``: ``reset(seed)`` is the ParallelEnv's episode, lean infos by
  default, object encodings honour the scenario's ``lidar.no_return``, ``make_env`` merges
  config sections; the time-out callback on RLlib-shaped episode stand-ins; the policy
  mappings of a config object;
* ``RecipeMultiAgentEnv``: the action space ``Box(-1, 1, (2,))``, commands = clip(action) x
  scale in float64 then float32, then the dead zone; ``ReturnScaler``'s documented defaults;
* ``rllib_start``: SB3 <-> RLlib parameter names, ``(actor, critic)`` layers of a
  ``net_arch``, ``init_problems`` of shipped model files (exact messages) and ``start_state``
  giving a real RLlib module the SB3 model's actions on raw observations.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("ray")

from baselines.learned.dead_zone import OutputDeadZone
from baselines.learned.rllib_env import RecipeMultiAgentEnv, ReturnScaler
from baselines.learned.rllib_start import _arch, init_problems, rllib_name, sb3_name, start_state
from formation_env import load_config, parallel_env
from formation_env.integrations.rllib import (
    FormationMultiAgentEnv,
    RolePolicyMapping,
    keep_time_outs_truncated,
    learner_agents,
    make_env,
    role_policy_mapping,
)
from formation_env.wrappers.observation import encode_frames

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "results" / "train"


# --------------------------------------------------------------------------- FormationMultiAgentEnv
def test_reset_with_a_seed_is_the_parallel_envs_episode_for_that_seed() -> None:
    jittered = {"name": "jittered", "agents": {"lattice": {"n": 4, "jitter": 0.1}}}  # seeds move the robots
    env = FormationMultiAgentEnv(jittered)
    ref = parallel_env(jittered, lean_infos=True, num_threads=1)
    for seed in (3, 11):
        obs, infos = env.reset(seed=seed)
        want, want_infos = ref.reset(seed=seed)
        assert list(obs) == list(want) == env.agents
        for agent in obs:
            np.testing.assert_array_equal(obs[agent], want[agent])
        assert infos == want_infos
    assert env.last_dones == ({}, {})


def test_infos_are_lean_by_default_and_full_on_request() -> None:
    env = FormationMultiAgentEnv("thesis/basic_4")
    env.reset(seed=0)
    *_, infos = env.step({})
    assert {frozenset(info) for info in infos.values()} == {frozenset({"collision"})}
    full = FormationMultiAgentEnv("thesis/basic_4", lean_infos=False)
    full.reset(seed=0)
    *_, infos = full.step({})
    assert all(set(info) > {"collision"} for info in infos.values())


def test_object_encodings_skip_the_scenarios_no_return_value() -> None:
    lidar = {"no_return": 9.0}  # inside range_max: a no-return ray must not look like an object at 9 m
    env = FormationMultiAgentEnv("thesis/basic_4", observation="objects", objects=6, lidar=lidar)
    ref = parallel_env("thesis/basic_4", lean_infos=True, num_threads=1, lidar=lidar)
    obs, _ = env.reset(seed=0)
    scans, _ = ref.reset(seed=0)
    names = list(scans)
    want = encode_frames(np.stack([scans[a] for a in names]), "objects", 6, 9.0)
    assert env.no_return == 9.0
    for k, agent in enumerate(names):
        np.testing.assert_array_equal(obs[agent], want[k])
        assert obs[agent].reshape(6, 3)[:, 0].sum() == 3  # the three other robots, no more


def test_make_env_merges_config_sections_and_options() -> None:
    env = make_env(
        {"config": "thesis/basic_4", "observation": "objects", "objects": 2, "world": {"max_time": 2.5}}
    )
    assert env.config.world.max_time == 2.5 and env.config.name == "basic_4"
    assert env.encoding == "objects" and env.objects == 2
    assert env.observation_spaces["nexus_1"].shape == (6,)


def _episode(agents: dict[str, tuple[bool, bool]], ends: tuple[bool, bool] = (True, False)):
    """A stand-in for RLlib's ``MultiAgentEpisode``: flags of the episode and of each robot."""
    episode = SimpleNamespace(is_terminated=ends[0], is_truncated=ends[1], agent_episodes={})
    for agent, (term, trunc) in agents.items():
        episode.agent_episodes[agent] = SimpleNamespace(is_terminated=term, is_truncated=trunc)
    return episode


def _flags(episode) -> dict[str, tuple[bool, bool]]:
    out = {"__all__": (episode.is_terminated, episode.is_truncated)}
    out.update({a: (e.is_terminated, e.is_truncated) for a, e in episode.agent_episodes.items()})
    return out


def _timed_out_env(time_out) -> FormationMultiAgentEnv:
    env = FormationMultiAgentEnv(time_out[0])
    env.reset(seed=0)
    for _ in range(10):  # 1 s: nexus_2 left at 0.5 s, the tenth step is the time-out
        env.step({})
    return env


def test_the_time_out_callback_puts_back_the_envs_flags_through_a_vector_env(time_out) -> None:
    env = _timed_out_env(time_out)
    # RLlib's view: everyone done, one robot by termination, so the whole episode terminated
    episode = _episode({"nexus_1": (True, False), "nexus_2": (True, False), "nexus_3": (True, False)})
    vector = SimpleNamespace(envs=[None, SimpleNamespace(unwrapped=env)])
    keep_time_outs_truncated(episode=episode, env=vector, env_index=1)
    assert _flags(episode) == time_out[1]


def test_the_time_out_callback_takes_the_env_itself_and_leaves_other_steps_alone(time_out) -> None:
    env = _timed_out_env(time_out)
    episode = _episode({"nexus_1": (True, False), "nexus_3": (True, False)})
    keep_time_outs_truncated(episode=episode, env=env)
    assert _flags(episode) == {"__all__": (False, True), "nexus_1": (False, True), "nexus_3": (False, True)}

    running = FormationMultiAgentEnv(time_out[0])
    running.reset(seed=0)
    running.step({})  # not the last step
    episode = _episode({"nexus_1": (False, False)}, ends=(False, False))
    keep_time_outs_truncated(episode=episode, env=running)
    assert _flags(episode) == {"__all__": (False, False), "nexus_1": (False, False)}
    other = _episode({"nexus_1": (True, False)})
    keep_time_outs_truncated(episode=other, env=SimpleNamespace(last_dones=({}, {"__all__": True})))
    assert _flags(other) == {"__all__": (True, False), "nexus_1": (True, False)}  # not a formation env


def test_policy_mappings_of_a_config_object() -> None:
    assert learner_agents(load_config("thesis/addition")) == frozenset({"nexus_2"})
    churn = load_config("examples/random_churn")
    assert learner_agents(churn) == frozenset(churn.possible_agents()) - frozenset(churn.initial_names())
    mapping = role_policy_mapping(load_config("thesis/addition"))
    assert (mapping("nexus_2"), mapping("nexus_1", None)) == ("learner", "others")
    assert repr(RolePolicyMapping({"nexus_9", "nexus_10"})) == "RolePolicyMapping(['nexus_10', 'nexus_9'])"


# --------------------------------------------------------------------------- RecipeMultiAgentEnv
def test_the_recipe_env_acts_in_the_unit_box() -> None:
    env = RecipeMultiAgentEnv("thesis/basic_4", action={"scale": 0.25})
    box = env.action_spaces["nexus_1"]
    assert set(env.action_spaces) == set(env.possible_agents)
    assert box.shape == (2,) and box.dtype == np.float32
    np.testing.assert_array_equal(box.low, [-1.0, -1.0])
    np.testing.assert_array_equal(box.high, [1.0, 1.0])
    plain = RecipeMultiAgentEnv("thesis/basic_4")
    assert (
        plain.scale is None and plain.action_spaces == FormationMultiAgentEnv("thesis/basic_4").action_spaces
    )


def _float64_then_float32(actions: np.ndarray, scale: float) -> np.ndarray:
    """The deployed policy's product: clip, times the scale in float64, then float32."""
    return (np.clip(actions.astype(np.float64), -1.0, 1.0) * scale).astype(np.float32)


def test_recipe_commands_are_the_clipped_actions_times_the_scale_in_float64() -> None:
    scale = 0.3
    rng = np.random.default_rng(0)
    candidates = rng.uniform(-1.0, 1.0, (4000, 2)).astype(np.float32)
    # an action whose float32 product differs from the float64 one rounded to float32
    pick = next(a for a in candidates if (a * np.float32(scale) != _float64_then_float32(a, scale)).all())
    env = RecipeMultiAgentEnv("thesis/basic_4", action={"scale": scale})
    env.reset(seed=0)
    actions = {"nexus_1": pick, "nexus_2": np.float32([3.0, -7.0]), "nexus_3": [0.5, -0.5]}  # nexus_4: none
    env.step(actions)
    assert list(env.commands) == ["nexus_1", "nexus_2", "nexus_3", "nexus_4"]
    np.testing.assert_array_equal(env.commands["nexus_1"], _float64_then_float32(pick, scale))
    np.testing.assert_array_equal(env.commands["nexus_2"], np.float32([0.3, -0.3]))
    np.testing.assert_array_equal(env.commands["nexus_3"], np.float32([0.15, -0.15]))
    np.testing.assert_array_equal(env.commands["nexus_4"], np.float32([0.0, 0.0]))
    assert all(c.dtype == np.float32 for c in env.commands.values())
    env.step({a: pick for a in env.agents})  # float32 actions for every robot, as RLlib sends them
    for command in env.commands.values():
        np.testing.assert_array_equal(command, _float64_then_float32(pick, scale))


def test_recipe_commands_go_through_the_dead_zone_with_memory() -> None:
    action = {"scale": 0.5, "dead_zone": 0.1, "dead_zone_memory": 1}
    env = RecipeMultiAgentEnv("thesis/basic_4", action=action)
    rule = OutputDeadZone(0.1, 1)
    env.reset(seed=0)
    rule.reset()
    rng = np.random.default_rng(4)
    zeroed = 0
    for _ in range(6):
        agents = list(env.agents)
        actions = rng.uniform(-0.4, 0.4, (len(agents), 2))
        env.step(dict(zip(agents, actions, strict=True)))
        want = rule(agents, _float64_then_float32(actions, 0.5))
        for k, agent in enumerate(agents):
            np.testing.assert_array_equal(env.commands[agent], want[k])
        zeroed += int((want == 0).sum())
    assert zeroed > 0  # the rule had something to do


def test_recipe_env_refuses_a_bad_scale_and_non_finite_actions() -> None:
    with pytest.raises(ValueError, match=r"^action.scale: expected a speed > 0 m/s, got 0.0$"):
        RecipeMultiAgentEnv("thesis/basic_4", action={"scale": 0})
    env = RecipeMultiAgentEnv("thesis/basic_4", action={"scale": 0.2})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action of nexus_2: not finite, got \[nan, 0.0\]$"):
        env.step({"nexus_2": [np.nan, 0.0]})


def test_recipe_env_without_a_reward_rule_returns_the_task_rewards() -> None:
    env = RecipeMultiAgentEnv("thesis/basic_4", action={"scale": 0.2})
    ref = parallel_env("thesis/basic_4", lean_infos=True, num_threads=1)
    env.reset(seed=2)
    ref.reset(seed=2)
    _, rewards, *_ = env.step({"nexus_1": [1.0, 0.0]})
    _, want, *_ = ref.step({"nexus_1": np.float32([0.2, 0.0])})
    assert rewards == env.raw_rewards == pytest.approx({a: float(r) for a, r in want.items()}, rel=0, abs=0)
    assert env.scaler is None and env.scaler_state() is None


def test_return_scaler_defaults_are_vec_normalizes() -> None:
    scaler = ReturnScaler(3)
    assert (scaler.slots, scaler.gamma, scaler.clip, scaler.epsilon) == (3, 0.99, 10.0, 1e-8)
    assert scaler.state() == {"mean": 0.0, "var": 1.0, "count": pytest.approx(1e-4)}
    with pytest.raises(ValueError, match=r"^rewards: 4 robots in one step, the scaler has 3 slots$"):
        scaler({f"nexus_{n}": 0.0 for n in range(4)}, {})
    custom = ReturnScaler("2", gamma="0.5", clip=1, epsilon=0)
    assert (custom.slots, custom.gamma, custom.clip, custom.epsilon) == (2, 0.5, 1.0, 0.0)
    assert [type(v) for v in (custom.slots, custom.gamma, custom.clip)] == [int, float, float]


# --------------------------------------------------------------------------- rllib_start
@pytest.mark.parametrize(
    ("sb3", "rllib"),
    [
        ("mlp_extractor.policy_net.0.weight", "encoder.actor_encoder.net.mlp.0.weight"),
        ("mlp_extractor.policy_net.2.bias", "encoder.actor_encoder.net.mlp.2.bias"),
        ("mlp_extractor.value_net.0.weight", "encoder.critic_encoder.net.mlp.0.weight"),
        ("action_net.weight", "pi.net.mlp.0.weight"),
        ("value_net.bias", "vf.net.mlp.0.bias"),
        ("log_std", "pi.log_std"),
    ],
)
def test_parameter_names_map_both_ways(sb3, rllib) -> None:
    assert rllib_name(sb3) == rllib and sb3_name(rllib) == sb3


@pytest.mark.parametrize(
    "name",
    ["log_std_extra", "pi.log_std_clip_param_const", "vf.log_std_clip_param_const", "features.0.weight"],
)
def test_names_outside_the_network_map_to_none(name) -> None:
    assert rllib_name(name) is None and sb3_name(name) is None


def test_arch_gives_actor_and_critic_layers() -> None:
    assert _arch([64, 32]) == ([64, 32], [64, 32])
    assert _arch({"pi": [16], "vf": [8, 4]}) == ([16], [8, 4])
    assert _arch({"vf": [8]}) == ([], [8])
    assert _arch({"pi": ["3"]}) == ([3], [])


def _recipe(*overrides: str):
    from baselines.learned.config import load_train_config, resolve

    return resolve(load_train_config("formation_dagger_ppo_rllib", overrides=list(overrides)))


def test_the_shipped_recipe_start_fits() -> None:
    config, scenario = _recipe()
    assert Path(config.init_from).resolve() == (MODELS / "formation_dagger" / "model.zip").resolve()
    assert init_problems(config, scenario) == []


def test_a_start_of_another_action_rule_is_refused_field_by_field() -> None:
    model = MODELS / "formation_residual" / "model.zip"  # residual thesis, scale 0.05, [128, 128]
    config, scenario = _recipe(f"init_from={model}")
    head = f"{model}: the model's"
    assert init_problems(config, scenario) == [
        ("init_from", f"{head} network.net_arch is ([128, 128], [128, 128]), but the config's network.net_arch (actor, critic) is ([256, 256], [256, 256])"),
        ("init_from", f"{head} action.scale is 0.05, but the config's action.scale (m/s; the robot's max_speed when unset) is 0.2"),
        ("init_from", f"{head} action.residual is 'thesis', but the config's action.residual is 'none'"),
    ]  # fmt: skip


def test_a_start_with_another_scan_is_refused() -> None:
    config, scenario = _recipe("scenario_overrides=[lidar.rays=180]", "observation.objects=4")
    model = Path(config.init_from)
    assert init_problems(config, scenario) == [
        ("init_from", f"{model}: the model's observation.rays is 360, but the scenario's lidar.rays is 180"),
        ("init_from", f"{model}: the model's observation.objects is 6, but the config's observation.objects is 4"),
    ]  # fmt: skip


def test_a_start_with_a_set_extractor_is_refused(tmp_path) -> None:
    from baselines.learned.algorithms import build_model
    from baselines.learned.config import FormationTrainConfig, resolve
    from baselines.learned.envs import make_rows_env
    from baselines.learned.model_io import save_model
    from baselines.learned.pipeline import manifest_of

    config, _ = _recipe()
    fields = {
        **config.model_dump(mode="json", exclude={"init_from", "critic_warmup", "evaluation"}),
        "num_worlds": 1,
        "network": {"net_arch": [8], "extractor": "object_set", "object_layers": [4]},
        "normalize": {"observations": False},
    }
    resolved, scenario = resolve(FormationTrainConfig.model_validate(fields))
    venv = make_rows_env(resolved, scenario)
    model = build_model(
        resolved.algorithm, venv, {"n_steps": 16, "batch_size": 16}, resolved.network, resolved.observation
    )
    path = save_model(model, tmp_path / "set.zip", manifest_of(resolved, scenario, 0), None)
    venv.close()
    config, scenario = _recipe(f"init_from={path}", "network.net_arch=[8]", "normalize.observations=false")
    assert init_problems(config, scenario) == [
        (
            "init_from",
            f"{path}: the model's network.extractor is 'object_set', but the rllib backend's MLP is None",
        )
    ]


def test_start_state_gives_the_rllib_module_the_models_actions_on_raw_observations() -> None:
    import torch

    from baselines.learned import load_model

    path = MODELS / "formation_dagger" / "model.zip"
    module = _rllib_module(24, [256, 256])
    state = start_state(module.state_dict(), path)
    assert all(isinstance(v, torch.Tensor) and v.dtype == torch.float32 for v in state.values())
    np.testing.assert_array_equal(state["pi.log_std"], module.state_dict()["pi.log_std"])  # left alone
    module.load_state_dict(state)
    model = load_model(path)
    observations = _rows(model, 64)
    with torch.no_grad():
        out = module.forward_inference({"obs": torch.as_tensor(observations)})
    mean = out["action_dist_inputs"].numpy()[:, :2]
    np.testing.assert_allclose(np.clip(mean, -1, 1), model.predict(observations), atol=2e-5)


def test_start_state_names_the_module_weights_the_file_has_none_for() -> None:
    from baselines.learned.model_io import ModelLoadError

    path = MODELS / "formation_dagger" / "model.zip"
    module = _rllib_module(24, [256, 256, 256])
    with pytest.raises(ModelLoadError) as caught:
        start_state(module.state_dict(), path)
    message = str(caught.value)
    assert str(path) in message
    assert message.endswith(
        "init_from: no weights for the RLlib module's encoder.actor_encoder.net.mlp.4.weight, "
        "encoder.actor_encoder.net.mlp.4.bias, encoder.critic_encoder.net.mlp.4.weight, "
        "encoder.critic_encoder.net.mlp.4.bias"
    )


def _rllib_module(obs_size: int, hidden: list[int]):
    import gymnasium as gym
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    return RLModuleSpec(
        module_class=DefaultPPOTorchRLModule,
        observation_space=gym.spaces.Box(-12.0, 12.0, (obs_size,), np.float32),
        action_space=gym.spaces.Box(-1.0, 1.0, (2,), np.float32),
        model_config={
            "fcnet_hiddens": hidden,
            "fcnet_activation": "tanh",
            "vf_share_layers": False,
            "free_log_std": True,
        },
    ).build()


def _rows(model, n: int) -> np.ndarray:
    """objects_range rows of a churn episode the model drives (raw metres)."""
    env = RecipeMultiAgentEnv(
        ROOT / "configs" / "train" / "scenarios" / "churn_train.yaml",
        observation={"encoding": "objects_range", "objects": 6},
        action={"scale": 0.2, "dead_zone": 0.02},
    )
    obs, _ = env.reset(seed=5)
    rows = []
    while sum(len(r) for r in rows) < n:
        batch = np.stack(list(obs.values()))
        rows.append(batch)
        obs, *_ = env.step(dict(zip(obs, model.predict(batch), strict=True)))
    return np.concatenate(rows)[:n]
