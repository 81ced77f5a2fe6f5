"""The episode recorder: rows, commands, perception and flags against the env's own truth."""

from __future__ import annotations

import numpy as np
import pytest

import formation_env
from baselines import ThesisController
from formation_env.experiments.rollout import run_episode


@pytest.fixture(scope="module")
def exit_run():
    env = formation_env.parallel_env(
        "basic_4", world={"max_time": 12.0}, events=[{"type": "exit", "time": 4.0, "name": "nexus_2"}]
    )
    policy = ThesisController.from_env(env)
    return env, run_episode(env, policy, seed=1)


def test_rows_match_time_and_final_state(exit_run):
    env, rec = exit_run
    assert rec.times[0] == 0.0 and rec.times[-1] == pytest.approx(12.0)
    np.testing.assert_allclose(np.diff(rec.times), 0.1, atol=1e-9)
    last = rec.positions[-1]
    for k, name in enumerate(rec.agents):
        if name in env.world:
            np.testing.assert_array_equal(last[k], env.world.robot(name).position)


def test_final_row_keeps_the_agents_that_were_still_controlled(exit_run):
    _, rec = exit_run
    assert rec.controlled[-1].tolist() == rec.controlled[-2].tolist()
    assert rec.controlled[-1].sum() == 3  # nexus_2 left at 4 s


def test_commands_and_scripted_flags(exit_run):
    _, rec = exit_run
    k = rec.index("nexus_2")
    exit_row = int(np.searchsorted(rec.times, 4.0 - 1e-9))  # the state at t = 4 s
    assert rec.controlled[:exit_row, k].all() and not rec.controlled[exit_row, k]
    scripted = rec.present[:, k] & ~rec.controlled[:, k]
    assert scripted.any()
    speeds = np.linalg.norm(rec.commands[scripted, k], axis=1)
    np.testing.assert_allclose(speeds[:-1], 0.4, atol=1e-9)  # the exit script's speed
    controlled = rec.controlled[:-1]
    assert np.all(np.abs(rec.commands[:-1][controlled]) <= 0.2 + 1e-9)  # thesis saturation
    assert np.isnan(rec.commands[-1]).all()  # nothing is commanded after the episode


def test_perceived_errors_are_the_controllers_own(exit_run):
    _, rec = exit_run
    scan_env = formation_env.parallel_env("basic_4", world={"max_time": 12.0})
    obs, _ = scan_env.reset(seed=1)
    policy = ThesisController.from_env(scan_env)
    policy.reset(1)
    policy.act(obs)
    k = rec.index("nexus_1")
    expected = policy.last_errors["nexus_1"]
    np.testing.assert_allclose(rec.perceived_error[0, k, : len(expected)], expected)
    assert np.isnan(rec.perceived_error[0, k, len(expected) :]).all()
