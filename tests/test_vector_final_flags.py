"""``FormationVectorEnv``: the action space's bounds and the ``_final_info`` mask of a
same-step reset; ``SlotParallelEnv``: its pickled arguments and the ended-episode error."""

import pickle

import numpy as np
import pytest

from formation_env.vector import FormationVectorEnv
from formation_env.wrappers.slots import SlotParallelEnv

CFG = {
    "name": "t",
    "world": {"control_dt": 0.1, "max_time": 0.2},
    "robot": {"max_speed": 0.25},
    "agents": [
        {"name": "nexus_1", "position": [0.0, 0.0]},
        {"name": "nexus_2", "position": [0.85, 0.0]},
    ],
}


def test_action_space_is_symmetric_about_zero():
    env = FormationVectorEnv(CFG, num_worlds=2, seed=0)
    space = env.action_space
    assert space.shape == (2, 2, 2)
    assert np.all(space.low == np.float32(-0.25)) and np.all(space.high == np.float32(0.25))


def test_same_step_reset_marks_the_ended_worlds_in_final_info():
    env = FormationVectorEnv(CFG, num_worlds=2, seed=0, autoreset_mode="same-step")
    env.reset(seed=3)
    zero = np.zeros(env.action_space.shape, np.float32)
    _, _, _, truncated, info = env.step(zero)  # t = 0.1 s: nothing ended
    assert "_final_info" not in info and not truncated.any()
    _, _, _, truncated, info = env.step(zero)  # t = 0.2 s = max_time: both worlds end
    assert truncated.all()
    assert info["_final_info"].dtype == bool and info["_final_info"].tolist() == [True, True]
    assert info["_final_obs"].tolist() == [True, True]
    assert info["_final_info"] is not info["_final_obs"]
    assert info["final_info"]["time"].tolist() == pytest.approx([0.2, 0.2])


def test_slot_env_pickles_its_keyword_arguments():
    env = SlotParallelEnv(CFG, slots=3, robot={"max_speed": 0.4})  # a section keyword
    copy = pickle.loads(pickle.dumps(env))
    assert copy.possible_agents == ["slot_0", "slot_1", "slot_2"]
    assert copy.config.robot.max_speed == 0.4
    assert copy.action_space("slot_2").high.tolist() == [np.float32(0.4)] * 2


def test_slot_env_step_after_the_end_says_to_reset():
    env = SlotParallelEnv(CFG)
    env.reset(seed=0)
    env.agents = []
    with pytest.raises(RuntimeError) as err:
        env.step({})
    assert str(err.value) == "the episode has ended: call reset()"
