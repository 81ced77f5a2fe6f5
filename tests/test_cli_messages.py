"""What ``formation-env`` tells a user: one-line errors that close their quotes, config problems
one per line, ``--set`` problems named by their ``--set``, unwritable ``--out``, help texts."""

from __future__ import annotations

import argparse
import os
import re

import pytest

from formation_env.cli import build_parser, main

SHORT = ["--set", "world.max_time=3", "--quiet"]


def _stderr_lines(capsys) -> list[str]:
    captured = capsys.readouterr()
    return captured.err.strip("\n").splitlines()


def _balanced(text: str) -> bool:
    """Every quote closes: an even number of ' (apostrophes inside words aside) and of "."""
    quotes = re.sub(r"(?<=[A-Za-z])'(?=[A-Za-z])", "", text)
    return quotes.count("'") % 2 == 0 and quotes.count('"') % 2 == 0


def test_balanced_quote_check_can_fail():
    assert _balanced("unknown mode 'x'; expected 'thesis' or 'robust'")
    assert _balanced("the robot's scan")
    assert not _balanced("expected 'thesis' or 'robust")


# ------------------------------------------------------------------ --out that cannot be written


@pytest.mark.parametrize("command", ["run", "reproduce", "scan"])
def test_out_under_a_regular_file_is_one_line_and_exit_2(tmp_path, capsys, command):
    blocker = tmp_path / "results"
    blocker.write_text("a regular file, not a directory")
    out = blocker / "sub"
    args = {
        "run": ["run", "basic_4", "--out", str(out), *SHORT],
        "reproduce": ["reproduce", "--only", "basic_4", "--out", str(out), "--quiet"],
        "scan": ["scan", "--out", str(out / "scan.png")],
    }[command]
    assert main(args) == 2
    lines = _stderr_lines(capsys)
    assert len(lines) == 1, lines
    assert lines[0].startswith("formation-env: error: --out: cannot write ")
    assert lines[0].endswith(f"{blocker} is a file, not a directory")
    assert blocker.read_text() == "a regular file, not a directory"


def test_out_that_is_a_regular_file_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    out.write_text("keep me")
    assert main(["run", "basic_4", "--out", str(out), "--force", *SHORT]) == 2
    (line,) = _stderr_lines(capsys)
    assert line == f"formation-env: error: --out: cannot write {out}: it exists and is not a directory"
    assert out.read_text() == "keep me"


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores permission bits")
@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_out_in_a_read_only_directory_is_one_line_and_exit_2(tmp_path, capsys, command):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        out = locked / "run"
        args = {
            "run": ["run", "basic_4", "--out", str(out), *SHORT],
            "reproduce": ["reproduce", "--only", "basic_4", "--out", str(out), "--quiet"],
        }[command]
        assert main(args) == 2
        (line,) = _stderr_lines(capsys)
        assert line == f"formation-env: error: --out: cannot write {out}: permission denied in {locked}"
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)


# ------------------------------------------------------------------ message formatting


@pytest.mark.parametrize(
    "args",
    [
        ["run", "basic_4", "--set", "policy.options.perception=bogus"],  # ValueError ending in a quote
        ["run", "basic_4", "--set", "policy.options.nope=1"],  # TypeError ending in a quote
        ["run", "basic_4", "--policy", "nonsense"],
        ["run", "no_such_config"],
        ["run", "basic_4", "--set", "lidar.rays=abc"],
        ["run", "basic_4", "--set", "world.max_time"],
        ["run", "basic_4", "--seed", "x"],
        ["reproduce", "--only", "nope"],
    ],
)
def test_cli_messages_close_their_quotes(tmp_path, capsys, args):
    assert main([*args, "--out", str(tmp_path / "never"), "--quiet"]) == 2
    lines = _stderr_lines(capsys)
    assert lines and all(_balanced(line) for line in lines), lines
    assert not (tmp_path / "never").exists()


def test_set_problem_names_the_set_not_the_file(tmp_path, capsys):
    assert main(["run", "basic_4", "--set", "lidar.rays=abc", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    (line,) = _stderr_lines(capsys)
    assert "--set lidar.rays=abc: lidar.rays: Input should be a valid integer" in line
    assert "basic_4.yaml with overrides" in line and "in /" not in line


def test_several_config_problems_print_one_per_line_on_stderr(tmp_path, capsys):
    args = ["run", "basic_4", "--set", "lidar.rays=abc", "--set", "lidar.range_max=-1"]
    assert main([*args, "--out", str(tmp_path / "o"), "--quiet"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip("\n").splitlines()
    assert len(lines) == 3, lines
    assert lines[0].startswith("formation-env: error: invalid scenario config") and "2 problems" in lines[0]
    assert lines[1].startswith("  --set lidar.rays=abc: lidar.rays: ")
    assert lines[2].startswith("  --set lidar.range_max=-1: lidar.range_max: ")


def test_scan_robot_count_must_be_positive(capsys):
    with pytest.raises(SystemExit, match="2"):
        main(["scan", "--robots", "0"])
    assert "--robots: expected an integer >= 1, got 0" in capsys.readouterr().err


# ------------------------------------------------------------------ help


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_every_option_of_every_subcommand_has_help():
    commands = _subcommands()
    assert set(commands) == {"run", "reproduce", "benchmark", "scan", "train", "evaluate"}
    for name, parser in commands.items():
        for action in parser._actions:
            assert action.help and action.help != argparse.SUPPRESS, f"{name} {action.dest}: no help"


def test_scan_help_lists_robots_and_out(capsys):
    with pytest.raises(SystemExit, match="0"):
        main(["scan", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--robots ROBOTS robots in the lattice, at least 1 (default 4)" in text
    assert "--out OUT PNG file to write (default runs/scan.png)" in text
