"""Seeding: what ``reset(seed)`` derives, what ``reset(seed=None)`` continues, across processes and backends.

The contract (docs/conventions.md, "Determinism"): the same config and seed give the same
episode bit for bit, sensor noise and random events included; different seeds give different
layouts (lattice jitter), noise and events; ``reset(seed=None)`` uses the config's ``seed`` on
the first reset and continues the generator afterwards; the spaces are seeded from the reset
seed.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys

import numpy as np
import pytest

import formation_env
from formation_env.sensors import lidar_kernel

JITTER = 0.05  # m
_BACKENDS = ["numpy", "pymunk"] + (["numba"] if lidar_kernel.AVAILABLE else [])


def _jittered(**sections) -> formation_env.FormationParallelEnv:
    return formation_env.parallel_env("basic_4", agents={"lattice": {"n": 5, "jitter": JITTER}}, **sections)


def _layout(env, seed) -> np.ndarray:
    """Initial (5, 2) positions, m, after ``reset(seed)``."""
    _, infos = env.reset(seed=seed)
    return np.array([infos[a]["position"] for a in env.agents])


def test_seeds_give_different_jittered_layouts_within_the_jitter():
    """nexus_1 sits on the patch origin (0, 0) plus a uniform draw in [-jitter, jitter] per axis.

    Over 60 seeds each axis has a draw below -jitter/2 and one above +jitter/2 unless the
    jitter is narrower or one-sided: each misses with probability (3/4)^60 = 3e-8.
    """
    env = _jittered()
    layouts = [_layout(env, seed) for seed in range(60)]
    assert len({layout.tobytes() for layout in layouts}) == 60  # no two seeds alike
    np.testing.assert_array_equal(_layout(env, 7), layouts[7])
    np.testing.assert_array_equal(_layout(_jittered(), 7), layouts[7])  # a fresh env, too
    first = np.array([layout[0] for layout in layouts])
    assert np.abs(first).max() <= JITTER
    assert (first.min(axis=0) < -JITTER / 2).all() and (first.max(axis=0) > JITTER / 2).all()
    # No jitter: nothing random, the same layout for every seed.
    plain = formation_env.parallel_env("basic_4", agents={"lattice": {"n": 5}})
    np.testing.assert_array_equal(_layout(plain, 0), _layout(plain, 1))


def _noisy_scans(env, seed: int, steps: int = 2) -> list[np.ndarray]:
    """(agents, rays) scans at reset and after ``steps`` zero-command steps."""
    obs, _ = env.reset(seed=seed)
    scans = [np.stack([obs[a] for a in env.agents])]
    for _ in range(steps):
        obs, *_ = env.step({})
        scans.append(np.stack([obs[a] for a in env.agents]))
    return scans


@pytest.mark.parametrize("backend", _BACKENDS)
def test_seeds_give_different_sensor_noise_and_every_scan_draws_afresh(backend):
    """Noisy scans of a fixed layout follow the seed on every backend; an ideal sensor's do not."""
    env = formation_env.parallel_env(
        "basic_4", lidar_backend=backend, lidar={"noise_std": 0.01, "dropout": 0.05}
    )
    a, b, again = _noisy_scans(env, 3), _noisy_scans(env, 4), _noisy_scans(env, 3)
    for x, y in zip(a, again, strict=True):
        np.testing.assert_array_equal(x, y)
    for x, y in zip(a, b, strict=True):
        assert not np.array_equal(x, y)
    # Robots at rest see the same geometry each step; the noise must still differ.
    assert not np.array_equal(a[1], a[2])
    ideal = formation_env.parallel_env("basic_4", lidar_backend=backend)
    for x, y in zip(_noisy_scans(ideal, 3), _noisy_scans(ideal, 4), strict=True):
        np.testing.assert_array_equal(x, y)


def test_seeds_give_different_event_timelines():
    """No jitter, no noise: only the random events can tell two seeds apart, and they do."""
    events = [{"type": "random", "join_rate": 0.5, "leave_rate": 0.5, "max_joins": 3, "max_leaves": 3}]
    env = formation_env.parallel_env("basic_4", events=events)

    def schedule(seed):
        env.reset(seed=seed)
        return tuple(p.time for p in env.events._queue)

    timelines = [schedule(seed) for seed in range(10)]
    assert len(set(timelines)) == 10
    assert schedule(4) == timelines[4]


