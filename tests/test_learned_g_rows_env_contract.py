"""The shared policy's training env (``baselines.learned.envs.make_rows_env`` and
``EncodedRows``): it is seeded from the config's seed (the same config draws the same first
rows, another seed other rows), and a row whose world restarted reports its terminal
observation encoded as the rows are (one frame in the row space, float32), never raw.

Truth: ``make_rows_env``'s and ``EncodedRows``'s docstrings (``config.num_worlds`` worlds of
the scenario, seeded from ``training_seed(config.seed, ...)``; rows encode every scan, one
frame) and SB3's ``VecEnv`` convention that ``terminal_observation`` is what the policy would
have seen.
"""

from __future__ import annotations

import numpy as np

from baselines.learned.config import FormationTrainConfig, resolve
from baselines.learned.envs import make_rows_env

from train_configs import short_formation


def _formation(**fields) -> FormationTrainConfig:
    return short_formation(**{"seed": 3, **fields})


def _first_rows(seed: int) -> np.ndarray:
    resolved, scenario = resolve(_formation(seed=seed))
    timed = make_rows_env(resolved, scenario)
    try:
        return timed.reset()
    finally:
        timed.close()


def test_the_rows_env_is_seeded_from_the_configs_seed() -> None:
    first = _first_rows(3)
    np.testing.assert_array_equal(_first_rows(3), first)
    assert not np.array_equal(_first_rows(4), first)


def test_a_restarted_worlds_rows_report_their_terminal_observation_encoded() -> None:
    resolved, scenario = resolve(_formation())
    timed = make_rows_env(resolved, scenario)
    space = timed.observation_space
    try:
        timed.reset()
        terminals = []
        for _ in range(4):  # 0.3 s episodes: every world restarts within four steps
            timed.step_async(np.zeros((timed.num_envs, 2), np.float32))
            _, _, _, infos = timed.step_wait()
            terminals += [info["terminal_observation"] for info in infos if "terminal_observation" in info]
        assert terminals
        for terminal in terminals:
            assert isinstance(terminal, np.ndarray) and terminal.dtype == np.float32
            assert terminal.shape == space.shape == (16,)  # one frame of 4 objects x 4 numbers
            assert space.contains(terminal)
    finally:
        timed.close()
