"""The batched learner measures when the learner starts out of its slot robots' range
(``scenario.tasks.learner_batch.BatchMeasures``).

Pins: with the learner 3 m and then 1 m above the slot (the slot's robots not its
neighbours, so the slot error ``| |p_j - learner| - mast - d |`` of each slot robot counts),
then on the slot, every field of every world's snapshot equals
:class:`LearnerMeasures`' (the per-episode reference), step by step; the slot error is
positive while the slot robots are out of range and 0 once they are neighbours.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_learner_tasks import _join_plan

from formation_env.scenario.tasks import LearnerMeasures
from formation_env.scenario.tasks.learner_batch import BatchMeasures
from formation_env.wrappers import load_task


def test_a_join_from_out_of_range_measures_the_same_in_the_batch():
    task = load_task("join_near")
    plan, names, p = _join_plan(task)  # the learner 0.3 m above its slot
    far, mid, on = p.copy(), p.copy(), p.copy()
    far[0, 1] += 2.7
    mid[0, 1] += 0.7
    on[0, 1] -= 0.3
    single = LearnerMeasures(plan, task)
    batch = BatchMeasures(task, 2)
    first = single.reset(names, far, {}, 0.0)
    assert first.learner_neighbors == 0 and first.slot_error > 0.0
    for w in range(2):
        assert batch.start(w, plan, names, far, {}, 0.0) == first
    errors = []
    for k, q in enumerate([far, mid, on]):
        t = round(0.1 * (k + 1), 10)
        expected = dataclasses.asdict(single.update(names, q, {}, t))
        errors.append(expected["slot_error"])
        got = batch.update(np.concatenate([q, q]), np.array([False, False]), np.array([t, t]))
        for w, snapshot in enumerate(got):
            for field, value in dataclasses.asdict(snapshot).items():
                assert value == pytest.approx(expected[field], abs=1e-12), (k, w, field)
    assert errors[0] > errors[1] > 0.0 and errors[2] == 0.0
