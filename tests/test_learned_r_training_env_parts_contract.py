"""Parts of the SB3 training envs (``baselines/learned/envs.py``) a run leans on: the shared
policy's worlds are seeded as a fresh run's (``start_step`` 0 unless a resumed session says
otherwise), ``make_normalizer`` normalises only what ``normalize`` asks for, and the state
critic's row space is built cleanly (float32 bounds, no precision warning).

Truth: ``baselines.learned.config``'s seeding paragraph (training env ``rank`` starts from
``training_seed(seed, rank, start_step)``, ``start_step`` "0, or a resumed checkpoint's"),
``NormalizeConfig``'s field descriptions, ``VecNormalize``'s own attributes, a plain
``SB3VecEnv`` seeded by hand, and gymnasium's ``Box`` (it warns when it has to cast bounds)."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from baselines.learned.config import FormationTrainConfig, resolve, training_seed
from baselines.learned.envs import make_normalizer, make_rows_env, probe_spaces
from formation_env.integrations.sb3 import SB3VecEnv

from train_configs import short_formation


def _formation(**fields) -> FormationTrainConfig:
    return short_formation(**{"seed": 11, **fields})


def _first_scans(resolved, scenario, *start: int) -> np.ndarray:
    timed = make_rows_env(resolved, scenario, *start)
    try:
        timed.reset()
        return timed.venv.scans.copy()
    finally:
        timed.close()


def test_the_rows_env_is_seeded_as_a_fresh_run_unless_a_start_step_is_given() -> None:
    resolved, scenario = resolve(_formation())
    plain = SB3VecEnv(scenario, num_worlds=2, seed=training_seed(11, 0, 0) % 2**32, num_threads=1)
    try:
        want = np.asarray(plain.reset(), np.float32)
    finally:
        plain.close()
    np.testing.assert_array_equal(_first_scans(resolved, scenario), want)
    np.testing.assert_array_equal(_first_scans(resolved, scenario, 0), want)
    assert not np.array_equal(_first_scans(resolved, scenario, 512), want)  # a resumed session: new draws


class _Counter(gymnasium.Env):
    """Observations 1, 2, 3, ... (one number), reward 1 each step."""

    observation_space = spaces.Box(-100.0, 100.0, (1,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 1
        return np.array([self.t], np.float32), {}

    def step(self, action):
        self.t += 1
        return np.array([self.t], np.float32), 1.0, False, False, {}


def _normalizer(**normalize):
    config = _formation(normalize=normalize, hyperparameters={"n_steps": 16, "batch_size": 32, "gamma": 0.9})
    return make_normalizer(config, DummyVecEnv([_Counter]))


def test_a_normalizer_with_both_parts_normalises_both_with_the_configs_clip_and_gamma() -> None:
    normalizer = _normalizer(observations=True, rewards=True, clip_obs=3.0)
    assert isinstance(normalizer, VecNormalize)
    assert (normalizer.norm_obs, normalizer.norm_reward) == (True, True)
    assert normalizer.clip_obs == 3.0 and normalizer.gamma == pytest.approx(0.9)


def test_rewards_only_leaves_the_observations_as_they_are() -> None:
    normalizer = _normalizer(observations=False, rewards=True)
    assert (normalizer.norm_obs, normalizer.norm_reward) == (False, True)
    np.testing.assert_array_equal(normalizer.reset(), [[1.0]])
    normalizer.step_async(np.zeros((1, 1), np.float32))
    obs, *_ = normalizer.step_wait()
    np.testing.assert_array_equal(obs, [[2.0]])


def test_observations_only_leaves_the_rewards_as_they_are() -> None:
    normalizer = _normalizer(observations=True, rewards=False)
    assert (normalizer.norm_obs, normalizer.norm_reward) == (True, False)
    normalizer.reset()
    normalizer.step_async(np.zeros((1, 1), np.float32))
    _, rewards, *_ = normalizer.step_wait()
    np.testing.assert_array_equal(rewards, [1.0])


def test_nothing_to_normalise_is_no_normalizer() -> None:
    assert _normalizer(observations=False, rewards=False) is None


def test_the_state_critics_row_space_is_float32_without_a_cast_warning() -> None:
    resolved, scenario = resolve(_formation(network={"net_arch": [8], "critic": "state"}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        observations, _ = probe_spaces(resolved, scenario)
    assert observations.dtype == np.float32 and observations.shape == (16 + 5 * 3,)
    assert np.all(np.isneginf(observations.low[16:])) and np.all(np.isposinf(observations.high[16:]))
    assert np.all(np.isfinite(observations.low[:16])) and np.all(np.isfinite(observations.high[:16]))
