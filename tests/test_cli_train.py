"""``formation-env train`` (an entry point of the baselines package) and ``formation-env
evaluate`` (a model on a learner task beside its comparison controllers)."""

from __future__ import annotations

import importlib.metadata
import json
import sys
from pathlib import Path

import pytest

from formation_env.cli import COMMANDS_GROUP, main

ROOT = Path(__file__).resolve().parent.parent

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    tomllib = pytest.importorskip("tomli")


def _declared_commands() -> dict[str, str]:
    """The ``formation_env.commands`` entry points pyproject.toml declares."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    return dict(project["entry-points"][COMMANDS_GROUP])


@pytest.fixture
def declared_entry_points(monkeypatch):
    """The entry points as pyproject.toml declares them (an editable install's metadata may
    predate them until it is reinstalled)."""
    entries = [importlib.metadata.EntryPoint(n, v, COMMANDS_GROUP) for n, v in _declared_commands().items()]
    original = importlib.metadata.entry_points

    def entry_points(**kwargs):
        return entries if kwargs.get("group") == COMMANDS_GROUP else original(**kwargs)

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)


def test_the_train_command_is_the_trainer_of_the_baselines_package() -> None:
    pytest.importorskip("stable_baselines3")
    from baselines.learned.cli import train_command

    assert _declared_commands() == {"train": "baselines.learned.cli:train_command"}
    assert (
        importlib.metadata.EntryPoint("train", _declared_commands()["train"], COMMANDS_GROUP).load()
        is train_command
    )


def test_formation_env_train_takes_every_option_of_train_py(declared_entry_points, tmp_path, capsys) -> None:
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    assert main(["train", "--config", "join_near", "--set", "n_envs=0", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("formation-env train: error: invalid train config") and "n_envs" in err
    assert not out.exists()
    with pytest.raises(SystemExit, match="0"):
        main(["train", "--help"])
    assert "--resume" in capsys.readouterr().out


def test_train_without_the_train_extra_is_one_line(monkeypatch, capsys) -> None:
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda **kwargs: [])
    assert main(["train", "--config", "join_near"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "formation-env train needs the train extra" in err


def test_evaluate_runs_a_shipped_model_beside_its_comparison_on_the_chosen_seeds(tmp_path, capsys) -> None:
    pytest.importorskip("stable_baselines3")
    report_path = tmp_path / "eval.json"
    # join_near's own observation section is 360 raw readings; the shipped model's manifest
    # (objects encoding) decides what the model sees
    argv = [
        "evaluate",
        "learned:join_near",
        "--task",
        "join_near",
        "--seeds",
        "3-4",
        "--out",
        str(report_path),
    ]
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert (
        lines[0].startswith("policy")
        and lines[1].startswith("learned:join_near")
        and lines[2].startswith("thesis")
    )
    report = json.loads(report_path.read_text())
    assert list(report["results"]) == ["learned:join_near", "thesis"]
    for entry in report["results"].values():
        assert [e["seed"] for e in entry["episodes"]] == [3, 4] and entry["summary"]["episodes"] == 2


def test_evaluate_refuses_an_unknown_task_in_one_line(capsys) -> None:
    assert main(["evaluate", "thesis", "--task", "join_nowhere", "--seeds", "0-0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "join_nowhere" in err
