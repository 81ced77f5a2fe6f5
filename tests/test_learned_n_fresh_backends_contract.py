"""A training backend before ``start()`` (nothing built, no Ray started): its time split is
zero seconds in each of ``env``, ``policy`` and ``update``, its counters are zero, and closing
it does nothing (a run that fails before its backend starts still closes it).

Truth: ``pipeline.Backend``'s protocol (``split``: seconds in ``env``, ``policy``, ``update``
*this session*, added into the run's time split) and the rllib backend's docstring (counters
of env steps, agent steps, rows and iterations trained).
"""

from __future__ import annotations

from baselines.learned.rllib_backend import RLlibBackend
from baselines.learned.sb3_backend import SB3Backend


def test_a_fresh_rllib_backend_has_spent_no_time_and_trained_nothing() -> None:
    backend = RLlibBackend()
    assert backend.split == {"env": 0.0, "policy": 0.0, "update": 0.0}
    assert backend.counters_ == {"env_steps": 0, "agent_steps": 0, "rows": 0, "iterations": 0}


def test_closing_an_rllib_backend_that_never_started_does_nothing() -> None:
    backend = RLlibBackend()
    backend.close()
    backend.close()
    assert backend.algo is None


def test_a_fresh_sb3_backend_has_spent_no_time() -> None:
    backend = SB3Backend()
    assert backend.split == {"env": 0.0, "policy": 0.0, "update": 0.0}
    assert backend.model is None and backend.normalizer is None and backend.trained == 0
