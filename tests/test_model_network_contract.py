"""``network_of``: the manifest's ``network`` section of an SB3 model (untrained, nothing is
learned), with the ``object_set`` features extractor of a PPO model recorded field by field,
and the extractors that cannot be rebuilt refused by name.

Truth: ``baselines.learned.model_io.network_of``'s docstring (only the MLP policy; a features
extractor other than ``FlattenExtractor`` is an error unless it is one a manifest may name,
which only PPO models have: ``baselines.learned.manifest``) and the extractor's own arguments."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from baselines.learned.extractors import ObjectSetExtractor
from baselines.learned.model_io import network_of


class _Frame(gymnasium.Env):
    """Spaces only: one frame of 4 objects x 4 numbers, normalised (vx, vy)."""

    observation_space = spaces.Box(-12.0, 12.0, (16,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


class _Linear(BaseFeaturesExtractor):
    """A features extractor this package does not know."""

    def __init__(self, observation_space: spaces.Box) -> None:
        super().__init__(observation_space, features_dim=4)
        self.linear = nn.Linear(int(observation_space.shape[0]), 4)

    def forward(self, observations):
        return self.linear(observations)


SET = {"objects": 4, "width": 4, "hidden": [8, 6], "activation": "relu"}


def test_a_ppo_object_set_network_records_its_extractor() -> None:
    kwargs = {
        "net_arch": [16],
        "features_extractor_class": ObjectSetExtractor,
        "features_extractor_kwargs": SET,
    }
    model = PPO("MlpPolicy", _Frame(), policy_kwargs=kwargs, n_steps=16, batch_size=16, device="cpu")
    assert network_of(model) == {
        "net_arch": [16],
        "activation": "tanh",
        "extractor": {"kind": "object_set", "objects": 4, "width": 4, "hidden": [8, 6], "activation": "relu"},
    }


def test_a_plain_network_has_no_extractor_entry() -> None:
    model = PPO(
        "MlpPolicy", _Frame(), policy_kwargs={"net_arch": [16]}, n_steps=16, batch_size=16, device="cpu"
    )
    assert network_of(model) == {"net_arch": [16], "activation": "tanh"}


def test_a_sac_model_with_the_object_set_extractor_is_refused() -> None:
    kwargs = {
        "net_arch": [16],
        "features_extractor_class": ObjectSetExtractor,
        "features_extractor_kwargs": SET,
    }
    model = SAC("MlpPolicy", _Frame(), policy_kwargs=kwargs, buffer_size=16, device="cpu")
    with pytest.raises(ValueError, match=r"^model: features extractor ObjectSetExtractor is not supported$"):
        network_of(model)


def test_a_ppo_model_with_an_unknown_extractor_is_refused() -> None:
    kwargs = {"net_arch": [16], "features_extractor_class": _Linear}
    model = PPO("MlpPolicy", _Frame(), policy_kwargs=kwargs, n_steps=16, batch_size=16, device="cpu")
    with pytest.raises(ValueError, match=r"^model: features extractor _Linear is not supported$"):
        network_of(model)
