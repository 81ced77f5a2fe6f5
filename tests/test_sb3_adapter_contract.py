"""The SB3 ``VecEnv`` adapters driven directly (``formation_env/integrations/sb3.py``,
``sb3_learner.py``): seeding by the constructor and by ``seed()`` (the next reset only), the
Monitor-style ``episode`` record ``{"r", "l", "t"}`` at the end of a robot's life, the row
flags' dtypes and shapes, and ``env_is_wrapped`` (Monitor only, for the learner rows).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecNormalize

from formation_env.integrations.sb3 import SB3VecEnv
from formation_env.integrations.sb3_learner import LearnerSB3VecEnv

#: Four jittered robots (a seed moves them); nexus_2 leaves at 0.3 s, the episode ends at 1 s.
CONFIG = {
    "name": "seeded",
    "world": {"max_time": 1.0},
    "agents": {"lattice": {"n": 4, "jitter": 0.1}},
    "events": [{"type": "despawn", "time": 0.3, "name": "nexus_2"}],
}


def test_the_constructor_seed_and_seed_give_the_same_first_reset() -> None:
    by_constructor = SB3VecEnv(CONFIG, num_worlds=2, seed=5)
    by_call = SB3VecEnv(CONFIG, num_worlds=2)
    assert by_call.seed(5) == [5] * by_call.num_envs
    first = by_constructor.reset()
    np.testing.assert_array_equal(first, by_call.reset())
    other = SB3VecEnv(CONFIG, num_worlds=2, seed=6).reset()
    assert not np.array_equal(first, other)
    again = by_constructor.reset()  # the seed served one reset: this one continues the generator
    assert not np.array_equal(first, again)


def test_row_flags_have_one_entry_per_row_or_world() -> None:
    env = SB3VecEnv(CONFIG, num_worlds=3, seed=0)
    assert env.num_envs == 3 * env.num_slots
    for flags in (env.active, env.acted):
        assert flags.shape == (env.num_envs,) and flags.dtype == bool
    assert env.agent_id.shape == (env.num_envs,) and env.agent_id.dtype == np.int64
    env.reset()
    assert env.active.sum() == 3 * 4 and env.reset_infos[0] == {"active": True}
    env.step(np.zeros((env.num_envs, 2), np.float32))
    assert env.acted.sum() == 12 and env.world_reset.dtype == bool and env.world_reset.shape == (3,)


def test_a_robot_life_ends_with_a_monitor_episode_record() -> None:
    env = SB3VecEnv(CONFIG, num_worlds=1, seed=1)
    env.reset()
    total = np.zeros(env.num_envs)
    steps = 0
    while True:
        _, rewards, dones, infos = env.step(np.zeros((env.num_envs, 2), np.float32))
        total += rewards
        steps += 1
        if dones[1]:  # nexus_2's slot: it leaves in its third step
            break
    record = infos[1]["episode"]
    assert set(record) == {"r", "l", "t"}
    assert record["r"] == pytest.approx(total[1], rel=1e-6) and record["l"] == steps == 3
    assert isinstance(record["t"], float) and record["t"] >= 0.0
    assert infos[1]["TimeLimit.truncated"] is False and infos[1]["active"] is False
    assert all("episode" not in info for k, info in enumerate(infos) if k != 1)


def test_learner_rows_are_wrapped_by_monitor_only() -> None:
    env = LearnerSB3VecEnv("join_near", num_worlds=2, seed=0)
    assert env.env_is_wrapped(Monitor) == [True, True]
    assert env.env_is_wrapped(Monitor, indices=[1]) == [True]
    assert env.env_is_wrapped(VecNormalize) == [False, False]
    assert env.env_is_wrapped("Monitor") == [False, False]
    env.close()
