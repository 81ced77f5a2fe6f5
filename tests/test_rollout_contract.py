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
