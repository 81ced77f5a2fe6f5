"""The formation ParallelEnv against PettingZoo's own checkers, plus the contracts of docs/conventions.md."""

from __future__ import annotations

import math
import pickle
import re
from types import MappingProxyType

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import formation_env
from formation_env import ConfigError, list_configs

SHIPPED = sorted(name for name, path in list_configs().items() if "train" not in path.parts)


def _short(name: str, max_time: float | None = None) -> formation_env.FormationParallelEnv:
    cfg = formation_env.load_config(name)
    world = {}
    if max_time is not None:
        world["max_time"] = min(cfg.world.max_time, max_time)
    return formation_env.parallel_env(name, world=world)


@pytest.mark.parametrize("name", SHIPPED)
def test_parallel_api_on_every_shipped_config(name):
    parallel_api_test(_short(name), num_cycles=400)


@pytest.mark.parametrize("name", SHIPPED)
def test_aec_api(name):
    api_test(formation_env.env(name), num_cycles=400, verbose_progress=False)


@pytest.mark.parametrize("name", SHIPPED)
def test_pettingzoo_seed_test(name):
    parallel_seed_test(lambda: _short(name, 30.0), num_cycles=50)


def _rollout(env, seed, steps=None):
    """Whole episode with a deterministic scripted policy; returns everything it saw."""
    from baselines import ThesisController

    policy = ThesisController.from_env(env)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    trace = [(obs, infos)]
    while env.agents and (steps is None or len(trace) <= steps):
        out = env.step(policy.act(obs))
        obs = out[0]
        trace.append(out)
    return trace


