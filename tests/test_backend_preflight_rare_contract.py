"""Two backends' preflight on an off-policy config: SB3 probes SAC without allocating the
config's replay buffer (and finds nothing wrong), RLlib refuses it naming the algorithm.

Truth: ``baselines.learned.sb3_backend``'s and ``rllib_backend``'s docstrings (the preflight
builds the model once on stand-in spaces; the rllib backend trains PPO only).
"""

from __future__ import annotations

import pytest

from baselines.learned.config import load_train_config, resolve
from baselines.learned.sb3_backend import SB3Backend

SAC = {
    "name": "sac_probe",
    "task": "join_near",
    "algorithm": "sac",
    "hyperparameters": {"buffer_size": 50_000_000, "learning_starts": 10},  # 50 M rows: ~GBs if allocated
    "total_timesteps": 100,
    "evaluation": {"every": 100, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]},
}


def test_sb3_probes_a_huge_replay_buffer_without_allocating_it_and_finds_nothing_wrong():
    config, task = resolve(load_train_config(SAC))
    assert SB3Backend().problems(config, task) == []
    assert config.hyperparameters["buffer_size"] == 50_000_000  # the config itself is not changed


def test_the_rllib_backend_refuses_an_algorithm_other_than_ppo_by_name():
    pytest.importorskip("ray")
    from baselines.learned.rllib_backend import RLlibBackend

    config, task = resolve(load_train_config(SAC))
    problems = RLlibBackend().problems(config, task)
    assert problems[0] == ("algorithm", "the rllib backend trains PPO, got sac")
    assert [field for field, _ in problems].count("algorithm") == 1
