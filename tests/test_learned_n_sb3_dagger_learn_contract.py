"""How far the ``sb3`` backend trains inside a run's imitation budget
(``SB3Backend.learn`` with DAgger rounds left), on a stand-in DAgger whose rounds add 32 rows
each: whole rounds until the step count is *at or past* ``until`` (a round that lands exactly
on ``until`` is the last), none when ``until`` is already reached or a signal has asked the
run to stop, and never more than the rounds there are.

Truth: ``SB3Backend.learn``'s docstring (train to ``until`` steps, the boundary at or past it,
or until the flag; whole DAgger rounds inside the imitation budget) and hand-counted rounds.
"""

from __future__ import annotations

import signal
from types import SimpleNamespace

import pytest

from baselines.learned.sb3_backend import SB3Backend
from baselines.learned.signals import StopFlag

ROWS = 32  # rows one stand-in round adds


class _Rounds:
    """A DAgger stand-in: ``rounds`` rounds of ``ROWS`` rows, counted on the model."""

    def __init__(self, model: SimpleNamespace, rounds: int) -> None:
        self.model, self.rounds, self.round = model, rounds, 0

    @property
    def done(self) -> bool:
        return self.round >= self.rounds

    def run_round(self) -> int:
        self.model.num_timesteps += ROWS
        self.round += 1
        return ROWS


def _backend(rounds: int = 5) -> SB3Backend:
    backend = SB3Backend()
    backend.model = SimpleNamespace(num_timesteps=0)
    backend.dagger = _Rounds(backend.model, rounds)
    backend.venv = SimpleNamespace(seconds=0.0)
    return backend


@pytest.mark.parametrize(("until", "rounds"), [(64, 2), (32, 1), (70, 3), (1, 1), (96, 3)])
def test_dagger_runs_whole_rounds_until_the_step_is_at_or_past_until(until: int, rounds: int) -> None:
    backend = _backend()
    backend.learn(until, StopFlag())
    assert backend.dagger.round == rounds
    assert backend.step == rounds * ROWS


def test_learning_to_a_step_already_reached_runs_no_round() -> None:
    backend = _backend()
    backend.learn(64, StopFlag())
    backend.learn(64, StopFlag())
    backend.learn(40, StopFlag())
    assert backend.dagger.round == 2 and backend.step == 64


def test_a_raised_stop_flag_runs_no_round() -> None:
    backend = _backend()
    flag = StopFlag()
    flag.set(signal.SIGINT)
    backend.learn(64, flag)
    assert backend.dagger.round == 0 and backend.step == 0


def test_dagger_stops_after_its_last_round() -> None:
    backend = _backend(rounds=2)
    backend.learn(200, StopFlag())  # the budget's rounds end first; PPO is not asked here
    assert backend.dagger.done and backend.step == 64
