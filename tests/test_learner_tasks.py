"""Learner tasks: config validation, episode draws, measures and rewards against hand-worked
geometry (formation_env/config/learner.py, formation_env/scenario/tasks/)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_env import ConfigError
from formation_env.config.learner import LAB_LIDAR, LearnerTaskConfig
from formation_env.scenario.tasks import LearnerMeasures, draw_episode, learner_reward
from formation_env.scenario.tasks.episodes import EpisodePlan, SlotRef, slot_position
from formation_env.wrappers import load_task

SPACING = 0.85  # d + mast_radius with the defaults (0.8 + 0.05), m
SHIPPED = ["join_near", "join_far", "leave", "leave_interior"]


def _error(**fields) -> str:
    with pytest.raises(ConfigError) as info:
        load_task(fields)
    return str(info.value)


# ---------------------------------------------------------------- config validation


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_tasks_load(name: str) -> None:
    task = load_task(name)
    assert task.name == name and task.learner == "nexus_1"


def test_unknown_key_is_named() -> None:
    msg = _error(kind="join", start={"mode": "near"}, max_tme=3)
    assert "max_tme" in msg and "max_time" in msg and msg.startswith("invalid task config")


def test_start_mode_must_fit_the_kind() -> None:
    assert "start.mode" in _error(kind="join", start={"mode": "boundary"})
    assert "start.mode" in _error(kind="leave", start={"mode": "far"})


def test_interior_needs_six_incumbents() -> None:
    assert "interior" in _error(kind="leave", start={"mode": "interior"}, incumbents=[3, 7])


def test_far_start_must_lie_outside_sensing_range() -> None:
    msg = _error(kind="join", start={"mode": "far", "distance": [1.0, 3.0]})
    assert "start.distance" in msg and "1.25" in msg


def test_generated_sections_cannot_be_set() -> None:
    assert "'agents'" in _error(kind="join", start={"mode": "near"}, scenario={"agents": []})


def test_bad_scenario_section_names_its_path() -> None:
    msg = _error(kind="join", start={"mode": "near"}, scenario={"lidar": {"rays": 0}})
    assert "scenario.lidar.rays" in msg


def test_ranges_are_ordered() -> None:
    assert "incumbents" in _error(kind="join", start={"mode": "near"}, incumbents=[5, 3])
    assert "noise_level" in _error(kind="join", start={"mode": "near"}, noise_level=[1.0, 0.5])


def test_unknown_shipped_name_lists_the_tasks() -> None:
    with pytest.raises(ConfigError, match="join_near"):
        load_task("no_such_task")


def test_overrides_are_applied_and_checked() -> None:
    assert load_task("join_near", ["max_time=7"]).max_time == 7.0
    with pytest.raises(ConfigError, match="override max_time=-1"):
        load_task("join_near", ["max_time=-1"])


# ---------------------------------------------------------------- episode draws


def _pairwise(points: np.ndarray) -> np.ndarray:
    return np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))


def _positions(plan: EpisodePlan) -> dict[str, np.ndarray]:
    return {a.name: np.array(a.position) for a in plan.config.agents}


@pytest.mark.parametrize("seed", range(8))
def test_near_start_is_within_offset_of_a_free_slot(seed: int) -> None:
    task = load_task("join_near")
    plan = draw_episode(task, np.random.default_rng(seed))
    xy = _positions(plan)
    incumbents = np.array([xy[a] for a in plan.incumbents])
    assert task.incumbents[0] <= len(incumbents) <= task.incumbents[1]
    # settled: every incumbent has a lattice neighbour at exactly the spacing
    gaps = _pairwise(incumbents) + np.eye(len(incumbents)) * 99
    assert np.allclose(gaps.min(axis=1), SPACING)
    # the slot: SPACING from both robots that define it, no incumbent nearer than that
    slot = plan.slot
    target = slot_position(slot, xy[slot.first], xy[slot.second])
    assert math.dist(target, xy[slot.first]) == pytest.approx(SPACING)
    assert math.dist(target, xy[slot.second]) == pytest.approx(SPACING)
    assert np.hypot(*(incumbents - target).T).min() == pytest.approx(SPACING)
    start = xy[plan.learner]
    assert 0.1 - 1e-9 <= math.dist(start, target) <= 0.4 + 1e-9 or _other_slot_within(start, incumbents)
    assert np.hypot(*(incumbents - start).T).min() >= 0.4  # bodies (0.2 m) do not overlap


def _other_slot_within(start: np.ndarray, incumbents: np.ndarray) -> bool:
    """The start was drawn around another free slot, the one nearest to it was taken."""
    from formation_env.sim.lattice import free_boundary_slots

    return any(
        0.1 - 1e-9 <= math.dist(start, s) <= 0.4 + 1e-9 for s, _ in free_boundary_slots(incumbents, SPACING)
    )


@pytest.mark.parametrize("seed", range(8))
def test_far_start_is_out_of_range_at_the_drawn_distance(seed: int) -> None:
    task = load_task("join_far")
    plan = draw_episode(task, np.random.default_rng(seed))
    xy = _positions(plan)
    incumbents = np.array([xy[a] for a in plan.incumbents])
    nearest = np.hypot(*(incumbents - xy[plan.learner]).T).min()
    assert 2.0 - 1e-6 <= nearest <= 5.0 + 1e-6
    assert nearest - 0.05 > 1.2  # ideal reading beyond neighbor_range: no true neighbour


@pytest.mark.parametrize(("name", "degree"), [("leave", range(6)), ("leave_interior", [6])])
def test_leave_start_site(name: str, degree) -> None:
    task = load_task(name)
    for seed in range(6):
        plan = draw_episode(task, np.random.default_rng(seed))
        xy = _positions(plan)
        start = xy[plan.learner]
        around = sum(abs(math.dist(start, xy[a]) - SPACING) < 1e-6 for a in plan.incumbents)
        assert around in degree


def test_names_skip_the_learner_and_noise_scales_the_lab_level() -> None:
    task = load_task("join_near", ["learner=nexus_3", "noise_level=[0.5, 0.5]", "incumbents=[3, 3]"])
    plan = draw_episode(task, np.random.default_rng(0))
    assert plan.incumbents == ["nexus_1", "nexus_2", "nexus_4"]
    assert plan.config.policy.learner == "nexus_3"
    lidar = plan.config.lidar
    for key, value in LAB_LIDAR.items():
        assert getattr(lidar, key) == pytest.approx(0.5 * value)


def test_draws_are_deterministic() -> None:
    task = load_task("join_far")
    a = draw_episode(task, np.random.default_rng(5))
    b = draw_episode(task, np.random.default_rng(5))
    assert a.config == b.config and a.slot == b.slot


def test_slot_position_is_the_apex_on_the_chosen_side() -> None:
    slot = SlotRef("a", "b", side=1.0, spacing=1.0)
    apex = slot_position(slot, np.array([0.0, 0.0]), np.array([1.0, 0.0]))
    assert apex == pytest.approx([0.5, math.sqrt(3) / 2])
    other = slot_position(SlotRef("a", "b", -1.0, 1.0), np.array([0.0, 0.0]), np.array([1.0, 0.0]))
    assert other == pytest.approx([0.5, -math.sqrt(3) / 2])


# ---------------------------------------------------------------- measures (hand-worked)


def _join_plan(task: LearnerTaskConfig) -> tuple[EpisodePlan, list[str], np.ndarray]:
    """A hand-made triangle of incumbents with the learner 0.3 m off the slot above 2-3."""
    plan0 = draw_episode(task, np.random.default_rng(0))
    names = ["nexus_1", "nexus_2", "nexus_3", "nexus_4"]
    h = SPACING * math.sqrt(3) / 2
    positions = np.array([[0.425, h + 0.3], [0.0, 0.0], [SPACING, 0.0], [0.425, -h]])
    plan = EpisodePlan(
        plan0.config, "nexus_1", names[1:], SlotRef("nexus_2", "nexus_3", 1.0, SPACING), 0.0, positions[0]
    )
    return plan, names, positions


def test_join_measures_by_hand() -> None:
    task = load_task("join_near", ["success.hold=0.3"])
    plan, names, p = _join_plan(task)
    m = LearnerMeasures(plan, task)
    first = m.reset(names, p, {}, 0.0)
    assert first.target == pytest.approx(0.3) and first.progress == 0.0
    assert first.learner_neighbors == 2 and first.learner_within == 0  # 0.3 m off: errors ~0.25
    # learner onto the slot, nexus_4 pushed 0.1 m down: incumbent edges 2-4, 3-4 stretch
    q = p.copy()
    q[0, 1] -= 0.3
    q[3, 1] -= 0.1
    s = m.update(names, q, {}, 0.1)
    assert s.progress == pytest.approx(0.3) and s.target == pytest.approx(0.0, abs=1e-12)
    assert s.peak_displacement == pytest.approx(0.1) and s.displacement_growth == pytest.approx(0.1)
    stretched = math.hypot(0.425, SPACING * math.sqrt(3) / 2 + 0.1) - SPACING
    assert s.peak_edge_error == pytest.approx(stretched)
    assert s.learner_within == 2 and not s.condition  # incumbent edges are off by 0.094 m
    # nexus_4 back: the condition holds from 0.2 s; success once held 0.3 s (at 0.5 s)
    q[3, 1] += 0.1
    times = [0.2, 0.3, 0.4, 0.5, 0.6]
    snaps = [m.update(names, q, {}, t) for t in times]
    assert [x.condition for x in snaps] == [True] * 5
    assert [x.success for x in snaps] == [False, False, False, True, True]
    assert snaps[3].succeeded_now and not snaps[4].succeeded_now
    assert snaps[3].time_to_success == pytest.approx(0.2)
    assert snaps[4].peak_displacement == pytest.approx(0.1) and snaps[4].displacement_growth == 0.0


def test_join_hold_restarts_after_a_break() -> None:
    task = load_task("join_near", ["success.hold=0.2"])
    plan, names, p = _join_plan(task)
    m = LearnerMeasures(plan, task)
    m.reset(names, p, {}, 0.0)
    on = p.copy()
    on[0, 1] -= 0.3
    m.update(names, on, {}, 0.1)
    m.update(names, on, {}, 0.2)
    assert not m.update(names, p, {}, 0.3).condition  # off the slot again
    assert not m.update(names, on, {}, 0.4).success
    assert not m.update(names, on, {}, 0.5).success
    done = m.update(names, on, {}, 0.6)
    assert done.success and done.time_to_success == pytest.approx(0.4)


def test_leave_measures_by_hand() -> None:
    task = load_task("leave")
    plan0 = draw_episode(task, np.random.default_rng(0))
    names = ["nexus_1", "nexus_2", "nexus_3"]
    p = np.array([[0.0, 0.0], [SPACING, 0.0], [SPACING / 2, -SPACING * math.sqrt(3) / 2]])
    plan = EpisodePlan(plan0.config, "nexus_1", names[1:], None, 0.0, p[0])
    m = LearnerMeasures(plan, task)
    first = m.reset(names, p, {}, 0.0)
    assert first.target == pytest.approx(0.8) and first.learner_neighbors == 2
    q = p.copy()
    q[0] = [-0.3, 0.0]  # clearance to nexus_3 grows less than to nexus_2: min is to nexus_3
    s = m.update(names, q, {}, 0.1)
    expected = math.dist(q[0], p[2]) - 0.05
    assert s.target == pytest.approx(expected) and s.progress == pytest.approx(expected - 0.8)
    assert not s.success
    q[0] = [-2.0, 0.0]
    far = m.update(names, q, {}, 0.2)
    assert far.success and far.succeeded_now and far.time_to_success == pytest.approx(0.2)
    assert far.target == pytest.approx(1.3)  # capped at neighbor_range + 0.1


def test_leave_after_a_collision_is_no_success() -> None:
    task = load_task("leave")
    plan0 = draw_episode(task, np.random.default_rng(0))
    names = ["nexus_1", "nexus_2", "nexus_3"]
    p = np.array([[0.0, 0.0], [SPACING, 0.0], [SPACING / 2, -0.7]])
    plan = EpisodePlan(plan0.config, "nexus_1", names[1:], None, 0.0, p[0])
    m = LearnerMeasures(plan, task)
    m.reset(names, p, {}, 0.0)
    hit = m.update(names, p, {"nexus_1": True}, 0.1)
    assert hit.collided and hit.collision_steps == 1
    q = p.copy()
    q[0] = [-3.0, 0.0]
    assert not m.update(names, q, {}, 0.2).success


def test_reward_terms_by_hand() -> None:
    task = load_task("join_near")
    plan, names, p = _join_plan(task)
    m = LearnerMeasures(plan, task)
    m.reset(names, p, {}, 0.0)
    q = p.copy()
    q[0, 1] -= 0.1  # 0.1 m closer to the slot
    q[3, 1] -= 0.02
    s = m.update(names, q, {"nexus_1": True}, 0.1)
    reward, terms = learner_reward(task, s, np.array([0.5, -1.0], np.float32))
    w = task.reward
    assert terms["progress"] == pytest.approx(w.progress * 0.1)
    assert s.slot_error == 0.0  # both slot robots are true neighbours: counted once
    assert terms["error"] == pytest.approx(-w.error * s.learner_abs_error)
    assert terms["displacement"] == pytest.approx(-w.displacement * 0.02)
    assert terms["edge_peak"] == pytest.approx(-w.edge_peak * s.peak_edge_error)
    assert terms["collision"] == -w.collision
    assert terms["effort"] == pytest.approx(-w.effort * 1.25)
    assert terms["time"] == -w.time and terms["success"] == 0.0 and terms["hold"] == 0.0
    assert reward == pytest.approx(sum(terms.values()))
    # the learner's two edges, each 0.2 m short of the slot: e = |p - p_j| - 0.05 - 0.8
    errors = [math.dist(q[0], q[k]) - 0.85 for k in (1, 2)]
    assert s.learner_squared_error == pytest.approx(sum(e * e for e in errors))
    assert s.learner_abs_error == pytest.approx(sum(abs(e) for e in errors))


def test_hold_term_pays_while_the_condition_holds() -> None:
    task = load_task("join_near")
    plan, names, p = _join_plan(task)
    m = LearnerMeasures(plan, task)
    m.reset(names, p, {}, 0.0)
    on = p.copy()
    on[0, 1] -= 0.3  # onto the slot: both learner edges and every incumbent edge exact
    step = m.update(names, on, {}, 0.1)
    _, terms = learner_reward(task, step, np.zeros(2, np.float32))
    assert step.condition and terms["hold"] == task.reward.hold and terms["error"] == pytest.approx(0.0)
    _, terms = learner_reward(task, m.update(names, p, {}, 0.2), np.zeros(2, np.float32))
    assert terms["hold"] == 0.0


def test_running_out_of_range_does_not_escape_the_error_term() -> None:
    task = load_task("join_near")
    plan, names, p = _join_plan(task)
    m = LearnerMeasures(plan, task)
    m.reset(names, p, {}, 0.0)
    q = p.copy()
    q[0] = [0.425, 3.0]  # far above the slot: no true neighbour left
    s = m.update(names, q, {}, 0.1)
    assert s.learner_neighbors == 0 and s.learner_abs_error == 0.0
    expected = 2 * (math.dist(q[0], q[1]) - 0.85)  # to nexus_2 and nexus_3, the slot's robots
    assert s.slot_error == pytest.approx(expected)
    _, terms = learner_reward(task, s, np.zeros(2, np.float32))
    assert terms["error"] == pytest.approx(-task.reward.error * expected)
