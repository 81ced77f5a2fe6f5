"""``network_of``'s refusals of SB3 models the project cannot rebuild, each a one-line
``ValueError`` naming what is wrong: an activation other than tanh / relu (with the two it
takes) and a gSDE policy; and the activations it does take, recorded by name.

Truth: ``baselines.learned.model_io.network_of``'s docstring ("not the MLP policy, ..., gSDE,
an activation other than tanh/relu") and SB3's own model classes (untrained models on spaces
only, nothing is learned)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import PPO
from torch import nn

from baselines.learned.model_io import network_of


class _Frame(gymnasium.Env):
    """Spaces only: six numbers, normalised (vx, vy)."""

    observation_space = spaces.Box(-12.0, 12.0, (6,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


def _ppo(**policy_kwargs) -> PPO:
    return PPO(
        "MlpPolicy", _Frame(), policy_kwargs={"net_arch": [8], **policy_kwargs}, n_steps=16, batch_size=16,
        device="cpu",
    )  # fmt: skip


@pytest.mark.parametrize(("cls", "name"), [(nn.Tanh, "tanh"), (nn.ReLU, "relu")])
def test_tanh_and_relu_are_recorded_by_name(cls, name) -> None:
    assert network_of(_ppo(activation_fn=cls)) == {"net_arch": [8], "activation": name}


@pytest.mark.parametrize("cls", [nn.ELU, nn.Sigmoid])
def test_another_activation_is_refused_with_the_ones_taken(cls) -> None:
    with pytest.raises(ValueError) as caught:
        network_of(_ppo(activation_fn=cls))
    assert str(caught.value) == f"model: activation {cls.__name__} is not supported (tanh, relu)"


def test_a_gsde_policy_is_refused() -> None:
    model = PPO("MlpPolicy", _Frame(), use_sde=True, n_steps=16, batch_size=16, device="cpu")
    with pytest.raises(ValueError, match=r"^model: gSDE policies are not supported$"):
        network_of(model)
