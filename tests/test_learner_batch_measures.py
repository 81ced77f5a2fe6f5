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


def _onto_slot_with_a_stretched_edge(p: np.ndarray) -> np.ndarray:
    q = p.copy()
    q[0, 1] -= 0.3  # the learner onto its slot: its own edges are right
    q[3, 1] -= 0.1  # nexus_4 pushed down: the incumbent edges 2-4 and 3-4 stretch
    return q


def _held_at(overrides: list[str]) -> dict:
    """The last snapshot (both paths agreeing) of a learner held still on its slot."""
    task = load_task("join_near", ["success.hold=0.0", *overrides])
    plan, names, p = _join_plan(task)
    q = _onto_slot_with_a_stretched_edge(p)
    return _compare(task, plan, names, q, [(q, False), (q, False)])


def test_the_join_condition_s_boundaries_are_strict_for_the_tolerance_and_inclusive_for_neighbours():
    """``|e| < tolerance`` is strict and ``within >= min_neighbors`` inclusive (SuccessConfig),
    in the batch as in ``LearnerMeasures``: an incumbent edge error exactly at the tolerance
    fails the condition, one ulp more tolerance passes it (with ``hold`` 0: success, dated
    at the hold's start, the episode start); exactly ``min_neighbors`` neighbours within pass, one more needed fails."""
    probe = _held_at(["success.tolerance=1.0"])
    edge = probe["peak_edge_error"]  # the incumbent edge's error, the largest: ~0.07 m
    within = probe["learner_within"]
    assert 0.05 < edge < 0.1 and within == 2 and probe["condition"] and probe["success"]
    at_tolerance = _held_at([f"success.tolerance={edge!r}"])
    assert not at_tolerance["condition"] and not at_tolerance["success"]
    above = f"success.tolerance={float(np.nextafter(edge, 1.0))!r}"
    just_above = _held_at([above])
    assert (
        just_above["condition"]
        and just_above["success"]
        and just_above["time_to_success"] == 0.0  # the hold began at the start
    )
    assert _held_at([above, f"success.min_neighbors={within}"])["condition"]
    assert not _held_at([above, f"success.min_neighbors={within + 1}"])["condition"]
