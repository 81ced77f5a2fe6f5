"""``SB3Policy`` on a small untrained model (nothing is trained): one agent's action through
``act_agent`` (the normalised action times the speed, m/s) and the rays an env announces,
whichever way it announces them (a multi-agent env's ``observation_space(agent)``, or a
``lidar_spec``), checked against the model's; what the policy takes from the manifest (the
observation layout, the optional ``scale``, ``dead_zone``, ``dead_zone_memory`` and
``residual``) and its whole refusals (a residual model without an env, other rays).

Truth: ``baselines.learned.policy``'s docstring (actions are the model's normalised action
times ``max_speed``: the env's when it has one, else the manifest's; a model whose rays differ
from the env's raises ``ModelLoadError``) and ``LoadedModel.predict`` of the same file."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO

from baselines.learned.model_io import ModelLoadError, load_model, save_model
from baselines.learned.policy import SB3Policy

RAYS = 4


class _Scans(gymnasium.Env):
    """Spaces only: scans of four readings in [0, 5] m, normalised (vx, vy)."""

    observation_space = spaces.Box(0.0, 5.0, (RAYS,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    model = PPO(
        "MlpPolicy",
        _Scans(),
        policy_kwargs={"net_arch": [8]},
        n_steps=16,
        batch_size=16,
        seed=3,
        device="cpu",
    )
    with torch.no_grad():  # a visible output: actions well away from 0 and inside (-1, 1)
        model.policy.action_net.bias.copy_(torch.tensor([0.4, -0.3]))
    manifest = {
        "observation": {"rays": RAYS, "history": 1, "last_action": False},
        "action": {"max_speed": 0.5},
        "task": "tiny",
        "learner": "nexus_1",
    }
    return save_model(model, tmp_path_factory.mktemp("policy") / "tiny.zip", manifest)


SCAN = np.array([1.0, 2.5, 0.0, 4.0], np.float32)


def test_one_agents_action_is_the_normalised_action_times_the_manifest_speed(model_path) -> None:
    policy = SB3Policy(model_path)
    normalised = load_model(model_path).predict(SCAN)
    assert np.abs(normalised).min() > 0.05  # not a zero action: a scale mistake shows
    command = policy.act_agent("nexus_1", SCAN, policy.initial_state("nexus_1"))
    assert command.dtype == np.float32 and command.shape == (2,)
    np.testing.assert_allclose(command, normalised.astype(np.float64) * 0.5, rtol=1e-6)
    # act() gives the same command for a single agent
    np.testing.assert_allclose(SB3Policy(model_path).act({"nexus_1": SCAN})["nexus_1"], command, rtol=1e-6)


def test_one_agents_action_uses_the_envs_speed(model_path) -> None:
    policy = SB3Policy(model_path, SimpleNamespace(max_speed=2.0))
    normalised = load_model(model_path).predict(SCAN)
    command = policy.act_agent("nexus_1", SCAN, policy.initial_state("nexus_1"))
    np.testing.assert_allclose(command, normalised.astype(np.float64) * 2.0, rtol=1e-6)


class _Agents:
    """A multi-agent env that tells its scans' size only through ``observation_space(agent)``."""

    def __init__(self, rays: int) -> None:
        self.possible_agents = ["nexus_1", "nexus_2"]
        self.rays = rays
        self.config = SimpleNamespace(name="tiny_agents")

    def observation_space(self, agent: str) -> spaces.Box:
        return spaces.Box(0.0, 5.0, (self.rays,), np.float32)


def test_a_multi_agent_env_with_other_rays_is_refused_naming_both_counts(model_path) -> None:
    with pytest.raises(ModelLoadError, match=r"scans of 4 rays but scenario tiny_agents has 6 rays"):
        SB3Policy(model_path, _Agents(6))
    SB3Policy(model_path, _Agents(RAYS))  # the same count is fine


def test_an_env_announcing_its_lidar_spec_is_checked_too(model_path) -> None:
    env = SimpleNamespace(lidar_spec=SimpleNamespace(rays=8))
    with pytest.raises(ModelLoadError, match=r"scans of 4 rays but scenario the env has 8 rays"):
        SB3Policy(model_path, env)
    SB3Policy(model_path, SimpleNamespace(lidar_spec=SimpleNamespace(rays=RAYS)))


