"""The output dead zone of learned policies, by hand: a model file whose manifest has
``action.dead_zone`` sends components below it as 0 (``SB3Policy``), and the dead zone with
memory (``OutputDeadZone``) sums each robot's last outputs with its command before comparing.

Truth: ``baselines.learned.policy``'s docstring (a model whose manifest has
``action.dead_zone`` sends command components below it as 0, each summed first with the
agent's last ``action.dead_zone_memory`` outputs) and ``baselines.learned.dead_zone``'s
(``|command + recent| < dead_zone`` -> 0; a robot's memory holds its last ``memory``
outputs). The model's action is made exact: zero output weights, a chosen bias.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO

from baselines.learned.dead_zone import OutputDeadZone
from baselines.learned.model_io import save_model
from baselines.learned.policy import SB3Policy

RAYS = 4
SCAN = np.array([1.0, 2.5, 0.5, 4.0], np.float32)


class _Scans(gymnasium.Env):
    observation_space = spaces.Box(0.0, 5.0, (RAYS,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


def _model_file(path, action: dict):
    model = PPO(
        "MlpPolicy", _Scans(), policy_kwargs={"net_arch": [8]}, n_steps=16, batch_size=16, device="cpu"
    )
    with torch.no_grad():  # the mean action is the bias: (0.4, -0.1) -> (0.2, -0.05) m/s at 0.5 m/s
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.copy_(torch.tensor([0.4, -0.1]))
    manifest = {
        "observation": {"rays": RAYS, "history": 1, "last_action": False},
        "action": {"max_speed": 0.5, **action},
        "task": "tiny",
        "learner": "nexus_1",
    }
    return save_model(model, path, manifest)


def test_a_manifest_dead_zone_sends_the_small_component_as_zero(tmp_path) -> None:
    plain = SB3Policy(_model_file(tmp_path / "plain.zip", {}))
    np.testing.assert_allclose(plain.act({"nexus_1": SCAN})["nexus_1"], [0.2, -0.05], rtol=1e-6)
    zoned = SB3Policy(_model_file(tmp_path / "zoned.zip", {"dead_zone": 0.1}))
    for _ in range(2):  # memoryless: the same on every step
        command = zoned.act({"nexus_1": SCAN})["nexus_1"]
        np.testing.assert_allclose(command, [0.2, 0.0], rtol=1e-6)
        assert command.dtype == np.float32


def test_the_dead_zone_with_memory_sums_each_robots_last_outputs() -> None:
    zone = OutputDeadZone(0.1, memory=1)
    first = zone(["a", "b"], np.array([[0.05, 0.2], [0.3, -0.02]]))
    np.testing.assert_allclose(first, [[0.0, 0.2], [0.3, 0.0]])
    # a: recent (0, 0.2): totals (0.06, 0.05) both small; b: recent (0.3, 0): (0.25, -0.05)
    second = zone(["a", "b"], np.array([[0.06, -0.15], [-0.05, -0.05]]))
    np.testing.assert_allclose(second, [[0.0, 0.0], [-0.05, 0.0]])
    # a's memory is now (0, 0): 0.06 alone is small; b's is (-0.05, 0): -0.08 is small too
    third = zone(["a", "b"], np.array([[0.06, 0.12], [-0.03, 0.12]]))
    np.testing.assert_allclose(third, [[0.0, 0.12], [0.0, 0.12]])


def test_keys_and_commands_must_pair_up_with_memory() -> None:
    with pytest.raises(ValueError, match=r"keys: expected one per command row \(2\), got 1"):
        OutputDeadZone(0.1, memory=2)(["a"], np.zeros((2, 2)))
