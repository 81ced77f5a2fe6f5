"""``BatchMeasures.update`` equals ``LearnerMeasures.update`` bit for bit on jostled worlds.

The module docstring of ``scenario.tasks.learner_batch`` promises that every batched snapshot
is the one ``LearnerMeasures`` gives for that world. The older comparison tests keep the
incumbents still on their lattice; here every robot of every world takes a random walk (so
incumbent edges stretch, break and close, incumbents move in x and y, the slot's robots leave
and re-enter the learner's range), worlds of one batch have different sizes (from 4 robots to
more than ``_PADDED_MAX + 1``), and every field of every snapshot must be equal exactly.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from formation_env.scenario.tasks import LearnerMeasures, draw_episode
from formation_env.scenario.tasks.learner_batch import BatchMeasures
from formation_env.wrappers import load_task


def _worlds(task, seeds):
    out = []
    for s in seeds:
        plan = draw_episode(task, np.random.default_rng(s))
        names = [a.name for a in plan.config.agents]
        start = np.array([a.position for a in plan.config.agents], float)
        out.append((plan, names, start))
    return out


def _run(task, worlds, steps: int, scale: float, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    batch = BatchMeasures(task, len(worlds))
    singles = []
    positions = []
    for w, (plan, names, start) in enumerate(worlds):
        single = LearnerMeasures(plan, task)
        first = single.reset(names, start, {}, 0.0)
        assert batch.start(w, plan, names, start, {}, 0.0) == first
        singles.append(single)
        positions.append(start.copy())
    last = []
    for k in range(steps):
        t = round(0.1 * (k + 1), 10)
        touching = rng.random(len(worlds)) < 0.3
        for q in positions:
            q += rng.normal(0.0, scale, q.shape)
        got = batch.update(np.concatenate(positions), touching, np.full(len(worlds), t))
        last = []
        for w, (plan, names, _) in enumerate(worlds):
            expected = singles[w].update(names, positions[w], {plan.learner: bool(touching[w])}, t)
            a, b = dataclasses.asdict(got[w]), dataclasses.asdict(expected)
            assert a == b, (k, w, {f: (a[f], b[f]) for f in a if a[f] != b[f]})
            last.append(a)
    return last


@pytest.mark.parametrize("spread", [0.02, 0.15])
def test_jostled_join_worlds_of_different_sizes_measure_the_same(spread: float) -> None:
    task = load_task("join_near", ["incumbents=[3, 9]", "rotation_deg=[0, 60]"])
    worlds = _worlds(task, range(6))
    sizes = {len(names) for _, names, _ in worlds}
    assert min(sizes) <= 8 and len(sizes) > 1
    last = _run(task, worlds, steps=12, scale=spread, seed=1)
    # the walk really did move the incumbents and stretch their edges
    assert all(s["peak_displacement"] > 0 and s["peak_edge_error"] > 0 for s in last)


def test_jostled_join_worlds_with_more_than_the_padded_width() -> None:
    task = load_task("join_near", ["incumbents=[8, 10]"])
    worlds = _worlds(task, range(3))
    assert max(len(names) for _, names, _ in worlds) - 1 > 7
    _run(task, worlds, steps=8, scale=0.1, seed=2)


@pytest.mark.parametrize("spread", [0.03, 0.2])
def test_jostled_leave_worlds_measure_the_same(spread: float) -> None:
    task = load_task("leave", ["incumbents=[3, 9]", "rotation_deg=[0, 60]"])
    worlds = _worlds(task, range(5))
    last = _run(task, worlds, steps=12, scale=spread, seed=3)
    assert all(s["peak_displacement"] > 0 for s in last)


def test_far_join_worlds_measure_the_same() -> None:
    task = load_task("join_far", ["incumbents=[3, 8]"])
    _run(task, _worlds(task, range(4)), steps=6, scale=0.1, seed=4)


def test_an_incumbent_edge_exactly_at_the_reach_counts_in_the_batch_too() -> None:
    from formation_env.scenario.tasks.episodes import EpisodePlan

    task = load_task("leave")
    base = draw_episode(task, np.random.default_rng(0)).config
    plan = EpisodePlan(base, "nexus_1", ["nexus_2", "nexus_3"], None, 0.0, np.zeros(2))
    names = ["nexus_1", "nexus_2", "nexus_3"]
    # nexus_2 and nexus_3 exactly neighbor_range + mast_radius = 1.25 m apart: an edge, |e| 0.4
    start = np.array([[0.6, 3.0], [0.0, 0.0], [1.0, 0.0]])
    there = np.array([[0.6, 3.0], [0.0, 0.0], [1.25, 0.0]])
    single = LearnerMeasures(plan, task)
    batch = BatchMeasures(task, 1)
    assert batch.start(0, plan, names, start, {}, 0.0) == single.reset(names, start, {}, 0.0)
    got = batch.update(there, np.array([False]), np.array([0.1]))[0]
    expected = single.update(names, there, {}, 0.1)
    assert got == expected
    assert got.peak_edge_error == pytest.approx(0.4) and got.edge_peak_growth == pytest.approx(0.4 - 0.15)
