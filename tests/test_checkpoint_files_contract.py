"""Checkpoint folders and model building on tiny hand-built inputs
(``baselines/learned/checkpoints.py``, ``algorithms.build_model``): what a checkpoint folder
holds, its permissions (a normal new directory's, not ``mkdtemp``'s 0o700), replacing a
step's checkpoint, pruning to ``keep``, listing oldest first; a built model's policy and
its hyperparameters as the constructor takes them (``lin_X`` a schedule, lists as tuples).
"""

from __future__ import annotations

import json
import stat

import pytest

pytest.importorskip("stable_baselines3")

from baselines.learned.algorithms import build_model
from baselines.learned.checkpoints import CHECKPOINTS, STATE, list_checkpoints, write_checkpoint
from baselines.learned.config import NetworkConfig
from formation_env.util.atomic import new_directory_mode

CURVE = [{"timesteps": 8.0, "return_mean": 1.5}]


def _saver(text: str):
    def save(folder):
        (folder / "model.txt").write_text(text)

    return save


def test_a_checkpoint_folder_holds_the_backend_state_the_curve_and_state_json(tmp_path) -> None:
    checkpoint = write_checkpoint(tmp_path, 8, _saver("a"), CURVE, {"sessions": 1}, keep=2)
    assert checkpoint.path == tmp_path / CHECKPOINTS / "step_8" and checkpoint.step == 8
    assert sorted(p.name for p in checkpoint.path.iterdir()) == ["learning_curve.csv", "model.txt", STATE]
    assert checkpoint.state == {"sessions": 1, "timesteps": 8}
    assert (checkpoint.path / "learning_curve.csv").read_text().splitlines() == [
        "timesteps,return_mean",
        "8,1.5",
    ]
    assert stat.S_IMODE(checkpoint.path.stat().st_mode) == new_directory_mode()


def test_a_second_checkpoint_of_a_step_replaces_the_first(tmp_path) -> None:
    write_checkpoint(tmp_path, 8, _saver("old"), CURVE, {}, keep=2)
    checkpoint = write_checkpoint(tmp_path, 8, _saver("new"), CURVE, {"again": True}, keep=2)
    assert (checkpoint.path / "model.txt").read_text() == "new"
    assert json.loads((checkpoint.path / STATE).read_text()) == {"again": True, "timesteps": 8}
    assert [p.name for p in (tmp_path / CHECKPOINTS).iterdir()] == ["step_8"]  # nothing left aside


def test_only_the_newest_checkpoints_are_kept_and_listed_oldest_first(tmp_path) -> None:
    for step in (30, 10, 20, 40):
        write_checkpoint(tmp_path, step, _saver(str(step)), CURVE, {}, keep=3)
    (tmp_path / CHECKPOINTS / "step_5").mkdir()  # incomplete: no state.json
    assert [c.step for c in list_checkpoints(tmp_path)] == [20, 30, 40]
    assert list_checkpoints(tmp_path / "nowhere") == []


def test_a_built_model_has_the_plain_policy_and_the_constructor_values() -> None:
    import gymnasium as gym
    from stable_baselines3.common.policies import ActorCriticPolicy

    model = build_model(
        "ppo",
        gym.make("Pendulum-v1"),
        {"n_steps": 16, "batch_size": 16, "learning_rate": "lin_0.002"},
        NetworkConfig(net_arch=[8], activation="relu", log_std_init=-2.0),
    )
    assert type(model.policy) is ActorCriticPolicy
    assert model.n_steps == 16 and model.lr_schedule(0.5) == pytest.approx(0.001)
    assert model.policy.net_arch == [8] and model.policy.log_std.tolist() == [-2.0]
