"""Spawns that cannot happen: the t = 0 config error, the max_wait rule, and every outcome
reported in the event log, the infos, the metrics and the CLI (docs/conventions.md, "Joining
and leaving")."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

import formation_env
from formation_env import ConfigError
from formation_env.analysis import metrics
from formation_env.cli import main
from formation_env.scenario import events

#: Two robots that never move (the zero policy) and three events that cannot happen:
#: nexus_3 is due at 5 s 0.1 m from nexus_1 (bodies 0.4 m across) and gives up after the
#: default max_wait of 5 s, so its despawn at 11.5 s has nothing to remove; nexus_4 is due at
#: 11 s 0.1 m from nexus_2 and still waits (1 s of 5) when the episode ends at 12 s.
BLOCKED = {
    "name": "blocked",
    "world": {"max_time": 12.0},
    "agents": [
        {"name": "nexus_1", "position": [0.0, 0.0]},
        {"name": "nexus_2", "position": [0.85, 0.0]},
    ],
    "events": [
        {"type": "spawn", "time": 5.0, "name": "nexus_3", "position": [0.1, 0.0]},
        {"type": "despawn", "time": 11.5, "name": "nexus_3"},
        {"type": "spawn", "time": 11.0, "name": "nexus_4", "position": [0.85, 0.1]},
    ],
    "policy": {"name": "zero"},
}

#: The records, by hand: the control grid is 0.1 s, so nexus_3 is tried at 5.0, 5.1, ...,
#: and given up at 10.0 s (waited 5.0 s >= max_wait); the despawn is due on the grid at
#: 11.5 s; the episode ends at step 120, t = 12.0 s, with nexus_4 waiting since 11.0 s.
EXPECTED = [
    {
        "time": 10.0,
        "type": "spawn_failed",
        "agent": "nexus_3",
        "event": "spawn",
        "due": 5.0,
        "waited": 5.0,
        "blocked_by": ["nexus_1"],
        "reason": "blocked by nexus_1 for 5.0 s (max_wait 5 s); gave up at 10.0 s",
    },
    {
        "time": 11.5,
        "type": "skipped",
        "agent": "nexus_3",
        "event": "despawn",
        "due": 11.5,
        "reason": "nexus_3 is not in the world (its spawn was not executed)",
    },
    {
        "time": 12.0,
        "type": "spawn_failed",
        "agent": "nexus_4",
        "event": "spawn",
        "due": 11.0,
        "waited": 1.0,
        "blocked_by": ["nexus_2"],
        "reason": "blocked by nexus_2 until the end of the episode",
    },
]
#: Step (1-based, t = step * 0.1 s) whose infos carry each record.
EXPECTED_STEPS = [100, 115, 120]


def _approx(record: dict) -> dict:
    return {k: pytest.approx(v, abs=1e-9) if isinstance(v, float) else v for k, v in record.items()}


def test_blocked_spawns_are_in_the_log_and_in_every_agents_infos_of_their_step():
    env = formation_env.parallel_env(BLOCKED)
    env.reset(seed=0)
    seen: list[tuple[int, dict]] = []
    step = 0
    while env.agents:
        obs, _, _, _, infos = env.step({})
        step += 1
        assert "nexus_3" not in obs and "nexus_4" not in obs
        lists = [info["events"] for info in infos.values()]
        assert all(events == lists[0] for events in lists)  # the same records for every agent
        assert set(infos) == {"nexus_1", "nexus_2"}
        seen += [(step, record) for record in lists[0]]
    assert [s for s, _ in seen] == EXPECTED_STEPS
    assert [record for _, record in seen] == [_approx(r) for r in EXPECTED]
    assert env.event_log == [_approx(r) for r in EXPECTED]
    assert env.world.names == ["nexus_1", "nexus_2"]


def test_blocked_spawns_are_in_the_metrics_and_printed_by_the_cli(tmp_path, capsys):
    config = tmp_path / "blocked.yaml"
    config.write_text(yaml.safe_dump(BLOCKED))
    out = tmp_path / "run"
    assert main(["run", str(config), "--out", str(out), "--no-animation", "--quiet"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith(f"wrote {out}: ")
    assert lines[1:] == [
        "not executed: spawn nexus_3 due at 5.0 s, blocked by nexus_1 for 5.0 s (max_wait 5 s); "
        "gave up at 10.0 s",
        "not executed: despawn nexus_3 due at 11.5 s, nexus_3 is not in the world "
        "(its spawn was not executed)",
        "not executed: spawn nexus_4 due at 11.0 s, blocked by nexus_2 until the end of the episode",
    ]
    result = json.loads((out / "metrics.json").read_text())
    assert result["event_counts"] == {"executed": 0, "not_executed": 3}
    listed = result["events"]
    assert [e["executed"] for e in listed] == [False, False, False]
    for entry, record in zip(listed, EXPECTED, strict=True):
        assert {k: entry[k] for k in record} == _approx(record)
        assert entry["peak_abs_error_all_edges"] is None and entry["incumbent_max_displacement"] == {}


def _nexus_2_spawns(
    time: float, position: list[float], max_time: float
) -> formation_env.FormationParallelEnv:
    """nexus_1 at the origin; nexus_2 due at ``time`` (s) at ``position`` (m); after reset."""
    config = {
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}],
        "events": [{"type": "spawn", "time": time, "name": "nexus_2", "position": position}],
        "world": {"max_time": max_time},
    }
    env = formation_env.parallel_env(config)
    env.reset(seed=0)
    return env


def test_a_spawn_waits_while_blocked_then_appears_once_its_blocker_has_moved():
    env = _nexus_2_spawns(0.5, [0.1, 0.0], max_time=5.0)
    spot = np.array([0.1, 0.0])
    joined = None
    clear_at = None  # first grid time >= 0.5 s at which nexus_1's body has left the spot
    while joined is None and env.agents:
        backing = env.time >= 1.0 - 1e-9  # stays put until t = 1 s, then backs away at 0.2 m/s
        obs, _, _, _, infos = env.step({"nexus_1": np.array([-0.2 if backing else 0.0, 0.0])})
        gap = float(np.linalg.norm(infos["nexus_1"]["position"] - spot)) - 0.4  # 2 * body radius
        assert abs(gap) > 1e-6  # no step lands on the boundary, so "clear" is unambiguous
        if clear_at is None and env.time >= 0.5 - 1e-9 and gap > 0:
            clear_at = env.time
        if "nexus_2" in obs:
            joined = (env.time, infos)
    assert clear_at is not None and joined is not None
    t_join, infos = joined
    assert t_join == pytest.approx(clear_at, abs=1e-9)
    assert 1.5 < t_join - 0.5 < 5.0  # it waited (0.3 m to go at <= 0.2 m/s from 1 s), within max_wait
    assert infos["nexus_2"]["spawn_delay"] == pytest.approx(t_join - 0.5, abs=1e-9)
    (record,) = [e for e in env.event_log if e["agent"] == "nexus_2"]
    assert record == {
        "time": pytest.approx(t_join, abs=1e-9),
        "type": "spawn",
        "agent": "nexus_2",
        "delay": pytest.approx(t_join - 0.5, abs=1e-9),
        "blocked_by": ["nexus_1"],
    }


def test_an_unblocked_spawn_off_the_grid_has_no_spawn_delay():
    env = _nexus_2_spawns(0.55, [0.85, 0.0], max_time=1.0)
    for _ in range(6):  # due at 0.55 s, carried out at the next grid time, 0.6 s
        obs, _, _, _, infos = env.step({})
    assert "nexus_2" in obs and "spawn_delay" not in infos["nexus_2"]
    assert env.event_log[0]["delay"] == pytest.approx(0.05, abs=1e-9)  # only the grid
    assert "blocked_by" not in env.event_log[0]


def test_events_not_yet_due_are_reported_when_no_agent_is_left():
    config = {
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}],
        "events": [
            {"type": "despawn", "time": 1.0, "name": "nexus_1"},
            {"type": "spawn", "time": 3.0, "name": "nexus_2", "position": [5.0, 0.0]},
        ],
        "world": {"max_time": 10.0},
    }
    env = formation_env.parallel_env(config)
    env.reset(seed=0)
    while env.agents:
        _, _, terminations, _, infos = env.step({})
    assert env.time == pytest.approx(1.0) and terminations == {"nexus_1": True}
    despawn, failed = infos["nexus_1"]["events"]
    assert despawn["type"] == "despawn"
    assert failed == _approx(
        {
            "time": 1.0,
            "type": "spawn_failed",
            "agent": "nexus_2",
            "event": "spawn",
            "due": 3.0,
            "waited": 0.0,
            "blocked_by": [],
            "reason": "the episode ended at 1.0 s, before it was due",
        }
    )


def test_a_random_join_with_no_free_slot_gives_up_after_max_wait():
    # One robot alone has no pair of adjacent boundary robots, so no lattice slot ever opens.
    config = {
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}],
        "events": [{"type": "random", "join_rate": 1.0, "max_joins": 1, "max_wait": 0.5}],
        "world": {"max_time": 10.0},
    }
    env = formation_env.parallel_env(config)
    env.reset(seed=0)
    while env.agents:
        env.step({})
    (record,) = env.event_log
    due = record["due"]
    assert due < 9.0  # this seed's draw: due early enough to give up before the end
    gave_up = math.ceil((due + 0.5) / 0.1 - 1e-6) * 0.1  # first grid time with t - due >= 0.5
    assert record == _approx(
        {
            "time": gave_up,
            "type": "spawn_failed",
            "agent": "nexus_2",
            "event": "random join",
            "due": due,
            "waited": gave_up - due,
            "blocked_by": [],
            "reason": f"no free lattice slot next to two adjacent robots for {gave_up - due:.1f} s "
            f"(max_wait 0.5 s); gave up at {gave_up:.1f} s",
        }
    )


def test_leaves_that_cannot_happen_are_skipped_with_a_reason():
    # nexus_3 approaches a far point, so it is still scripted when its exit is due.
    approach = {"speed": 0.3, "toward": [20.0, 20.0]}
    config = {
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [0.85, 0.0]}],
        "events": [
            {"type": "spawn", "time": 1.0, "name": "nexus_3", "position": [5.0, 5.0], "approach": approach},
            {"type": "exit", "time": 2.0, "name": "nexus_3"},
        ],
        "world": {"max_time": 2.0},
    }
    env = formation_env.parallel_env(config)
    env.reset(seed=0)
    while env.agents:
        env.step({})
    assert [e["type"] for e in env.event_log] == ["approach", "skipped"]
    assert env.event_log[1] == _approx(
        {
            "time": 2.0,
            "type": "skipped",
            "agent": "nexus_3",
            "event": "exit",
            "due": 2.0,
            "reason": "nexus_3 is already scripted (approaching)",
        }
    )


def test_a_random_leave_with_nobody_left_to_leave_is_skipped():
    # At 100 leaves/s both leaves of this seed fall due before the first step (t = 0.1 s):
    # the first removes the only robot, the second finds no robot under policy control.
    config = {
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}],
        "events": [{"type": "random", "leave_rate": 100.0, "max_leaves": 2, "leave_mode": "despawn"}],
        "world": {"max_time": 1.0},
    }
    env = formation_env.parallel_env(config)
    env.reset(seed=0)
    _, _, terminations, _, infos = env.step({})
    assert terminations == {"nexus_1": True} and not env.agents
    despawn, skipped = infos["nexus_1"]["events"]
    assert despawn["type"] == "despawn" and despawn["agent"] == "nexus_1"
    assert 0.0 < skipped["due"] <= 0.1
    assert {k: skipped[k] for k in ("type", "agent", "event", "reason")} == {
        "type": "skipped",
        "agent": None,
        "event": "random leave",
        "reason": "no robot under policy control to leave",
    }


# ---------------------------------------------------------------------- config checks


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


def test_max_wait_must_be_non_negative():
    with pytest.raises(
        ConfigError, match=r"events\[2\]\.max_wait: Input should be greater than or equal to 0"
    ):
        formation_env.load_config(
            {**BLOCKED, "events": [*BLOCKED["events"][:2], {**BLOCKED["events"][2], "max_wait": -1.0}]}
        )


def test_metrics_knows_the_envs_not_executed_types():
    assert metrics.NOT_EXECUTED == events.NOT_EXECUTED
