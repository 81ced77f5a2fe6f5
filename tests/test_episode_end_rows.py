"""How the end of an episode is reported, row by row, when worlds end at different steps.

* ``FormationVectorEnv`` with same-step autoreset: ``info["final_obs"]`` holds the final
  observations of the worlds that ended (``_final_obs``) and zeros in every other world's
  rows (as Gymnasium's vector envs leave them empty), however many slots are active there.
* ``SlotParallelEnv``: an episode that ends by running out of time is truncated in every
  slot and terminated in none; one that ends with no robot left is terminated.
"""

from __future__ import annotations

import numpy as np

from formation_env.vector import FormationVectorEnv
from formation_env.wrappers import SlotParallelEnv

#: Two robots that both leave by random despawns: each world ends when its second robot
#: leaves, at a step drawn from its own seed.
EMPTYING = {
    "name": "emptying",
    "world": {"max_time": 30.0},
    "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [0.85, 0.0]}],
    "events": [{"type": "random", "leave_rate": 1.0, "max_leaves": 2, "leave_mode": "despawn"}],
}


def test_final_obs_rows_of_worlds_that_did_not_end_are_zero():
    env = FormationVectorEnv(EMPTYING, num_worlds=3, seed=1, autoreset_mode="same-step")
    env.reset()
    single_ends = 0
    for _ in range(200):
        _, _, _, _, info = env.step(np.zeros((3, env.num_slots, 2)))
        if "final_obs" not in info:
            continue
        ended = info["_final_obs"]
        assert ended.any()
        for m in range(3):
            if not ended[m]:
                assert not info["final_obs"][m].any(), f"world {m} did not end"
        single_ends += int(ended.sum() < 3)
    assert single_ends >= 2  # worlds ended at different steps


def test_slot_env_time_out_is_truncation_and_emptying_is_termination():
    timed = SlotParallelEnv("basic_4", world={"max_time": 0.5})
    timed.reset(seed=0)
    for _ in range(5):
        _, _, terms, truncs, _ = timed.step({})
    assert not timed.agents
    assert all(truncs.values()) and not any(terms.values())
    emptied = SlotParallelEnv(EMPTYING)
    emptied.reset(seed=0)
    while emptied.agents:
        _, _, terms, truncs, _ = emptied.step({})
    assert all(terms.values()) and not any(truncs.values())
