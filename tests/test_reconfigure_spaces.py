"""``FormationParallelEnv.reconfigure``: kept spaces stay the same objects, changed bounds
and agent counts get new ones, the metadata follows the control step."""

import numpy as np

from formation_env.env import FormationParallelEnv

AGENTS = [
    {"name": "nexus_1", "position": [0.0, 0.0]},
    {"name": "nexus_2", "position": [0.85, 0.0]},
]


def _cfg(**sections) -> dict:
    return {"name": "t", "agents": list(AGENTS), **sections}


def test_same_bounds_keep_the_space_objects_and_fps_follows_control_dt():
    env = FormationParallelEnv(_cfg(world={"control_dt": 0.1}))
    act, obs, state = env.action_space("nexus_2"), env.observation_space("nexus_2"), env.state_space
    assert env.metadata["render_fps"] == 10
    env.reconfigure(_cfg(world={"control_dt": 0.04}))
    assert env.metadata["render_fps"] == 25  # round(1 / 0.04)
    assert env.action_space("nexus_2") is act
    assert env.observation_space("nexus_2") is obs
    assert env.state_space is state and state.shape == (10,)


def test_a_new_speed_or_robot_count_builds_new_spaces():
    env = FormationParallelEnv(_cfg(robot={"max_speed": 0.2}))
    act, state = env.action_space("nexus_1"), env.state_space
    env.reconfigure(_cfg(robot={"max_speed": 0.3}))
    new = env.action_space("nexus_1")
    assert new is not act
    assert new.low.tolist() == [np.float32(-0.3)] * 2 and new.high.tolist() == [np.float32(0.3)] * 2
    assert env.state_space is state
    three = _cfg(robot={"max_speed": 0.3})
    three["agents"] = [*AGENTS, {"name": "nexus_3", "position": [0.425, 0.736]}]
    env.reconfigure(three)
    assert env.action_space("nexus_1") is new
    assert env.state_space.shape == (15,)
    assert env.action_space("nexus_3").high.tolist() == [np.float32(0.3)] * 2