def test_noise_does_not_change_the_layout_or_the_event_schedule():
    """Layout, sensor and events draw from independent generators: turning noise on changes
    neither the jittered layout nor the random event times."""
    events = [{"type": "random", "join_rate": 0.5, "leave_rate": 0.5, "max_joins": 3, "max_leaves": 3}]
    quiet = _jittered(events=events)
    noisy = _jittered(events=events, lidar={"noise_std": 0.02, "dropout": 0.1})
    for seed in range(3):
        np.testing.assert_array_equal(_layout(quiet, seed), _layout(noisy, seed))
        assert [p.time for p in quiet.events._queue] == [p.time for p in noisy.events._queue]


_CHURN = {
    "world": {"max_time": 3.0},
    "lidar": {"noise_std": 0.01, "dropout": 0.05},
    "agents": {"lattice": {"n": 5, "jitter": 0.03}},
    "events": [
        {"type": "random", "join_rate": 2.0, "leave_rate": 1.0, "max_joins": 2, "max_leaves": 1, "start": 0.3}
    ],
}


def _trace(env, seed: int | None) -> list:
    """Everything one short episode shows: observations, rewards, flags and the event log."""
    obs, _ = env.reset(seed=seed)
    trace = [{a: o.copy() for a, o in obs.items()}]
    while env.agents:
        actions = {a: np.array([0.05, -0.03]) for a in env.agents}
        obs, rewards, terminations, truncations, _ = env.step(actions)
        trace.append(({a: o.copy() for a, o in obs.items()}, rewards, terminations, truncations))
    trace.append([(e["time"], e["type"], e["agent"]) for e in env.event_log])
    return trace


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


def test_reset_without_seed_continues_the_generator():
    first = formation_env.parallel_env("basic_4", **_CHURN)
    other = formation_env.parallel_env("basic_4", **_CHURN)
    one = _trace(first, 5)
    two = _trace(first, None)
    assert not _same(one, two)  # the second episode is a new draw
    assert _same(_trace(other, 5), one)
    assert _same(_trace(other, None), two)  # ... the same new draw after the same first seed
    assert _same(_trace(first, 5), one)  # a seed starts over
    # The first reset without a seed uses the config's seed.
    configured = formation_env.parallel_env("basic_4", seed=5, **_CHURN)
    assert _same(_trace(configured, None), one)
    assert _same(_trace(configured, None), two)


def _space_samples(env, seed: int | None) -> tuple[np.ndarray, np.ndarray]:
    env.reset(seed=seed)
    actions = np.stack([env.action_space(a).sample() for a in env.possible_agents])
    scans = np.stack([env.observation_space(a).sample() for a in env.possible_agents])
    return actions, scans


def test_space_seeds_are_derived_from_the_reset_seed():
    env = formation_env.parallel_env("basic_4")
    actions, scans = _space_samples(env, 3)
    again = _space_samples(formation_env.parallel_env("basic_4"), 3)
    np.testing.assert_array_equal(actions, again[0])
    np.testing.assert_array_equal(scans, again[1])
    np.testing.assert_array_equal(_space_samples(env, 3)[0], actions)  # re-seeded by every reset
    assert not np.array_equal(_space_samples(env, 4)[0], actions)
    assert not np.array_equal(_space_samples(env, None)[0], actions)  # continues, as the episode does
    # Every agent's action space has its own stream, and no agent's action space shares the
    # stream of its observation space (Box.sample draws uniform u: action = -0.6 + 1.2 u).
    assert len({row.tobytes() for row in actions}) == len(actions)
    u_action = (actions[:, 0] + 0.6) / 1.2
    u_scan = scans[:, 0] / 12.0
    assert not np.allclose(u_action, u_scan, atol=1e-6)


