"""``formation-env train`` hands ``run_training`` the train config it loaded, with the
command line's overrides applied (``--seed``, ``--total-timesteps``, ``--set KEY=VALUE``), the
backend it built and the run folder; the training itself is replaced by a stand-in that
records its arguments.

Truth: ``baselines.learned.cli``'s module docstring (``--total-timesteps`` and ``--seed`` are
shorthands for ``--set total_timesteps=N`` / ``--set seed=S``; ``--set`` overrides a train
config field) and the shipped ``join_near`` config read by ``load_train_config``."""

from __future__ import annotations

import pytest

import baselines.learned.cli as cli
from baselines.learned.cli import main
from baselines.learned.config import load_train_config


class _Result:
    def summary_line(self) -> str:
        return "done"


@pytest.fixture
def calls(monkeypatch):
    seen = []

    def fake_run_training(config, out, backend, **kwargs):
        seen.append({"config": config, "out": out, "backend": backend, **kwargs})
        return _Result()

    monkeypatch.setattr(cli, "run_training", fake_run_training)
    return seen


def test_the_run_gets_the_loaded_config_with_the_command_lines_overrides(calls, tmp_path) -> None:
    shipped = load_train_config("join_near")
    argv = ["--config", "join_near", "--out", str(tmp_path / "run"), "--quiet"]
    argv += ["--seed", "7", "--total-timesteps", "4096", "--set", "checkpoint.keep=5"]
    assert main(argv) == 0
    (call,) = calls
    config = call["config"]
    assert type(config) is type(shipped) and config.name == shipped.name == "join_near"
    assert (config.seed, config.total_timesteps, config.checkpoint.keep) == (7, 4096, 5)
    assert config.hyperparameters == shipped.hyperparameters  # the rest as shipped
    assert type(call["backend"]).__name__ == "SB3Backend"
    assert call["out"] == tmp_path / "run"


def test_without_overrides_the_run_gets_the_shipped_config(calls, tmp_path) -> None:
    assert main(["--config", "join_near", "--out", str(tmp_path / "run"), "--quiet"]) == 0
    assert calls[-1]["config"] == load_train_config("join_near")
