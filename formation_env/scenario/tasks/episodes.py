"""One draw of a learner task: the scenario of one join or leave episode.

:func:`draw_episode` turns a :class:`~formation_env.config.learner.LearnerTaskConfig` and a
generator into an :class:`EpisodePlan`: a concrete
:class:`~formation_env.config.ScenarioConfig` (every robot placed at ``t = 0``, no events) plus
what the measures need (the learner, the incumbents, the slot the learner is shaped toward).
What is drawn, in this order, from the generator:

1. the number of incumbents, uniform in ``incumbents`` (inclusive);
2. the lattice orientation, uniform in ``rotation_deg``;
3. the LIDAR noise level ``u``, uniform in ``noise_level``; the scenario's lidar gets ``u``
   times each value of :data:`~formation_env.config.learner.LAB_LIDAR` (``u = 0``: ideal);
4. the start:

   - ``near``: a free slot (next to two adjacent incumbents, :func:`free_boundary_slots`),
     uniform, then a point at a distance uniform in ``start.offset`` from it in a uniform
     direction, redrawn (up to 200 times) until its body clears every incumbent's;
   - ``far``: a uniform direction from the incumbents' centroid and a centre distance ``r``
     uniform in ``start.distance``; the start is the point on that ray whose nearest
     incumbent is ``r`` away (bisection);
   - ``boundary`` / ``interior``: a lattice site of the ``incumbents + 1`` robots with fewer
     than six / exactly six lattice neighbours, uniform; the learner stands there.

Incumbents stand exactly on the lattice of spacing ``d + mast_radius``: a settled formation
(every edge error 0 m). Names: the learner has ``task.learner``; incumbents are ``nexus_1,
nexus_2, ...`` in lattice order, skipping the learner's id. The join slot the learner is
shaped toward is the free slot nearest its start (:class:`SlotRef`: it follows the two
incumbents that define it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation_env.config import ConfigError, ScenarioConfig
from formation_env.config.errors import problems_from
from formation_env.config.learner import LAB_LIDAR, LearnerTaskConfig
from formation_env.sim.ids import agent_index
from formation_env.sim.lattice import free_boundary_slots, triangular_lattice

__all__ = ["EpisodePlan", "SlotRef", "draw_episode", "slot_position"]

#: Attempts at a non-overlapping ``near`` start before the draw is refused.
_NEAR_ATTEMPTS = 200
#: Extra clearance between bodies at a ``near`` start, m.
_BODY_MARGIN = 0.02


@dataclass(frozen=True)
class SlotRef:
    """A lattice slot defined by two adjacent incumbents: the apex of the equilateral triangle
    of side ``spacing`` on their edge, on side ``side`` (+1: left of ``first -> second``)."""

    first: str
    second: str
    side: float
    spacing: float


def slot_position(slot: SlotRef, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """World position (m, ``(2,)``) of ``slot`` for its two robots' centres ``first``/``second``."""
    first, second = np.asarray(first, float), np.asarray(second, float)
    edge = second - first
    length = max(float(np.hypot(edge[0], edge[1])), 1e-12)
    normal = np.array([-edge[1], edge[0]]) / length
    return (first + second) / 2 + slot.side * (math.sqrt(3) / 2) * slot.spacing * normal


@dataclass(frozen=True)
class EpisodePlan:
    """A drawn episode.

    Attributes:
        config: the scenario (all robots at ``t = 0``, no events, ``world.max_time`` = the
            task's), with ``policy.learner`` set.
        learner: the learner's id.
        incumbents: the other robots' ids, in lattice order.
        slot: join: the slot the learner is shaped toward; leave: None.
        noise_level: the drawn LIDAR noise level (0 ideal, 1 lab).
        start: the learner's start position, m.
    """

    config: ScenarioConfig
    learner: str
    incumbents: list[str]
    slot: SlotRef | None
    noise_level: float
    start: np.ndarray


def _names(learner: str, count: int) -> list[str]:
    skip = agent_index(learner)
    names, k = [], 1
    while len(names) < count:
        if k != skip:
            names.append(f"nexus_{k}")
        k += 1
    return names


def _base_sections(task: LearnerTaskConfig) -> dict:
    sections = {k: dict(v) for k, v in task.scenario.items()}
    sections["world"] = {**sections.get("world", {}), "max_time": task.max_time}
    return sections


def _probe(task: LearnerTaskConfig) -> ScenarioConfig:
    """The base sections validated as a scenario (with two placeholder robots)."""
    data = {
        **_base_sections(task),
        "name": task.name,
        "agents": [
            {"name": "nexus_1", "position": [0.0, 0.0]},
            {"name": "nexus_2", "position": [100.0, 0.0]},
        ],
    }
    try:
        return ScenarioConfig.model_validate(data)
    except Exception as exc:
        problems = getattr(exc, "problems", None)
        if isinstance(exc, ConfigError) or problems:
            raise
        raise ConfigError(
            [(f"scenario.{p}" if p else "scenario", m) for p, m in problems_from(exc, ScenarioConfig)],
            kind="task config",
        ) from None


