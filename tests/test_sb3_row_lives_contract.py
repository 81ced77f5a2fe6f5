"""One SB3 row through a robot's departure, an idle gap, a newcomer's life and the world's
time-out (``formation_env.integrations.sb3.SB3VecEnv.step_wait``).

Pins (the module docstring): a robot that leaves ends its row's episode with its last scan as
``terminal_observation``, ``TimeLimit.truncated`` False and a Monitor record of that life only;
the row then observes zeros, is inactive with agent id 0 and gets reward 0; a robot that joins
takes the lowest free slot, is active with its own id, gets reward 0 for the step before its
first action and is not ``done``; its record counts only its own steps and rewards; at the
time-out every robot's row is ``done`` and truncated, the returned rows are the next episode's
(original ids, every initial robot active) and ``world_reset`` is set for that step only;
``infos[i]`` holds ``active`` and nothing else between episodes.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from formation_env.integrations.sb3 import SB3VecEnv

#: Three robots; nexus_2 leaves at 0.2 s (after 2 steps of 0.1 s), nexus_4 appears at 0.35 s
#: far from the others (in the step that ends at 0.4 s); the episode ends at 0.6 s (6 steps).
CONFIG = {
    "name": "lives",
    "world": {"max_time": 0.6},
    "agents": {"lattice": {"n": 3}},
    "events": [
        {"type": "despawn", "time": 0.2, "name": "nexus_2"},
        {"type": "spawn", "time": 0.35, "name": "nexus_4", "position": [0.0, -3.0]},
    ],
}


@pytest.fixture(scope="module")
def steps():
    env = SB3VecEnv(CONFIG, num_worlds=1, seed=0)
    first = env.reset()
    out = []
    for _ in range(6):
        obs, rewards, dones, infos = env.step(np.full((env.num_envs, 2), 0.01, np.float32))
        out.append(
            {
                "obs": obs,
                "rewards": rewards,
                "dones": dones,
                "infos": infos,
                "acted": env.acted.copy(),
                "active": env.active.copy(),
                "agent_id": env.agent_id.copy(),
                "world_reset": env.world_reset.copy(),
            }
        )
    return env, first, out


def test_between_episodes_each_row_reports_only_whether_it_is_active(steps):
    env, _, out = steps
    assert env.num_slots == 4
    step = out[0]
    assert step["infos"] == [{"active": True}, {"active": True}, {"active": True}, {"active": False}]
    assert step["dones"].tolist() == [False] * 4
    assert step["rewards"].dtype == np.float32 and step["rewards"][3] == 0.0  # the idle row
    assert step["agent_id"].tolist() == [1, 2, 3, 0]
    assert not step["obs"][3].any()
    assert [s["world_reset"].tolist() for s in out[:5]] == [[False]] * 5


def test_a_robot_that_leaves_ends_its_rows_episode_with_its_last_scan(steps):
    _, _, out = steps
    step = out[1]
    assert step["dones"].tolist() == [False, True, False, False]
    info = step["infos"][1]
    assert set(info) == {"terminal_observation", "TimeLimit.truncated", "episode", "active"}
    assert info["TimeLimit.truncated"] is False and info["active"] is False
    assert info["terminal_observation"].shape == (step["obs"].shape[1],)
    assert info["terminal_observation"].any()  # a real scan
    assert not step["obs"][1].any()  # the row shows zeros from here on
    assert step["active"].tolist() == [True, False, True, False]
    assert step["agent_id"].tolist() == [1, 0, 3, 0]
    record = info["episode"]
    assert record["l"] == 2 and type(record["l"]) is int
    assert record["r"] == pytest.approx(float(out[0]["rewards"][1]) + float(step["rewards"][1]), rel=1e-6)
    assert type(record["r"]) is float and record["t"] >= 0.0 and round(record["t"], 6) == record["t"]


def test_an_idle_row_gets_no_reward_and_is_never_done(steps):
    _, _, out = steps
    step = out[2]
    assert step["acted"].tolist() == [True, False, True, False]
    assert step["rewards"][1] == 0.0 and step["rewards"][3] == 0.0
    assert step["rewards"][0] != 0.0
    assert not step["dones"].any()
    assert step["infos"][1] == {"active": False}


def test_a_robot_that_joins_takes_the_free_slot_and_is_rewarded_after_its_first_action(steps):
    _, _, out = steps
    joined = out[3]
    assert joined["active"].tolist() == [True, True, True, False]
    assert joined["agent_id"].tolist() == [1, 4, 3, 0]
    assert joined["acted"][1] == False  # noqa: E712 (numpy bool)
    assert joined["rewards"][1] == 0.0 and not joined["dones"][1]
    assert joined["obs"][1].any()  # its first scan
    assert joined["infos"][1] == {"active": True}
    after = out[4]
    assert after["acted"][1] == True and after["rewards"][1] != 0.0  # noqa: E712


def test_at_the_time_out_every_robot_is_truncated_and_the_next_episode_starts(steps):
    _, first, out = steps
    last = out[5]
    assert last["dones"].tolist() == [True, True, True, False]
    assert last["world_reset"].tolist() == [True]
    assert last["agent_id"].tolist() == [1, 2, 3, 0]  # the next episode's robots
    assert last["active"].tolist() == [True, True, True, False]
    np.testing.assert_array_equal(last["obs"], first)  # the next episode's first scans
    for i in range(3):
        assert last["infos"][i]["TimeLimit.truncated"] is True
        assert last["infos"][i]["active"] is True
    assert last["infos"][3] == {"active": False}
    # nexus_4's life: its own two steps and rewards only (nexus_2's were not carried over)
    newcomer = last["infos"][1]["episode"]
    assert newcomer["l"] == 2
    assert newcomer["r"] == pytest.approx(float(out[4]["rewards"][1]) + float(last["rewards"][1]), rel=1e-6)
    # nexus_1 was there all six steps
    record = last["infos"][0]["episode"]
    assert record["l"] == 6
    assert record["r"] == pytest.approx(sum(float(s["rewards"][0]) for s in out), rel=1e-6)
