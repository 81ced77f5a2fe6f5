"""What the training pipeline hands ``model.zip`` and what the SB3 backend sets up before it
learns, without training: ``manifest_of`` of a formation run by hand (and of a learner run,
section by section), the backend's time split, the run-long schedule progress over the budget
rounded up to whole rollouts, and the preflight of a state-critic config.

Truth: the manifest layout of ``baselines.learned.manifest`` (format 1, the observation of one
frame of the shared policy's rows, the action fields of the config, ``normalizer`` as the config
normalises observations), the ``Backend`` protocol (``split``: seconds in ``env``, ``policy``,
``update``) and ``sb3_backend``'s docstring (the progress a schedule sees is ``1 - step /
planned``, ``planned`` the budget rounded up to whole rollouts); hand-picked tiny configs."""

from __future__ import annotations

import pytest

from baselines.learned.config import FormationTrainConfig, load_train_config, resolve
from baselines.learned.manifest import check_manifest
from baselines.learned.pipeline import manifest_of
from baselines.learned.sb3_backend import SB3Backend

from train_configs import SHORT_LIDAR

#: Three robots, a 90-ray LIDAR reaching 6 m whose no-return reading is -1.
SCENARIO = SHORT_LIDAR


def formation(**fields) -> FormationTrainConfig:
    base = {
        "task": "formation",
        "scenario": SCENARIO,
        "num_worlds": 2,
        "observation": {"encoding": "objects", "objects": 5},
        "action": {"scale": 0.25, "dead_zone": 0.02, "dead_zone_memory": 2},
        "normalize": {"observations": False, "rewards": True},
        "hyperparameters": {"n_steps": 16, "batch_size": 32, "n_epochs": 1},
        "network": {"net_arch": [8, 4], "activation": "relu"},
        "total_timesteps": 1000,
        "seed": 5,
    }
    base.update(fields)
    return FormationTrainConfig.model_validate(base)


def test_the_manifest_of_a_formation_run_by_hand() -> None:
    resolved, scenario = resolve(formation())
    manifest = manifest_of(resolved, scenario, 123)
    assert manifest == {
        "format": 1,
        "algorithm": "ppo",
        "network": {"net_arch": [8, 4], "activation": "relu"},
        "normalizer": False,
        "timesteps": 123,
        "seed": 5,
        "observation": {
            "rays": 90,
            "history": 1,
            "last_action": False,
            "encoding": "objects",
            "objects": 5,
            "no_return": -1.0,
            "size": 15,  # one frame of 5 objects x 3 numbers
            "low": -1.0,  # the no-return reading is the lowest
            "high": 6.0,
        },
        "action": {"size": 2, "max_speed": 0.6, "scale": 0.25, "dead_zone": 0.02, "dead_zone_memory": 2},
        "task": "formation",
        "learner": "all",
        "slots": 3,
    }
    assert check_manifest(manifest)["observation"] == manifest["observation"]


def test_a_formation_manifest_leaves_out_the_action_fields_the_config_does_not_use() -> None:
    resolved, scenario = resolve(formation(action={}, normalize={"observations": True, "rewards": False}))
    manifest = manifest_of(resolved, scenario, 0)
    assert manifest["action"] == {"size": 2, "max_speed": 0.6}
    assert manifest["normalizer"] is True


def test_the_manifest_of_a_learner_run_has_the_documented_sections() -> None:
    resolved, task = resolve(load_train_config("join_near", ["seed=9"]))
    manifest = manifest_of(resolved, task, 64)
    sections = {"format", "algorithm", "observation", "action", "network", "task", "learner", "normalizer"}
    assert set(manifest) == sections | {"timesteps", "seed"}
    assert (manifest["format"], manifest["timesteps"], manifest["seed"]) == (1, 64, 9)
    assert manifest["normalizer"] is bool(resolved.normalize.observations)
    assert (manifest["task"], manifest["learner"]) == (task.name, task.learner)
    assert manifest["action"] == {"size": 2, "max_speed": 0.6}
    checked = check_manifest(manifest)
    assert checked["observation"]["size"] == manifest["observation"]["size"]


def test_a_new_backend_has_spent_no_time_in_any_part() -> None:
    assert SB3Backend().split == {"env": 0.0, "policy": 0.0, "update": 0.0}


def test_schedules_run_over_the_budget_rounded_up_to_whole_rollouts() -> None:
    # 2 worlds x 3 slots = 6 rows per step, n_steps 16: rollouts of 96 rows; 1000 -> 1056
    resolved, scenario = resolve(formation(total_timesteps=1000))
    backend = SB3Backend()
    backend.start(resolved, scenario, None, seed=0)
    try:
        assert backend.rollout_size()[0] == 96
        assert backend._progress.total == 1056.0
        backend.model._update_current_progress_remaining(264, 1000)
        assert backend.model._current_progress_remaining == pytest.approx(0.75)
        backend.model._update_current_progress_remaining(2000, 1000)
        assert backend.model._current_progress_remaining == 0.0
    finally:
        backend.close()


def test_the_preflight_of_a_state_critic_config_finds_nothing_and_builds_no_world() -> None:
    resolved, scenario = resolve(formation(network={"net_arch": [8], "critic": "state"}))
    assert SB3Backend().problems(resolved, scenario) == []
    bad = resolved.model_copy(update={"hyperparameters": {**resolved.hyperparameters, "n_epoch": 1}})
    (problem,) = SB3Backend().problems(bad, scenario)
    assert problem[0] == "hyperparameters"
