"""``formation-env train`` / ``train.py`` between the parser and the run: what ``main`` hands
``run_training`` (the ``--resume`` / ``--force`` flags, the command line, ``echo`` unless
``--quiet``), every line of a refusal with several problems on stderr, the progress bar of the
sb3 backend (only on a terminal, never with ``--quiet``), the ``--out`` default in the help,
``train_command``'s program name, and the loaded train config with ``--seed``,
``--total-timesteps`` and ``--set KEY=VALUE`` applied (checked against the shipped ``join_near``
read by ``load_train_config``).

Truth: ``baselines.learned.cli``'s docstring (``--quiet``: no progress bar and no per-evaluation
lines; ``--out`` defaults to ``runs/<config name>``; exit status 2 with one line per problem;
``--force`` replaces the run in ``--out``, ``--resume`` continues it) and
``SB3Backend(progress=False)``'s documented default. The training itself is replaced by a
stand-in that records its arguments (this file pins the command line, not training)."""

from __future__ import annotations

import io
import shlex

import pytest

import baselines.learned.cli as cli
from baselines.learned.cli import build_parser, main, train_command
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


def test_force_and_resume_reach_the_run_as_given(calls, tmp_path) -> None:
    out = tmp_path / "run"
    assert main(["--config", "join_near", "--out", str(out), "--force", "--quiet"]) == 0
    assert (calls[-1]["force"], calls[-1]["resume"]) == (True, False)
    assert main(["--config", "join_near", "--out", str(out), "--resume", "--quiet"]) == 0
    assert (calls[-1]["force"], calls[-1]["resume"]) == (False, True)
    assert main(["--config", "join_near", "--out", str(out), "--quiet"]) == 0
    assert (calls[-1]["force"], calls[-1]["resume"]) == (False, False)
    assert all(call["out"] == out for call in calls)


def test_the_run_gets_the_command_line_and_echoes_unless_quiet(calls, tmp_path) -> None:
    argv = ["--config", "join_near", "--out", str(tmp_path / "run")]
    assert main(argv, prog="formation-env train") == 0
    assert calls[-1]["command"] == shlex.join(["formation-env", "train", *argv])
    assert calls[-1]["echo"] is print
    assert main([*argv, "--quiet"]) == 0
    assert calls[-1]["command"] == shlex.join(["train.py", *argv, "--quiet"])
    assert calls[-1]["echo"] is None


def test_without_out_the_run_goes_to_runs_and_the_config_name(calls) -> None:
    assert main(["--config", "join_near", "--quiet"]) == 0
    assert calls[-1]["out"].parts == ("runs", "join_near")


def test_every_problem_of_a_refused_config_gets_its_own_stderr_line(calls, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    argv = [
        "--config",
        "join_near",
        "--out",
        str(out),
        "--set",
        "evaluation.every=0",
        "--set",
        "checkpoint.keep=0",
    ]
    assert main(argv) == 2
    assert calls == [] and not out.exists()
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 3, lines
    assert lines[0].startswith("train.py: error: invalid train config") and "(2 problems)" in lines[0]
    rest = sorted(line.strip() for line in lines[1:])
    assert rest[0].startswith("--set checkpoint.keep=0: checkpoint.keep: ")
    assert rest[1].startswith("--set evaluation.every=0: evaluation.every: ")


def test_the_train_command_names_itself_formation_env_train(calls, tmp_path, capsys) -> None:
    assert train_command(["--out", str(tmp_path / "run")]) == 2
    assert capsys.readouterr().err.startswith("formation-env train: error: --config is required")
    assert train_command(["--config", "join_near", "--out", str(tmp_path / "run"), "--quiet"]) == 0
    assert calls[-1]["command"].startswith("formation-env train --config join_near ")


class _Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


@pytest.mark.parametrize(
    ("quiet", "tty", "progress"),
    [(False, True, True), (False, False, False), (True, True, False), (True, False, False)],
)
def test_the_sb3_progress_bar_is_for_a_terminal_and_not_quiet(monkeypatch, quiet, tty, progress) -> None:
    monkeypatch.setattr(cli.sys, "stderr", _Stream(tty))
    argv = ["--config", "join_near", *(["--quiet"] if quiet else [])]
    backend = cli._backend(build_parser().parse_args(argv))
    assert type(backend).__name__ == "SB3Backend"
    assert backend.progress is progress


def test_a_new_sb3_backend_shows_no_progress_bar() -> None:
    from baselines.learned.sb3_backend import SB3Backend

    assert SB3Backend().progress is False
    assert SB3Backend(progress=True).progress is True


def test_the_out_help_gives_its_default() -> None:
    helps = {o: a.help for a in build_parser()._actions for o in a.option_strings}
    assert "default: runs/<config name>" in helps["--out"]
    assert helps["--quiet"] == "no progress bar and no per-evaluation lines"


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
