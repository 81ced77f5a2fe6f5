"""When a contact counts: hand-worked geometry at the contact distance, and the reset instant.

Two bodies of radius r touch when their centres are ``2 r`` apart; pymunk resolves a contact
so that pressed bodies overlap by at most ``collision_slop`` (0.2 mm here: "keep overlap to
well under 1 mm", ``sim/world.py``). The collision flag must follow the geometry exactly at
the boundary (a gap of a tenth of a millimetre is no contact) and pressed bodies must stay
within the slop, far tighter than the few millimetres ``test_world.py`` allows.

A contact present at the reset instant is no collision of the episode: the learner measures
count steps (``collision_steps``) from the first step on, and the metrics count contact
spells that begin after the reset row.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import formation_env
from formation_env.analysis.metrics import collision_count
from formation_env.experiments.rollout import run_episode
from formation_env.scenario.tasks import LearnerMeasures, draw_episode
from formation_env.scenario.tasks.episodes import EpisodePlan
from formation_env.scenario.tasks.learner_batch import BatchMeasures
from formation_env.sim.specs import Arena
from formation_env.sim.world import World
from formation_env.wrappers import load_task

R = 0.2  # RobotSpec.body_radius default, m
SLOP = 2e-4  # the world's collision_slop, m


def _pymunk_overlaps(world: World, name: str) -> bool:
    """pymunk's own shape query: does the body circle overlap anything?"""
    hits = world.space.shape_query(world.robot(name).body_shape)
    return any(p.distance < 0 for hit in hits for p in hit.contact_point_set.points)


@pytest.mark.parametrize("gap", [0.0, 1e-6, 1e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1.1e-2])
def test_resting_bodies_at_or_just_outside_the_contact_distance_do_not_collide(gap):
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (2 * R + gap, 0.0))
    assert world.in_contact() == {"nexus_1": False, "nexus_2": False}  # at placement
    for _ in range(5):
        world.step()
        assert world.in_contact() == {"nexus_1": False, "nexus_2": False}, gap


def test_a_body_cannot_be_placed_just_inside_the_contact_distance():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    with pytest.raises(ValueError, match="overlaps nexus_1"):
        world.add_robot("nexus_2", (2 * R - 1e-4, 0.0))


def _gap_to_wall(world: World) -> float:
    return 1.0 - R - float(world.positions()[0, 0])  # wall at x = 1 m


def test_the_flag_follows_the_gap_to_a_wall_step_by_step():
    """Pressed against a wall (overlap = the slop), then backed off 0.1 mm per step: the flag
    is set exactly while the body overlaps the wall and clears on the first step it does not."""
    world = World(arena=Arena(width=2.0, height=2.0))
    world.add_robot("nexus_1", (0.0, 0.0))
    for _ in range(40):
        world.set_command("nexus_1", (0.6, 0.0))
        world.step()
    pressed = _gap_to_wall(world)
    assert -1.5 * SLOP <= pressed <= -0.5 * SLOP  # the slop, not millimetres
    assert world.in_contact()["nexus_1"] and _pymunk_overlaps(world, "nexus_1")
    seen = []
    for _ in range(30):
        world.set_command("nexus_1", (-0.001, 0.0))  # 0.1 mm per 0.1 s step
        world.step()
        gap = _gap_to_wall(world)
        flag = world.in_contact()["nexus_1"]
        seen.append((round(gap, 6), flag))
        if gap > 1e-6:
            assert not flag, seen
        elif gap < -1e-6:
            assert flag, seen
        assert flag == _pymunk_overlaps(world, "nexus_1") or abs(gap) <= 1e-6, seen
    assert seen[-1][0] > 2e-3 and not seen[-1][1]


