"""The learner vector env's two less common setups, each against the common one it must equal.

* ``others`` as a factory ``(parallel_env) -> policy`` (module docstring, "Incumbents"): called
  for every world at every episode, and acting exactly as the same policy given as an object.
* An explicit ``num_threads``: the worlds' scans, cast in one batched call, are the same bit
  for bit as with the thread count the LIDAR chooses itself.
"""

from __future__ import annotations

import numpy as np

from baselines.trivial import RandomPolicy
from formation_env.wrappers.learner_vector import LearnerVectorEnv

SHORT = ["max_time=1.0"]  # 10 control steps: an autoreset inside 14 steps


def _trajectory(env: LearnerVectorEnv, steps: int = 14) -> list[np.ndarray]:
    obs, _ = env.reset(seed=[5, 6])
    seen = [obs]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        obs, rewards, terminated, truncated, _ = env.step(rng.uniform(-1, 1, (env.num_worlds, 2)))
        seen += [obs, rewards, terminated, truncated]
    return seen


def test_a_factory_is_called_for_every_world_and_episode_and_acts_as_the_policy_object():
    built = []

    def factory(parallel_env):
        built.append(sorted(parallel_env.agents))
        return RandomPolicy(0.2)

    made = _trajectory(LearnerVectorEnv("join_near", 2, others=factory, overrides=SHORT))
    given = _trajectory(LearnerVectorEnv("join_near", 2, others=RandomPolicy(0.2), overrides=SHORT))
    for a, b in zip(made, given, strict=True):
        np.testing.assert_array_equal(a, b)
    assert len(built) == 4  # two worlds, each reset once by reset() and once by the autoreset
    assert built[0] != built[1]  # each world's own env: join_near draws 6 or 7 incumbents


def test_an_explicit_thread_count_scans_the_worlds_as_the_chosen_one_does():
    fixed = _trajectory(LearnerVectorEnv("join_near", 2, num_threads=1, overrides=SHORT))
    chosen = _trajectory(LearnerVectorEnv("join_near", 2, overrides=SHORT))
    for a, b in zip(fixed, chosen, strict=True):
        np.testing.assert_array_equal(a, b)