_DIGEST_SCRIPT = """
import hashlib, json, sys
import numpy as np
import formation_env
from baselines import ThesisController

def digest(backend, seed):
    lidar = {"noise_std": 0.01, "dropout": 0.05}
    if backend != "pymunk":  # the pymunk reference models no bearing jitter
        lidar["bearing_std"] = 0.002
    env = formation_env.parallel_env(
        "random_churn",
        lidar_backend=backend,
        world={"max_time": 8.0},
        lidar=lidar,
        events=[{"type": "random", "join_rate": 0.6, "leave_rate": 0.4, "max_joins": 3,
                 "max_leaves": 2, "start": 0.5, "stop": 7.5}],
    )
    policy = ThesisController.from_env(env)
    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    h = hashlib.sha256()
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step(policy.act(obs))
        for agent in sorted(obs):
            h.update(agent.encode()); h.update(obs[agent].tobytes())
            h.update(np.float64(rewards[agent]).tobytes())
            h.update(np.asarray(infos[agent].get("position", np.zeros(2))).tobytes())
    return [h.hexdigest(), len(env.event_log)]

if __name__ == "__main__":
    print(json.dumps({b: digest(b, 9) for b in sys.argv[1:]}))
"""


def test_equal_seeds_give_equal_episodes_across_processes_on_every_backend():
    """Bit for bit in two fresh interpreters with different hash seeds, for each LIDAR backend,
    and equal to the same episode run in this process (whose RNG state is anything but fresh)."""
    runs = [
        subprocess.Popen(
            [sys.executable, "-c", _DIGEST_SCRIPT, *_BACKENDS],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=dict(os.environ, PYTHONHASHSEED=hash_seed),
        )
        for hash_seed in ("1", "2")
    ]
    outputs = []
    for run in runs:
        out, err = run.communicate(timeout=600)
        assert run.returncode == 0, err
        outputs.append(json.loads(out))
    assert outputs[0] == outputs[1]
    assert set(outputs[0]) == set(_BACKENDS)
    assert all(events > 0 for _, events in outputs[0].values())  # the episodes had events
    namespace: dict = {}
    exec(compile(_DIGEST_SCRIPT, "digest", "exec"), namespace)
    # The legacy global generators, on purpose: the env must not draw from them.
    saved = np.random.get_state(), random.getstate()  # noqa: NPY002
    np.random.seed(123)  # noqa: NPY002
    random.seed(456)
    try:
        for backend in _BACKENDS:
            if backend != "pymunk":
                assert namespace["digest"](backend, 9) == outputs[0][backend], backend
        assert namespace["digest"]("numpy", 10) != outputs[0]["numpy"]
    finally:
        np.random.set_state(saved[0])  # noqa: NPY002
        random.setstate(saved[1])


@pytest.mark.parametrize("backend", _BACKENDS)
def test_every_backend_follows_the_seed_in_process(backend):
    """Two envs, same backend and seed: the same noisy episode; another seed: another episode."""
    sections = dict(_CHURN, lidar_backend=backend)
    first = _trace(formation_env.parallel_env("basic_4", **sections), 2)
    assert _same(_trace(formation_env.parallel_env("basic_4", **sections), 2), first)
    assert not _same(_trace(formation_env.parallel_env("basic_4", **sections), 3), first)


def test_sensor_draws_are_independent_of_the_layout_draws():
    """The layout jitter and the sensor's dropout come from independent streams.

    nexus_1 stands 0.9 m in front of the arena's left wall, so its rays 0 and 1 (straight back)
    always return; with dropout 0.5, each is lost with probability 1/2 whatever the layout.
    Were the sensor seeded like the layout, the first dropout draws would be the very numbers
    that set nexus_1's jitter, and "ray 0 lost" would coincide with "x offset < 0" (and ray 1
    with y) in every episode. Independent streams agree half the time: over 200 seeds (400
    pairs) the agreement exceeds 0.75 with probability below 1e-20.
    """
    env = formation_env.parallel_env(
        {
            "name": "wall_behind",
            "world": {"arena": {"center": [1.1, 0.0], "width": 4.0, "height": 4.0}},
            "agents": {"lattice": {"n": 2, "rotation_deg": 0.0, "jitter": 0.05}},
            "lidar": {"dropout": 0.5},
        }
    )
    nominal = np.array([0.0, 0.0])
    agree = 0
    for seed in range(200):
        observations, infos = env.reset(seed=seed)
        offset = infos["nexus_1"]["position"] - nominal
        lost = observations["nexus_1"][:2] == env.config.lidar.no_return
        agree += int((offset[0] < 0) == lost[0]) + int((offset[1] < 0) == lost[1])
    assert agree / 400 < 0.75
