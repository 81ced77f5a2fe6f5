"""``formation-env train``'s rllib options: what ``--backend rllib`` hands the RLlib backend, and
the help that marks every rllib-only option as such with its placeholder.

Truth: ``baselines.learned.cli``'s docstring (``--num-cpus N`` sizes the local Ray instance,
``--num-env-runners N`` sampling actors, default 0, ``--resources NAME=AMOUNT[,...]`` custom Ray
resources of each runner, ``--address`` a running cluster) and ``RLlibBackend``'s constructor
(``address``, ``num_env_runners``, ``num_cpus``, ``env_runner_resources``). Building the backend
starts nothing (Ray is not imported here)."""

from __future__ import annotations

import re

import pytest

from baselines.learned.cli import _backend, build_parser

RLLIB_ONLY = ("--address", "--num-env-runners", "--resources", "--num-cpus")


def _rllib(*argv: str):
    pytest.importorskip("ray")
    return _backend(build_parser().parse_args(["--backend", "rllib", *argv]))


def test_the_rllib_options_reach_the_backend_each_in_its_place() -> None:
    backend = _rllib("--num-cpus", "3", "--num-env-runners", "2", "--resources", "sim=2")
    assert type(backend).__name__ == "RLlibBackend"
    assert backend.address is None
    assert backend.num_env_runners == 2
    assert backend.num_cpus == 3
    assert backend.env_runner_resources == {"sim": 2.0}


def test_the_rllib_defaults_are_a_local_instance_sampled_by_the_driver() -> None:
    backend = _rllib()
    assert (backend.address, backend.num_env_runners, backend.num_cpus) == (None, 0, None)
    assert backend.env_runner_resources == {}


def test_an_address_is_kept_and_no_cpu_count_is_asked() -> None:
    backend = _rllib("--address", "10.0.0.1:6379", "--num-env-runners", "1")
    assert (backend.address, backend.num_env_runners, backend.num_cpus) == ("10.0.0.1:6379", 1, None)


def test_every_rllib_only_option_says_so_in_its_help() -> None:
    parser = build_parser()
    helps = {option: action.help for action in parser._actions for option in action.option_strings}
    for option in RLLIB_ONLY:
        assert helps[option].startswith("rllib: "), option


def test_the_resources_and_eval_episodes_placeholders_are_in_the_help() -> None:
    text = build_parser().format_help()
    for usage in ("--resources NAME=AMOUNT[,...]", "--eval-episodes N"):
        assert re.search(rf"{re.escape(usage)}(?![\w=])", text), usage


def test_the_numeric_options_parse_as_integers() -> None:
    args = build_parser().parse_args(
        [
            "--total-timesteps",
            "64",
            "--seed",
            "3",
            "--eval-episodes",
            "5",
            "--num-env-runners",
            "2",
            "--num-cpus",
            "4",
        ]
    )
    values = (args.total_timesteps, args.seed, args.eval_episodes, args.num_env_runners, args.num_cpus)
    assert values == (64, 3, 5, 2, 4)
    assert all(type(v) is int for v in values)
