"""How a bad train request names what is wrong: a bad task override found when the run's task
is resolved (``baselines.learned.config.resolve``) is an invalid *task config* of the task's
file, attributed to the override; a bad shorthand value on the train command line is an
invalid *train config* of the config's file, attributed to the option (``--seed -1``), not to
the ``--set`` it stands for.

Truth: ``ConfigError``'s docstring (``str(error)`` names the source file, "with overrides"
when an override is involved, and prefixes each problem with the override that set it; the
first words name the kind) and the CLI's module docstring (a problem of a shorthand's value
names the option; exit status 2, one line on stderr).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from baselines.learned.cli import main
from baselines.learned.config import load_train_config, resolve
from formation_env.config import ConfigError


def test_a_bad_task_override_is_an_invalid_task_config_of_the_task_file() -> None:
    config = load_train_config("join_near", ["task_overrides=[max_time=abc]"])
    with pytest.raises(ConfigError) as exc:
        resolve(config)
    error = exc.value
    assert error.kind == "task config"
    assert error.source is not None and Path(error.source).name == "join_near.yaml"
    assert error.origins == [(("task override", "max_time=abc"),)]
    assert str(error).startswith(
        f"invalid task config ({error.source} with overrides): task override max_time=abc: max_time: "
    )


def test_a_bad_shorthand_is_an_invalid_train_config_named_by_its_option(capsys) -> None:
    assert main(["--config", "join_near", "--seed", "-1", "--out", "/nonexistent/run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert (
        err.startswith("train.py: error: invalid train config (")
        and "join_near.yaml with overrides): " in err
    )
    assert "): --seed -1: seed: " in err and "--set" not in err
