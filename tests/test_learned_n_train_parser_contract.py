"""The integer options of ``formation-env train`` (``baselines.learned.cli.build_parser``).

Pins that every option whose placeholder is a count or a seed (``--total-timesteps N``,
``--seed S``, ``--eval-episodes N``, ``--num-env-runners N``, ``--num-cpus N``) is read as an
``int``, and that a value that is not an integer is refused by the parser: exit status 2 and
one line on stderr naming the option and the value.

Truth: the CLI's module docstring (usage with those placeholders; exit status 2 a bad request,
one line on stderr per problem) and argparse's own wording for a bad ``int``.
"""

from __future__ import annotations

import pytest

from baselines.learned.cli import build_parser

INTEGER_OPTIONS = ("--total-timesteps", "--seed", "--eval-episodes", "--num-env-runners", "--num-cpus")


@pytest.mark.parametrize("option", INTEGER_OPTIONS)
def test_an_integer_option_is_read_as_an_int(option: str) -> None:
    args = build_parser().parse_args([option, "12"])
    value = getattr(args, option[2:].replace("-", "_"))
    assert type(value) is int and value == 12


@pytest.mark.parametrize("option", INTEGER_OPTIONS)
def test_an_integer_option_refuses_a_value_that_is_not_an_integer(option: str, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([option, "two"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"train.py: error: argument {option}: invalid int value: 'two'"), err
