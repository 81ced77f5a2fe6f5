"""The batched learner measures equal the per-episode ones, field by field, step by step.

``BatchMeasures`` (the learner vector env's bookkeeping) reimplements
``LearnerMeasures._measure`` over all worlds at once. The same trajectories are fed to both:
a join that reaches its slot, breaks the hold and holds again until success, and a leave
that touches something and then drives clear; every field of every snapshot must agree
(times of success included), in every world of one batch.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_learner_tasks import _join_plan

from formation_env.scenario.tasks import LearnerMeasures
from formation_env.scenario.tasks.learner_batch import BatchMeasures
from formation_env.wrappers import load_task


def _join_trajectory(p: np.ndarray, hold: float) -> list[tuple[np.ndarray, bool]]:
    on = p.copy()
    on[0, 1] -= 0.3  # onto the slot (test_learner_tasks.test_hold_term_pays_while_the_condition_holds)
    half = p.copy()
    half[0, 1] -= 0.15
    steps = [(half, False), (on, False), (on, False), (half, True)]  # a hold broken
    steps += [(on, False)] * (round(hold / 0.1) + 3)  # ... then held to success
    return steps


def _compare(task, plan, names, start, trajectory):
    single = LearnerMeasures(plan, task)
    batch = BatchMeasures(task, 2)
    first = single.reset(names, start, {}, 0.0)
    for w in range(2):
        assert batch.start(w, plan, names, start, {}, 0.0) == first
    for k, (q, touching) in enumerate(trajectory):
        t = round(0.1 * (k + 1), 10)
        expected = dataclasses.asdict(single.update(names, q, {plan.learner: touching}, t))
        got = batch.update(np.concatenate([q, q]), np.array([touching, touching]), np.array([t, t]))
        for w, snapshot in enumerate(got):
            for field, value in dataclasses.asdict(snapshot).items():
                assert value == pytest.approx(expected[field], abs=1e-12), (k, w, field)
    return expected


def test_a_join_with_a_broken_hold_measures_the_same_in_the_batch():
    task = load_task("join_near")
    plan, names, p = _join_plan(task)
    last = _compare(task, plan, names, p, _join_trajectory(p, task.success.hold))
    assert last["success"] and last["time_to_success"] == pytest.approx(0.5)  # the second hold's start


def test_a_leave_with_a_contact_measures_the_same_in_the_batch():
    from test_contact_geometry import _leave_plan

    task, plan, names, p = _leave_plan()
    clear = p.copy()
    clear[0] = [-3.0, 0.0]
    mid = p.copy()
    mid[0] = [-1.0, 0.0]
    last = _compare(task, plan, names, p, [(p, True), (mid, False), (clear, False), (clear, False)])
    assert last["collision_steps"] == 1 and not last["success"]
