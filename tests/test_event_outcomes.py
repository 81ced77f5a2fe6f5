"""Outcomes of events on robots under a script, and the exit time-out, worked by hand.

``test_same_step_events.py`` checks the PettingZoo semantics of every pair of events; these
pin what happens to the robots themselves: an exit that runs out of time is removed exactly
``timeout`` seconds after it started (on the control grid), and a despawn removes a robot at
once even while a script drives it (an approaching robot is in the world), while an *exit*
of a robot already under a script is skipped.
"""

from __future__ import annotations

import pytest

import formation_env

#: Seven robots on a lattice; nexus_1 (the centre) cannot clear 1.2 m of range in 0.5 s at
#: 0.4 m/s, so its exit ends by the time-out.
LATTICE = {"name": "outcomes", "world": {"max_time": 4.0}, "agents": {"lattice": {"n": 7}}}


def _log(config: dict, seed: int = 0) -> list[dict]:
    env = formation_env.parallel_env(config)
    env.reset(seed=seed)
    while env.agents:
        env.step({})
    return env.event_log


@pytest.mark.parametrize(("start", "timeout"), [(1.0, 0.5), (2.0, 1.2)])
def test_an_exit_that_runs_out_of_time_is_removed_timeout_seconds_after_it_started(start, timeout):
    log = _log(
        {**LATTICE, "events": [{"type": "exit", "time": start, "name": "nexus_1", "timeout": timeout}]}
    )
    (began,) = [r for r in log if r["type"] == "exit"]
    (done,) = [r for r in log if r["type"] == "exit_done"]
    assert began["time"] == pytest.approx(start)
    assert done["timed_out"] is True
    assert done["time"] == pytest.approx(start + timeout, abs=1e-9)


def test_a_despawn_removes_an_approaching_robot_at_once():
    config = {
        **LATTICE,
        "events": [
            {
                "type": "spawn",
                "time": 1.0,
                "name": "nexus_9",
                "position": [4.0, 0.0],
                "approach": {"speed": 0.05},
            },
            {"type": "despawn", "time": 1.5, "name": "nexus_9"},
        ],
    }
    env = formation_env.parallel_env(config)
    env.reset(seed=0)
    seen = set()
    while env.agents:
        obs, *_ = env.step({})
        seen |= set(obs)
        if env.world.time > 1.5 + 1e-9:
            assert "nexus_9" not in env.world.names
    assert "nexus_9" not in seen  # scripted all along: never an agent
    records = [r for r in env.event_log if r.get("agent") == "nexus_9"]
    assert [r["type"] for r in records] == ["approach", "despawn"]
    assert records[1]["time"] == pytest.approx(1.5)


def test_an_exit_of_an_approaching_robot_is_skipped():
    """(A despawn or exit after an exit is refused by the timeline check: a robot leaves once.)"""
    env = formation_env.parallel_env(
        {
            **LATTICE,
            "events": [
                {
                    "type": "spawn",
                    "time": 0.5,
                    "name": "nexus_9",
                    "position": [4.0, 0.0],
                    "approach": {"speed": 0.05},
                },
                {"type": "exit", "time": 1.0, "name": "nexus_9"},
            ],
        }
    )
    env.reset(seed=0)
    while env.agents:
        env.step({})
    (skipped,) = [r for r in env.event_log if r["type"] == "skipped"]
    assert skipped["agent"] == "nexus_9" and "already scripted (approaching)" in skipped["reason"]
