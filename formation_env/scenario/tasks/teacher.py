"""Privileged teachers for the learner tasks, for imitation only: the slot teacher (joins) and
the gap teacher (leaves).

Slot teacher
------------

A join episode (:class:`~formation_env.scenario.tasks.episodes.EpisodePlan`) names the slot
the learner is shaped toward: the apex of the equilateral triangle on the edge of two
incumbents (:class:`~formation_env.scenario.tasks.episodes.SlotRef`). The teacher reads the
*true* positions of those two robots from the world (not the learner's scan), so it is not a
policy a robot could run; it is the expert a scan-only student is cloned from (DAgger with a
privileged teacher, ``imitation.teacher: slot`` of a train config).

Its command is a proportional step toward the slot, saturated at the robot's top speed::

    v_world = gain * (slot(first, second) - learner)        (m/s; gain in 1/s)
    v_world <- v_world * max_speed / |v_world|   if |v_world| > max_speed
    command = R(-heading) v_world                           (robot frame, m/s)

A fast, straight approach is what keeps the incumbents still: they react to the joiner as
soon as it is within their ``neighbor_range``, so the shorter it is off its slot the less they
move. On ``join_near``'s held-out seeds 20000-20049 at ``gain`` 5 it joins in all 50 episodes
with a mean peak incumbent displacement of 0.030 m, against 0.064 m for the thesis controller
driving the joiner (``docs/starting-right.md``).

Gap teacher
-----------
A leave from the interior (``leave_interior``) must slip between two of the six neighbours
around the learner (a 0.45 m gap between bodies for a 0.4 m body). At the first step of an
episode the teacher picks the gap (:func:`choose_exit_gap`): of the six gaps between angularly
adjacent nearest incumbents, the one whose outward ray is clearest of the incumbents beyond it.
It then drives through the middle of that gap and on, along the gap's normal, while steering
back onto the gap's perpendicular bisector (the pair moves as it reacts)::

    m = (p_a + p_b) / 2,  e = unit(p_b - p_a),  n = the normal of e pointing away from the start
    v_world = speed * n - gain * ((learner - m) . e) * e      (saturated at max_speed)

On ``leave_interior``'s validation seeds 10000-10029 at ``speed`` 0.55 m/s and ``gain`` 8 1/s it
leaves in all 30 episodes without a contact; the scripted exit collides in half of them.
"""

from __future__ import annotations

import math

import numpy as np

from formation_env.scenario.tasks.episodes import EpisodePlan, slot_position

__all__ = [
    "DEFAULT_GAIN",
    "DEFAULT_GAP_GAIN",
    "DEFAULT_GAP_SPEED",
    "choose_exit_gap",
    "gap_teacher_command",
    "slot_teacher_command",
]

#: Proportional gain of the slot teacher's approach, 1/s (saturates beyond ``max_speed / gain`` m).
DEFAULT_GAIN = 5.0
#: The gap teacher's speed along the gap's normal, m/s.
DEFAULT_GAP_SPEED = 0.55
#: The gap teacher's gain back onto the gap's bisector, 1/s.
DEFAULT_GAP_GAIN = 8.0
#: Incumbents nearer than this to the outward ray of a gap (m, laterally) count against it.
_RAY_CLEARANCE = 0.6


def slot_teacher_command(
    plan: EpisodePlan,
    names: list[str],
    positions: np.ndarray,
    headings: np.ndarray,
    max_speed: float,
    gain: float = DEFAULT_GAIN,
) -> np.ndarray:
    """The teacher's command (module docstring) for the learner of ``plan``.

    Args:
        plan: a join episode (``plan.slot`` set).
        names: the robots in the world, rows of ``positions``/``headings``.
        positions: ``(n, 2)`` world positions, m.
        headings: ``(n,)`` world headings, rad.
        max_speed: the robots' top speed, m/s.
        gain: proportional gain, 1/s (> 0).

    Returns:
        ``(2,)`` float64 command in the learner's frame, m/s, norm at most ``max_speed``; zeros
        when a robot of the slot has left the world.

    Raises:
        ValueError: ``plan`` has no slot (a leave task) or ``gain`` is not positive.
    """
    slot = plan.slot
    if slot is None:
        raise ValueError(f"the slot teacher needs a join task; episode of {plan.learner!r} has no slot")
    if not gain > 0:
        raise ValueError(f"gain must be > 0 (1/s), got {gain!r}")
    row = {name: k for k, name in enumerate(names)}
    if slot.first not in row or slot.second not in row:
        return np.zeros(2)
    k = row[plan.learner]
    target = slot_position(slot, positions[row[slot.first]], positions[row[slot.second]])
    velocity = gain * (target - np.asarray(positions[k], float))
    speed = math.hypot(velocity[0], velocity[1])
    if speed > max_speed:
        velocity *= max_speed / speed
    return _to_body(velocity, float(headings[k]))


