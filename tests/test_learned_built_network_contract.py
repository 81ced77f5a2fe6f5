"""The acting network ``load_model`` rebuilds from a manifest (``model_io._build_network``):
for ``ppo`` an ``ActorCriticPolicy`` on the manifest's observation box, ``[-1, 1]^2`` actions,
its ``net_arch`` and activation, the ``object_set`` extractor with the manifest's fields; for
``sac`` the actor alone on flat features of the observation size; always in evaluation mode,
with the layer shapes stable-baselines3 itself gives a model of that network, and without
moving the caller's torch random stream or the manifest.

Truth: the model module docstrings (the manifest says everything needed to rebuild the network;
only a SAC model's actor is rebuilt for acting), ``formation_env.wrappers.observation_space``
(the observation box of a layout), and stable-baselines3's own ``PPO`` / ``SAC`` models built
on the same spaces with the same ``policy_kwargs`` (the weight names and shapes a saved model
holds)."""

from __future__ import annotations

import copy

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.sac.policies import Actor
from torch import nn

from baselines.learned.extractors import ObjectSetExtractor
from baselines.learned.manifest import check_manifest
from baselines.learned.model_io import _build_network
from formation_env.wrappers.observation import observation_space


def _manifest(algorithm="ppo", net_arch=(8,), activation="relu", **observation) -> dict:
    obs = {"rays": 4, "history": 1, "last_action": False, "low": 0.5, "high": 6.0, **observation}
    obs.setdefault("encoding", "scan")
    obs.setdefault("objects", 6)
    frame = {"scan": obs["rays"], "objects": 3 * obs["objects"], "objects_range": 4 * obs["objects"]}
    obs["size"] = obs["history"] * frame[obs["encoding"]] + 2 * obs["last_action"]
    return check_manifest(
        {
            "format": 1,
            "algorithm": algorithm,
            "observation": obs,
            "action": {"size": 2, "max_speed": 0.5},
            "network": {"net_arch": copy.deepcopy(net_arch) if isinstance(net_arch, dict) else list(net_arch),
                        "activation": activation},
            "task": "tiny",
            "learner": "nexus_1",
            "normalizer": False,
        }
    )  # fmt: skip


class _Spaces(gymnasium.Env):
    def __init__(self, box: spaces.Box) -> None:
        self.observation_space = box
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


def _shapes(module: nn.Module) -> dict[str, tuple[int, ...]]:
    return {k: tuple(v.shape) for k, v in module.state_dict().items()}


def _box(manifest: dict) -> spaces.Box:
    o = manifest["observation"]
    return observation_space(
        o["rays"], o["history"], o["last_action"], o["low"], o["high"], o["encoding"], o["objects"]
    )


@pytest.mark.parametrize(
    ("net_arch", "activation", "fn"),
    [([8], "relu", nn.ReLU), ([8, 4], "tanh", nn.Tanh), ({"pi": [8], "vf": [16, 4]}, "tanh", nn.Tanh)],
)
def test_a_ppo_network_is_sb3s_policy_of_that_architecture(net_arch, activation, fn) -> None:
    manifest = _manifest("ppo", net_arch, activation, history=2, last_action=True)
    before = copy.deepcopy(manifest)
    policy = _build_network(manifest)
    assert type(policy) is ActorCriticPolicy and policy.training is False
    assert policy.observation_space == _box(manifest) and policy.observation_space.shape == (10,)
    assert policy.action_space == spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert policy.activation_fn is fn and policy.ortho_init is False
    reference = PPO(
        "MlpPolicy", _Spaces(_box(manifest)), policy_kwargs={"net_arch": copy.deepcopy(net_arch), "activation_fn": fn},
        device="cpu", n_steps=16, batch_size=16,
    )  # fmt: skip
    assert _shapes(policy) == _shapes(reference.policy)
    assert manifest == before


@pytest.mark.parametrize("encoding", ["objects", "objects_range"])
def test_an_object_encoding_sets_the_box_of_its_objects(encoding) -> None:
    manifest = _manifest(encoding=encoding, objects=3, high=5.0)
    policy = _build_network(manifest)
    width = 3 if encoding == "objects" else 4
    assert policy.observation_space.shape == (3 * width,)
    assert policy.observation_space == _box(manifest)
    assert float(policy.observation_space.high[1]) == 5.0 and float(policy.observation_space.low[1]) == -5.0


def test_an_object_set_network_has_the_manifests_extractor() -> None:
    manifest = _manifest(encoding="objects_range", objects=4)
    manifest["network"]["extractor"] = {
        "kind": "object_set", "objects": 4, "width": 4, "hidden": [8, 6], "activation": "tanh",
    }  # fmt: skip
    manifest = check_manifest(manifest)
    before = copy.deepcopy(manifest)
    policy = _build_network(manifest)
    extractor = policy.features_extractor
    assert type(extractor) is ObjectSetExtractor
    assert (extractor.objects, extractor.width, extractor.hidden, extractor.activation) == (
        4,
        4,
        [8, 6],
        "tanh",
    )
    kwargs = {"objects": 4, "width": 4, "hidden": [8, 6], "activation": "tanh"}
    reference = PPO(
        "MlpPolicy", _Spaces(_box(manifest)), device="cpu", n_steps=16, batch_size=16,
        policy_kwargs={"net_arch": [8], "activation_fn": nn.ReLU,
                       "features_extractor_class": ObjectSetExtractor, "features_extractor_kwargs": kwargs},
    )  # fmt: skip
    assert _shapes(policy) == _shapes(reference.policy)
    assert manifest == before  # the manifest's extractor keeps its kind


@pytest.mark.parametrize(
    ("net_arch", "actor"), [([8, 4], [8, 4]), ({"pi": [6], "qf": [16, 16]}, [6])], ids=["list", "dict"]
)
def test_a_sac_network_is_its_actor_alone(net_arch, actor) -> None:
    manifest = _manifest("sac", net_arch, "tanh", last_action=True)
    policy = _build_network(manifest)
    assert type(policy) is Actor and policy.training is False
    assert policy.observation_space == _box(manifest)
    assert policy.features_dim == 6 and policy.net_arch == actor
    assert policy.activation_fn is nn.Tanh
    reference = SAC(
        "MlpPolicy", _Spaces(_box(manifest)), device="cpu",
        policy_kwargs={"net_arch": copy.deepcopy(net_arch), "activation_fn": nn.Tanh},
    )  # fmt: skip
    assert _shapes(policy) == _shapes(reference.actor)


@pytest.mark.parametrize("algorithm", ["ppo", "sac"])
def test_building_leaves_the_callers_random_stream_alone(algorithm) -> None:
    torch.manual_seed(11)
    expected = torch.rand(4)
    torch.manual_seed(11)
    _build_network(_manifest(algorithm))
    assert torch.equal(torch.rand(4), expected)
