"""What the shared policy's training env (``EncodedRows``) sends its worlds: actions clipped to
``[-1, 1]`` then times the scale (m/s, float32; the robot's ``max_speed`` when no scale is
given), plus the thesis controller's command on the row's current scan for a residual config;
and, with a state critic, a restarted row's terminal observation is its encoded last scan
followed by the critic's state of the step before (the world has moved on).

Truth: ``EncodedRows``' docstring ("scales actions from [-1, 1] to m/s (scale m/s per unit,
default the robot's max_speed)"; "every row's command is the controller's on the row's current
scan plus the scaled action"), ``step_wait``'s comment on the state critic's terminal rows, and
a second thesis controller driven in lockstep for the residual's base; the commands are read
where the worlds receive them (the inner vector env's ``step_async``)."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.learned.config import resolve
from baselines.learned.envs import EncodedRows, make_rows_env, thesis_controller

from train_configs import short_formation


def _rows(**fields):
    resolved, scenario = resolve(short_formation(**{"seed": 5, **fields}))
    timed = make_rows_env(resolved, scenario)
    return timed, timed.venv, scenario


def _record(rows, monkeypatch) -> list[np.ndarray]:
    sent = []
    inner = rows.venv.step_async

    def keep(commands):
        sent.append(np.array(commands, copy=True))
        return inner(commands)

    monkeypatch.setattr(rows.venv, "step_async", keep)
    return sent


def test_actions_are_clipped_to_the_unit_box_then_scaled_to_m_per_s(monkeypatch) -> None:
    timed, rows, _ = _rows()
    try:
        sent = _record(rows, monkeypatch)
        rows.reset()
        actions = np.zeros((rows.num_envs, 2), np.float32)
        actions[0] = (2.0, -3.0)
        actions[1] = (0.5, -0.25)
        actions[2] = (1.0, -1.0)
        rows.step_async(actions)
        rows.step_wait()
        (commands,) = sent
        assert commands.dtype == np.float32 and commands.shape == (rows.num_envs, 2)
        np.testing.assert_allclose(commands[0], [0.2, -0.2], rtol=1e-6)
        np.testing.assert_allclose(commands[1], [0.1, -0.05], rtol=1e-6)
        np.testing.assert_allclose(commands[2], [0.2, -0.2], rtol=1e-6)
        np.testing.assert_array_equal(commands[3:], 0.0)
    finally:
        timed.close()


def test_without_a_scale_a_unit_action_is_the_robots_max_speed(monkeypatch) -> None:
    timed, rows, scenario = _rows()
    try:
        plain = EncodedRows(rows.venv, rows.encoder)
        top = float(scenario.robot.max_speed)
        assert plain.max_speed == top
        sent = _record(plain, monkeypatch)
        plain.reset()
        actions = np.zeros((plain.num_envs, 2), np.float32)
        actions[0] = (1.0, 0.5)
        actions[1] = (4.0, -4.0)
        plain.step_async(actions)
        plain.step_wait()
        np.testing.assert_allclose(sent[0][0], [top, 0.5 * top], rtol=1e-6)
        np.testing.assert_allclose(sent[0][1], [top, -top], rtol=1e-6)
    finally:
        timed.close()


def test_a_residual_command_is_the_thesis_controllers_plus_the_scaled_action(monkeypatch) -> None:
    timed, rows, scenario = _rows(action={"scale": 0.2, "residual": "thesis"})
    try:
        assert rows.controller is not None
        twin = thesis_controller(scenario)
        sent = _record(rows, monkeypatch)
        rows.reset()
        rng = np.random.default_rng(0)
        moved = False
        for _ in range(5):  # across a restart of every world
            base = rows.commands_of(twin)
            actions = rng.uniform(-1.5, 1.5, (rows.num_envs, 2)).astype(np.float32)
            rows.step_async(actions)
            want = np.clip(actions, -1.0, 1.0) * np.float32(0.2) + base
            np.testing.assert_allclose(sent[-1], want, rtol=1e-5, atol=1e-6)
            moved |= bool(np.any(base != 0))
            rows.step_wait()
        assert moved  # the controller's part is not nothing
    finally:
        timed.close()


def test_a_state_critics_terminal_row_carries_the_state_of_the_step_before() -> None:
    timed, rows, _ = _rows(network={"net_arch": [8], "critic": "state"})
    try:
        obs = rows.reset()
        local = 16  # one frame of 4 objects x 4 numbers
        terminals = 0
        for _ in range(5):
            previous = obs[:, local:].copy()
            rows.step_async(np.zeros((rows.num_envs, 2), np.float32))
            obs, _, _, infos = rows.step_wait()
            for row, info in enumerate(infos):
                if "terminal_observation" in info:
                    terminal = info["terminal_observation"]
                    assert terminal.shape == obs.shape[1:] and terminal.dtype == np.float32
                    np.testing.assert_array_equal(terminal[local:], previous[row])
                    terminals += 1
        assert terminals > 0
    finally:
        timed.close()


@pytest.mark.parametrize("critic", ["local", "state"])
def test_the_rows_match_their_space_and_the_state_part_follows_the_frame(critic) -> None:
    timed, rows, _ = _rows(network={"net_arch": [8], "critic": critic})
    try:
        obs = rows.reset()
        assert obs.shape == (rows.num_envs, *rows.observation_space.shape)
        assert obs.shape[1] == (16 + 5 * 3 if critic == "state" else 16)
        np.testing.assert_array_equal(obs[:, :16], rows.encode(rows.scans))
        if critic == "state":
            np.testing.assert_array_equal(obs[:, 16:], rows.critic)
    finally:
        timed.close()
