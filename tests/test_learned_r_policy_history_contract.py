"""``SB3Policy.act_agent`` keeps each agent's observation history across calls, as the module
docstring says: the first scan since a reset fills every history frame with that scan and a
zero last action; every later scan is pushed, with the normalised action the policy sent that
agent the call before. A small untrained model (history 2, last action on), nothing trained.

Truth: ``baselines.learned.policy``'s module docstring, the observation vector built by hand
from the scans (``[older frame, newer frame, last action]``), and ``LoadedModel.predict`` of
the same file on those hand-built vectors."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO

from baselines.learned.model_io import load_model, save_model
from baselines.learned.policy import SB3Policy

RAYS, HISTORY = 4, 2
SIZE = RAYS * HISTORY + 2


class _Rows(gymnasium.Env):
    """Spaces only: two frames of four readings and the last normalised action."""

    observation_space = spaces.Box(-5.0, 5.0, (SIZE,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    model = PPO(
        "MlpPolicy", _Rows(), policy_kwargs={"net_arch": [8]}, n_steps=16, batch_size=16, seed=4, device="cpu"
    )
    with torch.no_grad():  # actions away from 0, so a forgotten last action shows
        model.policy.action_net.bias.copy_(torch.tensor([0.5, -0.4]))
    manifest = {
        "observation": {"rays": RAYS, "history": HISTORY, "last_action": True},
        "action": {"max_speed": 0.5},
        "task": "tiny",
        "learner": "nexus_1",
    }
    return save_model(model, tmp_path_factory.mktemp("history") / "tiny.zip", manifest)


FIRST = np.array([1.0, 2.0, 0.0, 3.0], np.float32)
SECOND = np.array([0.5, 0.0, 4.0, 1.5], np.float32)
THIRD = np.array([2.5, 1.0, 1.0, 0.0], np.float32)


def test_the_first_scan_fills_the_history_and_later_scans_are_pushed_with_the_last_action(model_path) -> None:
    policy = SB3Policy(model_path)
    model = load_model(model_path)
    state = policy.initial_state("nexus_1")

    first = policy.act_agent("nexus_1", FIRST, state)
    want_first = np.concatenate([FIRST, FIRST, [0.0, 0.0]]).astype(np.float32)
    np.testing.assert_array_equal(state.observation, want_first)
    sent_first = model.predict(want_first)
    np.testing.assert_allclose(first, sent_first.astype(np.float64) * 0.5, rtol=1e-6)

    second = policy.act_agent("nexus_1", SECOND, state)
    want_second = np.concatenate([FIRST, SECOND, sent_first]).astype(np.float32)
    np.testing.assert_allclose(state.observation, want_second, rtol=1e-6)
    sent_second = model.predict(want_second)
    np.testing.assert_allclose(second, sent_second.astype(np.float64) * 0.5, rtol=1e-5)

    policy.act_agent("nexus_1", THIRD, state)  # the oldest frame drops out
    want_third = np.concatenate([SECOND, THIRD, sent_second]).astype(np.float32)
    np.testing.assert_allclose(state.observation, want_third, rtol=1e-5)


def test_act_agent_and_act_build_the_same_history_over_several_calls(model_path) -> None:
    single, batched = SB3Policy(model_path), SB3Policy(model_path)
    state = single.initial_state("nexus_1")
    for scan in (FIRST, SECOND, THIRD):
        one = single.act_agent("nexus_1", scan, state)
        both = batched.act({"nexus_1": scan})["nexus_1"]
        np.testing.assert_allclose(one, both, rtol=1e-5, atol=1e-7)
