"""Learner-task evaluation (``formation_env.experiments.learner_eval``) on hand-made inputs.

Pins, without running a simulation:

* :class:`ScanPolicyDriver`: builds the named policy on ``env.parallel_env`` with its options,
  hands it only the learner's own scan, and returns the command in units of ``max_speed``
  clipped to ``[-1, 1]`` on both sides (the ``Driver`` contract), as float32;
* :func:`run_episode`: one ``reset(seed)``, ``begin`` after it, steps until terminated or
  truncated, the return summed, and every :class:`EpisodeResult` field taken from the last
  step's info;
* :func:`summarize`: the exact figures of a hand-worked set of results (Wilson interval of
  the successes, the median time to success over the successes only, means and medians of
  the disturbance, the share of episodes with a collision), and NaN where undefined.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_env.experiments import learner_eval
from formation_env.experiments.benchmark.stats import wilson_interval
from formation_env.experiments.learner_eval import EpisodeResult, ScanPolicyDriver, run_episode, summarize


class _FakePolicy:
    def __init__(self, command):
        self.command = command
        self.seen: list[dict] = []
        self.seeds: list[int | None] = []

    def reset(self, seed=None):
        self.seeds.append(seed)

    def act(self, observations):
        self.seen.append(observations)
        return {agent: np.asarray(self.command, dtype=np.float64) for agent in observations}


class _FakeSingleAgentEnv:
    """What a driver reads of a SingleAgentEnv: the learner, its scan, max speed, the env."""

    learner = "nexus_3"
    max_speed = 0.5

    def __init__(self):
        self.parallel_env = object()
        self.learner_scan = np.linspace(0.1, 1.0, 8, dtype=np.float32)


@pytest.fixture
def built(monkeypatch):
    """Records make_policy calls of learner_eval and returns one fake policy per call."""
    calls = []

    def fake_make_policy(name, env, **options):
        policy = _FakePolicy(options.pop("command"))
        calls.append((name, env, options, policy))
        return policy

    monkeypatch.setattr(learner_eval, "make_policy", fake_make_policy)
    return calls


@pytest.mark.parametrize(
    ("command", "want"),
    [
        ([0.25, -0.1], [0.5, -0.2]),  # inside: divided by max_speed 0.5
        ([0.9, 0.2], [1.0, 0.4]),  # above max_speed: clipped to +1
        ([-2.0, 0.5], [-1.0, 1.0]),  # below -max_speed: clipped to -1; exactly max_speed: 1
        ([-0.5, -0.75], [-1.0, -1.0]),
    ],
)
def test_scan_policy_driver_scales_by_max_speed_and_clips_to_minus_one_one(built, command, want):
    env = _FakeSingleAgentEnv()
    driver = ScanPolicyDriver("thesis", command=command, extra=1)
    driver.begin(env, 7)
    ((name, parallel, options, policy),) = built
    assert name == "thesis" and parallel is env.parallel_env and options == {"extra": 1}
    assert policy.seeds == [7]
    action = driver.action(env, observation=None)
    assert action.dtype == np.float32 and action.shape == (2,)
    np.testing.assert_allclose(action, want, rtol=0, atol=1e-7)
    ((given,),) = [list(o.items()) for o in policy.seen]
    assert given[0] == "nexus_3" and given[1] is env.learner_scan  # the learner's own scan only


def test_each_begin_builds_a_fresh_policy(built):
    env = _FakeSingleAgentEnv()
    driver = ScanPolicyDriver("zero", command=[0.0, 0.0])
    driver.begin(env, 1)
    driver.begin(env, 2)
    assert [c[3].seeds for c in built] == [[1], [2]]


class _ScriptedEnv:
    """Three steps of rewards 1.0, 0.5, -0.25, truncated at the third; records every call."""

    def __init__(self, final_info):
        self.calls: list = []
        self.final_info = final_info

    def reset(self, seed=None):
        self.calls.append(("reset", seed))
        self.t = 0
        return np.zeros(3), {}

    def step(self, action):
        self.calls.append(("step", None if action is None else np.asarray(action).tolist()))
        self.t += 1
        reward = (1.0, 0.5, -0.25)[self.t - 1]
        truncated = self.t == 3
        info = self.final_info if truncated else {"is_success": False}
        return np.full(3, self.t), reward, False, truncated, info


class _CountingDriver:
    def __init__(self, env):
        self.env = env

    def begin(self, env, seed):
        env.calls.append(("begin", seed))

    def action(self, env, observation):
        return [float(observation[0]), 0.0]


def test_run_episode_takes_every_result_field_from_the_last_info():
    info = {
        "is_success": True,
        "time_to_success": 4.2,
        "peak_displacement": 0.125,
        "peak_edge_error": 0.03,
        "collision_steps": 2,
        "incumbents": 3,
        "noise_level": 0.5,
    }
    env = _ScriptedEnv(info)
    result = run_episode(env, _CountingDriver(env), 11)
    assert env.calls == [
        ("reset", 11),
        ("begin", 11),
        ("step", [0.0, 0.0]),
        ("step", [1.0, 0.0]),
        ("step", [2.0, 0.0]),
    ]
    assert result == EpisodeResult(
        seed=11,
        success=True,
        time_to_success=4.2,
        peak_displacement=0.125,
        peak_edge_error=0.03,
        collision_steps=2,
        steps=3,
        episode_return=1.25,
        incumbents=3,
        noise_level=0.5,
    )
    assert result.to_dict()["episode_return"] == 1.25 and set(result.to_dict()) == {
        "seed",
        "success",
        "time_to_success",
        "peak_displacement",
        "peak_edge_error",
        "collision_steps",
        "steps",
        "episode_return",
        "incumbents",
        "noise_level",
    }


def _result(seed, success, time_to_success, displacement, edge, collisions, ret):
    return EpisodeResult(seed, success, time_to_success, displacement, edge, collisions, 10, ret, 2, 0.0)


def test_summarize_a_hand_worked_set():
    """Four episodes, three successes at 2, 6 and 3 s (median 3, not counting the failure's
    none), displacements 0.1, 0.2, 0.3, 0.6 (mean 0.3, median 0.25), edge errors 0.01, 0.02,
    0.03, 0.10 (mean 0.04, median 0.025), a collision in one of four, returns 1, 2, 3, 6."""
    results = [
        _result(0, True, 2.0, 0.1, 0.01, 0, 1.0),
        _result(1, False, None, 0.6, 0.10, 5, 6.0),
        _result(2, True, 6.0, 0.2, 0.02, 0, 2.0),
        _result(3, True, 3.0, 0.3, 0.03, 0, 3.0),
    ]
    summary = summarize(results)
    assert set(summary) == {
        "episodes",
        "success_rate",
        "success_ci95",
        "time_to_success_median",
        "peak_displacement_mean",
        "peak_displacement_median",
        "peak_edge_error_mean",
        "peak_edge_error_median",
        "collision_rate",
        "return_mean",
    }
    assert summary["episodes"] == 4 and summary["success_rate"] == 0.75
    # Wilson 3 of 4: centre (0.75 + 1.96^2/8) / (1 + 1.96^2/4) = 0.6275, half-width 0.3269
    assert summary["success_ci95"] == pytest.approx([0.3006, 0.9544], abs=1e-4)
    assert summary["success_ci95"] == list(wilson_interval(3, 4))
    assert summary["time_to_success_median"] == 3.0
    assert summary["peak_displacement_mean"] == pytest.approx(0.3)
    assert summary["peak_displacement_median"] == pytest.approx(0.25)
    assert summary["peak_edge_error_mean"] == pytest.approx(0.04)
    assert summary["peak_edge_error_median"] == pytest.approx(0.025)
    assert summary["collision_rate"] == 0.25 and summary["return_mean"] == 3.0


def test_summarize_is_nan_where_undefined():
    failed = summarize([_result(0, False, None, 0.2, 0.01, 0, -1.0)])
    assert failed["success_rate"] == 0.0 and math.isnan(failed["time_to_success_median"])
    assert failed["success_ci95"] == pytest.approx([0.0, 0.7935], abs=1e-4)  # Wilson 0 of 1
    empty = summarize([])
    assert empty["episodes"] == 0 and empty["success_ci95"] == [0.0, 1.0]
    for name in ("success_rate", "time_to_success_median", "peak_displacement_mean", "collision_rate"):
        assert math.isnan(empty[name]), name