def _to_body(velocity: np.ndarray, heading: float) -> np.ndarray:
    c, s = math.cos(heading), math.sin(heading)
    return np.array([c * velocity[0] + s * velocity[1], -s * velocity[0] + c * velocity[1]])


def choose_exit_gap(learner: str, names: list[str], positions: np.ndarray) -> tuple[str, str]:
    """The gap a leaver from the interior goes through: two angularly adjacent robots among the
    six nearest the learner.

    Each gap ``(a, b)`` is scored by the incumbents beyond its midpoint ``m`` within
    :data:`_RAY_CLEARANCE` of the ray from ``m`` along ``n = unit(m - learner)``, each weighing
    ``1 / (1 + distance along the ray)``; the lowest score wins (ties: the first gap counter-
    clockwise from the bearing -pi).

    Args:
        learner: the leaver's id.
        names: the robots in the world, rows of ``positions``.
        positions: ``(n, 2)`` world positions, m.

    Returns:
        The two robots' ids, in counter-clockwise order seen from the learner.

    Raises:
        ValueError: fewer than two other robots.
    """
    positions = np.asarray(positions, float)
    k = names.index(learner)
    others = [j for j in range(len(names)) if j != k]
    if len(others) < 2:
        raise ValueError(f"{learner!r} has {len(others)} other robot(s); a gap needs two")
    offsets = positions[others] - positions[k]
    nearest = [others[i] for i in np.argsort(np.hypot(offsets[:, 0], offsets[:, 1]), kind="stable")[:6]]
    bearing = {
        j: math.atan2(positions[j, 1] - positions[k, 1], positions[j, 0] - positions[k, 0]) for j in nearest
    }
    ring = sorted(nearest, key=lambda j: bearing[j])
    best: tuple[float, int] | None = None
    choice = (ring[0], ring[1])
    for i in range(len(ring)):
        a, b = ring[i], ring[(i + 1) % len(ring)]
        middle = (positions[a] + positions[b]) / 2
        normal = middle - positions[k]
        normal /= max(float(np.hypot(normal[0], normal[1])), 1e-12)
        lateral_axis = np.array([-normal[1], normal[0]])
        score = 0.0
        for j in others:
            if j in (a, b):
                continue
            r = positions[j] - middle
            along = float(r @ normal)
            if along > 0 and abs(float(r @ lateral_axis)) < _RAY_CLEARANCE:
                score += 1.0 / (1.0 + along)
        if best is None or (score, i) < best:
            best, choice = (score, i), (a, b)
    return names[choice[0]], names[choice[1]]


def gap_teacher_command(
    gap: tuple[str, str],
    start: np.ndarray,
    learner: str,
    names: list[str],
    positions: np.ndarray,
    headings: np.ndarray,
    max_speed: float,
    speed: float = DEFAULT_GAP_SPEED,
    gain: float = DEFAULT_GAP_GAIN,
) -> np.ndarray:
    """The gap teacher's command (module docstring) through ``gap``.

    Args:
        gap: the two robots of the gap (:func:`choose_exit_gap`).
        start: the learner's start position (m, ``(2,)``): the side the normal points away from.
        learner: the leaver's id.
        names, positions, headings: the world (rows; m; rad).
        max_speed: top speed, m/s.
        speed: speed along the gap's normal, m/s (> 0).
        gain: gain back onto the gap's bisector, 1/s (>= 0).

    Returns:
        ``(2,)`` float64 command in the learner's frame, m/s, norm at most ``max_speed``; once a
        robot of the gap has left the world, straight on along the start-to-learner direction.

    Raises:
        ValueError: ``speed`` not positive or ``gain`` negative.
    """
    if not speed > 0:
        raise ValueError(f"speed must be > 0 (m/s), got {speed!r}")
    if not gain >= 0:
        raise ValueError(f"gain must be >= 0 (1/s), got {gain!r}")
    positions = np.asarray(positions, float)
    k = names.index(learner)
    here = positions[k]
    if gap[0] in names and gap[1] in names:
        a, b = positions[names.index(gap[0])], positions[names.index(gap[1])]
        middle = (a + b) / 2
        edge = (b - a) / max(float(np.hypot(*(b - a))), 1e-12)
        normal = np.array([-edge[1], edge[0]])
        if normal @ (middle - np.asarray(start, float)) < 0:
            normal = -normal
        velocity = speed * normal - gain * float((here - middle) @ edge) * edge
    else:
        away = here - np.asarray(start, float)
        velocity = speed * away / max(float(np.hypot(*away)), 1e-12)
    norm = math.hypot(velocity[0], velocity[1])
    if norm > max_speed:
        velocity *= max_speed / norm
    return _to_body(velocity, float(headings[k]))
