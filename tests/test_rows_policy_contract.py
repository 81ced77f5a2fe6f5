"""``RowsPolicy`` of a residual formation config: each robot's command is the thesis
controller's plus the predicted correction times the action scale (m/s), so a zero correction
is the controller exactly and a constant one shifts every robot's command by the same amount.

Truth: ``RowsPolicy``'s docstring (actions times the config's action scale, plus the thesis
controller's command for a residual config) and a twin thesis policy built and reset the same
way on a twin env of the same seed."""

from __future__ import annotations

import numpy as np

from baselines.learned.config import FormationTrainConfig, resolve
from baselines.learned.evaluation import RowsPolicy
from formation_env import parallel_env
from formation_env.policies import make_policy

SCENARIO = {"name": "still_three", "world": {"max_time": 2.0}, "agents": {"lattice": {"n": 3, "jitter": 0.1}}}


def residual_config() -> FormationTrainConfig:
    config = FormationTrainConfig.model_validate(
        {
            "task": "formation",
            "scenario": SCENARIO,
            "observation": {"encoding": "objects_range", "objects": 4},
            "action": {"residual": "thesis", "scale": 0.25},
            "hyperparameters": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
            "network": {"net_arch": [8]},
            "total_timesteps": 100,
        }
    )
    return resolve(config)[0]


def _compare(correction: np.ndarray, steps: int = 4) -> None:
    config = residual_config()
    env, twin_env = parallel_env(SCENARIO), parallel_env(SCENARIO)
    policy = RowsPolicy(lambda rows: np.tile(correction, (len(rows), 1)), env, config)
    twin = make_policy("thesis", twin_env)
    observations, _ = env.reset(seed=4)
    twin_observations, _ = twin_env.reset(seed=4)
    policy.reset(4), twin.reset(4)
    for _ in range(steps):
        got = policy.act(observations)
        base = twin.act(twin_observations)
        assert set(got) == set(base) == set(observations)
        for agent, command in got.items():
            assert command.dtype == np.float32
            want = (correction.astype(np.float64) * 0.25 + base[agent]).astype(np.float32)
            np.testing.assert_allclose(command, want, atol=1e-6)
        observations, *_ = env.step(got)
        twin_observations, *_ = twin_env.step(got)
    env.close(), twin_env.close()


def test_a_zero_correction_is_the_thesis_controller() -> None:
    _compare(np.zeros(2, np.float32))


def test_a_correction_adds_its_scaled_command_to_the_controllers() -> None:
    _compare(np.array([0.5, -0.25], np.float32))  # + (0.125, -0.0625) m/s on every robot
