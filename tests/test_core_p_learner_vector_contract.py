"""LearnerVectorEnv's episode-start guard and its batched object encoding.

Pins: an episode whose world holds a robot that is neither the learner nor one of the plan's
incumbents is refused with a ``RuntimeError`` saying what a learner episode must start with;
the object-encoded observations with a non-zero ``lidar.no_return`` are bit for bit
``SingleAgentEnv``'s.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from formation_env.wrappers import SingleAgentEnv, learner_vector
from formation_env.wrappers.learner_vector import LearnerVectorEnv

SHORT = ["max_time=0.5"]


def test_an_episode_with_a_robot_outside_the_plan_is_refused(monkeypatch) -> None:
    draw = learner_vector.draw_episode

    def one_incumbent_forgotten(task, rng):
        plan = draw(task, rng)
        return dataclasses.replace(plan, incumbents=plan.incumbents[:-1])

    monkeypatch.setattr(learner_vector, "draw_episode", one_incumbent_forgotten)
    env = LearnerVectorEnv("join_near", num_worlds=1, seed=0, overrides=SHORT)
    with pytest.raises(
        RuntimeError, match=r"^a learner episode must start with the learner and its incumbents only$"
    ):
        env.reset()


@pytest.mark.parametrize("no_return", [-1.0, 15.0])
def test_objects_frames_with_a_non_zero_no_return_are_the_single_agent_envs(no_return) -> None:
    """The batched object encoding reads the task's ``lidar.no_return`` (below zero, or
    beyond ``range_max``) as "no hit", as ``SingleAgentEnv``'s own encoding does."""
    overrides = [*SHORT, "observation.encoding=objects", f"scenario.lidar.no_return={no_return}"]
    seeds = [3, 4]
    vector = LearnerVectorEnv("join_near", num_worlds=2, seed=seeds, overrides=overrides)
    singles = [SingleAgentEnv("join_near", overrides=overrides) for _ in seeds]
    assert vector.observation_layout()["no_return"] == no_return
    obs, _ = vector.reset()
    for m, (env, seed) in enumerate(zip(singles, seeds, strict=True)):
        np.testing.assert_array_equal(obs[m], env.reset(seed=seed)[0])
    actions = np.array([[0.3, -0.2], [-0.4, 0.1]], np.float32)
    for _ in range(2):
        obs, *_ = vector.step(actions)
        for m, env in enumerate(singles):
            ref = env.step(actions[m])[0]
            np.testing.assert_array_equal(obs[m], ref)
            present = ref[0:18:3]  # [present, x, y] of the 6 nearest objects: 3..7 incumbents seen
            assert set(present.tolist()) <= {0.0, 1.0} and present.sum() >= 3


class _Batched:
    """An ``act_batch`` policy commanding zero; records its resets and the ids it is given."""

    def __init__(self) -> None:
        self.resets = 0
        self.ids: list[np.ndarray] = []

    def reset(self, seed=None) -> None:
        self.resets += 1

    def act(self, observations):
        raise AssertionError("act_batch should be used")

    def act_batch(self, scans, active, agent_id=None):
        self.ids.append(agent_id[active])
        return np.zeros((*active.shape, 2))


def test_a_batched_policy_is_reset_once_and_told_new_ids_at_every_episode() -> None:
    """One object acts for every world: a world's new episode must not reset the state it
    keeps for the other worlds' incumbents; the new episode's robots get ids no earlier
    episode used instead (module docstring, "Incumbents")."""
    policy = _Batched()
    env = LearnerVectorEnv("join_near", num_worlds=2, seed=[1, 2], others=policy, overrides=SHORT)
    env.reset()
    for _ in range(11):  # max_time 0.5 s: both worlds restart after steps 5 and 10
        env.step(np.zeros((2, 2)))
    assert env.batched_incumbents
    assert policy.resets == 1
    episodes = [set(policy.ids[t].tolist()) for t in (0, 5, 10)]
    assert not episodes[0] & episodes[1] and not episodes[1] & episodes[2] and not episodes[0] & episodes[2]
