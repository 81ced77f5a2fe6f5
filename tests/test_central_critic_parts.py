"""Central-critic pieces: the actor slice's bounds, the split extractor's widths, and
``actor_only_model`` with normalizers that do not normalise observations."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from gymnasium import spaces
from torch import nn

from baselines.learned.central_critic import ActorSlice, SplitMlpExtractor, actor_only_model


def _box(n: int) -> spaces.Box:
    return spaces.Box(-1.0, 1.0, (n,), np.float32)


def test_actor_slice_takes_one_to_size_minus_one():
    assert ActorSlice(_box(5), 1).features_dim == 1
    assert ActorSlice(_box(5), 4).features_dim == 4
    for bad in (0, 5, 6):
        with pytest.raises(ValueError) as err:
            ActorSlice(_box(5), bad)
        assert str(err.value) == f"actor_size: expected 1..4, got {bad}"


def test_actor_slice_keeps_the_leading_numbers():
    rows = torch.arange(10.0).reshape(2, 5)
    assert ActorSlice(_box(5), 3)(rows).tolist() == [[0.0, 1.0, 2.0], [5.0, 6.0, 7.0]]


def test_split_extractor_reads_pi_and_vf_of_a_mapping():
    ex = SplitMlpExtractor(3, 7, {"pi": [4], "vf": [6, 2]}, nn.Tanh)
    assert (ex.latent_dim_pi, ex.latent_dim_vf) == (4, 2)
    assert [m.in_features for m in ex.value_net if isinstance(m, nn.Linear)] == [7, 6]
    assert ex.forward_critic(torch.zeros(1, 7)).shape == (1, 2)
    assert ex.forward_actor(torch.zeros(1, 3)).shape == (1, 4)


def test_split_extractor_list_is_shared_and_missing_key_is_identity():
    ex = SplitMlpExtractor(3, 7, [5], nn.ReLU)
    assert (ex.latent_dim_pi, ex.latent_dim_vf) == (5, 5)
    ex = SplitMlpExtractor(3, 7, {"pi": [4]}, nn.ReLU)
    assert ex.latent_dim_vf == 7 and len(ex.value_net) == 0


class _Policy:
    def __init__(self, size: int, weights: dict) -> None:
        self.actor_size = size
        self._weights = weights
        self.loaded = None

    def state_dict(self) -> dict:
        return dict(self._weights)

    def load_state_dict(self, state: dict) -> None:
        self.loaded = state


def _models():
    big = SimpleNamespace(
        policy=_Policy(
            2,
            {
                "action_net.weight": torch.ones(2, 4),
                "mlp_extractor.value_net.0.weight": torch.ones(3, 9),
            },
        ),
        observation_space=spaces.Box(-2.0, 2.0, (5,), np.float32),
    )
    built = []

    def build(space):
        plain = SimpleNamespace(policy=_Policy(0, {"action_net.weight": torch.zeros(2, 4)}))
        built.append((space, plain))
        return plain

    return big, build, built


@pytest.mark.parametrize(
    "normalizer", [None, SimpleNamespace(), SimpleNamespace(norm_obs=False, obs_rms=None)]
)
def test_actor_only_model_without_observation_statistics(normalizer):
    big, build, built = _models()
    plain, norm = actor_only_model(big, normalizer, build)
    assert norm is None
    ((space, made),) = built
    assert made is plain and space.shape == (2,) and space.low.tolist() == [-2.0, -2.0]
    assert plain.policy.loaded["action_net.weight"].sum().item() == 8.0  # the actor's weights
    assert "mlp_extractor.value_net.0.weight" not in plain.policy.loaded


def test_actor_only_model_cuts_the_statistics():
    big, build, _ = _models()
    rms = SimpleNamespace(mean=np.arange(5.0), var=np.arange(5.0) + 1, count=7)
    normalizer = SimpleNamespace(norm_obs=True, obs_rms=rms, clip_obs=3.0, epsilon=1e-6)
    _, norm = actor_only_model(big, normalizer, build)
    assert norm.obs_rms.mean.tolist() == [0.0, 1.0] and norm.obs_rms.var.tolist() == [1.0, 2.0]
    assert (norm.obs_rms.count, norm.clip_obs, norm.epsilon, norm.norm_obs) == (7, 3.0, 1e-6, True)
