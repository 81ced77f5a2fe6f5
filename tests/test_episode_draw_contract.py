"""The whole of one learner-episode draw (``scenario.tasks.episodes.draw_episode``).

Pins what the module docstring promises for every start mode: the incumbent count drawn
uniformly over the inclusive range, the lattice orientation drawn from ``rotation_deg`` (every
lattice edge at that bearing modulo 60 deg, for join and leave alike), the noise level and the
lidar it scales (added to the task's own lidar values), the leave sites (boundary: fewer than
six lattice neighbours, interior: six; no slot), the join slot (the free slot nearest the
start, on the correct side), the scenario built (agent order, names, ``world.max_time``,
``policy``), and the full text of each refusal. Geometry is checked against hand-worked
lattice facts (spacing 0.85 m = d 0.8 + mast 0.05 with the defaults), not against the code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_env import ConfigError
from formation_env.config.learner import LAB_LIDAR
from formation_env.scenario.tasks.episodes import EpisodePlan, draw_episode, slot_position
from formation_env.sim.lattice import free_boundary_slots
from formation_env.wrappers import load_task

SPACING = 0.85  # d + mast_radius with the defaults, m


def _task(kind: str, start: dict, **fields):
    return load_task({"kind": kind, "start": start, **fields})


def _xy(plan: EpisodePlan) -> dict[str, np.ndarray]:
    return {a.name: np.array(a.position, float) for a in plan.config.agents}


def _edge_bearings(points: np.ndarray) -> list[float]:
    """Bearings (deg, modulo 60) of every pair of points exactly one spacing apart."""
    out = []
    for i in range(len(points)):
        for j in range(len(points)):
            if i != j and abs(math.dist(points[i], points[j]) - SPACING) < 1e-9:
                d = points[j] - points[i]
                out.append(math.degrees(math.atan2(d[1], d[0])) % 60.0)
    return out


def _assert_bearing(points: np.ndarray, deg: float) -> None:
    bearings = _edge_bearings(points)
    assert bearings, "no lattice edge at the spacing"
    for b in bearings:
        assert min(abs(b - deg), 60.0 - abs(b - deg)) < 1e-6, (b, deg)


# ---------------------------------------------------------------- what is drawn


@pytest.mark.parametrize("kind, start", [("join", {"mode": "near"}), ("leave", {"mode": "boundary"})])
def test_incumbent_count_is_uniform_over_the_inclusive_range(kind, start) -> None:
    task = _task(kind, start, incumbents=[3, 5])
    counts = {len(draw_episode(task, np.random.default_rng(s)).incumbents) for s in range(30)}
    assert counts == {3, 4, 5}


def test_a_single_incumbent_count_is_always_drawn() -> None:
    task = _task("join", {"mode": "near"}, incumbents=[4, 4])
    for s in range(5):
        plan = draw_episode(task, np.random.default_rng(s))
        assert plan.incumbents == ["nexus_2", "nexus_3", "nexus_4", "nexus_5"]
        assert len(plan.config.agents) == 5


@pytest.mark.parametrize(
    "kind, start", [("join", {"mode": "near"}), ("join", {"mode": "far"}), ("leave", {"mode": "boundary"})]
)
def test_the_lattice_is_rotated_by_the_drawn_orientation(kind, start) -> None:
    task = _task(kind, start, rotation_deg=[40.0, 40.0], incumbents=[4, 6])
    for s in range(4):
        plan = draw_episode(task, np.random.default_rng(s))
        xy = _xy(plan)
        robots = [xy[a] for a in plan.incumbents]
        if kind == "leave":  # the learner stands on the lattice too
            robots.append(xy[plan.learner])
        _assert_bearing(np.array(robots), 40.0)


def test_orientations_spread_over_the_rotation_range() -> None:
    task = _task("leave", {"mode": "boundary"}, rotation_deg=[0.0, 50.0], incumbents=[3, 3])
    seen = []
    for s in range(12):
        plan = draw_episode(task, np.random.default_rng(s))
        xy = _xy(plan)
        robots = np.array([xy[a] for a in [plan.learner, *plan.incumbents]])
        b = _edge_bearings(robots)
        assert max(b) - min(b) < 1e-6 or max(b) - min(b) > 60 - 1e-6  # one orientation per draw
        seen.append(b[0])
    assert all(-1e-6 <= b <= 50.0 + 1e-6 or b > 60 - 1e-6 for b in seen)
    assert max(seen) - min(seen) > 10.0


def test_noise_level_is_drawn_in_range_and_scales_the_lab_lidar() -> None:
    task = _task("join", {"mode": "near"}, noise_level=[0.25, 0.75])
    levels = []
    for s in range(8):
        plan = draw_episode(task, np.random.default_rng(s))
        assert 0.25 <= plan.noise_level <= 0.75
        for key, value in LAB_LIDAR.items():
            assert getattr(plan.config.lidar, key) == pytest.approx(plan.noise_level * value, rel=1e-12)
        levels.append(plan.noise_level)
    assert max(levels) - min(levels) > 0.1


def test_noise_adds_to_the_tasks_own_lidar_values() -> None:
    scenario = {"lidar": {"noise_std": 0.01, "rays": 90}}
    plan = draw_episode(
        _task("join", {"mode": "near"}, noise_level=[0.5, 0.5], scenario=scenario), np.random.default_rng(0)
    )
    lidar = plan.config.lidar
    assert plan.noise_level == 0.5
    assert lidar.noise_std == pytest.approx(0.01 + 0.001)
    assert lidar.noise_rel == pytest.approx(0.005)
    assert lidar.dropout == pytest.approx(0.01)
    assert lidar.bearing_std == pytest.approx(0.00175)
    assert lidar.rays == 90


def test_zero_noise_leaves_the_lidar_ideal_or_as_the_task_set_it() -> None:
    plan = draw_episode(_task("join", {"mode": "near"}, noise_level=[0.0, 0.0]), np.random.default_rng(0))
    assert plan.noise_level == 0.0
    for key in LAB_LIDAR:
        assert getattr(plan.config.lidar, key) == 0.0
    scenario = {"lidar": {"noise_std": 0.01}}
    plan = draw_episode(
        _task("join", {"mode": "near"}, noise_level=[0.0, 0.0], scenario=scenario), np.random.default_rng(0)
    )
    assert plan.config.lidar.noise_std == 0.01 and plan.config.lidar.dropout == 0.0


# ---------------------------------------------------------------- the scenario built


@pytest.mark.parametrize(
    "kind, start", [("join", {"mode": "near"}), ("join", {"mode": "far"}), ("leave", {"mode": "boundary"})]
)
def test_the_scenario_lists_the_learner_first_then_the_incumbents(kind, start) -> None:
    task = _task(
        kind,
        start,
        learner="nexus_2",
        incumbents=[3, 3],
        name="my_task",
        description="some words",
        max_time=7.5,
        others={"name": "thesis", "options": {}},
    )
    plan = draw_episode(task, np.random.default_rng(3))
    names = [a.name for a in plan.config.agents]
    assert names == ["nexus_2", "nexus_1", "nexus_3", "nexus_4"]
    assert plan.learner == "nexus_2" and plan.incumbents == ["nexus_1", "nexus_3", "nexus_4"]
    assert plan.config.name == "my_task" and plan.config.description == "some words"
    assert plan.config.world.max_time == 7.5
    assert plan.config.policy.name == "thesis" and plan.config.policy.learner == "nexus_2"
    assert plan.config.events == [] or not plan.config.events
    start_xy = np.array(plan.config.agents[0].position)
    assert isinstance(plan.start, np.ndarray) and plan.start.dtype == np.float64 and plan.start.shape == (2,)
    assert np.array_equal(plan.start, start_xy)
    # the incumbents stand exactly on the lattice: each has a neighbour at the spacing
    inc = np.array([a.position for a in plan.config.agents[1:]])
    gaps = np.hypot(*(inc[:, None, :] - inc[None, :, :]).transpose(2, 0, 1)) + 99 * np.eye(len(inc))
    assert np.allclose(gaps.min(axis=1), SPACING, atol=1e-12)


def test_a_learner_with_a_high_index_leaves_the_low_names_to_incumbents() -> None:
    plan = draw_episode(
        _task("join", {"mode": "near"}, learner="nexus_9", incumbents=[3, 3]), np.random.default_rng(0)
    )
    assert plan.incumbents == ["nexus_1", "nexus_2", "nexus_3"]


# ---------------------------------------------------------------- leave starts


def _leave_starts(task, episodes: int):
    """``(plan, learner start, incumbents one spacing away)`` of seeds 0, 1, ..., ``episodes - 1``."""
    for seed in range(episodes):
        plan = draw_episode(task, np.random.default_rng(seed))
        xy = _xy(plan)
        start = xy[plan.learner]
        yield plan, start, sum(abs(math.dist(start, xy[a]) - SPACING) < 1e-9 for a in plan.incumbents)


def test_a_boundary_start_is_never_the_centre_of_a_hexagon() -> None:
    # 6 incumbents + the learner: the centre (6 neighbours) and a hexagon around it (3 each)
    task = _task("leave", {"mode": "boundary"}, incumbents=[6, 6])
    starts = set()
    for plan, start, around in _leave_starts(task, 30):
        assert around == 3
        assert plan.slot is None
        assert np.array_equal(plan.start, start)
        starts.add((round(start[0], 6), round(start[1], 6)))
    assert len(starts) >= 4  # the site is drawn among the six boundary sites


def test_an_interior_start_has_six_neighbours_and_no_slot() -> None:
    task = _task("leave", {"mode": "interior"}, incumbents=[6, 8])
    for s in range(6):
        plan = draw_episode(task, np.random.default_rng(s))
        xy = _xy(plan)
        start = xy[plan.learner]
        around = sum(abs(math.dist(start, xy[a]) - SPACING) < 1e-9 for a in plan.incumbents)
        assert around == 6 and plan.slot is None


# ---------------------------------------------------------------- join starts and slots


@pytest.mark.parametrize("start", [{"mode": "near"}, {"mode": "far"}])
def test_the_join_slot_is_the_free_slot_nearest_the_start(start) -> None:
    task = _task("join", start, incumbents=[3, 6], rotation_deg=[0.0, 90.0])
    for s in range(6):
        plan = draw_episode(task, np.random.default_rng(s))
        xy = _xy(plan)
        inc = np.array([xy[a] for a in plan.incumbents])
        free = [p for p, _ in free_boundary_slots(inc, SPACING)]
        nearest = min(free, key=lambda p: math.dist(p, plan.start))
        slot = plan.slot
        assert slot.spacing == pytest.approx(SPACING) and slot.side in (1.0, -1.0)
        assert slot.first in plan.incumbents and slot.second in plan.incumbents
        # the slot's position, on its side of its two robots, is that free slot
        assert slot_position(slot, xy[slot.first], xy[slot.second]) == pytest.approx(nearest, abs=1e-9)
        # and it is empty: no incumbent nearer than the spacing
        assert np.hypot(*(inc - nearest).T).min() == pytest.approx(SPACING)


def test_near_starts_lie_the_offset_from_a_slot_and_clear_every_body() -> None:
    task = _task("join", {"mode": "near", "offset": [0.3, 0.3]}, incumbents=[3, 5])
    for s in range(8):
        plan = draw_episode(task, np.random.default_rng(s))
        xy = _xy(plan)
        inc = np.array([xy[a] for a in plan.incumbents])
        free = [p for p, _ in free_boundary_slots(inc, SPACING)]
        assert min(abs(math.dist(p, plan.start) - 0.3) for p in free) < 1e-9
        assert np.hypot(*(inc - plan.start).T).min() >= 2 * 0.2 + 0.02


def test_far_starts_have_the_drawn_distance_to_the_nearest_incumbent() -> None:
    task = _task("join", {"mode": "far", "distance": [3.0, 3.0]}, incumbents=[3, 5])
    directions = []
    for s in range(8):
        plan = draw_episode(task, np.random.default_rng(s))
        xy = _xy(plan)
        inc = np.array([xy[a] for a in plan.incumbents])
        assert np.hypot(*(inc - plan.start).T).min() == pytest.approx(3.0, abs=1e-6)
        d = plan.start - inc.mean(axis=0)
        directions.append(math.atan2(d[1], d[0]))
    assert max(directions) - min(directions) > 1.0  # drawn in every direction, not one


def test_far_start_low_end_at_the_sensing_range_is_refused_in_full() -> None:
    with pytest.raises(ConfigError) as info:
        _task("join", {"mode": "far", "distance": [1.25, 3.0]})
    assert str(info.value) == (
        "invalid task config: start.distance: low end 1.25 m is within sensing range "
        "(neighbor_range + mast_radius = 1.25 m); a far start must exceed it"
    )
    assert info.value.problems[0][0] == "start.distance"
    plan = draw_episode(_task("join", {"mode": "far", "distance": [1.26, 1.26]}), np.random.default_rng(0))
    xy = _xy(plan)
    inc = np.array([xy[a] for a in plan.incumbents])
    assert np.hypot(*(inc - plan.start).T).min() == pytest.approx(1.26, abs=1e-6)


def test_near_start_that_cannot_clear_the_bodies_is_refused_in_full() -> None:
    with pytest.raises(ConfigError) as info:
        _task("join", {"mode": "near", "offset": [0.0, 0.05]}, scenario={"formation": {"distance": 0.1}})
    assert str(info.value) == (
        "invalid task config: start.offset: no start within (0.0, 0.05) m of a free slot clears the incumbents"
    )
    assert info.value.problems == [
        ("start.offset", "no start within (0.0, 0.05) m of a free slot clears the incumbents")
    ]


@pytest.mark.parametrize("mode, degrees", [("boundary", range(6)), ("interior", [6])])
def test_leave_sites_in_an_uneven_formation_are_classed_by_their_true_neighbours(mode, degrees) -> None:
    # 14 robots: the centre, a hexagon, the six sqrt(3)-ring sites and one more: the formation
    # is not point-symmetric, and the hexagon site next to the extra one has six neighbours.
    task = _task("leave", {"mode": mode}, incumbents=[13, 13], rotation_deg=[0.0, 0.0])
    interior_seen = set()
    for s, (_, start, around) in enumerate(_leave_starts(task, 40)):
        assert around in degrees, (s, around)
        interior_seen.add((round(start[0], 6), round(start[1], 6)))
    if mode == "interior":
        assert len(interior_seen) == 2  # the centre and the hexagon site beside the extra robot
