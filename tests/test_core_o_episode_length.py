"""An episode lasts ``world.max_time / world.control_dt`` steps (``FormationParallelEnv``).

Pins: with ``max_time`` 0.5 s and the default control period 0.1 s, steps 1-4 are not
truncated and step 5 truncates every agent (and ends the episode: no agents left).
"""

from __future__ import annotations

from formation_env.env import FormationParallelEnv


def test_the_fifth_step_of_a_half_second_episode_truncates_every_agent():
    env = FormationParallelEnv("basic_4", world={"max_time": 0.5})
    env.reset(seed=0)
    assert env.config.world.control_dt == 0.1
    names = list(env.agents)
    for step in range(1, 5):
        _, _, terminated, truncated, _ = env.step({})
        assert not any(truncated.values()) and not any(terminated.values()), step
    _, _, _, truncated, _ = env.step({})
    assert truncated == {a: True for a in names}
    assert env.agents == []
