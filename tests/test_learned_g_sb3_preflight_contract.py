"""The SB3 backend's checks and rollout sizes without training
(``baselines.learned.sb3_backend.SB3Backend``): the preflight of a formation run cloned from
the thesis controller, and of one whose network reads objects through an ``object_set``
extractor, finds nothing; a hyperparameter SB3 refuses comes back with SB3's own words; an
SAC model's rollout is its train frequency (in steps) times its envs, and no fixed size when
it counts episodes. Also: ``CentralCriticPolicy`` refuses each extractor argument it sets
itself.

Truth: ``SB3Backend.problems``'s and ``rollout_size``'s docstrings ("what SB3 would refuse,
found on a throwaway model"; "SAC: ``train_freq * n_envs``; None for SAC counting its train
frequency in episodes"), SB3's constructors, and ``CentralCriticPolicy``'s docstring (its
features extractors are fixed).
"""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.vec_env import DummyVecEnv

from baselines.learned.config import FormationTrainConfig, resolve
from baselines.learned.sb3_backend import SB3Backend

from train_configs import SHORT_LIDAR

SCENARIO = SHORT_LIDAR


def _formation(**fields) -> FormationTrainConfig:
    base = {
        "task": "formation",
        "scenario": SCENARIO,
        "num_worlds": 1,
        "observation": {"encoding": "objects_range", "objects": 5},
        "normalize": {"observations": False, "rewards": False},
        "hyperparameters": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
        "network": {"net_arch": [8], "activation": "relu"},
        "total_timesteps": 100,
        "seed": 1,
    }
    base.update(fields)
    return FormationTrainConfig.model_validate(base)


@pytest.mark.parametrize(
    "fields",
    [
        {"imitation": {"teacher": "thesis", "rounds": 1, "samples_per_round": 50}},
        {"network": {"net_arch": [8], "activation": "relu", "extractor": "object_set", "object_layers": [6]}},
    ],
    ids=["thesis_teacher", "object_set"],
)
def test_the_preflight_of_a_sound_formation_config_finds_nothing(fields) -> None:
    resolved, scenario = resolve(_formation(**fields))
    assert SB3Backend().problems(resolved, scenario) == []


def test_a_hyperparameter_sb3_refuses_comes_back_in_sb3s_words() -> None:
    resolved, scenario = resolve(_formation())
    hyperparameters = {**resolved.hyperparameters, "n_epoch": 1}  # past the config's own check
    (problem,) = SB3Backend().problems(
        resolved.model_copy(update={"hyperparameters": hyperparameters}), scenario
    )
    field, message = problem
    assert field == "hyperparameters"
    assert "n_epoch" in message and "\n" not in message  # the constructor's own message, one line


class _Box(gymnasium.Env):
    observation_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


def _sac_backend(train_freq) -> SB3Backend:
    backend = SB3Backend()
    backend.config = SimpleNamespace(total_timesteps=1000, kind="learner")
    backend.imitation_steps = 0
    venv = DummyVecEnv([_Box, _Box])
    backend.model = SAC(
        "MlpPolicy",
        venv,
        train_freq=train_freq,
        buffer_size=100,
        policy_kwargs={"net_arch": [4]},
        device="cpu",
    )
    return backend


def test_an_sac_rollout_is_its_train_frequency_in_steps_times_its_envs() -> None:
    assert _sac_backend((3, "step")).rollout_size() == (6, "train_freq 3 x 2 envs")


def test_an_sac_counting_episodes_has_no_fixed_rollout() -> None:
    assert _sac_backend((1, "episode")).rollout_size() is None


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("features_extractor_class", object),
        ("features_extractor_kwargs", {}),
        ("share_features_extractor", True),
    ],
)
def test_the_central_critic_policy_refuses_the_extractor_arguments_it_sets_itself(name, value) -> None:
    from baselines.learned.central_critic import CentralCriticPolicy

    with pytest.raises(TypeError, match=rf"^CentralCriticPolicy sets {name} itself$"):
        CentralCriticPolicy(
            spaces.Box(-1.0, 1.0, (6,), np.float32),
            spaces.Box(-1.0, 1.0, (2,), np.float32),
            lambda _progress: 0.0,
            actor_size=2,
            **{name: value},
        )
