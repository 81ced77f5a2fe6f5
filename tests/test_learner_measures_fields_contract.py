"""Every field of ``LearnerMeasures`` snapshots on small hand-built worlds.

Pins the definitions of ``scenario/tasks/learner.py``'s module docstring and of
``MeasuresSnapshot``: the first snapshot (progress and growths 0, no success time, a contact at
the reset instant not counted as a collision step), rows looked up by name (the world's
``names`` need not be in plan order), only incumbent-incumbent edges in ``peak_edge_error``,
only the learner's own contacts in ``collision_steps``, running maxima and their growths,
``learner_*`` sums over the learner's true neighbours, ``slot_error`` only for slot robots out
of range, ``target``/``progress`` for join and leave (clearance capped at
``neighbor_range + 0.1``), and robots missing from the world. Defaults: d 0.8 m, mast 0.05 m,
neighbor_range 1.2 m, so an edge exists up to a centre distance of 1.25 m and
``e = |p_i - p_j| - 0.85``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from formation_env.scenario.tasks import LearnerMeasures, draw_episode
from formation_env.scenario.tasks.episodes import EpisodePlan, SlotRef
from formation_env.wrappers import load_task

S = 0.85
H = S * math.sqrt(3) / 2


def _e(a, b) -> float:
    return math.dist(a, b) - S


def _join(hold: float = 3.0):
    task = load_task("join_near", [f"success.hold={hold}"])
    base = draw_episode(task, np.random.default_rng(0)).config
    plan = EpisodePlan(
        base,
        "nexus_1",
        ["nexus_2", "nexus_3", "nexus_4"],
        SlotRef("nexus_2", "nexus_3", 1.0, S),
        0.0,
        np.zeros(2),
    )
    # rows deliberately not in plan order: the learner is row 1
    names = ["nexus_3", "nexus_1", "nexus_4", "nexus_2"]
    xy = {"nexus_2": [0.0, 0.0], "nexus_3": [S, 0.0], "nexus_4": [S / 2, -H], "nexus_1": [S / 2, H + 0.3]}
    return task, plan, names, xy


def _arr(names, xy) -> np.ndarray:
    return np.array([xy[n] for n in names], float)


def test_the_first_snapshot_of_a_join() -> None:
    task, plan, names, xy = _join()
    m = LearnerMeasures(plan, task)
    first = m.reset(names, _arr(names, xy), {"nexus_1": True}, 2.5)
    e = _e(xy["nexus_1"], xy["nexus_2"])  # the same to nexus_3; nexus_4 is 1.77 m away
    assert dataclasses.asdict(first) == pytest.approx(
        {
            "time": 2.5,
            "condition": False,
            "success": False,
            "succeeded_now": False,
            "time_to_success": None,
            "peak_displacement": 0.0,
            "peak_edge_error": 0.0,
            "displacement_growth": 0.0,
            "edge_peak_growth": 0.0,
            "learner_neighbors": 2,
            "learner_within": 0,
            "learner_squared_error": 2 * e * e,
            "learner_abs_error": 2 * e,
            "slot_error": 0.0,
            "collided": True,
            "collision_steps": 0,  # a contact at the reset instant is no collision step
            "target": 0.3,
            "progress": 0.0,
        },
        abs=1e-12,
    )
    assert m.last is first


def test_join_steps_field_by_field() -> None:
    task, plan, names, xy = _join(hold=0.2)
    m = LearnerMeasures(plan, task)
    m.reset(names, _arr(names, xy), {}, 0.0)
    # step 1: the learner onto its slot, nexus_4 pushed (0.06, -0.08): displaced 0.1 m
    q = dict(xy, nexus_1=[S / 2, H], nexus_4=[S / 2 + 0.06, -H - 0.08])
    s1 = m.update(names, _arr(names, q), {"nexus_2": True, "nexus_1": False}, 0.1)
    peak = max(_e(q["nexus_4"], q["nexus_2"]), _e(q["nexus_4"], q["nexus_3"]))  # 0.0994 m
    assert s1.time == 0.1 and not s1.collided and s1.collision_steps == 0  # others' contacts ignored
    assert s1.peak_displacement == pytest.approx(0.1) and s1.displacement_growth == pytest.approx(0.1)
    assert s1.peak_edge_error == pytest.approx(peak) and s1.edge_peak_growth == pytest.approx(peak)
    assert s1.learner_neighbors == 2 and s1.learner_within == 2
    assert s1.learner_squared_error == pytest.approx(0.0, abs=1e-24)
    assert s1.target == pytest.approx(0.0, abs=1e-12) and s1.progress == pytest.approx(0.3)
    assert not s1.condition  # an incumbent edge is off by more than the tolerance
    # step 2: nexus_4 half way back (0.03, -0.04): peaks keep, the edges are within 0.05
    q2 = dict(q, nexus_4=[S / 2 + 0.03, -H - 0.04])
    s2 = m.update(names, _arr(names, q2), {"nexus_1": True}, 0.2)
    assert s2.collided and s2.collision_steps == 1
    assert s2.peak_displacement == pytest.approx(0.1) and s2.displacement_growth == 0.0
    assert s2.peak_edge_error == pytest.approx(peak) and s2.edge_peak_growth == 0.0
    assert s2.condition and not s2.success and s2.time_to_success is None
    assert s2.progress == pytest.approx(0.0, abs=1e-12)
    # steps 3, 4: held 0.1 s, then 0.2 s = hold: success at 0.4 s, timed from 0.2 s
    s3 = m.update(names, _arr(names, q2), {}, 0.3)
    assert s3.condition and not s3.success and s3.collision_steps == 1
    s4 = m.update(names, _arr(names, q2), {}, 0.4)
    assert s4.success and s4.succeeded_now and s4.time_to_success == pytest.approx(0.2)
    # step 5: condition broken, success latched, the learner 0.1 m off the slot
    q5 = dict(q2, nexus_1=[S / 2, H + 0.1])
    s5 = m.update(names, _arr(names, q5), {}, 0.5)
    assert s5.success and not s5.succeeded_now and not s5.condition
    assert s5.time_to_success == pytest.approx(0.2)
    assert s5.target == pytest.approx(0.1) and s5.progress == pytest.approx(-0.1)
    e = _e(q5["nexus_1"], q5["nexus_2"])
    assert s5.learner_abs_error == pytest.approx(2 * e) and s5.learner_within == 0


def test_only_learner_edges_out_of_range_count_in_the_slot_error() -> None:
    task, plan, names, xy = _join()
    m = LearnerMeasures(plan, task)
    m.reset(names, _arr(names, xy), {}, 0.0)
    # the learner 1.3 m right of nexus_3: nexus_3 (slot robot) out of range, as is nexus_2
    q = dict(xy, nexus_1=[S + 1.3, 0.0])
    s = m.update(names, _arr(names, q), {}, 0.1)
    assert s.learner_neighbors == 0 and s.learner_abs_error == 0.0 and s.learner_squared_error == 0.0
    assert s.slot_error == pytest.approx((1.3 - S) + (S + 1.3 - S))
    # 1.2 m right: nexus_3 is a neighbour (its error counts there), nexus_2 is not
    q = dict(xy, nexus_1=[S + 1.2, 0.0])
    s = m.update(names, _arr(names, q), {}, 0.2)
    assert s.learner_neighbors == 1 and s.learner_abs_error == pytest.approx(1.2 - S)
    assert s.learner_squared_error == pytest.approx((1.2 - S) ** 2)
    assert s.slot_error == pytest.approx(S + 1.2 - S)
    assert s.target == pytest.approx(math.dist(q["nexus_1"], [S / 2, H]))


def test_a_world_without_a_slot_robot_has_target_zero() -> None:
    task, plan, names, xy = _join()
    names = ["nexus_1", "nexus_2", "nexus_4"]  # nexus_3 (a slot robot) is absent
    m = LearnerMeasures(plan, task)
    first = m.reset(names, _arr(names, xy), {}, 0.0)
    assert first.target == 0.0
    q = dict(xy, nexus_4=[S / 2 + 0.3, -H + 0.4])
    s = m.update(names, _arr(names, q), {}, 0.1)
    assert s.peak_displacement == pytest.approx(0.5)
    assert s.peak_edge_error == pytest.approx(abs(_e(q["nexus_4"], q["nexus_2"])))
    assert s.slot_error == pytest.approx(0.0)  # nexus_2 is in range; nexus_3 is not there


def _leave():
    task = load_task("leave")
    base = draw_episode(task, np.random.default_rng(0)).config
    plan = EpisodePlan(base, "nexus_1", ["nexus_2", "nexus_3"], None, 0.0, np.zeros(2))
    names = ["nexus_2", "nexus_3", "nexus_1"]
    xy = {"nexus_1": [0.0, 0.0], "nexus_2": [S, 0.0], "nexus_3": [S / 2, -H]}
    return task, plan, names, xy


def test_leave_steps_field_by_field() -> None:
    task, plan, names, xy = _leave()
    m = LearnerMeasures(plan, task)
    first = m.reset(names, _arr(names, xy), {"nexus_1": True}, 0.0)
    assert first.target == pytest.approx(0.8) and first.slot_error == 0.0
    assert first.collision_steps == 0 and first.learner_neighbors == 2 and first.learner_within == 2
    assert not first.condition
    # 0.3 m left: clearance to nexus_3 (1.03 m) is the minimum, both still neighbours
    q = dict(xy, nexus_1=[-0.3, 0.0])
    s = m.update(names, _arr(names, q), {}, 0.1)
    clearance = math.dist(q["nexus_1"], xy["nexus_3"]) - 0.05
    assert s.target == pytest.approx(clearance) and s.progress == pytest.approx(clearance - 0.8)
    assert s.learner_neighbors == 2 and not s.condition and s.slot_error == 0.0
    # beyond every robot's range: success now, timed now; the clearance is capped at 1.3 m
    q = dict(xy, nexus_1=[-2.0, 0.0])
    s2 = m.update(names, _arr(names, q), {}, 0.2)
    assert s2.learner_neighbors == 0 and s2.condition and s2.success and s2.succeeded_now
    assert s2.time_to_success == pytest.approx(0.2)
    assert s2.target == pytest.approx(1.3) and s2.progress == pytest.approx(1.3 - clearance)
    assert s2.peak_displacement == 0.0 and s2.peak_edge_error == pytest.approx(0.0, abs=1e-12)


def test_leave_just_outside_range_and_with_no_incumbent_left() -> None:
    task, plan, names, xy = _leave()
    m = LearnerMeasures(plan, task)
    m.reset(names, _arr(names, xy), {}, 0.0)
    # nearest incumbent at 1.26 m: clearance 1.21 m (under the cap), no neighbour
    q = dict(xy, nexus_1=[S / 2, -H - 1.26])
    s = m.update(names, _arr(names, q), {}, 0.1)
    assert s.learner_neighbors == 0 and s.success and s.target == pytest.approx(1.21)
    # a world with only the learner: clearance is the cap
    lone = LearnerMeasures(plan, task)
    first = lone.reset(["nexus_1"], np.zeros((1, 2)), {}, 0.0)
    assert first.target == pytest.approx(1.3) and first.success and first.succeeded_now
    assert first.peak_displacement == 0.0 and first.peak_edge_error == 0.0
    s = lone.update(["nexus_1"], np.ones((1, 2)), {}, 0.1)
    assert s.peak_displacement == 0.0 and s.peak_edge_error == 0.0 and s.learner_neighbors == 0
    assert s.displacement_growth == 0.0 and s.edge_peak_growth == 0.0
    assert s.success and not s.succeeded_now and s.time_to_success == 0.0 and s.progress == 0.0


def test_incumbents_out_of_each_others_range_have_no_edge_error() -> None:
    task, plan, names, _ = _leave()
    xy = {"nexus_1": [0.0, 0.0], "nexus_2": [1.0, 0.0], "nexus_3": [-1.0, 0.0]}  # 2 m apart
    m = LearnerMeasures(plan, task)
    first = m.reset(names, _arr(names, xy), {}, 0.0)
    assert first.peak_edge_error == 0.0 and first.learner_neighbors == 2
    q = dict(xy, nexus_2=[1.0, 0.2])
    s = m.update(names, _arr(names, q), {}, 0.1)
    assert s.peak_edge_error == 0.0 and s.edge_peak_growth == 0.0
    assert s.peak_displacement == pytest.approx(0.2)
    assert s.learner_abs_error == pytest.approx(abs(math.hypot(1.0, 0.2) - S) + abs(1.0 - S))
    # two incumbents exactly at the reach (1.25 m centre distance) share an edge: |e| 0.4 m
    q = dict(xy, nexus_3=[-0.25, 0.0])
    s = m.update(names, _arr(names, q), {}, 0.2)
    assert s.peak_edge_error == pytest.approx(0.4) and s.edge_peak_growth == pytest.approx(0.4)


def test_a_leave_that_touched_something_never_succeeds() -> None:
    task, plan, names, xy = _leave()
    m = LearnerMeasures(plan, task)
    m.reset(names, _arr(names, xy), {}, 0.0)
    hit = m.update(names, _arr(names, xy), {"nexus_1": True}, 0.1)
    assert hit.collided and hit.collision_steps == 1
    q = dict(xy, nexus_1=[-3.0, 0.0])
    s = m.update(names, _arr(names, q), {}, 0.2)
    assert s.learner_neighbors == 0 and not s.condition and not s.success and s.collision_steps == 1
