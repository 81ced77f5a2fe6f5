"""The event record of a spawned robot's approach and join (``scenario.events``).

Pins, on a triangle with a fourth robot spawned 1.8 m out at 0.5 s and driven in by its
approach script (``toward: null``: it heads for what it sees): the log holds the
``approach`` record at the spawn time, then, at the step the robot becomes an agent, one
``join`` record ``{"time", "type": "join", "agent", "waited"}`` with ``waited`` the time
since the spawn (s).
"""

from __future__ import annotations

import pytest

from formation_env.env import FormationParallelEnv

CONFIG = {
    "name": "approach_join",
    "world": {"max_time": 12.0},
    "agents": {"lattice": {"n": 3}},
    "events": [
        {
            "type": "spawn",
            "time": 0.5,
            "name": "nexus_4",
            "position": [0.4, 1.8],
            "approach": {"speed": 0.3, "toward": None},
        }
    ],
}


def test_an_approaching_robot_joins_with_one_join_record_saying_how_long_it_waited():
    env = FormationParallelEnv(CONFIG)
    env.reset(seed=0)
    while "nexus_4" not in env.agents:
        assert env.world.time < 10.0, "the approaching robot never joined"
        env.step({})
    joined_at = env.world.time
    approach, join = env.event_log
    assert approach["type"] == "approach" and approach["agent"] == "nexus_4" and approach["time"] == 0.5
    assert set(join) == {"time", "type", "agent", "waited"}
    assert join["type"] == "join" and join["agent"] == "nexus_4"
    assert join["time"] == pytest.approx(joined_at)
    assert join["waited"] == pytest.approx(joined_at - 0.5)
