"""The centralised critic's split, end to end on a real ``CentralCriticPolicy``: the actor reads only
the row's first ``actor_size`` numbers, the critic the whole row, in SB3's training path
(``forward`` / ``evaluate_actions``) as well as in acting; and ``actor_only_model``'s refusal
names every actor parameter that does not fit the plain network.

Truth: ``baselines.learned.central_critic``'s docstring (row = own scan | critic state; the actor
slice, the critic on the whole row, the features extractors fixed, the actor's parameter names
those of the usual policy), hand-built rows."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from gymnasium import spaces

from baselines.learned.central_critic import CentralCriticPolicy, actor_only_model

ACTOR, CRITIC = 3, 5


def _policy() -> CentralCriticPolicy:
    torch.manual_seed(0)
    return CentralCriticPolicy(
        spaces.Box(-5.0, 5.0, (ACTOR + CRITIC,), np.float32),
        spaces.Box(-1.0, 1.0, (2,), np.float32),
        lambda _: 1e-3,
        actor_size=ACTOR,
        net_arch={"pi": [4], "vf": [6]},
    )


def _rows() -> tuple[torch.Tensor, torch.Tensor]:
    """Two batches of rows with the same actor part and different critic parts."""
    gen = torch.Generator().manual_seed(1)
    own = torch.rand(4, ACTOR, generator=gen)
    a = torch.cat([own, torch.rand(4, CRITIC, generator=gen)], 1)
    b = torch.cat([own, 3 * torch.rand(4, CRITIC, generator=gen) - 1], 1)
    return a, b


def test_the_training_forward_pass_acts_on_the_scan_and_values_the_whole_row() -> None:
    policy = _policy()
    a, b = _rows()
    with torch.no_grad():
        actions_a, values_a, _ = policy(a, deterministic=True)
        actions_b, values_b, _ = policy(b, deterministic=True)
    assert actions_a.shape == (4, 2) and values_a.shape == (4, 1)
    torch.testing.assert_close(actions_a, actions_b)  # the critic's numbers never reach the actor
    assert not torch.allclose(values_a, values_b)  # but they do reach the critic


def test_evaluate_actions_gives_the_same_log_probabilities_whatever_the_critic_state() -> None:
    policy = _policy()
    a, b = _rows()
    actions = torch.zeros(4, 2)
    with torch.no_grad():
        values_a, log_a, entropy_a = policy.evaluate_actions(a, actions)
        values_b, log_b, _ = policy.evaluate_actions(b, actions)
    torch.testing.assert_close(log_a, log_b)
    assert not torch.allclose(values_a, values_b)
    assert log_a.shape == (4,) and entropy_a.shape == (4,)
    torch.testing.assert_close(values_a, policy.predict_values(a))


def test_the_actor_and_the_critic_have_their_own_extractors() -> None:
    policy = _policy()
    assert policy.share_features_extractor is False
    assert policy.actor_size == ACTOR
    assert policy.pi_features_extractor is not policy.vf_features_extractor
    assert policy.vf_features_extractor.features_dim == ACTOR + CRITIC


class _Weights:
    def __init__(self, weights: dict, actor_size: int = 0) -> None:
        self.actor_size = actor_size
        self._weights = weights

    def state_dict(self) -> dict:
        return dict(self._weights)

    def load_state_dict(self, state: dict) -> None:  # pragma: no cover - never reached here
        raise AssertionError("a misfit must not be loaded")


def test_a_misfit_actor_is_refused_naming_each_bad_parameter() -> None:
    big = SimpleNamespace(
        policy=_Weights(
            {
                "action_net.weight": torch.ones(2, 4),
                "log_std": torch.zeros(2),
                "mlp_extractor.policy_net.0.bias": torch.zeros(4),
                "mlp_extractor.value_net.0.weight": torch.ones(3, 9),
            },
            actor_size=2,
        ),
        observation_space=spaces.Box(-2.0, 2.0, (5,), np.float32),
    )

    def build(space):  # a plain net with a different action head and no log_std
        return SimpleNamespace(
            policy=_Weights(
                {"action_net.weight": torch.zeros(2, 3), "mlp_extractor.policy_net.0.bias": torch.zeros(4)}
            )
        )

    with pytest.raises(ValueError) as err:
        actor_only_model(big, None, build)
    assert str(err.value) == "the actor does not fit a plain network: action_net.weight, log_std"
