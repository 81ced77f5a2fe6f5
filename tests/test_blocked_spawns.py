"""Spawns that cannot happen: the t = 0 config error (docs/conventions.md, "Joining and
leaving")."""

from __future__ import annotations

import pytest

import formation_env
from formation_env import ConfigError


def _spawn_at_start(position, **extra) -> dict:
    return {
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [2.0, 0.0]}],
        "events": [
            *extra.pop("before", []),
            {"type": "spawn", "name": "nexus_3", "position": position, **extra},
        ],
    }


def test_a_spawn_at_t0_onto_an_initial_robot_is_a_config_error():
    with pytest.raises(
        ConfigError,
        match=r"events\[0\]\.position: nexus_3 overlaps nexus_1 \(agents\[0\]\) at t = 0: "
        r"centre distance 0\.1 m < 2 \* robot\.body_radius = 0\.4 m",
    ):
        formation_env.load_config(_spawn_at_start([0.1, 0.0], time=0.0))


def test_a_spawn_at_t0_may_take_the_spot_of_a_robot_despawned_before_it():
    before = [{"type": "despawn", "time": 0.0, "name": "nexus_1"}]
    cfg = formation_env.load_config(_spawn_at_start([0.1, 0.0], time=0.0, before=before))
    assert [e.type for e in cfg.scripted_events] == ["despawn", "spawn"]
    formation_env.load_config(_spawn_at_start([0.1, 0.0], time=0.1))  # later: it may wait


def test_a_spawn_at_t0_near_a_jittered_lattice_robot_is_a_config_error():
    config = {
        "agents": {"lattice": {"n": 1, "jitter": 0.05}},
        "events": [{"type": "spawn", "time": 0.0, "name": "nexus_2", "position": [0.45, 0.0]}],
    }
    # 0.45 m >= 0.4 m, but jitter may move nexus_1 up to sqrt(2) * 0.05 = 0.0707 m closer.
    with pytest.raises(ConfigError, match=r"events\[0\]\.position: nexus_2 can overlap nexus_1 .* 0\.471 m"):
        formation_env.load_config(config)
