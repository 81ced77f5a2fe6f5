"""The training algorithms' registry checks (baselines/learned/algorithms.py). Truth: the
constructors' own signatures in stable-baselines3, and schedules worked out by hand."""

from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO, SAC

from baselines.learned.algorithms import (
    RESERVED,
    algorithm_of,
    algorithm_problems,
    constructor_value,
    hyperparameter_problems,
    network_problems,
    policy_kwargs,
)
from baselines.learned.config import NetworkConfig


def test_algorithms_and_task_kinds() -> None:
    assert algorithm_problems("ppo", "learner") == []
    assert algorithm_problems("masked_ppo", "formation") == []
    assert algorithm_problems("dqn", "learner") == [
        "unknown algorithm 'dqn'; supported: ppo, sac, masked_ppo"
    ]
    assert algorithm_problems("sac", "formation") == [
        "sac does not train task kind formation; use masked_ppo"
    ]


def test_dict_net_arch_keys_by_algorithm() -> None:
    assert network_problems("ppo", {"pi": [4], "vf": [4]}) == []
    assert network_problems("sac", {"pi": [4], "qf": [4]}) == []
    assert network_problems("ppo", [64, 64]) == []
    assert network_problems("sac", {"pi": [4], "vf": [4], "x": [1]}) == [
        ("net_arch", "sac takes the keys pi and qf, got ['vf', 'x']")
    ]


def test_hyperparameters_against_the_constructor_signature() -> None:
    assert (
        hyperparameter_problems(
            "ppo", {"n_steps": 64, "gamma": 0.9, "gae_lambda": 1, "normalize_advantage": True}
        )
        == []
    )
    assert (
        hyperparameter_problems("ppo", {"learning_rate": "lin_3e-4", "clip_range": 0.2, "target_kl": None})
        == []
    )
    known = [
        n
        for n in PPO.__init__.__code__.co_varnames[1 : PPO.__init__.__code__.co_argcount]
        if n not in RESERVED
    ]
    ((name, message),) = hyperparameter_problems("ppo", {"n_step": 8})
    assert name == "n_step"
    assert message == f"not a hyperparameter of PPO (did you mean 'n_steps'?); it takes {', '.join(known)}"
    ((_, message),) = hyperparameter_problems("sac", {"zzzz": 1})
    assert message.startswith("not a hyperparameter of SAC; it takes ")  # nothing close: no hint
    assert hyperparameter_problems("ppo", {"seed": 1}) == [
        ("seed", f"cannot be set here: {RESERVED['seed']}")
    ]


@pytest.mark.parametrize(
    ("values", "problem"),
    [
        ({"learning_rate": "lin_0"}, "expected a number or a schedule lin_X (X > 0), got 'lin_0'"),
        ({"learning_rate": "lin_x"}, "expected a number or a schedule lin_X (X > 0), got 'lin_x'"),
        ({"clip_range": "lin_1e"}, "expected a number or a schedule lin_X (X > 0), got 'lin_1e'"),
        ({"n_steps": 2.5}, "expected int, got 2.5"),
        ({"n_steps": True}, "expected int, got True"),
        ({"normalize_advantage": 1}, "expected bool, got 1"),
        ({"target_kl": "small"}, "expected float or null, got 'small'"),
        ({"rollout_buffer_class": "x"}, "cannot be set from a config (it takes a Python object)"),
    ],
)
def test_bad_hyperparameter_values(values, problem) -> None:
    ((name, message),) = hyperparameter_problems("ppo", values)
    assert (name, message) == (next(iter(values)), problem)


def test_schedules_and_lists_as_the_constructor_takes_them() -> None:
    schedule = constructor_value("learning_rate", "lin_0.5")
    assert schedule(1.0) == 0.5 and schedule(0.25) == 0.125
    assert constructor_value("clip_range", "lin_2")(0.5) == 1.0
    assert constructor_value("ent_coef", "lin_2") == "lin_2"  # not a scheduled parameter
    assert constructor_value("train_freq", [1, "episode"]) == (1, "episode")
    assert constructor_value("gamma", 0.9) == 0.9


def test_policy_kwargs_of_a_network_section() -> None:
    import torch

    kwargs = policy_kwargs(NetworkConfig(net_arch=[8, 4], activation="relu"))
    assert kwargs == {"net_arch": [8, 4], "activation_fn": torch.nn.ReLU}
    kwargs = policy_kwargs(NetworkConfig(net_arch={"pi": [3], "vf": [5]}, log_std_init=-1))
    assert kwargs == {
        "net_arch": {"pi": [3], "vf": [5]},
        "activation_fn": torch.nn.Tanh,
        "log_std_init": -1.0,
    }


def test_algorithm_of_a_model_is_its_most_specific_row() -> None:
    import gymnasium as gym
    import numpy as np

    env = gym.make("Pendulum-v1")
    assert algorithm_of(SAC("MlpPolicy", env, learning_starts=0, buffer_size=10)).name == "sac"
    assert algorithm_of(PPO("MlpPolicy", env, n_steps=8, batch_size=8)).name == "ppo"
    with pytest.raises(ValueError, match=r"^model: expected one of ppo, sac, masked_ppo, got ndarray$"):
        algorithm_of(np.zeros(1))
