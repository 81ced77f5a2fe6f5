"""Batched success bookkeeping equals ``LearnerMeasures`` world by world under mixed schedules.

``BatchMeasures`` snapshots (``scenario/tasks/learner_batch.py``) must be bit for bit those of
``LearnerMeasures`` per world. Here the worlds of one batch follow different schedules: join
learners glide onto their slots at different speeds, hold, break the hold or not, touch
something or not; leave learners drive out at different speeds, some after a contact. Each
world's snapshot must equal its single-episode one exactly at every step, and the schedules
must actually produce successes at different times (so the latching, the hold start, the
success time and the collision count are all exercised per world).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from formation_env.scenario.tasks import LearnerMeasures, draw_episode
from formation_env.scenario.tasks.episodes import slot_position
from formation_env.scenario.tasks.learner_batch import BatchMeasures
from formation_env.wrappers import load_task


def _setup(task, seeds):
    worlds = []
    for s in seeds:
        plan = draw_episode(task, np.random.default_rng(s))
        names = [a.name for a in plan.config.agents]
        start = np.array([a.position for a in plan.config.agents], float)
        worlds.append((plan, names, start))
    return worlds


def _compare(task, worlds, positions_at, touching_at, steps):
    batch = BatchMeasures(task, len(worlds))
    singles = []
    for w, (plan, names, start) in enumerate(worlds):
        single = LearnerMeasures(plan, task)
        assert batch.start(w, plan, names, start, {}, 0.0) == single.reset(names, start, {}, 0.0)
        singles.append(single)
    history = []
    for k in range(1, steps + 1):
        t = round(0.1 * k, 10)
        qs = [positions_at(w, k) for w in range(len(worlds))]
        touching = np.array([touching_at(w, k) for w in range(len(worlds))])
        got = batch.update(np.concatenate(qs), touching, np.full(len(worlds), t))
        row = []
        for w, (plan, names, _) in enumerate(worlds):
            expected = singles[w].update(names, qs[w], {plan.learner: bool(touching[w])}, t)
            assert got[w] == expected, (k, w, dataclasses.asdict(got[w]), dataclasses.asdict(expected))
            row.append(got[w])
        history.append(row)
    return history


def test_join_worlds_succeed_at_their_own_times() -> None:
    task = load_task("join_near", ["success.hold=0.3", "incumbents=[3, 6]"])
    worlds = _setup(task, range(5))
    speeds = [1, 2, 3, 4, 2]  # steps to reach the slot
    breaks = {1: 5, 3: 7}  # world -> step at which the learner steps off the slot once
    touches = {2: 4, 4: 9}

    def positions_at(w, k):
        plan, names, start = worlds[w]
        q = start.copy()
        row = {n: i for i, n in enumerate(names)}
        slot = plan.slot
        target = slot_position(slot, start[row[slot.first]], start[row[slot.second]])
        f = min(1.0, k / speeds[w])
        if breaks.get(w) == k:
            f = 0.5
        q[0] = start[0] + f * (target - start[0])
        return q

    history = _compare(task, worlds, positions_at, lambda w, k: touches.get(w) == k, steps=14)
    last = history[-1]
    assert all(s.success for s in last)
    times = [s.time_to_success for s in last]
    assert len({round(t, 6) for t in times}) >= 3
    assert last[2].collision_steps == 1 and last[0].collision_steps == 0
    assert times[1] == pytest.approx(0.6)  # the hold restarted after the break at 0.5 s
    for w in range(len(worlds)):
        assert sum(row[w].succeeded_now for row in history) == 1


def test_leave_worlds_succeed_unless_they_touched_something() -> None:
    task = load_task("leave", ["incumbents=[3, 6]"])
    worlds = _setup(task, range(4))
    speeds = [0.2, 0.35, 0.5, 0.3]  # m per step, away from the incumbents' centroid
    touched = {1: 2}

    def positions_at(w, k):
        start = worlds[w][2]
        q = start.copy()
        centre = start[1:].mean(axis=0)
        away = start[0] - centre
        away = away / max(np.hypot(*away), 1e-9)
        q[0] = start[0] + speeds[w] * k * away
        return q

    history = _compare(task, worlds, positions_at, lambda w, k: touched.get(w) == k, steps=12)
    last = history[-1]
    assert [s.success for s in last] == [True, False, True, True]
    assert last[1].collision_steps == 1
    assert last[2].time_to_success < last[0].time_to_success
    assert all(s.target == pytest.approx(1.3) for s in last)