def _assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _assert_same(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype
    else:
        assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


def test_whole_episode_is_deterministic_with_noise_and_events():
    sections = {
        "lidar": {"noise_std": 0.01, "dropout": 0.05, "bearing_std": 0.002},
        "agents": {"lattice": {"n": 6, "jitter": 0.05}},
        "world": {"max_time": 40.0},
        "events": [
            {
                "type": "random",
                "join_rate": 0.2,
                "leave_rate": 0.1,
                "max_joins": 3,
                "max_leaves": 2,
                "start": 5.0,
            }
        ],
    }
    a = _rollout(formation_env.parallel_env("basic_4", **sections), seed=11)
    b = _rollout(formation_env.parallel_env("basic_4", **sections), seed=11)
    _assert_same(a, b)
    c = _rollout(formation_env.parallel_env("basic_4", **sections), seed=12)
    assert len(c) != len(a) or any(
        not np.array_equal(x[0][k], y[0][k]) for x, y in zip(a, c, strict=False) for k in x[0] if k in y[0]
    )


def test_reset_with_same_seed_replays_the_same_env_instance():
    env = formation_env.parallel_env("random_churn", world={"max_time": 30.0})
    first = _rollout(env, seed=3)
    second = _rollout(env, seed=3)
    _assert_same(first, second)


def test_spaces_and_scan_convention():
    env = formation_env.parallel_env("basic_4")
    obs, _ = env.reset(seed=0)
    for agent in env.possible_agents:
        space = env.observation_space(agent)
        assert space.shape == (360,) and space.dtype == np.float32 and space.high[0] == 12.0
        assert env.action_space(agent).shape == (2,) and env.action_space(agent).high[0] == 0.6
    for agent, scan in obs.items():
        assert scan.dtype == np.float32 and env.observation_space(agent).contains(scan)
    assert env.observation_space("nexus_1") is env.observation_space("nexus_1")  # cached


def test_infos_carry_ground_truth_edges():
    env = formation_env.parallel_env("basic_4")
    _, infos = env.reset(seed=0)
    mast = env.config.robot.mast_radius
    p = {a: np.array(env.world.robot(a).body.position) for a in env.agents}  # pymunk's own
    for a in env.agents:
        np.testing.assert_array_equal(infos[a]["position"], p[a])
        for b, edge in infos[a]["neighbors"].items():
            dist = float(np.linalg.norm(p[a] - p[b]))
            assert edge["distance"] == pytest.approx(dist, abs=1e-12)
            assert edge["error"] == pytest.approx(dist - mast - env.desired_distance(a), abs=1e-12)
            assert dist - mast <= env.config.formation.neighbor_range
        for b in env.agents:
            if b != a and b not in infos[a]["neighbors"]:
                assert np.linalg.norm(p[a] - p[b]) - mast > env.config.formation.neighbor_range
    # basic_4: a rhombus of two triangles has 5 sensing edges (10 directed).
    assert sum(len(infos[a]["neighbors"]) for a in env.agents) == 10


def test_actions_are_checked_and_clipped():
    env = formation_env.parallel_env("basic_4")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="nexus_2"):
        env.step({"nexus_2": np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match="nexus_99"):
        env.step({"nexus_99": np.zeros(2)})
    with pytest.raises(ValueError, match=r"nexus_1.*shape"):
        env.step({"nexus_1": np.zeros(3)})
    with pytest.raises(ValueError, match="nexus_3"):
        env.step({"nexus_3": "fast"})
    with pytest.raises(ValueError, match="nexus_4"):
        env.step({"nexus_4": np.array(["a", "b"])})
    before = env.world.robot("nexus_1").position
    for _ in range(20):
        env.step({"nexus_1": np.array([5.0, 0.0])})  # clipped to 0.6 m/s; the others command 0
    assert env.world.robot("nexus_1").command[0] == pytest.approx(0.6)
    assert env.world.robot("nexus_2").command.tolist() == [0.0, 0.0]
    assert env.world.robot("nexus_1").position[0] - before[0] < 0.6 * 2.0 + 1e-6


@pytest.mark.parametrize("actions", [None, [], [(0.1, 0.0)], np.zeros((4, 2)), "nexus_1"])
def test_step_rejects_actions_that_are_not_a_mapping(actions):
    env = formation_env.parallel_env("thesis/basic_4")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must be a dict \{agent: \(vx, vy\)\}.*got "):
        env.step(actions)


def test_empty_dict_and_any_mapping_are_actions():
    env = formation_env.parallel_env("thesis/basic_4")  # heading 0: body frame = world frame
    env.reset(seed=0)
    env.step({})
    assert all(env.world.robot(a).command.tolist() == [0.0, 0.0] for a in env.agents)
    env.step(MappingProxyType({"nexus_1": (0.1, -0.2)}))
    assert env.world.robot("nexus_1").command.tolist() == [0.1, -0.2]
    assert env.world.robot("nexus_2").command.tolist() == [0.0, 0.0]


def test_body_frame_actions_are_rotated_by_heading():
    env = formation_env.parallel_env("basic_4", world={"heading": math.pi / 2})
    env.reset(seed=0)
    env.step({"nexus_1": np.array([0.2, 0.0])})  # "ahead" of a robot facing +y
    np.testing.assert_allclose(env.world.robot("nexus_1").command, [0.0, 0.2], atol=1e-12)


def _exit_env():
    return formation_env.parallel_env(
        "basic_4",
        events=[{"type": "exit", "time": 2.0, "name": "nexus_2", "speed": 0.5}],
        world={"max_time": 30.0},
    )


def test_exit_hands_over_then_removes_and_stays_visible_until_gone():
    env = _exit_env()
    obs, _ = env.reset(seed=0)
    zero = {a: np.zeros(2) for a in env.agents}
    seen_terminated = False
    gone = False
    ever = set(env.agents)
    mast = env.config.robot.mast_radius
    for _ in range(290):
        obs, rewards, terms, truncs, infos = env.step({a: zero.get(a, np.zeros(2)) for a in obs})
        assert set(obs) == set(rewards) == set(terms) == set(truncs) == set(infos)
        ever |= set(obs)
        if terms.get("nexus_2"):
            assert not seen_terminated
            seen_terminated = True
            assert "nexus_2" not in env.agents and "nexus_2" in env.world
        elif seen_terminated:
            assert "nexus_2" not in obs
        if "nexus_2" in env.world and "nexus_1" in obs:
            # nexus_1's scan still shows nexus_2's mast (nothing else lies that way).
            rel = env.world.robot("nexus_2").position - env.world.robot("nexus_1").position
            k = round((math.atan2(rel[1], rel[0]) + math.pi) / (2 * math.pi / 360)) % 360
            assert obs["nexus_1"][k] == pytest.approx(np.linalg.norm(rel) - mast, abs=0.01)
        elif seen_terminated and "nexus_2" not in env.world:
            gone = True
        if not env.agents:
            break
    assert seen_terminated and gone
    assert any(e["type"] == "exit_done" and e["agent"] == "nexus_2" for e in env.event_log)


@settings(max_examples=6, derandomize=True)  # fixed examples: every run checks the same episodes
@given(
    seed=st.integers(0, 2**31 - 1),
    join_mode=st.sampled_from(["lattice", "approach"]),
    leave_mode=st.sampled_from(["exit", "despawn"]),
)
def test_ids_never_return_and_bodies_never_overlap(seed, join_mode, leave_mode):
    env = formation_env.parallel_env(
        "random_churn",
        world={"max_time": 45.0},
        events=[
            {
                "type": "random",
                "join_rate": 0.3,
                "leave_rate": 0.15,
                "max_joins": 4,
                "max_leaves": 3,
                "join_mode": join_mode,
                "leave_mode": leave_mode,
            }
        ],
    )
    from baselines import ThesisController

    policy = ThesisController.from_env(env)
    obs, _ = env.reset(seed=seed)
    left = set()
    worst = 0.0
    while env.agents:
        obs, _, terms, _, _ = env.step(policy.act(obs))
        assert not (set(obs) & left), "an id came back"
        left |= {a for a, t in terms.items() if t}
        p = env.world.positions()
        if len(p) > 1:
            d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(len(p)) * 9
            worst = max(worst, 2 * env.config.robot.body_radius - d.min())
    assert worst < 0.003
    kinds = {e["type"] for e in env.event_log}
    assert kinds & {"spawn", "approach"} and kinds & {"exit", "despawn"}


def test_spawn_appears_in_all_dicts_in_its_step():
    env = formation_env.parallel_env(
        "basic_4",
        events=[{"type": "spawn", "time": 1.0, "name": "nexus_5", "position": [3.0, 0.0]}],
        world={"max_time": 5.0},
    )
    obs, _ = env.reset(seed=0)
    assert "nexus_5" in env.possible_agents and "nexus_5" not in obs
    for _ in range(10):
        obs, rewards, terms, truncs, infos = env.step({})
    assert all("nexus_5" in d for d in (obs, rewards, terms, truncs, infos))
    assert "nexus_5" in env.agents


def test_spawn_onto_occupied_space_waits_and_reports_delay():
    env = formation_env.parallel_env(
        "basic_4",
        agents=[{"name": "nexus_1", "position": [0.0, 0.0]}],
        events=[{"type": "spawn", "time": 0.5, "name": "nexus_2", "position": [0.3, 0.0]}],
        world={"max_time": 10.0},
    )
    env.reset(seed=0)
    delay = None
    for k in range(40):
        command = np.array([-0.3, 0.0]) if k >= 10 else np.zeros(2)  # moves away from t = 1 s
        obs, _, _, _, infos = env.step({"nexus_1": command})
        if "nexus_2" in obs:
            delay = infos["nexus_2"]["spawn_delay"]
            break
    assert delay is not None and 0.5 < delay < 1.2
    p = env.world.positions()
    assert np.linalg.norm(p[0] - p[1]) >= 0.4 - 1e-6


def test_approach_is_scripted_until_two_robots_in_range():
    env = formation_env.parallel_env("spawn_approach")
    obs, _ = env.reset(seed=0)
    joined_at = None
    while env.agents:
        obs, _, _, _, infos = env.step({a: np.zeros(2) for a in obs})
        if "nexus_4" in env.world and joined_at is None:
            if "nexus_4" in obs:
                joined_at = env.time
                seen = sum(1 for e in infos["nexus_4"]["neighbors"].values())
                assert seen >= 2
            else:
                assert "nexus_4" not in env.agents
    assert joined_at is not None and joined_at > 15.0


def test_truncation_at_max_time():
    env = formation_env.parallel_env("basic_4", world={"max_time": 1.0})
    env.reset(seed=0)
    for k in range(10):
        _, _, _, truncs, _ = env.step({})
        assert all(truncs.values()) == (k == 9)
    assert env.agents == [] and env.time == pytest.approx(1.0)


def _flags_env(events: list[dict], max_time: float = 1.0) -> formation_env.FormationParallelEnv:
    """Three robots in a row, 0.85 m apart, and an event timeline."""
    agents = [{"name": f"nexus_{k + 1}", "position": [0.85 * k, 0.0]} for k in range(3)]
    return formation_env.parallel_env(
        {"name": "flags", "agents": agents, "events": events, "world": {"max_time": max_time}}
    )


@pytest.mark.parametrize("kind", ["despawn", "exit"])
def test_leaving_robot_is_terminated_not_truncated_in_its_last_step(kind):
    env = _flags_env([{"type": kind, "time": 0.3, "name": "nexus_3"}])
    env.reset(seed=0)
    for step in range(1, 11):
        returned = env.step({})
        obs, _, terms, truncs, _ = returned
        if step < 3:
            assert terms == truncs == dict.fromkeys(["nexus_1", "nexus_2", "nexus_3"], False)
        elif step == 3:  # t = 0.3 s: its last step, in all five dicts
            assert all("nexus_3" in d for d in returned)
            assert terms == {"nexus_1": False, "nexus_2": False, "nexus_3": True}
            assert truncs == dict.fromkeys(["nexus_1", "nexus_2", "nexus_3"], False)
            assert env.agents == ["nexus_1", "nexus_2"]
        else:
            assert "nexus_3" not in obs and "nexus_3" not in terms and "nexus_3" not in truncs
            assert terms == {"nexus_1": False, "nexus_2": False}
            assert truncs == dict.fromkeys(["nexus_1", "nexus_2"], step == 10)
    assert env.agents == []


def test_robot_leaving_in_the_final_step_is_terminated_and_truncated():
    env = _flags_env([{"type": "despawn", "time": 1.0, "name": "nexus_2"}])
    env.reset(seed=0)
    for _ in range(9):
        _, _, terms, truncs, _ = env.step({})
        assert not any(terms.values()) and not any(truncs.values())
    _, _, terms, truncs, _ = env.step({})
    assert terms == {"nexus_1": False, "nexus_2": True, "nexus_3": False}
    assert truncs == dict.fromkeys(["nexus_1", "nexus_2", "nexus_3"], True)
    assert env.agents == []


@pytest.mark.parametrize(
    ("max_time", "control_dt", "steps"),
    [
        (1.0, 0.1, 10),  # 1.0 / 0.1 is 10 in floating point: no extra step
        (1.05, 0.1, 11),  # ceil(10.5)
        (0.3, 0.1, 3),  # 0.3 / 0.1 = 2.9999999999999996: still 3 steps
        (0.7, 0.2, 4),  # ceil(3.5)
        (2.0, 0.25, 8),
        (0.05, 0.1, 1),  # shorter than one step: one step
    ],
)
def test_every_agent_is_truncated_exactly_at_max_steps(max_time, control_dt, steps):
    env = formation_env.parallel_env("basic_4", world={"max_time": max_time, "control_dt": control_dt})
    env.reset(seed=0)
    assert env.config.world.max_steps == steps
    for step in range(1, steps + 1):
        _, _, terms, truncs, _ = env.step({})
        assert set(truncs) == {"nexus_1", "nexus_2", "nexus_3", "nexus_4"}
        assert all(truncs[a] == (step == steps) for a in truncs), step
        assert not any(terms.values())
        assert env.agents == ([] if step == steps else ["nexus_1", "nexus_2", "nexus_3", "nexus_4"])
    assert env.time == pytest.approx(steps * control_dt)


def test_state_rows_are_present_position_velocity_per_possible_agent():
    agents = [
        {"name": "nexus_1", "position": [0.0, 0.0]},
        {"name": "nexus_3", "position": [0.85, 0.0]},
        {"name": "nexus_4", "position": [0.0, -0.85]},
    ]
    events = [
        {"type": "exit", "time": 0.2, "name": "nexus_3", "speed": 0.4},  # scripted, still in the world
        {"type": "despawn", "time": 0.3, "name": "nexus_4"},
        {"type": "spawn", "time": 0.5, "name": "nexus_2", "position": [3.0, 3.0]},
    ]
    env = formation_env.parallel_env({"name": "state", "agents": agents, "events": events})
    env.reset(seed=0)
    assert env.possible_agents == ["nexus_1", "nexus_2", "nexus_3", "nexus_4"]
    present_at = {}
    for step in range(8):
        rows = env.state().reshape(4, 5)
        assert env.state().dtype == np.float32
        for k, name in enumerate(env.possible_agents):
            if name in env.world:
                body = env.world.robot(name).body  # pymunk's own state of the robot
                expected = [1.0, *body.position, *body.velocity]
                np.testing.assert_allclose(rows[k], expected, atol=1e-6, err_msg=f"{step} {name}")
            else:
                assert rows[k].tolist() == [0.0] * 5, (step, name)
            present_at[(step, name)] = rows[k, 0] == 1.0
        env.step({"nexus_1": (0.3, -0.2), "nexus_2": (-0.1, 0.4), "nexus_3": (0.5, 0.5)})
    assert abs(env.state().reshape(4, 5)[0, 3:5]).min() > 0.1  # nexus_1 moves: vx, vy both non-zero
    assert not present_at[(0, "nexus_2")] and present_at[(7, "nexus_2")]  # spawned at 0.5 s
    assert present_at[(0, "nexus_4")] and not present_at[(4, "nexus_4")]  # despawned at 0.3 s
    assert present_at[(4, "nexus_3")] and "nexus_3" not in env.agents  # exiting: scripted, present


def test_state_and_pickle():
    env = formation_env.parallel_env("basic_4")
    env.reset(seed=0)
    state = env.state()
    assert state.shape == env.state_space.shape and state.dtype == np.float32
    rows = state.reshape(-1, 5)
    bodies = [env.world.robot(a).body.position for a in env.possible_agents]  # pymunk's own
    np.testing.assert_allclose(rows[:, 1:3], bodies, atol=1e-6)
    clone = pickle.loads(pickle.dumps(env))
    a, _ = clone.reset(seed=4)
    b, _ = env.reset(seed=4)
    _assert_same(a, b)


@pytest.mark.parametrize(
    ("sections", "path"),
    [
        ({"lidar": {"nosie_std": 0.1}}, "lidar.nosie_std"),
        ({"world": {"max_time": "long"}}, "world.max_time"),
        (
            {"agents": [{"name": "nexus_1", "position": [0, 0]}, {"name": "nexus_2", "position": [0.1, 0]}]},
            "agents[1]",
        ),
        ({"events": [{"type": "despawn", "time": 1.0, "name": "nexus_9"}]}, "events[0]"),
        ({"events": [{"type": "spawn", "time": 1.0, "name": "nexus_1", "position": [5, 5]}]}, "events[0]"),
        ({"events": [{"type": "despawn", "time": 99.0, "name": "nexus_1"}]}, "events[0].time"),
    ],
)
def test_bad_configs_name_the_field(sections, path):
    with pytest.raises(ConfigError, match=re.escape(path)) as err:
        formation_env.parallel_env("basic_4", **sections)
    assert isinstance(err.value, ValueError)


@pytest.mark.parametrize("name", SHIPPED)
def test_pettingzoo_render_test(name):
    from pettingzoo.test import render_test

    render_test(lambda render_mode=None: _short_render(name, render_mode))


def _short_render(name, render_mode):
    """AEC env (PettingZoo's render test drives agent_iter)."""
    return formation_env.env(name, render_mode=render_mode)


def test_rgb_array_frame_shows_robots():
    env = formation_env.parallel_env("basic_4", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape[2] == 3 and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5
    env.close()


def test_scan_kernels_agree_inside_the_env():
    """The compiled/numpy kernels and the pymunk reference give the same observations."""
    runs = {}
    for backend in ("auto", "numpy", "pymunk"):
        env = formation_env.parallel_env("arena_obstacles", lidar_backend=backend, lidar={"bearing_std": 0.0})
        obs, _ = env.reset(seed=2)
        trace = [obs]
        for _ in range(20):
            obs, *_ = env.step({a: np.full(2, 0.1, np.float32) for a in env.agents})
            trace.append(obs)
        runs[backend] = trace
    for other in ("numpy", "pymunk"):
        for a, b in zip(runs["auto"], runs[other], strict=True):
            for agent in a:
                np.testing.assert_allclose(a[agent], b[agent], atol=1e-5)


def test_render_can_show_one_robots_rays():
    plain = formation_env.parallel_env("basic_4", render_mode="rgb_array")
    rays = formation_env.parallel_env("basic_4", render_mode="rgb_array", render_rays_of="nexus_1")
    plain.reset(seed=0)
    rays.reset(seed=0)
    a, b = plain.render(), rays.render()
    assert a.shape == b.shape and (a != b).any(axis=2).sum() > 100


_DIGEST_SCRIPT = """
import hashlib, numpy as np, formation_env
from baselines import ThesisController
env = formation_env.parallel_env("random_churn", world={"max_time": 30.0}, lidar={"noise_std": 0.01, "dropout": 0.05})
policy = ThesisController.from_env(env)
obs, _ = env.reset(seed=9)
policy.reset(9)
h = hashlib.sha256()
while env.agents:
    obs, rewards, terms, truncs, infos = env.step(policy.act(obs))
    for agent in sorted(obs):
        h.update(agent.encode()); h.update(obs[agent].tobytes()); h.update(np.float64(rewards[agent]).tobytes())
        h.update(np.asarray(infos[agent].get("position", np.zeros(2))).tobytes())
print(h.hexdigest(), len(env.event_log))
"""


def test_episode_is_identical_across_processes():
    """Bit for bit across interpreter runs (different hash seeds, fresh RNG state)."""
    import os
    import subprocess
    import sys

    outputs = []
    for hash_seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed)
        result = subprocess.run(
            [sys.executable, "-c", _DIGEST_SCRIPT], capture_output=True, text=True, env=env, check=True
        )
        outputs.append(result.stdout.strip())
    assert outputs[0] == outputs[1]
    assert int(outputs[0].split()[1]) > 0  # the episode had events


def test_reset_reinitialises_the_one_event_engine():
    spawn = {"type": "spawn", "time": 0.5, "name": "nexus_4", "position": [0.4, 2.5]}
    spawn["approach"] = {"speed": 0.3, "toward": None}
    env = formation_env.parallel_env("spawn_approach", world={"max_time": 2.0}, events=[spawn])
    engine = env.events
    env.reset(seed=1)
    while env.agents:
        env.step({a: np.zeros(2) for a in env.agents})
    assert set(engine.scripted) == {"nexus_4"}  # still approaching when the episode ends
    assert set(engine.desired) == {"nexus_1", "nexus_2", "nexus_3", "nexus_4"}
    env.reset(seed=1)
    assert env.events is engine
    assert engine.scripted == {}
    assert set(engine.desired) == {"nexus_1", "nexus_2", "nexus_3"}  # the spawn is pending again
    for _ in range(5):
        env.step({a: np.zeros(2) for a in env.agents})
    assert set(engine.scripted) == {"nexus_4"}
