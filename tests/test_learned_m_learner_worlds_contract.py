"""The learner backend's training env with ``num_worlds > 1`` (``make_vec_env``): world ``m`` is
seeded as training env rank ``m`` of the ``n_envs`` path would be, so its first observation is
that rank's; the config's seed chooses the episodes (another seed, other first observations).

Truth: ``make_vec_env``'s docstring ("world m seeded as rank m would be, so the worlds draw the
episodes of as many ranks") and the ``n_envs`` path itself (``DummyVecEnv`` of the task's
single-agent envs, env ``rank`` seeded with ``training_seed(config.seed, rank, ...)``)."""

from __future__ import annotations

import numpy as np

from baselines.learned.config import load_train_config, resolve
from baselines.learned.envs import make_vec_env


def _first(overrides: list[str]) -> np.ndarray:
    config, task = resolve(load_train_config("join_near", ["task_overrides=[max_time=2.0]", *overrides]))
    venv = make_vec_env(config, task)
    try:
        return np.asarray(venv.reset())
    finally:
        venv.close()


def test_world_m_starts_as_training_env_rank_m() -> None:
    worlds = _first(["num_worlds=2", "n_envs=1", "seed=5"])
    ranks = _first(["num_worlds=1", "n_envs=2", "seed=5", "vec_env=dummy"])
    assert worlds.shape == ranks.shape == (2, worlds.shape[1])
    np.testing.assert_array_equal(worlds, ranks)
    assert not np.array_equal(worlds[0], worlds[1])


def test_the_configs_seed_chooses_the_worlds_episodes() -> None:
    first = _first(["num_worlds=2", "n_envs=1", "seed=5"])
    np.testing.assert_array_equal(_first(["num_worlds=2", "n_envs=1", "seed=5"]), first)
    assert not np.array_equal(_first(["num_worlds=2", "n_envs=1", "seed=6"]), first)
