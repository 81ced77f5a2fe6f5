"""ParallelEnv contracts of its module docstring, on small hand-built scenarios.

Pins: the messages of malformed actions (ragged dicts, a wrong shape, the non-finite agent
named), body-to-world rotation of commands for a turned robot, infos of a robot despawned this
step and the step's events in every agent's infos, a spawn's ``spawn_delay``, the zero float32
observation of a robot that joins and leaves in one step, reset infos that stay as they were
returned, the true pair list with a hand-worked error, the pymunk reference backend, seeded
sensor noise, pickling with every constructor argument, and an env after ``reconfigure`` that
behaves like a fresh one before its first reset.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from formation_env.env import FormationParallelEnv

_TWO = [
    {"name": "nexus_1", "position": [0.0, 0.0]},
    {"name": "nexus_2", "position": [0.9, 0.0]},
]


def _env(**sections) -> FormationParallelEnv:
    return FormationParallelEnv({"name": "t", "agents": list(_TWO), **sections}, lidar={"rays": 36})


# ------------------------------------------------------------------ actions


def test_ragged_actions_name_the_agent_with_the_wrong_shape() -> None:
    env = _env()
    env.reset(seed=0)
    with pytest.raises(
        ValueError, match=r"^action for 'nexus_2': expected shape \(2,\) \(vx, vy\) in m/s, got \(3,\)$"
    ):
        env.step({"nexus_1": (0.1, 0.0), "nexus_2": (0.1, 0.0, 0.0)})


def test_a_three_component_action_alone_is_a_shape_error() -> None:
    env = _env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action for 'nexus_1': expected shape \(2,\) .* got \(3,\)$"):
        env.step({"nexus_1": np.array([0.1, 0.0, 0.0])})


def test_the_non_finite_agent_is_named_not_the_first_finite_one() -> None:
    env = _env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action for 'nexus_2' is not finite: \[0\.0, nan\]$"):
        env.step({"nexus_1": (0.1, 0.0), "nexus_2": (0.0, float("nan"))})


def test_body_frame_commands_are_rotated_into_the_world_frame() -> None:
    """Heading pi/2: body (vx, vy) = (0.1, 0) is world (0, 0.1); body (0, 0.1) is world (-0.1, 0)."""
    env = _env(world={"heading": math.pi / 2})
    env.reset(seed=0)
    env.step({"nexus_1": (0.1, 0.0), "nexus_2": (0.0, 0.1)})
    commands = env.last_commands
    np.testing.assert_allclose(commands["nexus_1"], [0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(commands["nexus_2"], [-0.1, 0.0], atol=1e-12)


# ------------------------------------------------------------------ infos and events


def test_a_robot_despawned_this_step_reports_bare_infos_and_the_steps_events() -> None:
    env = _env(events=[{"type": "despawn", "time": 0.1, "name": "nexus_2"}])
    env.reset(seed=0)
    _, _, terminations, _, infos = env.step({})
    assert terminations == {"nexus_1": False, "nexus_2": True}
    events = infos["nexus_2"]["events"]
    assert [e["type"] for e in events] == ["despawn"] and events[0]["agent"] == "nexus_2"
    assert infos["nexus_2"] == {"collision": False, "neighbors": {}, "time": env.time, "events": events}
    # the surviving robot's infos carry the same step events
    assert infos["nexus_1"]["events"] == events
    assert env.agents == ["nexus_1"]


def test_every_agents_infos_carry_the_step_events() -> None:
    env = _env(events=[{"type": "spawn", "time": 0.1, "name": "nexus_3", "position": [0.45, 0.78]}])
    env.reset(seed=0)
    _, _, _, _, infos = env.step({})
    assert set(infos) == {"nexus_1", "nexus_2", "nexus_3"}
    for agent in infos:
        assert [e["type"] for e in infos[agent]["events"]] == ["spawn"]
        assert "spawn_delay" not in infos[agent]


def test_a_spawn_that_waited_for_its_spot_reports_its_delay() -> None:
    """nexus_3 is due at t = 0.1 s on nexus_1's centre; nexus_1 drives away along +y at
    0.6 m/s, so the spot clears after a few steps and nexus_3 appears with spawn_delay > 0."""
    env = _env(events=[{"type": "spawn", "time": 0.1, "name": "nexus_3", "position": [0.0, 0.0]}])
    env.reset(seed=0)
    for _ in range(40):
        _, _, _, _, infos = env.step({"nexus_1": (0.0, 0.6)})
        if "nexus_3" in infos:
            break
    assert "nexus_3" in infos
    record = next(e for e in infos["nexus_3"]["events"] if e["type"] == "spawn")
    assert "blocked_by" in record and record["delay"] > 0
    assert infos["nexus_3"]["spawn_delay"] == record["delay"]
    assert "spawn_delay" not in infos["nexus_1"]


def test_a_robot_that_joins_and_leaves_in_one_step_observes_float32_zeros() -> None:
    env = _env(
        events=[
            {"type": "spawn", "time": 0.1, "name": "nexus_3", "position": [0.45, 0.78]},
            {"type": "despawn", "time": 0.1, "name": "nexus_3"},
        ]
    )
    env.reset(seed=0)
    obs, _, terminations, _, _ = env.step({})
    assert terminations["nexus_3"] is True
    assert obs["nexus_3"].dtype == np.float32 and obs["nexus_3"].shape == (36,)
    assert not obs["nexus_3"].any()
    assert env.agents == ["nexus_1", "nexus_2"]


def test_reset_infos_keep_the_events_of_the_reset() -> None:
    env = _env(
        events=[
            {"type": "spawn", "time": 0.0, "name": "nexus_3", "position": [0.45, 0.78]},
            {"type": "despawn", "time": 0.1, "name": "nexus_3"},
        ]
    )
    _, infos = env.reset(seed=0)
    assert env.agents == ["nexus_1", "nexus_2", "nexus_3"]
    assert [e["type"] for e in infos["nexus_1"]["events"]] == ["spawn"]
    env.step({})
    assert [e["type"] for e in infos["nexus_1"]["events"]] == ["spawn"]
    assert [e["type"] for e in env.event_log] == ["spawn", "despawn"]


def test_pair_error_of_two_robots_by_hand() -> None:
    """Centres 0.9 m apart, mast 0.05 m, d = 0.8 m: e = 0.9 - 0.05 - 0.8 = 0.05 m."""
    env = _env()
    env.reset(seed=0)
    pairs = env._last_truth.pair_errors()
    assert len(pairs) == 1
    a, b, error = pairs[0]
    assert (a, b) == ("nexus_1", "nexus_2")
    assert error == pytest.approx(0.05, abs=1e-9)


# ------------------------------------------------------------------ sensor paths


def test_pymunk_reference_backend_sees_the_neighbour_mast() -> None:
    """nexus_2's mast (radius 0.05 m) is 0.9 m along +x of nexus_1: nexus_1's ray at bearing 0
    (index rays / 2) reads 0.85 m."""
    env = FormationParallelEnv(
        {"name": "t", "agents": list(_TWO)}, lidar_backend="pymunk", lidar={"rays": 36}
    )
    obs, _ = env.reset(seed=0)
    assert obs["nexus_1"].dtype == np.float32 and obs["nexus_1"].shape == (36,)
    assert obs["nexus_1"][18] == pytest.approx(0.85, abs=1e-4)
    assert obs["nexus_2"][0] == pytest.approx(0.85, abs=1e-4)


@pytest.mark.parametrize("backend", ["numpy", "pymunk"])
def test_noisy_scans_are_reproducible_from_the_seed(backend) -> None:
    def run() -> list[np.ndarray]:
        env = FormationParallelEnv(
            {"name": "t", "agents": list(_TWO)},
            lidar_backend=backend,
            lidar={"rays": 36, "noise_std": 0.01},
        )
        obs, _ = env.reset(seed=5)
        out = [obs["nexus_1"]]
        for _ in range(3):
            obs, *_ = env.step({})
            out.append(obs["nexus_1"])
        return out

    first, second = run(), run()
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(first[0], first[1])  # the noise is drawn anew every scan


# ------------------------------------------------------------------ construction, pickling, reconfigure


def test_pickling_keeps_every_constructor_argument() -> None:
    env = FormationParallelEnv(
        {"name": "t", "agents": list(_TWO)},
        None,
        True,
        "numpy",
        "nexus_2",
        1,
        lidar={"rays": 36},
    )
    copy = pickle.loads(pickle.dumps(env))
    assert copy.render_rays_of == "nexus_2"
    assert copy.lean_infos is True
    assert copy.config.lidar.rays == 36
    _, infos = copy.reset(seed=0)
    assert infos == {"nexus_1": {"collision": False}, "nexus_2": {"collision": False}}


def test_reconfigure_to_another_sensor_rebuilds_it() -> None:
    env = FormationParallelEnv({"name": "t", "agents": list(_TWO)}, num_threads=1)
    env.reconfigure({"name": "u", "agents": list(_TWO), "lidar": {"rays": 24}})
    obs, _ = env.reset(seed=0)
    assert env.lidar.spec.rays == 24
    assert obs["nexus_1"].shape == (24,)


def test_after_reconfigure_the_env_is_like_a_fresh_one_before_reset() -> None:
    config = {"name": "u", "agents": list(_TWO), "lidar": {"rays": 24}}
    env = FormationParallelEnv({"name": "t", "agents": list(_TWO)})
    env.reset(seed=1)
    env.step({"nexus_1": (0.1, 0.0)})
    env.reconfigure(config)
    fresh = FormationParallelEnv(config)
    assert env.last_commands == fresh.last_commands == {}
    assert env.agents == [] and env.time == 0.0 and env.event_log == []
    np.testing.assert_array_equal(env.state(), fresh.state())
    obs, _ = env.reset(seed=2)
    ref, _ = fresh.reset(seed=2)
    assert obs.keys() == ref.keys()
    for a in obs:
        np.testing.assert_array_equal(obs[a], ref[a])


def test_after_reconfigure_a_scenario_whose_robots_all_leave_at_start_resets_like_a_fresh_env() -> None:
    config = {
        "name": "gone",
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}],
        "events": [{"type": "despawn", "time": 0.0, "name": "nexus_1"}],
    }
    env = FormationParallelEnv({"name": "t", "agents": list(_TWO)})
    env.reconfigure(config)
    obs, infos = env.reset(seed=0)
    fresh_obs, fresh_infos = FormationParallelEnv(config).reset(seed=0)
    assert obs == fresh_obs == {} and infos == fresh_infos == {}
    assert env.agents == []


def test_a_frame_draws_the_rays_of_the_chosen_robot_from_its_scan() -> None:
    """``render_rays_of`` draws that robot's rays and hits: the frame differs from the same
    world's frame without it."""
    config = {"name": "t", "agents": list(_TWO), "lidar": {"rays": 36}}
    frames = []
    for rays_of in (None, "nexus_1"):
        env = FormationParallelEnv(config, render_mode="rgb_array", render_rays_of=rays_of)
        env.reset(seed=0)
        frames.append(env.render())
        env.close()
    plain, with_rays = frames
    assert plain.shape == with_rays.shape and plain.dtype == np.uint8
    assert not np.array_equal(plain, with_rays)
