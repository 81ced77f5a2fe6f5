"""The SB3 training envs' bookkeeping (``baselines/learned/envs.py``): the wall time a
``TimedVecEnv`` adds up, the wrappers a learner env is built of (with a residual learner's
scale), the episodes each world of the shared policy's ``EncodedRows`` has started, and the
spaces ``probe_spaces`` gives without building a world.

Truth: the module docstring (learner env, innermost first: ``SingleAgentEnv``,
``ResidualLearner`` for a residual run, ``FirstResetSeed``, ``Monitor``), ``EncodedRows``'s
docstring (``world_episodes``: episodes each world has started), the training env itself for
the probed spaces, and a clock stubbed with hand-picked readings for the timing."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from baselines.learned import envs
from baselines.learned.config import FormationTrainConfig, resolve
from baselines.learned.envs import EnvFactory, FirstResetSeed, TimedVecEnv, make_rows_env, probe_spaces
from baselines.learned.residual import ResidualLearner
from formation_env.wrappers import SingleAgentEnv

from train_configs import short_formation


class _Still(gymnasium.Env):
    """One number that never changes; episodes of three steps."""

    observation_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.zeros(1, np.float32), 0.0, self.t >= 3, False, {}


def test_a_fresh_timed_env_has_spent_no_time_and_then_adds_each_call(monkeypatch) -> None:
    timed = TimedVecEnv(DummyVecEnv([_Still]))
    assert timed.seconds == 0.0
    readings = iter([10.0, 10.25, 20.0, 20.5, 30.0, 31.0])  # start, end of each timed call
    monkeypatch.setattr(envs.time, "perf_counter", lambda: next(readings))
    timed.reset()
    timed.step_async(np.zeros((1, 1), np.float32))
    timed.step_wait()
    assert timed.seconds == pytest.approx(0.25 + 0.5 + 1.0, abs=1e-12)


def test_a_learner_env_is_seeded_and_monitored_around_the_task_env() -> None:
    env = EnvFactory("join_near", 7, in_worker=False)()
    assert isinstance(env, Monitor)
    assert isinstance(env.env, FirstResetSeed)
    assert isinstance(env.env.env, SingleAgentEnv)
    env.close()


def test_a_residual_learner_env_wraps_the_task_env_with_its_scale() -> None:
    env = EnvFactory("join_near", 7, in_worker=False, residual_scale=0.25)()
    assert isinstance(env, Monitor) and isinstance(env.env, FirstResetSeed)
    residual = env.env.env
    assert isinstance(residual, ResidualLearner) and residual.scale == 0.25
    assert isinstance(residual.env, SingleAgentEnv)
    env.close()


def _formation(**fields) -> FormationTrainConfig:
    return short_formation(**fields)


def test_each_world_counts_the_episodes_it_has_started() -> None:
    resolved, scenario = resolve(_formation())
    timed = make_rows_env(resolved, scenario)
    rows = timed.venv
    np.testing.assert_array_equal(rows.world_episodes, [0, 0])
    rows.reset()
    np.testing.assert_array_equal(rows.world_episodes, [1, 1])
    rows.reset()
    np.testing.assert_array_equal(rows.world_episodes, [2, 2])
    seen = [rows.world_episodes.copy()]
    for _ in range(7):  # 0.3 s episodes: each world restarts at least twice
        rows.step_async(np.zeros((rows.num_envs, 2), np.float32))
        rows.step_wait()
        restarted = rows.venv.world_reset.astype(np.int64)
        np.testing.assert_array_equal(rows.world_episodes, seen[-1] + restarted)
        seen.append(rows.world_episodes.copy())
    assert (seen[-1] >= 4).all()  # two resets, then at least two restarts per world
    timed.close()


@pytest.mark.parametrize("critic", ["local", "state"])
def test_the_probed_spaces_are_those_of_the_training_env(critic) -> None:
    resolved, scenario = resolve(_formation(network={"net_arch": [8], "critic": critic}))
    observations, actions = probe_spaces(resolved, scenario)
    timed = make_rows_env(resolved, scenario)
    assert observations == timed.observation_space
    assert actions == spaces.Box(-1.0, 1.0, (2,), np.float32) == timed.action_space
    # one frame of 4 objects x 4 numbers, then 5 numbers per possible robot for a state critic
    assert observations.shape == ((16 + 5 * 3) if critic == "state" else 16,)
    timed.close()


def test_a_learner_probe_is_the_single_agent_env_space() -> None:
    from baselines.learned.config import load_train_config

    resolved, task = resolve(load_train_config("join_near"))
    observations, actions = probe_spaces(resolved, task)
    env = SingleAgentEnv(task)
    assert observations == env.observation_space
    assert actions == spaces.Box(-1.0, 1.0, (2,), np.float32)
    env.close()
