"""``network_of`` (the manifest's ``network`` section of an SB3 model) refuses a policy class it
cannot rebuild, naming that class: only the plain MLP policy is written as a model file.

Truth: ``network_of``'s docstring (``ValueError``: "a policy this module cannot rebuild (not
the MLP policy, ...)"); the model is a tiny untrained PPO whose policy is given a subclass."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy

from baselines.learned.model_io import network_of


class _Scans(gymnasium.Env):
    observation_space = spaces.Box(0.0, 5.0, (4,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


class HomeMadePolicy(ActorCriticPolicy):
    """The MLP policy under another name: a class the manifest cannot describe."""


def test_a_policy_of_another_class_is_refused_by_its_name() -> None:
    model = PPO(
        "MlpPolicy", _Scans(), policy_kwargs={"net_arch": [8]}, n_steps=16, batch_size=16, device="cpu"
    )
    assert network_of(model)["net_arch"]  # the plain policy is described
    model.policy.__class__ = HomeMadePolicy
    with pytest.raises(ValueError, match=r"only the MlpPolicy can be rebuilt, got HomeMadePolicy"):
        network_of(model)
