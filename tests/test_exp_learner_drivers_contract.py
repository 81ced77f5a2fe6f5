"""The comparison drivers of a learner task and :func:`evaluate` (``experiments.learner_eval``),
on stand-in envs (nothing is simulated):

* :class:`TeacherDriver` asks the env for its teacher's action with the driver's teacher,
  gain and speed, and returns it as is;
* :func:`comparison_drivers`: ``thesis`` always (the registered ``thesis`` policy), plus
  ``scripted-exit`` for a ``leave`` task, plus the teacher under its comparison name only when
  it teaches the task's kind (``slot`` joins, ``gap`` leaves);
* :func:`evaluate`: one episode per seed, in the order given, with the driver given.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from formation_env.experiments import learner_eval
from formation_env.experiments.learner_eval import (
    ScanPolicyDriver,
    TeacherDriver,
    comparison_drivers,
    evaluate,
)


class _TeacherEnv:
    def __init__(self):
        self.asked = []

    def teacher_action(self, teacher, gain, speed):
        self.asked.append((teacher, gain, speed))
        return np.array([0.25, -0.5], dtype=np.float32)


def test_a_teacher_driver_passes_its_teacher_gain_and_speed():
    env = _TeacherEnv()
    driver = TeacherDriver("gap", gain=2.0, speed=0.3)
    driver.begin(env, 4)  # nothing to do: the env keeps the episode's gap
    assert env.asked == []
    action = driver.action(env, np.zeros(8, np.float32))
    assert env.asked == [("gap", 2.0, 0.3)]
    assert np.array_equal(action, [0.25, -0.5])


def test_a_teacher_driver_defaults_to_the_slot_teacher_with_the_envs_gain_and_speed():
    env = _TeacherEnv()
    TeacherDriver().action(env, np.zeros(8, np.float32))
    assert env.asked == [("slot", None, None)]


def _names(drivers):
    return {name: (d.name if isinstance(d, ScanPolicyDriver) else d) for name, d in drivers.items()}


def test_a_join_task_is_compared_with_the_thesis_controller():
    drivers = comparison_drivers(SimpleNamespace(kind="join"))
    assert _names(drivers) == {"thesis": "thesis"}
    assert drivers["thesis"].options == {}


def test_a_leave_task_is_also_compared_with_the_exit_script():
    drivers = comparison_drivers(SimpleNamespace(kind="leave"))
    assert _names(drivers) == {"thesis": "thesis", "scripted-exit": "scripted-exit"}


@pytest.mark.parametrize(
    ("kind", "teacher", "expected"),
    [
        ("join", "slot", "slot-teacher"),
        ("leave", "gap", "gap-teacher"),
        ("join", "gap", None),  # the gap teacher teaches leaving, not joining
        ("leave", "slot", None),
        ("join", "nope", None),
    ],
)
def test_a_teacher_is_compared_only_on_the_kind_it_teaches(kind, teacher, expected):
    given = TeacherDriver(teacher)
    drivers = comparison_drivers(SimpleNamespace(kind=kind), given)
    extra = {name: d for name, d in drivers.items() if name not in ("thesis", "scripted-exit")}
    assert extra == ({} if expected is None else {expected: given})


def test_the_thesis_comparison_builds_the_registered_thesis_policy(monkeypatch):
    built = []

    class _Policy:
        def reset(self, seed=None):
            built.append(("reset", seed))

    def make_policy(name, env, **options):
        built.append((name, env, options))
        return _Policy()

    monkeypatch.setattr(learner_eval, "make_policy", make_policy)
    env = SimpleNamespace(parallel_env=object())
    comparison_drivers(SimpleNamespace(kind="join"))["thesis"].begin(env, 7)
    assert built == [("thesis", env.parallel_env, {}), ("reset", 7)]


def test_evaluate_runs_one_episode_per_seed_in_order(monkeypatch):
    ran = []

    def run_episode(env, driver, seed):
        ran.append((env, driver, seed))
        return seed * 10

    monkeypatch.setattr(learner_eval, "run_episode", run_episode)
    env, driver = object(), object()
    assert evaluate(env, driver, [3, np.int64(1), 2]) == [30, 10, 20]
    assert ran == [(env, driver, 3), (env, driver, 1), (env, driver, 2)]
    assert all(type(seed) is int for *_, seed in ran)
