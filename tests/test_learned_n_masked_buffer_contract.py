"""``MaskedRolloutBuffer`` on a hand-filled two-step rollout of two rows: ``add`` takes SB3's
positional arguments and records the mask source's ``acted`` rows (every row counts without a
source); ``compute_returns_and_advantage`` keeps *copies* of the last values and dones it was
given (``last_values``, ``last_dones``: the advantages can be worked out again from them
later, whatever the caller does with its arrays afterwards); ``slot_source`` finds the
innermost env's ``acted`` mask through a wrapper.

Truth: the masked module's docstring (each stored step records whether its row held a robot;
every row counts for an env without a mask; advantages are SB3's GAE over all rows) and SB3's
own ``RolloutBuffer`` run on the same data.
"""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from baselines.learned.masked import MaskedRolloutBuffer, slot_source

OBS = spaces.Box(-1.0, 1.0, (3,), np.float32)
ACT = spaces.Box(-1.0, 1.0, (2,), np.float32)
ROWS, STEPS = 2, 2


def _fill(buffer: RolloutBuffer, source=None) -> None:
    masks = [np.array([True, False]), np.array([False, True])]
    for t in range(STEPS):
        if source is not None:
            source.acted = masks[t]
        buffer.add(
            np.full((ROWS, 3), 0.1 * t, np.float32),
            np.full((ROWS, 2), -0.2 * t, np.float32),
            np.array([1.0, 2.0 + t], np.float32),
            np.array([t == 0, False]),
            th.tensor([0.5, -0.5 * t]),
            th.tensor([-1.0, -2.0]),
        )


def _buffer(cls=MaskedRolloutBuffer) -> RolloutBuffer:
    return cls(STEPS, OBS, ACT, device="cpu", gamma=0.9, gae_lambda=0.8, n_envs=ROWS)


def test_add_records_the_acted_rows_of_the_mask_source() -> None:
    buffer = _buffer()
    source = SimpleNamespace(acted=None)
    buffer.mask_source = source
    _fill(buffer, source)
    np.testing.assert_array_equal(buffer.active, [[True, False], [False, True]])
    assert buffer.active_count == 2 and buffer.full


def test_without_a_mask_source_every_row_counts() -> None:
    buffer = _buffer()
    _fill(buffer)
    assert buffer.active.all() and buffer.active_count == STEPS * ROWS
    # the stored data is SB3's own
    plain = _buffer(RolloutBuffer)
    _fill(plain)
    for name in ("observations", "actions", "rewards", "episode_starts", "values", "log_probs"):
        np.testing.assert_array_equal(getattr(buffer, name), getattr(plain, name), err_msg=name)


def test_the_last_values_and_dones_are_kept_as_copies() -> None:
    buffer, plain = _buffer(), _buffer(RolloutBuffer)
    _fill(buffer), _fill(plain)
    last_values, dones = th.tensor([0.25, -0.75]), np.array([False, True])
    buffer.compute_returns_and_advantage(last_values, dones)
    plain.compute_returns_and_advantage(th.tensor([0.25, -0.75]), np.array([False, True]))
    np.testing.assert_array_equal(buffer.advantages, plain.advantages)  # SB3's GAE over all rows
    np.testing.assert_array_equal(buffer.returns, plain.returns)
    last_values += 10.0  # the caller reuses its arrays
    dones[:] = [True, False]
    np.testing.assert_array_equal(buffer.last_values.numpy(), np.float32([0.25, -0.75]))
    np.testing.assert_array_equal(buffer.last_dones, [False, True])
    # the advantages worked out again from what the buffer kept are the same
    kept = buffer.advantages.copy()
    buffer.compute_returns_and_advantage(buffer.last_values, buffer.last_dones)
    np.testing.assert_array_equal(buffer.advantages, kept)


class _Acting(DummyVecEnv):
    acted = np.array([True])


def test_slot_source_is_the_innermost_env_with_an_acted_mask() -> None:
    inner = _Acting([lambda: _Spaces()])
    wrapped = VecMonitor(inner)  # a VecEnvWrapper
    assert slot_source(inner) is inner
    assert slot_source(wrapped) is inner
    assert slot_source(DummyVecEnv([lambda: _Spaces()])) is None


class _Spaces(gymnasium.Env):
    """Spaces only (nothing steps)."""

    observation_space, action_space = OBS, ACT
