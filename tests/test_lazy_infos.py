"""The ParallelEnv's infos are built on first read and behave like the dicts they replace.

The reference for every value is computed here from the world itself (positions and
velocities read from pymunk bodies, neighbours from the pair distances), not from the env's
own arrays; each dict-like behaviour (``==``, ``repr``, ``json``, ``copy``, ``pickle``,
``dict(...)``, ``{**info}``) is checked against a plain dict built from those values.
"""

from __future__ import annotations

import copy
import json
import math
import pickle

import numpy as np
import pytest

import formation_env
from formation_env.sim.truth import AgentInfo

KEYS = ["position", "velocity", "neighbors", "collision", "time", "events"]


def _env(**sections):
    env = formation_env.parallel_env("basic_4", world={"max_time": 3.0}, **sections)
    env.reset(seed=3)
    return env


def _truth_now(env, agent):
    """The info of ``agent`` from the world itself (bodies and pair distances)."""
    world = env.world
    body = world.robot(agent).body
    mast, reach = env.config.robot.mast_radius, env.config.formation.neighbor_range
    p = np.array(body.position)
    neighbors = {}
    for other in world.names:
        if other == agent:
            continue
        d = math.dist(p, world.robot(other).body.position)
        if d - mast <= reach:
            neighbors[other] = {"distance": d, "error": d - mast - env.desired_distance(agent)}
    return p, np.array(body.velocity), neighbors


def _step(env):
    rng = np.random.default_rng(1)
    return env.step({a: rng.uniform(-0.2, 0.2, 2).astype(np.float32) for a in env.agents})


def test_values_equal_the_world_read_directly_even_when_read_later():
    env = _env()
    _step(env)
    *_, infos = _step(env)
    expected = {a: _truth_now(env, a) for a in infos}
    for _ in range(3):  # the world moves on; the infos keep the values of their step
        _step(env)
    for agent, info in infos.items():
        assert isinstance(info, AgentInfo) and isinstance(info, dict)
        position, velocity, neighbors = expected[agent]
        assert list(info) == KEYS
        assert np.array_equal(info["position"], position)
        assert np.array_equal(info["velocity"], velocity)
        assert info["neighbors"].keys() == neighbors.keys()
        for other, edge in neighbors.items():
            assert info["neighbors"][other]["distance"] == pytest.approx(edge["distance"], abs=1e-12)
            assert info["neighbors"][other]["error"] == pytest.approx(edge["error"], abs=1e-12)


def _cold(agent="nexus_1"):
    """An info nothing has read yet (the same step of the same episode every time)."""
    return _step(_env())[4][agent]


def _plain(info) -> dict:
    """A plain dict of the same entries (the same value objects)."""
    return {k: info[k] for k in KEYS}


def _as_json(info) -> str:
    return json.dumps(info, default=lambda a: a.tolist())


def test_behaves_like_the_plain_dict():
    reference = _plain(_cold())
    text = _as_json(reference)
    assert _as_json(_cold()) == text  # json of an unread info
    assert json.dumps(_cold(), default=lambda a: a.tolist(), indent=1) == json.dumps(
        reference, default=lambda a: a.tolist(), indent=1
    )  # the pure-Python encoder too
    assert repr(_cold()) == repr(reference) and str(_cold()) == str(reference)
    assert len(_cold()) == len(KEYS) and list(_cold()) == KEYS and "neighbors" in _cold()
    assert np.array_equal(_cold().get("position"), reference["position"])
    for copy_of in (
        dict,
        copy.copy,
        copy.deepcopy,
        lambda i: pickle.loads(pickle.dumps(i)),
        lambda i: {**i},
        lambda i: i.copy(),
        lambda i: i | {},
    ):
        out = copy_of(_cold())
        assert type(out) is dict and list(out) == KEYS and _as_json(out) == text
    info = _cold()
    same = _plain(info)  # the same value objects: == holds both ways, as between plain dicts
    assert info == same and same == info and not (info != same)
    assert info != {} and {} != _cold()


def test_writes_keep_every_entry():
    info = _cold()
    info["extra"] = 1
    assert list(info) == [*KEYS, "extra"]
    info = _cold()
    info.pop("collision")
    assert list(info) == KEYS[:3] + KEYS[4:]
    info = _cold()
    info.update(time=-1.0)
    assert list(info) == KEYS and info["time"] == -1.0


def test_lean_infos_stay_plain_dicts():
    env = formation_env.parallel_env("basic_4", lean_infos=True)
    env.reset(seed=0)
    *_, infos = env.step({})
    assert all(type(i) is dict and list(i) == ["collision"] for i in infos.values())


JOIN_AND_LEAVE = {
    "world": {"max_time": 2.0},
    "events": [
        {"type": "spawn", "time": 1.0, "name": "nexus_9", "position": [2.0, 2.0]},
        {"type": "despawn", "time": 1.0, "name": "nexus_9"},
    ],
}


def test_a_robot_that_joins_and_leaves_in_one_step_is_reported_once_terminated():
    env = formation_env.parallel_env("basic_4", **JOIN_AND_LEAVE)
    env.reset(seed=0)
    seen = []
    while env.agents:
        obs, rewards, term, trunc, infos = env.step({})
        if "nexus_9" in obs:
            seen.append(env.world.time)
            assert term["nexus_9"] and not obs["nexus_9"].any()
            assert set(obs) == set(rewards) == set(term) == set(trunc) == set(infos)
            assert infos["nexus_9"]["neighbors"] == {} and infos["nexus_9"]["collision"] is False
            assert "nexus_9" not in env.agents and "nexus_9" not in env.world
    assert seen == [1.0]


def test_a_robot_that_joins_and_leaves_at_reset_is_never_an_agent():
    env = formation_env.parallel_env(
        "basic_4",
        world={"max_time": 1.0},
        events=[
            {"type": "spawn", "time": 0.0, "name": "nexus_9", "position": [2.0, 2.0]},
            {"type": "despawn", "time": 0.0, "name": "nexus_9"},
        ],
    )
    obs, _ = env.reset(seed=0)
    assert "nexus_9" not in obs and "nexus_9" not in env.agents
    env.step({})  # the world steps without the robot that left


def test_the_vector_env_matches_for_a_join_and_leave_in_one_step():
    from test_vector import _lockstep

    counts = _lockstep("basic_4", JOIN_AND_LEAVE, 45)
    assert counts["terminated"] >= 3  # nexus_9 once in each of the three worlds
