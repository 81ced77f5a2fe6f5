"""Where a learner starts in drawn episodes (``scenario.tasks.episodes.draw_episode``).

Pins the module docstring's start rules over many seeds:

* ``near`` (join_near): the start is ``start.offset`` m from its free slot (the apex of an
  equilateral triangle on the two slot robots, spacing ``slot.spacing``) in a uniform
  direction: every quadrant around the slot is drawn;
* ``far`` (join_far): the start's nearest incumbent is at a distance inside
  ``start.distance`` (the bisection along the drawn ray from the incumbents' centroid).
"""

from __future__ import annotations

import math

import numpy as np

from formation_env.scenario.tasks.episodes import draw_episode
from formation_env.wrappers import load_task

SEEDS = range(100)


def _positions(plan) -> dict[str, np.ndarray]:
    return {a.name: np.array(a.position, dtype=float) for a in plan.config.agents}


def _slot_offset(plan) -> np.ndarray:
    """Start minus the slot: of the two triangle apexes on the slot robots, the one nearer."""
    pos = _positions(plan)
    first, second = pos[plan.slot.first], pos[plan.slot.second]
    edge = second - first
    normal = np.array([-edge[1], edge[0]]) / math.hypot(*edge)
    start = np.asarray(plan.start, dtype=float)
    apexes = [(first + second) / 2 + k * math.sqrt(3) / 2 * plan.slot.spacing * normal for k in (1, -1)]
    return min((start - a for a in apexes), key=lambda v: math.hypot(*v))


def test_near_starts_lie_the_offset_from_their_slot_in_every_direction():
    task = load_task("join_near")
    low, high = task.start.offset
    offsets = [_slot_offset(draw_episode(task, np.random.default_rng(s))) for s in SEEDS]
    distances = [math.hypot(*v) for v in offsets]
    assert low - 1e-9 <= min(distances) and max(distances) <= high + 1e-9
    quadrants = {int((math.atan2(v[1], v[0]) + math.pi) // (math.pi / 2)) % 4 for v in offsets}
    assert quadrants == {0, 1, 2, 3}


def test_far_starts_have_their_nearest_incumbent_inside_the_start_distance():
    task = load_task("join_far")
    low, high = task.start.distance
    for s in range(30):
        plan = draw_episode(task, np.random.default_rng(s))
        pos = _positions(plan)
        others = np.array([p for name, p in pos.items() if name != plan.learner])
        nearest = float(np.min(np.hypot(*(others - np.asarray(plan.start, dtype=float)).T)))
        assert low - 1e-6 <= nearest <= high + 1e-6, s
