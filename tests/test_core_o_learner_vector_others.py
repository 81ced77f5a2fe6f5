"""A policy instance (``act`` and ``reset``, no ``act_batch``) as the incumbents of a
one-world learner vector env (``wrappers.learner_vector``).

Pins: the instance itself drives the world (no copy for one world): ``reset`` gets each
episode's seed, and each step its ``act`` gets the incumbents' scans by id (join_near: 3 to 7 of
them, the learner ``nexus_1`` not among them).
"""

from __future__ import annotations

import numpy as np

from formation_env.wrappers.learner_vector import LearnerVectorEnv


class _Still:
    """Commands zero to every robot it is asked about; records its calls."""

    def __init__(self) -> None:
        self.seeds: list = []
        self.asked: list[list[str]] = []

    def reset(self, seed=None) -> None:
        self.seeds.append(seed)

    def act(self, scans):
        self.asked.append(sorted(scans))
        return {name: np.zeros(2) for name in scans}


def test_a_policy_instance_drives_the_incumbents_of_a_one_world_env():
    others = _Still()
    env = LearnerVectorEnv("join_near", num_worlds=1, others=others, seed=0)
    env.reset()
    assert len(others.seeds) == 1 and isinstance(others.seeds[0], int)
    env.step(np.zeros((1, 2), np.float32))
    assert others.asked, "act was asked for the incumbents"
    names = others.asked[-1]
    assert 3 <= len(names) <= 7 and "nexus_1" not in names  # join_near: 3-7 incumbents, learner nexus_1
