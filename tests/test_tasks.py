"""The task registry: every task a config may name has a reward function, and vice versa."""

from __future__ import annotations

from typing import get_args

from formation_env.config.sections import TaskName
from formation_env.scenario.tasks import REWARDS


def test_config_task_names_and_registered_rewards_are_the_same_set():
    assert set(get_args(TaskName)) == set(REWARDS)
    assert "formation" in REWARDS  # the default task
