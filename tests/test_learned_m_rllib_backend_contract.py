"""The rllib backend without a running Ray: a config with an ``imitation`` section is refused
with the advice to run DAgger with SB3 and start from its model, and closing a backend that
started nothing (a new one, or one joining a cluster) stops no Ray instance.

Truth: ``baselines.learned.rllib_backend``'s docstring table (``imitation``: refused, DAgger runs
with SB3, start from its model with ``init_from``) and the backend's ``start`` / ``close``
contract (it stops only the local instance it started); ``stop_ray`` is replaced by a recorder,
so nothing is started or stopped."""

from __future__ import annotations

import pytest

pytest.importorskip("ray")

import baselines.learned.rllib_backend as rllib_backend
from baselines.learned.config import load_train_config, resolve
from baselines.learned.rllib_backend import RLlibBackend


def test_a_dagger_config_is_refused_with_the_way_to_start_from_it() -> None:
    config, scenario = resolve(load_train_config("formation_dagger"))
    problems = RLlibBackend().problems(config, scenario)
    assert (
        "imitation",
        "the rllib backend runs no DAgger; train it with --backend sb3 and start from it (init_from)",
    ) in problems
    assert [field for field, _ in problems].count("imitation") == 1


def test_closing_a_backend_that_started_nothing_stops_no_ray(monkeypatch) -> None:
    stopped = []
    monkeypatch.setattr(rllib_backend, "stop_ray", lambda: stopped.append(True))
    RLlibBackend().close()
    RLlibBackend("10.0.0.1:6379", num_env_runners=1).close()
    assert stopped == []
