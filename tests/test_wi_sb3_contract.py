"""The SB3 adapters' rows at a world's time-out and their shared attributes
(``formation_env/integrations/sb3.py``, ``sb3_learner.py``):

* ``step`` returns ``(num_envs, rays)`` observations, ``(num_envs,)`` float32 rewards and
  ``(num_envs,)`` bool dones, one per (world, slot) row, with one world or several;
* when a world's time runs out every robot's row is done with ``TimeLimit.truncated`` True,
  its ``terminal_observation`` the final scan (``(rays,)``) and a Monitor ``episode`` record
  of that robot's whole life; the row's observation is the next episode's first;
* ``set_attr`` sets the vector env's attribute, which ``get_attr`` then reads once per row;
* the learner adapter's ``episode`` record: the rounded return and length of each episode.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from formation_env.integrations.sb3 import SB3VecEnv
from formation_env.integrations.sb3_learner import LearnerSB3VecEnv

#: Four still robots on an exact lattice, no events: zero commands keep every scan the same.
STILL = {"name": "still", "world": {"max_time": 0.5}, "agents": {"lattice": {"n": 4}}}


@pytest.mark.parametrize("worlds", [1, 2])
def test_a_world_time_out_ends_every_robots_row_as_a_truncation(worlds) -> None:
    env = SB3VecEnv(STILL, num_worlds=worlds, seed=0)
    k = env.num_slots
    first = env.reset()
    assert first.shape == (worlds * k, env.observation_space.shape[0])
    robots = np.flatnonzero(env.active)
    assert len(robots) == 4 * worlds
    total = np.zeros(env.num_envs)
    for step in range(5):  # 0.5 s at the default 0.1 s control period
        obs, rewards, dones, infos = env.step(np.zeros((env.num_envs, 2), np.float32))
        assert obs.shape == first.shape and obs.dtype == np.float32
        assert rewards.shape == dones.shape == (env.num_envs,)
        assert rewards.dtype == np.float32 and dones.dtype == bool
        total += rewards
        if step < 4:
            assert not dones.any()
    assert dones.tolist() == env.active.tolist() == [bool(r in robots) for r in range(env.num_envs)]
    for i in robots.tolist():
        info = infos[i]
        assert info["TimeLimit.truncated"] is True and info["active"] is True
        terminal = info["terminal_observation"]
        assert terminal.shape == (env.observation_space.shape[0],)
        np.testing.assert_array_equal(terminal, first[i])  # nobody moved: the same scan
        np.testing.assert_array_equal(obs[i], first[i])  # the next episode's first scan
        assert info["episode"]["l"] == 5
        assert info["episode"]["r"] == pytest.approx(total[i], rel=1e-6)


def test_set_attr_sets_the_vector_envs_attribute_shared_by_every_row() -> None:
    env = SB3VecEnv(STILL, num_worlds=2, seed=0)
    env.set_attr("note", 3.5)
    assert env.vector.note == 3.5
    assert env.get_attr("note") == [3.5] * env.num_envs
    assert env.get_attr("note", indices=[0, 5]) == [3.5, 3.5]
    env.set_attr("note", "x", indices=[1])  # one vector env: every row sees it
    assert env.get_attr("note") == ["x"] * env.num_envs


def test_the_learner_rows_episode_record_has_the_rounded_return_and_length() -> None:
    env = LearnerSB3VecEnv("join_near", num_worlds=2, seed=[0, 1], overrides=["max_time=0.5"])
    env.reset()
    total = np.zeros(2)
    for step in range(5):
        _, rewards, dones, infos = env.step(np.zeros((2, 2), np.float32))
        total += rewards.astype(np.float64)
        assert dones.dtype == bool and dones.shape == (2,)
        assert all(type(info["TimeLimit.truncated"]) is bool for info in infos)
        if step < 4:
            assert not dones.any() and not any(info["TimeLimit.truncated"] for info in infos)
    assert dones.tolist() == [True, True]
    for m, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        record = info["episode"]
        assert set(record) == {"r", "l", "t", "is_success"}
        assert record["l"] == 5 and record["is_success"] is False
        assert record["r"] == pytest.approx(total[m], abs=1e-5)
        assert isinstance(record["t"], float) and record["t"] >= 0.0