def test_bodies_pressed_together_overlap_by_no_more_than_the_slop():
    world = World(arena=Arena(width=2.0, height=2.0))
    world.add_robot("nexus_1", (-0.5, 0.0))
    world.add_robot("nexus_2", (0.5, 0.0))
    worst = math.inf
    for _ in range(60):
        world.set_command("nexus_1", (0.6, 0.0))  # both pushed right, into each other and the wall
        world.set_command("nexus_2", (0.6, 0.0))
        world.step()
        p = world.positions()
        worst = min(worst, 1.0 - R - p[1, 0], float(np.linalg.norm(p[1] - p[0])) - 2 * R)
    assert worst >= -2.5 * SLOP, worst  # well under 1 mm
    assert all(world.in_contact().values())


def test_a_slow_approach_is_flagged_on_the_step_the_bodies_meet():
    """Closing at 2 mm per step from a 3 cm gap: no flag while the gap is open, a flag from
    the step the bodies meet, and no flag a millimetre before."""
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (2 * R + 0.03, 0.0))
    history = []
    for _ in range(25):
        world.set_command("nexus_1", (0.01, 0.0))
        world.set_command("nexus_2", (-0.01, 0.0))
        world.step()
        gap = float(np.linalg.norm(np.subtract(*world.positions()[::-1]))) - 2 * R
        history.append((gap, world.in_contact()["nexus_1"]))
    for gap, flag in history:
        if gap > 1e-6:
            assert not flag, history
        if gap < -1e-6:
            assert flag, history
    assert any(flag for _, flag in history) and not history[0][1]


TOUCHING = {
    "name": "touching",
    "world": {"max_time": 4.0},
    "agents": [
        {"name": "nexus_1", "position": [0.0, 0.0]},
        {"name": "nexus_2", "position": [2 * R, 0.0]},  # exactly touching at reset
        {"name": "nexus_3", "position": [0.0, 3.0]},
    ],
}


class _ApartThenTogether:
    """Steps 0-9 apart (0.05 m/s each), 10-19 still, 20-39 together (0.1 m/s each)."""

    def __init__(self) -> None:
        self.step = 0

    def reset(self, seed=None) -> None:
        self.step = 0

    def act(self, observations):
        k, self.step = self.step, self.step + 1
        v = 0.05 if k < 10 else (0.0 if k < 20 else -0.1)
        return {"nexus_1": (-v, 0.0), "nexus_2": (v, 0.0)}


def test_robots_touching_at_reset_count_only_when_a_new_contact_begins():
    env = formation_env.parallel_env(TOUCHING)
    _, infos = env.reset(seed=0)
    assert not any(info["collision"] for info in infos.values())
    rec = run_episode(env, _ApartThenTogether(), seed=0)
    flags = rec.collisions[:, rec.agents.index("nexus_1")]
    assert not flags[:21].any()  # touching at reset, then apart: no collision
    first = int(np.flatnonzero(flags)[0])
    assert first > 21  # the contact that begins when they are driven back together
    assert collision_count(rec)["per_agent"] == {"nexus_1": 1, "nexus_2": 1, "nexus_3": 0}


def _leave_plan():
    task = load_task("leave")
    plan0 = draw_episode(task, np.random.default_rng(0))
    names = ["nexus_1", "nexus_2", "nexus_3"]
    p = np.array([[0.0, 0.0], [0.85, 0.0], [0.425, -0.7]])
    return task, EpisodePlan(plan0.config, "nexus_1", names[1:], None, 0.0, p[0]), names, p


def test_a_contact_at_the_reset_instant_is_not_a_collision_step():
    task, plan, names, p = _leave_plan()
    m = LearnerMeasures(plan, task)
    start = m.reset(names, p, {"nexus_1": True}, 0.0)
    assert start.collided and start.collision_steps == 0
    assert m.update(names, p, {"nexus_1": True}, 0.1).collision_steps == 1  # still touching: a step
    assert m.update(names, p, {"nexus_1": False}, 0.2).collision_steps == 1
    assert m.update(names, p, {"nexus_1": True}, 0.3).collision_steps == 2


