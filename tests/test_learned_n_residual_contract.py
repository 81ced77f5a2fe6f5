"""Residual learning, checked step by step against a thesis controller run beside it.

Pins :class:`~baselines.learned.residual.ResidualLearner` (the env a residual learner trains
in sends ``thesis(scan) + scale * clip(action, -1, 1)`` m/s, clipped to the robot's speed
bound, as the normalised action of the wrapped ``SingleAgentEnv``) and a residual model as a
policy (:class:`~baselines.learned.policy.SB3Policy`: its scaled action is added to the
thesis controller's command; it has no per-agent ``act_agent``).

Truth: the docstrings of ``baselines.learned.residual`` and ``baselines.learned.policy``; the
reference is the registered ``thesis`` policy acting on a twin env reset with the same seed.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO

from baselines.learned.model_io import save_model
from baselines.learned.policy import SB3Policy
from baselines.learned.residual import ResidualLearner
from formation_env import parallel_env
from formation_env.policies import make_policy
from formation_env.wrappers import SingleAgentEnv

TASK = "join_near"
SEED = 3


def _twin_run(correction: np.ndarray, scale: float, steps: int) -> None:
    """Steps a residual learner with ``correction`` and a plain learner env with the normalised
    action worked out from the thesis policy by hand; their observations must agree."""
    residual = ResidualLearner(SingleAgentEnv(TASK), scale)
    plain = SingleAgentEnv(TASK)
    mine, _ = residual.reset(seed=SEED)
    want, _ = plain.reset(seed=SEED)
    np.testing.assert_array_equal(mine, want)
    thesis = make_policy("thesis", plain.parallel_env)
    thesis.reset(SEED)
    speed = plain.max_speed
    clipped = np.clip(correction, -1.0, 1.0)
    moved = False
    for _ in range(steps):
        command = np.asarray(thesis.act({plain.learner: plain.learner_scan})[plain.learner], np.float64)
        action = np.clip((command + scale * clipped) / speed, -1.0, 1.0).astype(np.float32)
        want, _, want_end, want_cut, _ = plain.step(action)
        before = mine
        mine, _, end, cut, _ = residual.step(correction)
        moved |= not np.array_equal(before, mine)
        np.testing.assert_allclose(mine, want, rtol=0, atol=1e-5)
        assert (end, cut) == (want_end, want_cut)
        if want_end or want_cut:
            break
    assert moved  # the learner's scans changed: the commands were not all zero
    residual.close()
    plain.close()


def test_a_zero_correction_drives_the_learner_as_the_thesis_controller() -> None:
    _twin_run(np.zeros(2, np.float32), 0.25, 12)


def test_a_correction_adds_scale_metres_per_second_per_unit_to_the_thesis_command() -> None:
    # 0.03 m/s along x and -0.015 m/s along y on top of the controller's command
    _twin_run(np.array([0.6, -0.3], np.float32), 0.05, 12)


def test_a_correction_beyond_one_is_clipped_to_one_unit_of_scale() -> None:
    _twin_run(np.array([4.0, -7.0], np.float32), 0.02, 8)


# --------------------------------------------------------------------------- residual policy


SCENARIO = "thesis/addition"
BIAS = (0.4, -0.3)  # the model's normalised action on every scan (zero weights)
SCALE = 0.05


class _Scans(gymnasium.Env):
    """Spaces only: the scenario's scans, normalised (vx, vy)."""

    def __init__(self, rays: int, high: float) -> None:
        self.observation_space = spaces.Box(0.0, high, (rays,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


@pytest.fixture(scope="module")
def residual_model(tmp_path_factory):
    env = parallel_env(SCENARIO)
    agent = env.possible_agents[0]
    rays = int(env.observation_space(agent).shape[0])
    high = float(env.observation_space(agent).high.max())
    model = PPO(
        "MlpPolicy",
        _Scans(rays, high),
        policy_kwargs={"net_arch": [8]},
        n_steps=16,
        batch_size=16,
        seed=3,
        device="cpu",
    )
    with torch.no_grad():  # the same normalised action whatever the scan
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.copy_(torch.tensor(BIAS))
    manifest = {
        "observation": {"rays": rays, "history": 1, "last_action": False},
        "action": {"max_speed": 0.5, "scale": SCALE, "residual": "thesis"},
        "task": "tiny",
        "learner": agent,
    }
    return save_model(model, tmp_path_factory.mktemp("residual") / "residual.zip", manifest)


def test_a_residual_policy_adds_its_scaled_action_to_the_thesis_command(residual_model) -> None:
    env = parallel_env(SCENARIO)
    policy, thesis = SB3Policy(residual_model, env), make_policy("thesis", env)
    observations, _ = env.reset(seed=2)
    policy.reset(2), thesis.reset(2)
    offset = np.array(BIAS, np.float64) * SCALE
    for _ in range(5):
        mine, want = policy.act(observations), thesis.act(observations)
        assert mine.keys() == want.keys() and len(want) > 1
        for agent in want:
            assert mine[agent].dtype == np.float32 and mine[agent].shape == (2,)
            np.testing.assert_allclose(mine[agent], want[agent] + offset, rtol=0, atol=1e-6)
        observations, *_ = env.step(want)


def test_a_residual_policy_refuses_one_agent_at_a_time(residual_model) -> None:
    env = parallel_env(SCENARIO)
    policy = SB3Policy(residual_model, env)
    observations, _ = env.reset(seed=2)
    agent = next(iter(observations))
    with pytest.raises(TypeError, match=r"residual model acts on every agent at once.*call act\(\)"):
        policy.act_agent(agent, observations[agent], policy.initial_state(agent))
