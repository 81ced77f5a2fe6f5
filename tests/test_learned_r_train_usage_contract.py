"""``formation-env train``'s usage line shows every option with the placeholder the CLI's
module docstring gives it (``--set KEY=VALUE``, ``--seed S``, ``--resources NAME=AMOUNT[,...]``,
...), and ``--set`` is repeatable, each value kept in order.

Truth: ``baselines.learned.cli``'s module docstring (its usage block and "``--set KEY=VALUE``
overrides a train config field", repeatable per the option's help)."""

from __future__ import annotations

import re

from baselines.learned import cli
from baselines.learned.cli import build_parser


def _documented_placeholders() -> list[tuple[str, str]]:
    usage = cli.__doc__.split("::", 1)[1].split("``--set KEY=VALUE``", 1)[0]
    return re.findall(r"\[(--[a-z-]+) ([A-Z][A-Z=]*(?:\[,\.\.\.\])?)", usage)


def test_the_docstring_lists_the_placeholders_this_test_reads() -> None:
    found = dict(_documented_placeholders())
    assert found["--set"] == "KEY=VALUE" and found["--resources"] == "NAME=AMOUNT[,...]"
    assert {"--total-timesteps", "--seed", "--eval-episodes", "--address", "--num-cpus"} <= set(found)


def test_every_documented_placeholder_is_in_the_usage_line() -> None:
    usage = " ".join(build_parser().format_usage().split())
    for option, placeholder in _documented_placeholders():
        assert re.search(rf"\[{re.escape(option)} {re.escape(placeholder)}\]", usage), (option, usage)


def test_set_is_repeatable_and_keeps_its_values_in_order() -> None:
    args = build_parser().parse_args(["--set", "seed=3", "--set", "task.KEY=1"])
    assert args.set == ["seed=3", "task.KEY=1"]
    assert build_parser().parse_args([]).set == []
