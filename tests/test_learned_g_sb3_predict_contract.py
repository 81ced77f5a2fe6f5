"""What the SB3 backend hands the evaluation and the checkpoint
(``baselines.learned.sb3_backend.SB3Backend``): ``predict`` is the model's deterministic action,
clipped to the box, with rows shorter than the model's observation (a state critic's model
fed the actor's numbers) padded with zeros; ``counters`` of a run with DAgger are its rounds,
its last loss and its imitation budget, under those names.

Truth: ``predict``'s docstring (deterministic normalised actions; the critic's part padded with
zeros, which the actor never reads) and ``counters``' (DAgger rounds done, their last loss and
budget), against SB3's own ``model.predict(..., deterministic=True)``; ``learn``'s docstring (PPO
with a frozen actor inside the critic warm-up that follows the imitation budget).
"""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO

from baselines.learned.sb3_backend import SB3Backend


class _Rows(gymnasium.Env):
    observation_space = spaces.Box(-10.0, 10.0, (6,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


def _backend() -> SB3Backend:
    backend = SB3Backend()
    backend.model = PPO(
        "MlpPolicy", _Rows(), policy_kwargs={"net_arch": [8]}, n_steps=16, batch_size=16, device="cpu", seed=0
    )
    with torch.no_grad():  # larger output weights: actions that differ clearly row by row
        backend.model.policy.action_net.weight.mul_(8.0)
    return backend


ROWS = np.array([[0.5, -1.0, 2.0, 0.1], [-3.0, 0.2, 0.0, 1.5], [1.0, 1.0, 1.0, 1.0]], np.float32)


def test_predict_pads_short_rows_with_zeros_and_acts_deterministically() -> None:
    backend = _backend()
    padded = np.concatenate([ROWS, np.zeros((3, 2), np.float32)], 1)
    want = np.clip(backend.model.predict(padded, deterministic=True)[0], -1.0, 1.0)
    for _ in range(3):  # the same every time: the mean action, not a sample
        got = backend.predict(ROWS)
        assert got.dtype == np.float32 and got.shape == (3, 2)
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(backend.predict(padded), want)  # full rows as they are
    assert np.abs(got).max() <= 1.0


def test_counters_of_a_dagger_run_name_its_rounds_loss_and_budget() -> None:
    backend = SB3Backend()
    assert backend.counters() == {}
    backend.dagger = SimpleNamespace(round=2, losses=[0.5, 0.25])
    backend.imitation_steps = 1200
    assert backend.counters() == {"imitation_rounds": 2, "imitation_mse": [0.25], "imitation_steps": 1200}


def test_the_critic_warmup_after_dagger_trains_with_a_frozen_actor_up_to_its_end() -> None:
    from baselines.learned.signals import StopFlag

    backend = _backend()
    backend.dagger, backend.imitation_steps = None, 100
    backend.config = SimpleNamespace(critic_warmup=50)
    backend.model.num_timesteps = 100  # DAgger's budget is spent: the warm-up runs to 150
    calls = []

    def record(until, flag):
        calls.append((until, backend.model.policy.action_net.weight.requires_grad))
        backend.model.num_timesteps = until

    backend._learn = record
    backend.learn(1000, StopFlag())
    backend.learn(1000, StopFlag())
    assert calls == [(150, False), (1000, True)]  # frozen inside the warm-up, then the whole PPO
