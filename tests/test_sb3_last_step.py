"""SB3VecEnv on the step where a robot leaves as the episode's time runs out.

That row is both terminated (the robot left) and truncated (the time ran out): for SB3 it is
a true end, so ``TimeLimit.truncated`` must be False there (SB3 would otherwise bootstrap
the value of a robot that is gone), and True on every other row of the world, which only
ran out of time.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from formation_env.integrations.sb3 import SB3VecEnv

CONFIG = {
    "name": "last_step",
    "world": {"max_time": 1.0},
    "agents": {"lattice": {"n": 4}},
    "events": [{"type": "despawn", "time": 1.0, "name": "nexus_2"}],
}


def test_a_robot_that_leaves_on_the_last_step_is_terminal_not_timed_out():
    env = SB3VecEnv(CONFIG, num_worlds=2, seed=0)
    env.reset()
    k = env.num_slots
    for step in range(10):
        _, _, dones, infos = env.step(np.zeros((env.num_envs, 2), np.float32))
        if step < 9:
            assert not dones.any()
    assert dones.all()
    for m in range(2):
        rows = infos[m * k : (m + 1) * k]
        leaver = rows[1]  # nexus_2 sits in slot 1 (initial robots fill slots in config order)
        assert leaver["TimeLimit.truncated"] is False
        assert all(r["TimeLimit.truncated"] is True for s, r in enumerate(rows) if s != 1)
        assert all("terminal_observation" in r and "episode" in r for r in rows)