def _ray_point(center: np.ndarray, direction: np.ndarray, others: np.ndarray, radius: float) -> np.ndarray:
    """The point ``center + s * direction`` whose nearest row of ``others`` is ``radius`` away."""
    lo, hi = 0.0, radius + float(np.max(np.hypot(*(others - center).T))) + 1.0

    def nearest(s: float) -> float:
        return float(np.min(np.hypot(*(others - (center + s * direction)).T)))

    for _ in range(60):
        mid = (lo + hi) / 2
        if nearest(mid) < radius:
            lo = mid
        else:
            hi = mid
    return center + hi * direction


def draw_episode(task: LearnerTaskConfig, rng: np.random.Generator) -> EpisodePlan:
    """Draw one episode of ``task`` from ``rng`` (module docstring for what is drawn).

    Raises:
        ConfigError: the task's scenario sections are invalid, a ``far`` start would be
            inside sensing range, or no start fits (``near`` with a tiny lattice spacing).
    """
    base = _probe(task)
    spacing = base.formation.distance + base.robot.mast_radius
    n = int(rng.integers(task.incumbents[0], task.incumbents[1] + 1))
    names = _names(task.learner, n)
    rotation = math.radians(float(rng.uniform(*task.rotation_deg)))
    level = float(rng.uniform(*task.noise_level))
    body = base.robot.body_radius
    mode = task.start.mode
    slot: SlotRef | None = None
    if task.kind == "leave":
        sites = triangular_lattice(n + 1, spacing, rotation)
        gaps = np.hypot(*(sites[:, None, :] - sites[None, :, :]).transpose(2, 0, 1))
        degree = (np.abs(gaps - spacing) < 1e-6 * spacing).sum(axis=1)
        candidates = np.flatnonzero(degree == 6) if mode == "interior" else np.flatnonzero(degree < 6)
        if len(candidates) == 0:
            raise ConfigError(
                [("start.mode", f"no {mode} site in a formation of {n + 1} robots")], kind="task config"
            )
        site = int(candidates[int(rng.integers(len(candidates)))])
        start = sites[site].copy()
        incumbent_xy = np.delete(sites, site, axis=0)
    else:
        incumbent_xy = triangular_lattice(n, spacing, rotation)
        slots = free_boundary_slots(incumbent_xy, spacing)
        if mode == "near":
            start = None
            for _ in range(_NEAR_ATTEMPTS):
                target = slots[int(rng.integers(len(slots)))][0]
                radius = float(rng.uniform(*task.start.offset))
                angle = float(rng.uniform(0.0, 2 * math.pi))
                point = target + radius * np.array([math.cos(angle), math.sin(angle)])
                if np.min(np.hypot(*(incumbent_xy - point).T)) >= 2 * body + _BODY_MARGIN:
                    start = point
                    break
            if start is None:
                raise ConfigError(
                    [
                        (
                            "start.offset",
                            f"no start within {task.start.offset} m of a free slot clears the incumbents",
                        )
                    ],
                    kind="task config",
                )
        else:
            reach = base.formation.neighbor_range + base.robot.mast_radius
            if task.start.distance[0] <= reach:
                raise ConfigError(
                    [
                        (
                            "start.distance",
                            f"low end {task.start.distance[0]} m is within sensing range "
                            f"(neighbor_range + mast_radius = {reach:g} m); a far start must exceed it",
                        )
                    ],
                    kind="task config",
                )
            angle = float(rng.uniform(0.0, 2 * math.pi))
            radius = float(rng.uniform(*task.start.distance))
            direction = np.array([math.cos(angle), math.sin(angle)])
            start = _ray_point(incumbent_xy.mean(axis=0), direction, incumbent_xy, radius)
        nearest = min(range(len(slots)), key=lambda k: float(np.hypot(*(slots[k][0] - start))))
        xy, (i, j) = slots[nearest]
        edge = incumbent_xy[j] - incumbent_xy[i]
        side = (
            1.0
            if float(edge[0] * (xy - incumbent_xy[i])[1] - edge[1] * (xy - incumbent_xy[i])[0]) > 0
            else -1.0
        )
        slot = SlotRef(names[i], names[j], side, spacing)

    sections = _base_sections(task)
    if level > 0:
        lidar = dict(sections.get("lidar", {}))
        for key, value in LAB_LIDAR.items():
            lidar[key] = lidar.get(key, 0.0) + level * value
        sections["lidar"] = lidar
    agents = [{"name": task.learner, "position": [float(start[0]), float(start[1])]}]
    agents += [
        {"name": nm, "position": [float(x), float(y)]} for nm, (x, y) in zip(names, incumbent_xy, strict=True)
    ]
    data = {
        **sections,
        "name": task.name,
        "description": task.description,
        "agents": agents,
        "policy": {**task.others.model_dump(), "learner": task.learner},
    }
    config = ScenarioConfig.model_validate(data)
    return EpisodePlan(config, task.learner, names, slot, level, np.asarray(start, float))
