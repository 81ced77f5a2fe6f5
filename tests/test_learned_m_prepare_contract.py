"""``prepare`` (``baselines.learned.pipeline``), the checks before anything is built: a backend's
problems come back as one ``ConfigError`` of kind ``train config`` listing every one; a resumed
run whose config differs from the run's own ``config.yaml`` is refused naming that file and the
changed field, one that differs only in its budget goes on from the newest checkpoint; a run
trained with another backend is refused naming it; without a config only ``--resume`` may
start, and it takes the run's own ``config.yaml``. Nothing is written.

Truth: ``prepare``'s docstring (ConfigError: the config, its task or the backend's problems,
every one; RunDirError: ``out`` cannot be used as asked), the ``--resume`` rule of
``baselines.learned.cli``'s docstring (only ``total_timesteps`` and ``evaluation.test_seeds``
may change) and a run directory laid out by hand as ``baselines.learned.checkpoints`` documents
(``OUT/config.yaml``, ``OUT/checkpoints/step_<N>/state.json``)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from baselines.learned.config import config_yaml, load_train_config, resolve
from baselines.learned.pipeline import prepare
from baselines.learned.rundir import RunDirError
from formation_env.config import ConfigError


def _base() -> dict:
    return {
        "name": "tiny",
        "task": "join_near",
        "task_overrides": ["max_time=2.0"],
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
        "network": {"net_arch": [16, 16]},
        "total_timesteps": 128,
        "evaluation": {"every": 128, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]},
        "checkpoint": {"every": 128, "keep": 5},
    }


class _Backend:
    """A backend that trains learner tasks and reports the problems it is given."""

    name = "toy"
    kinds = ("learner",)

    def __init__(self, problems=()) -> None:
        self._problems = list(problems)

    def problems(self, config, target):
        return list(self._problems)


def _run_dir(tmp_path: Path, backend: str = "toy") -> Path:
    out = tmp_path / "run"
    step = out / "checkpoints" / "step_128"
    step.mkdir(parents=True)
    resolved = resolve(load_train_config(_base()))[0]
    (out / "config.yaml").write_text(config_yaml(resolved, "run"), encoding="utf-8")
    (step / "state.json").write_text(json.dumps({"timesteps": 128, "backend": backend}), encoding="utf-8")
    return out


def _listing(out: Path) -> list[str]:
    return sorted(str(p.relative_to(out)) for p in out.rglob("*"))


def test_every_backend_problem_is_one_train_config_error(tmp_path) -> None:
    out = tmp_path / "run"
    backend = _Backend([("hyperparameters.n_steps", "too small"), ("network.net_arch", "too deep")])
    with pytest.raises(ConfigError) as info:
        prepare(_base(), out, backend)
    assert info.value.kind == "train config"
    assert info.value.problems == [("hyperparameters.n_steps", "too small"), ("network.net_arch", "too deep")]
    assert str(info.value).startswith("invalid train config")
    assert not out.exists()


def test_a_resumed_run_with_another_config_is_refused_naming_the_runs_config(tmp_path) -> None:
    out = _run_dir(tmp_path)
    before = _listing(out)
    mine = _base()
    mine["checkpoint"] = {"every": 128, "keep": 4}
    with pytest.raises(RunDirError) as info:
        prepare(mine, out, _Backend(), resume=True)
    assert str(info.value) == (
        f"--resume: the config differs from the run's ({out / 'config.yaml'}) in checkpoint.keep; "
        "only total_timesteps and evaluation.test_seeds may change"
    )
    assert _listing(out) == before


def test_a_resumed_run_with_a_larger_budget_goes_on_from_its_newest_checkpoint(tmp_path) -> None:
    out = _run_dir(tmp_path)
    mine = _base()
    mine["total_timesteps"] = 512
    resolved, _, checkpoint = prepare(mine, out, _Backend(), resume=True)
    assert resolved.total_timesteps == 512
    assert checkpoint.step == 128 and checkpoint.path == out / "checkpoints" / "step_128"


def test_a_run_of_another_backend_is_resumed_with_that_backend(tmp_path) -> None:
    out = _run_dir(tmp_path, backend="rllib")
    with pytest.raises(RunDirError) as info:
        prepare(_base(), out, _Backend(), resume=True)
    assert (
        str(info.value) == f"--resume: {out} was trained with --backend rllib; resume it with --backend rllib"
    )


def test_without_a_config_only_a_resume_may_start(tmp_path) -> None:
    with pytest.raises(RunDirError) as error:
        prepare(None, tmp_path / "fresh", _Backend())
    assert str(error.value) == "a train config is needed (only --resume can take the run's own)"
    assert not (tmp_path / "fresh").exists()


def test_a_resume_without_a_config_takes_the_runs_own(tmp_path) -> None:
    out = _run_dir(tmp_path)
    resolved, task, checkpoint = prepare(None, out, _Backend(), resume=True)
    assert resolved == resolve(load_train_config(_base()))[0]
    assert task.name == "join_near" and task.max_time == 2.0
    assert checkpoint is not None and checkpoint.step == 128
