"""Requests ``train.py`` refuses before building anything: exit status 2 and one stderr line
naming the option (``baselines.learned.cli``'s docstring), nothing written."""

from __future__ import annotations

import re

import pytest

from baselines.learned.cli import build_parser, main, split_sets


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["--config", "join_near", "--num-env-runners", "2"], "--num-env-runners needs --backend rllib"),
        (["--config", "join_near", "--num-cpus", "2"], "--num-cpus needs --backend rllib"),
        (["--config", "join_near", "--address", "auto"], "--address needs --backend rllib"),
        ([], "--config is required (only --resume --out DIR can take the run's own config)"),
        (["--config", "formation", "--set", "task.max_time=3"], "--set task.KEY=VALUE: task formation"),
    ],
)
def test_refused_requests_are_one_line_and_exit_2(argv, line, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"train.py: error: {line}") and err.count("\n") == 1, err
    assert not out.exists()


def test_resume_without_out_needs_a_config(capsys) -> None:
    assert main(["--resume"]) == 2
    assert capsys.readouterr().err.startswith("train.py: error: --config is required")


def test_resume_of_a_folder_without_its_config(tmp_path, capsys) -> None:
    assert main(["--resume", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == (
        f"train.py: error: --resume: {tmp_path} holds no run to resume (no config.yaml)\n"
    )


@pytest.mark.parametrize("argv", [["--num-cpus", "0"], ["--num-cpus", "2", "--address", "127.0.0.1:1"]])
def test_num_cpus_is_for_a_local_ray_instance(argv, tmp_path, capsys) -> None:
    pytest.importorskip("ray")
    assert main(["--config", "formation", "--backend", "rllib", *argv, "--out", str(tmp_path / "r")]) == 2
    assert capsys.readouterr().err == (
        "train.py: error: --num-cpus: an integer >= 1, for a local Ray instance only (not with --address)\n"
    )


def test_the_program_name_prefixes_every_line(tmp_path, capsys) -> None:
    assert main(["--out", str(tmp_path / "r")], prog="formation-env train") == 2
    assert capsys.readouterr().err.startswith("formation-env train: error: --config is required")


def test_parser_errors_are_one_line_with_a_pointer_to_help(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["--resume", "--force"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train.py: error: argument --force: not allowed")
    assert err.endswith(" (see --help)\n")


def test_parser_defaults() -> None:
    args = build_parser().parse_args([])
    assert (args.backend, args.set, args.resume, args.force, args.quiet) == ("sb3", [], False, False, False)
    assert args.address is None and args.num_env_runners is None and args.num_cpus is None
    sets = build_parser().parse_args(["--set", "a=1", "--set", "task.b=2"]).set
    assert sets == ["a=1", "task.b=2"]


def test_split_sets_keeps_task_keys_without_a_value_for_the_train_config() -> None:
    assert split_sets([" task.max_time = 30 ", "task.flag", "seed=1"]) == (
        ["task.flag", "seed=1"],
        ["max_time = 30"],
    )


def test_the_help_documents_every_option_with_its_placeholder() -> None:
    parser = build_parser()
    text = parser.format_help()
    assert "Train a policy: a learner task or the shared formation policy." in text
    usages = ("--total-timesteps N", "--seed S", "--set KEY=VALUE", "--num-env-runners N", "--num-cpus N")
    for usage in (*usages, "--address ADDR"):  # the placeholder itself, not a longer name
        assert re.search(rf"{re.escape(usage)}(?![\w=])", text), usage
    for action in parser._actions:
        assert action.help, action.option_strings
