"""``baselines.learned.config.resolve`` of a learner run: the config comes back with its task
inline (the task with the overrides applied, as a mapping) and no overrides left, so the
``config.yaml`` written from it rebuilds the same task on its own.

Truth: ``resolve``'s docstring ("config with its task or scenario inline and no overrides,
the task or scenario: the config written to ``OUT/config.yaml``") and ``load_task`` of the
shipped ``join_near`` task with the same override.
"""

from __future__ import annotations

import yaml

from baselines.learned.config import config_yaml, load_train_config, resolve
from formation_env.wrappers.single_agent import load_task


def test_a_learner_config_is_resolved_with_its_task_inline_and_no_overrides() -> None:
    config = load_train_config("join_near").model_copy(update={"task_overrides": ["max_time=7"]})
    resolved, task = resolve(config)
    want = load_task("join_near", ["max_time=7"])
    assert task == want and task.max_time == 7
    assert isinstance(resolved.task, dict)
    assert resolved.task == want.model_dump(mode="json")
    assert resolved.task_overrides == []
    # the written config rebuilds the same task without the overrides it no longer holds
    again, task_again = resolve(load_train_config(yaml.safe_load(config_yaml(resolved))))
    assert task_again == want and again.task == resolved.task
