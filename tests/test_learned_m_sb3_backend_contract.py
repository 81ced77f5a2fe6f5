"""The SB3 backend's start and log set-up, without training: a run with an ``imitation`` section
counts its DAgger budget (``rounds x samples_per_round`` rows) and has a DAgger phase to run, a
run without one has neither; a DAgger round collects its rows, fits the actor (one finite loss)
and counts the rows as trained; ``attach(out)`` makes the model log TensorBoard events under
``out/tensorboard``; a checkpoint of a run behind ``VecNormalize`` restores its statistics
around the new envs; the rollout figures are SB3's means over its last training episodes (nan
before the first).

Truth: ``SB3Backend``'s docstrings (``attach``: "Log to out/tensorboard"; ``learn``: "whole DAgger
rounds inside the imitation budget"; ``save``: the checkpoint's backend files, among them
``vecnormalize.pkl``; ``rollout``: SB3's means over its last training episodes), the train config's ``ImitationConfig`` (``timesteps`` is rounds x
samples_per_round), SB3's own ``VecNormalize``; tiny hand-picked configs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.learned.checkpoints import Checkpoint
from baselines.learned.config import FormationTrainConfig, resolve
from baselines.learned.sb3_backend import SB3Backend

from train_configs import SHORT_LIDAR

SCENARIO = SHORT_LIDAR


def formation(**fields) -> FormationTrainConfig:
    base = {
        "task": "formation",
        "scenario": SCENARIO,
        "num_worlds": 1,
        "observation": {"encoding": "objects_range", "objects": 5},
        "normalize": {"observations": False, "rewards": False},
        "hyperparameters": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
        "network": {"net_arch": [8], "activation": "tanh"},
        "total_timesteps": 960,
    }
    base.update(fields)
    return FormationTrainConfig.model_validate(base)


def _started(config: FormationTrainConfig, checkpoint=None) -> SB3Backend:
    resolved, scenario = resolve(config)
    backend = SB3Backend()
    backend.start(resolved, scenario, checkpoint, seed=0)
    return backend


def test_an_imitation_run_counts_its_dagger_budget() -> None:
    imitation = {"teacher": "gradient", "rounds": 3, "samples_per_round": 40, "batch_size": 16, "epochs": 1}
    backend = _started(formation(imitation=imitation))
    try:
        assert backend.imitation_steps == 120
        assert backend.dagger is not None and not backend.dagger.done
        assert backend.dagger.spec.rounds == 3
    finally:
        backend.close()


def test_a_run_without_imitation_has_no_dagger_phase() -> None:
    backend = _started(formation())
    try:
        assert backend.imitation_steps == 0 and backend.dagger is None
    finally:
        backend.close()


def test_attach_logs_tensorboard_events_under_the_run(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # nothing may land in the working directory
    out = tmp_path / "run"
    backend = _started(formation())
    try:
        backend.attach(out)
        assert backend.model.logger.get_dir() == str(out / "tensorboard")
        backend.model.logger.record("test/figure", 1.5)
        backend.model.logger.dump(0)
        assert any(p.name.startswith("events.out.tfevents") for p in (out / "tensorboard").iterdir())
        assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    finally:
        backend.close()


def test_a_checkpoint_restores_the_observation_statistics_around_the_new_envs(tmp_path) -> None:
    config = formation(normalize={"observations": True, "rewards": False})
    first = _started(config)
    try:
        rows = first.venv.reset()
        for _ in range(3):  # move the running statistics off their start
            first.normalizer.step_async(np.zeros((first.venv.num_envs, 2), np.float32))
            first.normalizer.step_wait()
        saved_mean = first.normalizer.obs_rms.mean.copy()
        assert rows.shape[1] == saved_mean.shape[0]
        folder = tmp_path / "step_48"
        folder.mkdir()
        first.save(folder)
        (folder / "state.json").write_text('{"timesteps": 48}', encoding="utf-8")
    finally:
        first.close()
    again = _started(config, Checkpoint(folder, 48))
    try:
        assert again.normalizer is not None and again.normalizer.venv is again.venv
        np.testing.assert_array_equal(again.normalizer.obs_rms.mean, saved_mean)
        assert again.normalizer.training is True
    finally:
        again.close()


def test_the_rollout_figures_are_sb3s_means_over_its_training_episodes() -> None:
    from baselines.learned.signals import StopFlag

    backend = _started(formation())
    try:
        before = backend.rollout()
        assert math.isnan(before["return_mean"]) and math.isnan(before["success_rate"])
        backend.learn(48, StopFlag())  # one rollout: n_steps 16 x 3 rows, episodes of 3 steps
        assert backend.step >= 48
        episodes = list(backend.model.ep_info_buffer)
        assert episodes  # 0.3 s episodes end inside the rollout
        figures = backend.rollout()
        assert figures["return_mean"] == pytest.approx(float(np.mean([e["r"] for e in episodes])))
        assert math.isfinite(figures["return_mean"])
    finally:
        backend.close()


def test_a_dagger_round_fits_the_actor_and_counts_its_rows() -> None:
    import torch

    from baselines.learned.signals import StopFlag

    imitation = {"teacher": "gradient", "rounds": 2, "samples_per_round": 30, "batch_size": 16, "epochs": 2}
    backend = _started(formation(imitation=imitation))
    try:
        before = {k: v.clone() for k, v in backend.model.policy.state_dict().items()}
        backend.learn(30, StopFlag())  # the first round's rows
        dagger = backend.dagger
        assert dagger.round == 1 and not dagger.done
        assert backend.step >= 30 and backend.step == sum(len(o) for o in dagger.observations)
        assert len(dagger.losses) == 1 and math.isfinite(dagger.losses[0]) and dagger.losses[0] >= 0
        after = backend.model.policy.state_dict()
        assert not torch.equal(after["action_net.weight"], before["action_net.weight"])  # the actor moved
    finally:
        backend.close()
