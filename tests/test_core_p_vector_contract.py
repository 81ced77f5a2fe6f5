"""FormationVectorEnv's same-step autoreset arrays, beside the module docstring.

Pins: in a same-step call where worlds ended, ``info["final_obs"]`` is an ``(M, K, rays)``
float32 array holding, for every world that ended, the final observation the next-step mode
returns in its ending step (the same episode, the same seed); its ``final_info`` arrays keep
their dtypes; the returned observation is already the next episode's first one (a fixed
layout and an ideal sensor: the first reset's observation again). Worlds whose robots all
leave at ``t = 0`` reset to idle slots (zeros, nothing active, the despawn records) and are
started afresh by the next call in either autoreset mode.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.vector import FormationVectorEnv

CFG = {
    "name": "t",
    "world": {"control_dt": 0.1, "max_time": 0.3},
    "lidar": {"rays": 36},
    "agents": [
        {"name": "nexus_1", "position": [0.0, 0.0]},
        {"name": "nexus_2", "position": [0.85, 0.0]},
        {"name": "nexus_3", "position": [0.425, 0.736]},
    ],
}


def _run(mode: str):
    env = FormationVectorEnv(CFG, num_worlds=2, seed=0, autoreset_mode=mode)
    first, _ = env.reset(seed=[4, 5])
    first = first.copy()
    actions = np.zeros(env.action_space.shape)
    actions[:, 0] = (0.2, 0.0)  # nexus_1 drives towards nexus_2: the scans change
    steps = [env.step(actions) for _ in range(3)]  # 0.3 s = max_time: both worlds end at step 3
    return first, steps


def test_same_step_final_obs_is_the_float32_final_observation_of_the_next_step_mode() -> None:
    first, same = _run("same-step")
    _, nxt = _run("next-step")
    obs, _, _, truncated, info = same[-1]
    ref_obs, _, _, ref_truncated, _ = nxt[-1]
    assert truncated.all() and ref_truncated.all()
    final = info["final_obs"]
    assert final.dtype == np.float32 and final.shape == (2, 3, 36)
    np.testing.assert_array_equal(final, ref_obs)
    assert info["_final_obs"].tolist() == [True, True]
    # the returned observation is the new episode's first: the fixed layout's scan again
    assert not np.array_equal(final, first)
    np.testing.assert_array_equal(obs, first)
    assert info["reset"].tolist() == [True, True]


def test_same_step_final_info_keeps_the_dtypes_of_the_step_arrays() -> None:
    _, same = _run("same-step")
    final = same[-1][4]["final_info"]
    assert set(final) == {"active", "agent_id", "collision", "time", "events"}
    assert final["active"].dtype == bool and final["active"].all()
    assert final["agent_id"].dtype == np.int64 and final["agent_id"].tolist() == [[1, 2, 3]] * 2
    assert final["collision"].dtype == bool
    assert final["time"].dtype == np.float64
    assert isinstance(final["events"], tuple) and len(final["events"]) == 2


#: Every robot despawns at t = 0: each episode is over at its reset (no robot under control).
GONE = {
    "name": "gone",
    "lidar": {"rays": 36},
    "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [0.9, 0.0]}],
    "events": [
        {"type": "despawn", "time": 0.0, "name": "nexus_1"},
        {"type": "despawn", "time": 0.0, "name": "nexus_2"},
    ],
}


@pytest.mark.parametrize("mode", ["next-step", "same-step"])
def test_worlds_whose_robots_all_leave_at_reset_report_idle_slots_and_restart(mode) -> None:
    env = FormationVectorEnv(GONE, num_worlds=2, seed=0, autoreset_mode=mode)
    obs, info = env.reset()
    assert obs.shape == (2, 2, 36) and obs.dtype == np.float32 and not obs.any()
    assert not info["active"].any() and not info["agent_id"].any()
    assert [[e["type"] for e in events] for events in info["events"]] == [["despawn", "despawn"]] * 2
    assert env.slot_agents(0) == env.slot_agents(1) == [None, None]
    obs, rewards, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    # the worlds had ended (nobody left): this call starts new episodes, as empty again
    assert info["reset"].tolist() == [True, True]
    assert not obs.any() and not rewards.any() and not terminated.any() and not truncated.any()
    assert not info["active"].any()
    assert [[e["type"] for e in events] for events in info["events"]] == [["despawn", "despawn"]] * 2
