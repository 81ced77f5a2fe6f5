"""The whole parser of ``formation-env train`` (``baselines.learned.cli.build_parser``).

Pins every option of the train command as a user sees it: its spelling, its placeholder in the
usage line (the module docstring's usage: ``--total-timesteps N``, ``--seed S``, ``--set
KEY=VALUE``, ``--address ADDR``, ``--resources NAME=AMOUNT[,...]``, ...), its help text (the
docstring promises every option has one; the texts below are the command's published
``--help``), its value type and default (``--backend`` ``sb3``, ``--set`` repeatable, flags
off), the ``--resume | --force`` exclusion, and the description and epilog of ``--help``
(the epilog's example lines kept as written, not re-wrapped).

Truth: the CLI module docstring (usage, defaults, exit status 2 for a bad request) and the
command's ``--help`` text as published.
"""

from __future__ import annotations

import argparse

import pytest

from baselines.learned.cli import build_parser

#: option -> (placeholder in the usage line, help text), in the order of ``--help``.
OPTIONS = {
    "--config": ("CONFIG", "train config: path or name under configs/train/ (e.g. join_near)"),
    "--out": ("OUT", "run directory (default: runs/<config name>)"),
    "--total-timesteps": ("N", "steps to train in total (rounded up to whole rollouts)"),
    "--seed": ("S", "seed of the run"),
    "--eval-episodes": (
        "N",
        "test episodes of the final evaluation (evaluation.test_seeds [A, A+N)); fewer is faster",
    ),
    "--set": (
        "KEY=VALUE",
        "override a train config field (value as YAML); task.KEY=VALUE overrides the task; repeatable",
    ),
    "--resume": (None, "continue the run in --out from its newest checkpoint"),
    "--force": (None, "replace the run in --out"),
    "--quiet": (None, "no progress bar and no per-evaluation lines"),
    "--backend": ("{sb3,rllib}", "sb3 (default) or rllib (task formation, the ray extra)"),
    "--address": ("ADDR", "rllib: join the Ray cluster at HOST:PORT; default a local instance"),
    "--num-env-runners": ("N", "rllib: sampling actors (default 0: the driver samples)"),
    "--resources": (
        "NAME=AMOUNT[,...]",
        "rllib: custom Ray resources each env runner needs, so runners start only on nodes "
        "started with them (ray start --resources '{\"sim\": 2}'); needs --num-env-runners >= 1",
    ),
    "--num-cpus": ("N", "rllib: CPUs of the local Ray instance (default: the core count)"),
}

DESCRIPTION = "Train a policy: a learner task or the shared formation policy."

EPILOG_LINES = (
    "time: a run trains --total-timesteps rounded up to whole rollouts (PPO: n_steps x n_envs",
    "steps; the run prints the rounding). It judges the policy on the validation seeds every",
    "evaluation.every steps and, at the end, on --eval-episodes test episodes beside the",
    "comparison controllers (join_near: 50, the longest part of a short run). A quick trial:",
    "  --total-timesteps 4096 --eval-episodes 5 --set evaluation.every=100000",
    '  --set "evaluation.validation_seeds=[10000, 10003]"',
)


def _actions() -> dict[str, argparse.Action]:
    parser = build_parser()
    return {opt: a for a in parser._actions for opt in a.option_strings if opt.startswith("--")}


def test_the_parser_has_exactly_the_documented_options_besides_help() -> None:
    assert sorted(opt for opt in _actions() if opt != "--help") == sorted(OPTIONS)


@pytest.mark.parametrize("option", sorted(OPTIONS))
def test_every_option_has_its_help_text(option: str) -> None:
    assert _actions()[option].help == OPTIONS[option][1]


@pytest.mark.parametrize("option", sorted(OPTIONS))
def test_every_option_shows_its_placeholder_in_the_usage_line(option: str, monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "400")
    usage = build_parser().format_usage()
    placeholder = OPTIONS[option][0]
    shown = option if placeholder is None else f"{option} {placeholder}"
    assert f"[{shown}]" in usage or f"[{shown} |" in usage or f"| {shown}]" in usage, usage


