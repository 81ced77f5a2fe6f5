"""``_check_resume``: the message naming the changed config fields (first five, then ...)."""

from pathlib import Path

import pytest

from baselines.learned.checkpoints import Checkpoint
from baselines.learned.config import config_yaml, load_train_config
from baselines.learned.pipeline import _check_resume, resolve
from baselines.learned.rundir import RunDirError


def _base() -> dict:
    return {
        "name": "tiny",
        "task": "join_near",
        "task_overrides": ["max_time=2.0"],
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
        "network": {"net_arch": [16, 16]},
        "total_timesteps": 100,
        "evaluation": {"every": 128, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]},
        "checkpoint": {"every": 128, "keep": 5},
    }


def _resolved(raw: dict):
    return resolve(load_train_config(raw))[0]


def _run_dir(tmp_path: Path, raw: dict) -> Path:
    (tmp_path / "config.yaml").write_text(config_yaml(_resolved(raw), "run"), encoding="utf-8")
    return tmp_path


def test_one_changed_field_is_named(tmp_path):
    out = _run_dir(tmp_path, _base())
    mine = _base()
    mine["checkpoint"] = {"every": 128, "keep": 4}
    with pytest.raises(RunDirError) as err:
        _check_resume(_resolved(mine), out, Checkpoint(out / "ckpt", 128))
    assert str(err.value) == (
        f"--resume: the config differs from the run's ({out / 'config.yaml'}) in checkpoint.keep; "
        "only total_timesteps and evaluation.test_seeds may change"
    )


def test_budget_and_test_seeds_may_change(tmp_path):
    out = _run_dir(tmp_path, _base())
    mine = _base()
    mine["total_timesteps"] = 5000
    mine["evaluation"] = dict(mine["evaluation"], test_seeds=[1, 2])
    _check_resume(_resolved(mine), out, Checkpoint(out / "ckpt", 128))  # no eval.json: fine


def test_more_than_five_changes_show_the_first_five_then_dots(tmp_path):
    out = _run_dir(tmp_path, _base())
    mine = _base()
    mine["name"] = "other"
    mine["network"] = {"net_arch": [8]}
    mine["checkpoint"] = {"every": 256, "keep": 4}
    mine["hyperparameters"] = dict(mine["hyperparameters"], n_epochs=2)
    mine["evaluation"] = dict(mine["evaluation"], every=256)
    with pytest.raises(RunDirError) as err:
        _check_resume(_resolved(mine), out, Checkpoint(out / "ckpt", 128))
    # _differences walks keys in sorted order: six paths, of which the sixth is cut
    assert (
        "in checkpoint.every, checkpoint.keep, evaluation.every, hyperparameters.n_epochs, name, ...; "
        in str(err.value)
    )


def test_a_complete_run_needs_a_larger_budget(tmp_path):
    out = _run_dir(tmp_path, _base())
    (out / "eval.json").write_text('{"total_timesteps": 128}', encoding="utf-8")
    with pytest.raises(RunDirError) as err:
        _check_resume(_resolved(_base()), out, Checkpoint(out / "ckpt", 128))
    assert str(err.value) == (
        "--resume: the run is complete at step 128 (eval.json) and total_timesteps is 100; "
        "raise --total-timesteps above 128 to train on"
    )
    # eval.json of an earlier step: the checkpoint is past it, training goes on
    (out / "eval.json").write_text('{"total_timesteps": 64}', encoding="utf-8")
    _check_resume(_resolved(_base()), out, Checkpoint(out / "ckpt", 128))
