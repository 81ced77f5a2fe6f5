"""``formation_env.experiments.rollout.run_episode``: the recording's run description and events.

Pins, on a short scenario with one spawn event:

* ``Recording.meta`` holds the documented run description (``config``, ``seed``,
  ``mast_radius``, ``body_radius``, ``neighbor_range``, ``control_dt``, ``max_time``) with the
  config's values, the seed given or else the config's, and the caller's extra entries;
* every event of ``env.event_log`` is in the recording with its time, type, agent and extra
  fields (the spawned robot's name, not lost on the way);
* a perceived neighbour has its bearing recorded beside its error (the same padding); with
  ``perception=False`` neither is.
"""

from __future__ import annotations

import numpy as np
import pytest

import formation_env
from formation_env.config import load_config
from formation_env.experiments.rollout import run_episode
from formation_env.policies import make_policy


@pytest.fixture(scope="module")
def config():
    """thesis/addition cut to 1.2 s, its spawn of nexus_2 moved to 0.5 s."""
    return load_config("thesis/addition", overrides=["world.max_time=1.2", "events[0].time=0.5"])


def _episode(config, seed, **kwargs):
    env = formation_env.parallel_env(config)
    try:
        return run_episode(env, make_policy("thesis", env), seed, **kwargs), env
    finally:
        env.close()


def test_meta_is_the_run_description_with_the_seed_given(config):
    recording, _ = _episode(config, 4, meta={"policy": "thesis"})
    assert recording.meta == {
        "config": config.name,
        "seed": 4,
        "mast_radius": config.robot.mast_radius,
        "body_radius": config.robot.body_radius,
        "neighbor_range": config.formation.neighbor_range,
        "control_dt": config.world.control_dt,
        "max_time": 1.2,
        "policy": "thesis",
    }


def test_meta_seed_is_the_configs_when_none_is_given(config):
    recording, _ = _episode(config, None, perception=False)
    assert recording.meta["seed"] == config.seed
    assert "policy" not in recording.meta


def test_events_keep_time_type_agent_and_extras(config):
    recording, env = _episode(config, 0)
    log = env.event_log
    spawns = [e for e in log if e["type"] == "spawn"]
    assert spawns and spawns[0]["agent"] == "nexus_2"
    assert len(recording.events) == len(log)
    for got, want in zip(recording.events, log, strict=True):
        assert got["time"] == pytest.approx(want["time"]) and got["type"] == want["type"]
        assert got["agent"] == want["agent"]
        for key in set(want) - {"time", "type", "agent"}:
            assert key in got, key


def test_perceived_bearings_go_with_the_perceived_errors(config):
    """A neighbour the controller perceived has both its error and its bearing recorded (the
    same NaN padding); ``perception=False`` records neither."""
    recording, _ = _episode(config, 0)
    assert recording.headings.dtype == np.float64
    errors, bearings = recording.perceived_error, recording.perceived_bearing
    assert errors.shape == bearings.shape and errors.shape[:2] == recording.positions.shape[:2]
    assert np.isfinite(errors).sum() > 0
    np.testing.assert_array_equal(np.isfinite(bearings), np.isfinite(errors))
    assert np.all(np.abs(bearings[np.isfinite(bearings)]) <= np.pi + 1e-9)
    quiet, _ = _episode(config, 0, perception=False)
    for field in (quiet.perceived_error, quiet.perceived_bearing):
        assert field is None or not np.isfinite(field).any()


class _Watched:
    """The thesis policy, with every ``reset`` seed and every step's commands written down."""

    def __init__(self, env):
        self.inner, self.env, self.seeds, self.applied = make_policy("thesis", env), env, [], []

    def reset(self, seed=None):
        self.seeds.append(seed)
        self.inner.reset(seed)

    def act(self, observations):
        if self.env.time > 0:
            self.applied.append(dict(self.env.last_commands))
        return self.inner.act(observations)

    def __getattr__(self, name):  # last_errors, last_perception
        return getattr(self.inner, name)


@pytest.mark.parametrize("seed", [3, None])
def test_the_recording_holds_every_step_before_its_command_and_the_final_state(config, seed):
    """One row per step (the state the command was computed from, with the command the world
    applied from it), then the final state with NaN commands; ``on_step`` gets each step's
    time; the policy is reset once with the episode's seed; a robot not yet spawned has NaN
    everywhere and is not under control."""
    env = formation_env.parallel_env(config)
    try:
        policy, times = _Watched(env), []
        recording = run_episode(env, policy, seed, on_step=times.append)
        policy.applied.append(dict(env.last_commands))  # the last step's
        final_positions = env.world.positions()
        final_names = env.world.names
    finally:
        env.close()
    dt = config.world.control_dt
    steps = round(1.2 / dt)
    assert policy.seeds == [seed]
    assert times == pytest.approx([dt * k for k in range(1, steps + 1)])
    np.testing.assert_allclose(recording.times, [dt * k for k in range(steps + 1)])
    assert sorted(recording.agents) == ["nexus_1", "nexus_2", "nexus_3", "nexus_4"]  # in order of appearance
    assert len(policy.applied) == steps
    for k, applied in enumerate(policy.applied):
        for i, name in enumerate(recording.agents):
            present = np.isfinite(recording.positions[k, i]).all()
            if name in applied and present:
                np.testing.assert_array_equal(recording.commands[k, i], applied[name], err_msg=f"{k} {name}")
            else:
                assert np.isnan(recording.commands[k, i]).all(), (k, name)
    assert np.isnan(recording.commands[-1]).all()  # nothing is commanded from the final state
    # the final row is the world at the end, every robot still under control (truncated)
    rows = [recording.agents.index(name) for name in final_names]
    np.testing.assert_allclose(recording.positions[-1, rows], final_positions)
    assert recording.controlled[-1, rows].all()
    # nexus_2 spawns at 0.5 s: absent (NaN, not controlled) before, present after
    j = recording.agents.index("nexus_2")
    before = recording.times < 0.5 - 1e-9
    assert np.isnan(recording.positions[before, j]).all() and not recording.controlled[before, j].any()
    assert np.isfinite(recording.positions[~before, j]).all()
    # the final row has no perception (nothing was decided from it)
    assert not np.isfinite(recording.perceived_error[-1]).any()


def test_the_recording_carries_the_worlds_arena_and_obstacles():
    config = load_config("examples/arena_obstacles", overrides=["world.max_time=0.2"])
    env = formation_env.parallel_env(config)
    try:
        recording = run_episode(env, make_policy("thesis", env), 1, perception=False)
        assert recording.arena == env.world.arena and recording.arena is not None
        assert recording.obstacles == env.world.obstacles and len(recording.obstacles) == 3
    finally:
        env.close()
    assert recording.meta["max_time"] == 0.2 and recording.meta["seed"] == 1
    assert len(recording.times) == round(0.2 / config.world.control_dt) + 1