def test_an_env_that_says_nothing_of_its_rays_is_taken_as_it_is(model_path) -> None:
    policy = SB3Policy(model_path, SimpleNamespace())
    assert policy.max_speed == 0.5  # no env speed either: the manifest's
    assert set(policy.act({"nexus_1": SCAN})) == {"nexus_1"}


# ------------------------------------------------------------- what the policy takes from the file


def _saved(tmp_path, observation: dict, action: dict, size: int, name: str = "m.zip"):
    """A tiny untrained PPO model file of ``size`` observation numbers and this manifest."""
    env = _Scans()
    env.observation_space = spaces.Box(0.0, 5.0, (size,), np.float32)
    model = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, n_steps=16, batch_size=16, device="cpu")
    manifest = {"observation": observation, "action": action, "task": "tiny", "learner": "nexus_1"}
    return save_model(model, tmp_path / name, manifest)


def test_the_observation_layout_is_the_manifests(tmp_path) -> None:
    layout = {"rays": RAYS, "history": 2, "last_action": True, "no_return": 5}
    path = _saved(tmp_path, layout, {"max_speed": 0.5}, 2 * RAYS + 2)
    policy = SB3Policy(path)
    got = (policy.rays, policy.history, policy.last_action, policy.encoding, policy.objects, policy.no_return)
    assert got == (RAYS, 2, True, "scan", 6, 5.0) and type(policy.no_return) is float
    history = policy.initial_state("nexus_1").history
    assert (history.rays, history.history, history.last_action) == (RAYS, 2, True)
    assert (history.encoding, history.objects, history.no_return) == ("scan", 6, 5.0)
    state = policy.initial_state("nexus_1")
    first = policy.act_agent("nexus_1", SCAN, state) / np.float32(0.5)
    policy.act_agent("nexus_1", SCAN, state)
    assert state.observation.shape == (2 * RAYS + 2,)
    np.testing.assert_allclose(state.observation[-2:], first, rtol=1e-6)  # the last action sent


def test_an_objects_layout_is_the_manifests(tmp_path) -> None:
    layout = {"rays": 8, "history": 1, "last_action": False, "encoding": "objects", "objects": 2}
    path = _saved(tmp_path, layout, {"max_speed": 0.5}, 6)
    policy = SB3Policy(path)
    assert (policy.rays, policy.encoding, policy.objects, policy.no_return) == (8, "objects", 2, 0.0)
    state = policy.initial_state("nexus_1")
    policy.act_agent("nexus_1", np.full(8, 3.0, np.float32), state)
    assert state.observation.shape == (6,)


def test_the_action_options_of_the_manifest_are_taken(tmp_path) -> None:
    action = {"max_speed": 0.5, "scale": 0.2, "dead_zone": 0.05, "dead_zone_memory": 3}
    path = _saved(tmp_path, {"rays": RAYS, "history": 1, "last_action": False}, action, RAYS)
    for env in (None, SimpleNamespace(max_speed=2.0)):
        policy = SB3Policy(path, env)
        assert policy.fixed_scale == 0.2 and policy.max_speed == 0.2  # the scale, whatever the env's speed
        assert (policy.dead_zone.dead_zone, policy.dead_zone.memory) == (0.05, 3)
        assert policy.residual is None and policy.controller is None


def test_without_action_options_the_speed_is_the_envs_and_nothing_is_held_back(model_path) -> None:
    policy = SB3Policy(model_path, SimpleNamespace(max_speed=2))
    assert policy.max_speed == 2.0 and type(policy.max_speed) is float
    assert policy.fixed_scale is None and policy.residual is None and policy.controller is None
    assert (policy.dead_zone.dead_zone, policy.dead_zone.memory) == (0.0, 0)
    loaded = load_model(model_path)
    assert SB3Policy(loaded).model is loaded  # a loaded model is used as it is


def test_a_residual_model_without_an_env_is_refused_naming_the_file(tmp_path) -> None:
    action = {"max_speed": 0.5, "residual": "thesis"}
    path = _saved(tmp_path, {"rays": RAYS, "history": 1, "last_action": False}, action, RAYS)
    with pytest.raises(ModelLoadError) as caught:
        SB3Policy(path)
    assert str(caught.value) == f"{path}: a residual model acts on a controller: give the env"


def test_the_rays_refusal_is_one_whole_line(model_path) -> None:
    with pytest.raises(ModelLoadError) as caught:
        SB3Policy(model_path, _Agents(6))
    assert str(caught.value) == (
        f"{model_path}: the model observes scans of 4 rays but scenario tiny_agents has 6 rays (lidar.rays)"
    )
