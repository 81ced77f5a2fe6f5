"""``ReturnScaler`` (the rllib env's copy of SB3 ``VecNormalize``'s reward scaling) on a hand-worked
episode: the discounted return per robot, the idle rows padding each step to ``slots`` values,
a joiner's first reward counting as 0, a finished robot's return restarting, the scaled reward
``r / sqrt(var + epsilon)`` clipped to ``[-clip, clip]`` on both sides, and the refusal of more
robots than slots.

Truth: ``baselines.learned.rllib_env.ReturnScaler``'s docstring; the variance is that of every
return value seen so far (SB3's ``RunningMeanStd`` starts from a count of 1e-4, negligible at
the tolerance used), worked by hand below."""

from __future__ import annotations

import math

import pytest

from baselines.learned.rllib_env import ReturnScaler


def test_a_hand_worked_episode_of_two_slots() -> None:
    scaler = ReturnScaler(2, gamma=0.5, clip=10.0, epsilon=0.0)
    # step 1: a alone; returns a=2, pooled with the idle row: [2, 0], var 1
    assert scaler({"a": 2.0}, {}) == pytest.approx({"a": 2.0}, rel=1e-3)
    # step 2: b joins (its reward counts 0); a = 0.5 * 2 + 1 = 2; pooled [2, 0, 2, 0], var 1
    assert scaler({"a": 1.0, "b": 3.0}, {}, {"b"}) == pytest.approx({"a": 1.0, "b": 0.0}, abs=1e-3)
    # step 3: a = 0.5 * 2 + 4 = 5, b = 0 + 2 = 2; pooled [2, 0, 2, 0, 5, 2]: var 101 / 36
    std = math.sqrt(101) / 6
    out = scaler({"a": 4.0, "b": 2.0}, {"a": True})
    assert out == pytest.approx({"a": 4.0 / std, "b": 2.0 / std}, rel=1e-3)
    # step 4: a's row ended, so its return restarts: a = 1; pooled [..., 1, 0]: var 2.5
    assert scaler({"a": 1.0}, {}) == pytest.approx({"a": 1.0 / math.sqrt(2.5)}, rel=1e-3)
    assert scaler.state()["var"] == pytest.approx(2.5, rel=1e-3)
    assert scaler.state()["mean"] == pytest.approx(1.5, rel=1e-3)


def test_the_returns_of_robots_still_running_carry_over_and_reset_clears_them() -> None:
    scaler = ReturnScaler(1, gamma=0.9, epsilon=0.0)
    scaler({"a": 1.0}, {})
    scaler({"a": 1.0}, {})
    assert scaler.returns == pytest.approx({"a": 1.9})
    scaler({"a": 1.0}, {"a": True})
    assert scaler.returns == {}
    scaler({"a": 1.0}, {})
    scaler.reset()
    assert scaler.returns == {}


def test_scaled_rewards_are_clipped_on_both_sides() -> None:
    # the first return 2 pooled with the idle row: [2, 0], var 1, so the scaled reward is 2
    high = ReturnScaler(2, gamma=0.0, clip=0.5, epsilon=0.0)
    assert high({"a": 2.0}, {}) == {"a": 0.5}
    low = ReturnScaler(2, gamma=0.0, clip=0.5, epsilon=0.0)
    assert low({"a": -2.0}, {}) == {"a": -0.5}


def test_the_statistics_round_trip_through_state() -> None:
    scaler = ReturnScaler(2, gamma=0.5)
    scaler({"a": 2.0}, {})
    copy = ReturnScaler(2, gamma=0.5)
    copy.load_state(scaler.state())
    assert copy.state() == scaler.state()
    scaler.reset()  # a checkpoint keeps the statistics; the returns restart
    assert copy({"a": 1.0}, {}) == scaler({"a": 1.0}, {})


def test_more_robots_than_slots_is_refused() -> None:
    with pytest.raises(ValueError, match=r"rewards: 3 robots in one step, the scaler has 2 slots"):
        ReturnScaler(2)({"a": 1.0, "b": 1.0, "c": 1.0}, {})