def test_a_contact_at_reset_does_not_spoil_a_leave():
    """The leave task succeeds with no neighbour and no collision step: touching something at
    the reset instant, then driving clear, is a success."""
    task, plan, names, p = _leave_plan()
    m = LearnerMeasures(plan, task)
    m.reset(names, p, {"nexus_1": True}, 0.0)
    q = p.copy()
    q[0] = [-3.0, 0.0]
    assert m.update(names, q, {}, 0.1).success


def test_the_batched_measures_ignore_a_contact_at_reset_too():
    task, plan, names, p = _leave_plan()
    batch = BatchMeasures(task, 2)
    for w in range(2):
        assert batch.start(w, plan, names, p, {"nexus_1": w == 0}, 0.0).collision_steps == 0
    positions = np.concatenate([p, p])
    steps = batch.update(positions, np.array([True, False]), np.array([0.1, 0.1]))
    assert [s.collision_steps for s in steps] == [1, 0]
    q = p.copy()
    q[0] = [-3.0, 0.0]
    steps = batch.update(np.concatenate([q, q]), np.array([False, False]), np.array([0.2, 0.2]))
    assert [s.collision_steps for s in steps] == [1, 0]
    assert not steps[0].success and steps[1].success


class _FakeArbiters:
    """Stands in for the pymunk buffer the contact pass reads: one arbiter per row of
    ``(body id a, body id b, contact count)`` with its first contact's separation, m."""

    def __init__(self, rows: list[tuple[int, int, int]], depths: list[float]) -> None:
        self._ints = np.array(rows, dtype=np.int64).reshape(-1, 3).tobytes()
        self._floats = np.array(depths, dtype=np.float64).tobytes()
        self._float_arr = self._int_arr = None

    def clear(self) -> None:
        pass

    def int_buf(self) -> bytes:
        return self._ints

    def float_buf(self) -> bytes:
        return self._floats


#: Separations of the one contact point, m, and whether it counts (below 1 mm: sim/world.py).
BOUNDARY = [(-2e-4, True), (0.0, True), (9e-4, True), (1.1e-3, False), (5e-3, False), (2e-2, False)]


@pytest.mark.parametrize(("depth", "counts"), BOUNDARY)
def test_a_contact_point_counts_below_one_millimetre_of_separation(monkeypatch, depth, counts):
    """pymunk reports touching shapes only (separation <= 0 in every case tried: circles,
    segments, polygons, walls), so the 1 mm rule is checked on arbiters given by hand, at,
    just inside and just outside it, for the world and for the batched pass of WorldBatch."""
    import pymunk

    from formation_env.sim import batch as batch_module
    from formation_env.sim.batch import AVAILABLE, WorldBatch

    worlds = []
    for _ in range(2):
        world = World()
        world.add_robot("nexus_1", (0.0, 0.0))
        world.add_robot("nexus_2", (3.0, 0.0))
        world.add_robot("nexus_3", (0.0, 3.0))
        worlds.append(world)
    ids = [w._rows().body_ids for w in worlds]
    pair = (int(ids[0][0]), int(ids[0][1]), 1)
    stale = (int(ids[0][2]), int(ids[1][0]), 0)  # a cached arbiter with no contact point
    fake = _FakeArbiters([pair, stale], [depth, -1e-3])
    monkeypatch.setattr(pymunk.batch, "get_space_arbiters", lambda *args: None)
    worlds[0]._batch = fake
    expected = [counts, counts, False]
    assert worlds[0].contact_flags().tolist() == expected
    if AVAILABLE:
        both = WorldBatch(worlds, [w.names for w in worlds])
        both._buffer = fake
        both._data = type("Data", (), {})()
        monkeypatch.setattr(
            batch_module,
            "_chipmunk",
            type("Lib", (), {"cpSpaceEachCachedArbiter": staticmethod(lambda *a: None)}),
        )
        assert both.contact_flags().tolist() == [*expected, False, False, False]
