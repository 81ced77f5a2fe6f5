"""``EncodedRows.commands_of`` hands the controller the worlds' restarts: on the first step of
a world's new episode every slot starts fresh (the thesis controller's memory of the episode
before is dropped, though the new episode reuses the robots' ids), so its commands there equal
a brand-new controller's on the same scans; within an episode the memory shows.

Truth: ``EncodedRows.commands_of``'s docstring ("every row's current scan, owner and world
restart"), ``EncodedRows``' ("the controller's slots follow the rows' owners and the worlds'
restarts") and ``baselines.thesis.batched`` (a slot starts fresh "when its world's
``episode_start`` is set"); the reference is a fresh ``thesis_controller`` per step."""

from __future__ import annotations

import numpy as np

from baselines.learned.config import FormationTrainConfig, resolve
from baselines.learned.envs import make_rows_env, thesis_controller

#: Three robots, 0.3 s episodes (3 steps of 0.1 s): both worlds restart every third step.
SHORT = {"name": "short", "world": {"max_time": 0.3}, "agents": {"lattice": {"n": 3, "jitter": 0.1}}}


def _rows():
    config = {
        "task": "formation",
        "scenario": SHORT,
        "num_worlds": 2,
        "observation": {"encoding": "objects_range", "objects": 4},
        "action": {"scale": 0.2, "residual": "thesis"},
        "hyperparameters": {"n_steps": 16, "batch_size": 32, "n_epochs": 1},
        "network": {"net_arch": [8]},
        "total_timesteps": 1000,
        "seed": 5,
    }
    resolved, scenario = resolve(FormationTrainConfig.model_validate(config))
    timed = make_rows_env(resolved, scenario)
    return timed, timed.venv, scenario


def test_a_restarted_worlds_commands_are_a_fresh_controllers_and_memory_shows_within_an_episode() -> None:
    timed, rows, scenario = _rows()
    try:
        twin = thesis_controller(scenario)  # one controller for the whole run
        rows.reset()
        m, k = rows.venv.num_worlds, rows.venv.num_slots
        restarts = remembered = 0
        for _ in range(8):  # three episodes of each world
            kept = rows.commands_of(twin)
            fresh = (
                thesis_controller(scenario)
                .act_batch(
                    rows.scans.reshape(m, k, -1),
                    rows.venv.active.reshape(m, k),
                    rows.venv.agent_id.reshape(m, k),
                )
                .reshape(m * k, 2)
            )
            assert kept.shape == (m * k, 2) and kept.dtype == np.float32
            for w in range(m):
                part = slice(w * k, (w + 1) * k)
                if rows.venv.world_reset[w]:
                    np.testing.assert_array_equal(kept[part], fresh[part])
                    restarts += 1
                elif np.any(kept[part] != fresh[part]):
                    remembered += 1
            rows.step_async(np.ones((rows.num_envs, 2), np.float32))
            rows.step_wait()
        assert restarts >= 3 * m  # the first reset and at least two restarts of each world
        assert remembered > 0  # the memory matters, so a kept one would show at a restart
    finally:
        timed.close()
