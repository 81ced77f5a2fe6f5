"""``LearnerVectorEnv``'s documented arrays and argument checks
(``formation_env/wrappers/learner_vector.py``):

* ``step`` returns ``(M, obs_size)`` float32 observations, ``(M,)`` float64 rewards and
  ``(M,)`` bool ``terminated`` / ``truncated``, also on the step where time runs out;
* the default task is ``join_near``; one world is a valid ``num_worlds``;
* seeds: the exact messages for a bad entry of a seed list and for a bad single seed.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.wrappers.learner_vector import LearnerVectorEnv

SHORT = ["max_time=0.3"]


def test_flags_are_bool_arrays_also_when_time_runs_out() -> None:
    env = LearnerVectorEnv("join_near", num_worlds=2, seed=[0, 1], overrides=SHORT)
    obs, infos = env.reset()
    assert obs.shape == (2, env.observation_space.shape[0]) and obs.dtype == np.float32
    assert len(infos) == 2
    for _ in range(3):
        obs, rewards, terminated, truncated, infos = env.step(np.zeros((2, 2), np.float32))
        assert obs.shape == (2, env.observation_space.shape[0]) and obs.dtype == np.float32
        assert rewards.shape == (2,) and rewards.dtype == np.float64
        for flags in (terminated, truncated):
            assert flags.shape == (2,) and flags.dtype == bool
        assert len(infos) == 2
    assert truncated.tolist() == [True, True] and terminated.tolist() == [False, False]
    assert all("final_observation" in info and "reset_info" in info for info in infos)


def test_the_default_task_is_join_near_and_one_world_is_enough() -> None:
    env = LearnerVectorEnv()
    assert env.task.name == "join_near" and env.num_worlds == 1
    assert LearnerVectorEnv("join_near", num_worlds=np.int64(1)).num_worlds == 1


@pytest.mark.parametrize(
    ("seed", "message"),
    [
        ([3, -1], r"^seed\[1\]: must be a non-negative integer or None, got -1$"),
        ([True, 2], r"^seed\[0\]: must be a non-negative integer or None, got True$"),
        ([1.5, 2], r"^seed\[0\]: must be a non-negative integer or None, got 1\.5$"),
        ([2, "7"], r"^seed\[1\]: must be a non-negative integer or None, got '7'$"),
        (-3, r"^seed: must be a non-negative integer, a list of them, or None, got -3$"),
        ("7", r"^seed: must be a non-negative integer, a list of them, or None, got '7'$"),
    ],
)
def test_bad_seeds_are_refused_naming_the_entry(seed, message) -> None:
    with pytest.raises(ValueError, match=message):
        LearnerVectorEnv("join_near", num_worlds=2, seed=seed)
    env = LearnerVectorEnv("join_near", num_worlds=2)
    with pytest.raises(ValueError, match=message):
        env.reset(seed=seed)


@pytest.mark.parametrize("worlds", [0, -1, 1.0, True, "2"])
def test_num_worlds_must_be_an_integer_of_at_least_one(worlds) -> None:
    with pytest.raises(ValueError, match=rf"^num_worlds: must be an integer >= 1, got {worlds!r}$"):
        LearnerVectorEnv("join_near", num_worlds=worlds)
