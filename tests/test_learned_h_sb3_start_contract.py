"""The SB3 backend's start-up decisions, without training: a privileged teacher asked for a task of
the other kind is refused by name, a run whose whole budget is DAgger has no rollout size, and a
new model with ``init_from`` starts from that model file's actor.

Truth: ``SB3Backend``'s docstrings (``problems``: "a privileged teacher asked for a task of the
other kind"; ``rollout_size``: "None ... for a run whose whole budget is DAgger"), the train
config's ``init_from`` ("a trained model.zip whose actor (and normaliser) the new model starts
from"), the teachers of ``formation_env.experiments.learner_eval`` (``slot`` teaches a ``join``
task, ``gap`` a ``leave`` task); tiny hand-picked configs."""

from __future__ import annotations

import pytest
import torch

from baselines.learned.config import FormationTrainConfig, load_train_config, resolve
from baselines.learned.pipeline import manifest_of
from baselines.learned.sb3_backend import SB3Backend

from train_configs import SHORT_LIDAR

SCENARIO = SHORT_LIDAR


def formation(**fields) -> FormationTrainConfig:
    base = {
        "task": "formation",
        "scenario": SCENARIO,
        "num_worlds": 1,
        "observation": {"encoding": "objects", "objects": 5},
        "normalize": {"observations": False, "rewards": False},
        "hyperparameters": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
        "network": {"net_arch": [8], "activation": "tanh"},
        "total_timesteps": 96,
    }
    base.update(fields)
    return FormationTrainConfig.model_validate(base)


@pytest.mark.parametrize(
    ("config", "task", "problem"),
    [
        ("join_near_dagger", "leave", "slot teaches a join; task 'leave' is kind 'leave'"),
        ("join_near_dagger", "leave_interior", "slot teaches a join; task 'leave_interior' is kind 'leave'"),
    ],
)
def test_a_teacher_of_the_other_task_kind_is_refused_by_name(config, task, problem) -> None:
    resolved, target = resolve(load_train_config(config, [f"task={task}"]))
    assert SB3Backend().problems(resolved, target) == [("imitation.teacher", problem)]


def test_a_teacher_of_the_same_task_kind_passes_the_preflight() -> None:
    resolved, target = resolve(load_train_config("join_near_dagger", ["task=join_far"]))
    assert SB3Backend().problems(resolved, target) == []


def test_a_run_spent_entirely_on_dagger_has_no_rollout_size() -> None:
    resolved, scenario = resolve(formation())
    backend = SB3Backend()
    backend.start(resolved, scenario, None, seed=0)
    try:
        # one world of 3 slots, n_steps 16: a PPO rollout is 48 rows
        assert backend.rollout_size() == (48, "n_steps 16 x 3 rows")
        backend.imitation_steps = 95  # DAgger leaves one step of the 96 to PPO
        assert backend.rollout_size() == (48, "n_steps 16 x 3 rows")
        for imitation in (96, 200):  # DAgger takes the whole budget
            backend.imitation_steps = imitation
            assert backend.rollout_size() is None, imitation
    finally:
        backend.close()


def _actor(policy) -> dict[str, torch.Tensor]:
    prefixes = ("mlp_extractor.policy_net.", "action_net.")
    return {k: v.clone() for k, v in policy.state_dict().items() if k.startswith(prefixes)}


def test_a_new_model_starts_from_the_actor_of_its_init_from_model(tmp_path) -> None:
    resolved, scenario = resolve(formation(seed=1))
    first = SB3Backend()
    first.start(resolved, scenario, None, seed=1)
    try:
        path = tmp_path / "model.zip"
        first.export(path, manifest_of(resolved, scenario, 0))
        trained = _actor(first.model.policy)
    finally:
        first.close()

    fresh_config, _ = resolve(formation(seed=2))
    fresh = SB3Backend()
    fresh.start(fresh_config, scenario, None, seed=2)
    try:
        own = _actor(fresh.model.policy)
    finally:
        fresh.close()
    assert any(not torch.equal(own[k], trained[k]) for k in trained)  # seeds 1 and 2 differ

    warm_config, _ = resolve(formation(seed=2, init_from=str(path)))
    warm = SB3Backend()
    warm.start(warm_config, scenario, None, seed=2)
    try:
        started = _actor(warm.model.policy)
    finally:
        warm.close()
    assert set(started) == set(trained)
    for key, value in trained.items():
        assert torch.equal(started[key], value), key