def test_the_usage_line_lists_the_options_in_order_with_resume_or_force(monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "400")
    usage = build_parser().format_usage()
    assert usage == (
        "usage: train.py [-h] [--config CONFIG] [--out OUT] [--total-timesteps N] [--seed S] "
        "[--eval-episodes N] [--set KEY=VALUE] [--resume | --force] [--quiet] "
        "[--backend {sb3,rllib}] [--address ADDR] [--num-env-runners N] "
        "[--resources NAME=AMOUNT[,...]] [--num-cpus N]\n"
    )


def test_the_help_lists_every_option_with_its_text(monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "400")
    text = build_parser().format_help()
    for option, (placeholder, help_text) in OPTIONS.items():
        shown = option if placeholder is None else f"{option} {placeholder}"
        # a long option's text starts on the next line: compare with whitespace collapsed
        assert f" {shown} {help_text} " in " ".join(text.split()) + " ", (option, text)


def test_the_help_starts_with_the_usage_then_the_description(monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "400")
    blocks = build_parser().format_help().split("\n\n")
    assert blocks[0].startswith("usage: train.py [-h] [--config CONFIG]")
    assert blocks[1] == DESCRIPTION


def test_the_help_ends_with_the_epilog_as_written_line_by_line(monkeypatch) -> None:
    # a narrow terminal would re-wrap a plain epilog; the example lines must stay as written
    monkeypatch.setenv("COLUMNS", "60")
    lines = build_parser().format_help().rstrip("\n").splitlines()
    assert tuple(lines[-len(EPILOG_LINES) :]) == EPILOG_LINES


def test_the_program_name_is_train_py_unless_given() -> None:
    assert build_parser().prog == "train.py"
    assert build_parser("formation-env train").prog == "formation-env train"
    assert build_parser("formation-env train").format_usage().startswith("usage: formation-env train [-h]")


def test_no_option_given_leaves_the_documented_defaults() -> None:
    args = build_parser().parse_args([])
    assert vars(args) == {
        "config": None,
        "out": None,
        "total_timesteps": None,
        "seed": None,
        "eval_episodes": None,
        "set": [],
        "resume": False,
        "force": False,
        "quiet": False,
        "backend": "sb3",
        "address": None,
        "num_env_runners": None,
        "resources": None,
        "num_cpus": None,
    }


def test_the_set_default_is_a_fresh_list_per_parser() -> None:
    first = build_parser().parse_args(["--set", "seed=1"])
    second = build_parser().parse_args([])
    assert first.set == ["seed=1"]
    assert second.set == []


def test_every_option_takes_its_value_as_documented() -> None:
    args = build_parser().parse_args(
        [
            "--config", "join_near", "--out", "runs/x", "--total-timesteps", "4096",
            "--seed", "3", "--eval-episodes", "5", "--set", "seed=1", "--set", "task.max_time=30",
            "--resume", "--quiet", "--backend", "rllib", "--address", "10.0.0.1:6379",
            "--num-env-runners", "2", "--resources", "sim=2,gpu=1", "--num-cpus", "4",
        ]
    )  # fmt: skip
    assert vars(args) == {
        "config": "join_near",
        "out": "runs/x",
        "total_timesteps": 4096,
        "seed": 3,
        "eval_episodes": 5,
        "set": ["seed=1", "task.max_time=30"],
        "resume": True,
        "force": False,
        "quiet": True,
        "backend": "rllib",
        "address": "10.0.0.1:6379",
        "num_env_runners": 2,
        "resources": "sim=2,gpu=1",
        "num_cpus": 4,
    }
    assert build_parser().parse_args(["--force"]).force is True


def test_resume_and_force_together_are_refused_in_one_line(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["--resume", "--force"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err == "train.py: error: argument --force: not allowed with argument --resume (see --help)\n"


def test_an_unknown_backend_is_refused_naming_the_choices(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["--backend", "torch"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err == (
        "train.py: error: argument --backend: invalid choice: 'torch' (choose from sb3, rllib) (see --help)\n"
    ) or err == (
        "train.py: error: argument --backend: invalid choice: 'torch' (choose from 'sb3', 'rllib') (see --help)\n"
    )


@pytest.mark.parametrize("option", ["--config", "--out", "--address", "--resources"])
def test_a_text_option_keeps_its_value_as_a_string(option: str) -> None:
    args = build_parser().parse_args([option, "7"])
    assert getattr(args, option[2:].replace("-", "_")) == "7"
