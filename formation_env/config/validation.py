"""Cross-field checks of a scenario, run once when a config is validated.

Each function returns ``[(field_path, message), ...]`` (empty when all is well); the scenario
model raises them together as one :class:`~formation_env.config.errors.ConfigError`, so a user
sees every problem of a file at once. Geometry comes from :mod:`formation_env.sim.geometry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation_env.config.sections import (
    AgentConfig,
    DespawnEvent,
    Event,
    FormationConfig,
    LatticeAgents,
    RandomEvents,
    ScriptedEvent,
    SpawnEvent,
    WorldConfig,
)
from formation_env.sim.geometry import check_placement, describe_obstacle, obstacle_clearance
from formation_env.sim.specs import LidarSpec, RobotSpec

__all__ = [
    "TimelineEntry",
    "check_agents",
    "check_events",
    "check_formation",
    "check_identities_raw",
    "check_spawns_at_start",
    "check_timeline",
    "obstacles_in_sensing_range",
    "scripted_events",
]

#: ``(field_path, message)``.
Problem = tuple[str, str]


def scripted_events(events: list[Event]) -> list[ScriptedEvent]:
    """Spawn/despawn/exit events sorted by time (stable: equal times keep list order)."""
    return sorted((e for e in events if not isinstance(e, RandomEvents)), key=lambda e: e.time)


def check_formation(formation: FormationConfig, lidar: LidarSpec) -> list[Problem]:
    """The desired distance against the sensing range and the LIDAR's reach."""
    f = formation
    out = []
    if f.neighbor_range <= f.distance:
        out.append(
            (
                "formation.neighbor_range",
                f"{f.neighbor_range:g} m must exceed formation.distance ({f.distance:g} m)",
            )
        )
    if lidar.range_max < f.distance:
        out.append(
            (
                "lidar.range_max",
                f"{lidar.range_max:g} m is shorter than formation.distance "
                f"({f.distance:g} m): robots cannot see a neighbour at the desired distance",
            )
        )
    return out


def check_agents(
    agents: list[AgentConfig] | LatticeAgents,
    names: list[str],
    positions: np.ndarray,
    spacing: float,
    robot: RobotSpec,
    world: WorldConfig,
) -> list[Problem]:
    """Initial robots: unique ids, no overlaps, inside the arena and clear of obstacles.

    Args:
        agents: the ``agents`` section.
        names: the initial ids, in config order.
        positions: their nominal centres (before jitter), shape (n, 2), m.
        spacing: the lattice spacing, m (used for lattices only).
        robot: the robot spec (body radius).
        world: the world section (arena, obstacles).
    """
    out: list[Problem] = []
    body = robot.body_radius
    if isinstance(agents, LatticeAgents):
        lat = agents.lattice
        margin = math.sqrt(2.0) * lat.jitter
        if spacing < 2 * body:
            out.append(
                (
                    "agents.lattice.spacing",
                    f"{spacing:g} m is less than 2 * robot.body_radius ({2 * body:g} m): robots overlap",
                )
            )
        elif spacing - 2 * margin < 2 * body:
            out.append(
                (
                    "agents.lattice.jitter",
                    f"{lat.jitter:g} m can make robots overlap (spacing {spacing:g} m, "
                    f"2 * body_radius {2 * body:g} m)",
                )
            )
        for k, name in enumerate(names):
            problem = check_placement(positions[k], body + margin, world.arena, world.obstacles)
            if problem:
                out.append(("agents.lattice", f"{name} at {problem}"))
        return out
    if not names:
        out.append(("agents", "at least one initial robot is required"))
    first: dict[str, int] = {}
    for k, name in enumerate(names):
        if name in first:
            out.append((f"agents[{k}].name", f"duplicate id {name} (also agents[{first[name]}])"))
        else:
            first[name] = k
    for k in range(len(names)):
        for j in range(k):
            dist = float(np.hypot(*(positions[k] - positions[j])))
            if dist < 2 * body:
                out.append(
                    (
                        f"agents[{k}].position",
                        f"{names[k]} overlaps {names[j]} (agents[{j}]): centre distance "
                        f"{dist:.3g} m < 2 * robot.body_radius = {2 * body:g} m",
                    )
                )
        problem = check_placement(positions[k], body, world.arena, world.obstacles)
        if problem:
            out.append((f"agents[{k}].position", f"{names[k]} at {problem}"))
    return out


def check_events(
    events: list[Event], initial_names: list[str], world: WorldConfig, robot: RobotSpec, *, lattice: bool
) -> list[Problem]:
    """The event timeline: times within the episode, spawns that fit, ids born once and
    leaving once, at most one ``random`` block (``lattice``: the initial robots are a
    generated lattice). Problems are sorted by event index."""
    out: list[Problem] = []
    max_time = world.max_time
    index = {id(e): k for k, e in enumerate(events)}
    random_seen: int | None = None
    for k, e in enumerate(events):
        if isinstance(e, RandomEvents):
            if random_seen is not None:
                out.append(
                    (
                        f"events[{k}]",
                        f"at most one random event block (also events[{random_seen}])",
                    )
                )
            random_seen = k
            stop = e.effective_stop(max_time)
            if e.start > max_time:
                out.append(
                    (
                        f"events[{k}].start",
                        f"{e.start:g} s is after world.max_time ({max_time:g} s)",
                    )
                )
            if stop < e.start:
                out.append((f"events[{k}].stop", f"{stop:g} s is before start ({e.start:g} s)"))
            continue
        if e.time > max_time:
            out.append((f"events[{k}].time", f"{e.time:g} s is after world.max_time ({max_time:g} s)"))
        if isinstance(e, SpawnEvent):
            problem = check_placement(e.position, robot.body_radius, world.arena, world.obstacles)
            if problem:
                out.append((f"events[{k}].position", f"{e.name} at {problem}"))
    where_initial = "agents.lattice" if lattice else None
    timeline = [TimelineEntry(index[id(e)], e.type, e.name, e.time) for e in scripted_events(events)]
    out += check_timeline(initial_names, timeline, where_initial)
    out.sort(key=lambda problem: int(problem[0].split("[", 1)[1].split("]", 1)[0]))
    return out


@dataclass(frozen=True)
class TimelineEntry:
    """A scripted event as the id checks see it: its index in ``events``, type, robot, time (s)."""

    index: int
    type: str
    name: str
    time: float


def check_timeline(
    initial_names: list[str], timeline: list[TimelineEntry], where_initial: str | None = None
) -> list[Problem]:
    """Every id is born once (initially or by a spawn), never reused, and leaves once; a
    despawn or exit names a robot that exists at its time. ``timeline`` is sorted by time
    (equal times in list order); ``where_initial`` names where the initial robots come from
    (``agents.lattice``; None: ``agents[k]``)."""
    out: list[Problem] = []
    initial: dict[str, int] = {}
    for k, name in enumerate(initial_names):
        initial.setdefault(name, k)
    born: dict[str, str] = {n: (where_initial or f"agents[{k}]") for n, k in initial.items()}
    spawned_at: dict[str, tuple[int, float]] = {}
    for e in sorted(timeline, key=lambda e: e.index):
        if e.type == "spawn":
            spawned_at.setdefault(e.name, (e.index, e.time))
    left: dict[str, str] = {}
    for e in timeline:
        path = f"events[{e.index}].name"
        if e.type == "spawn":
            if e.name in born:
                out.append(
                    (
                        path,
                        f"{e.name} already exists ({born[e.name]}); ids are never reused within an episode",
                    )
                )
            else:
                born[e.name] = f"spawned by events[{e.index}] at t={e.time:g} s"
            continue
        if e.name not in born:
            if e.name in spawned_at:
                j, t = spawned_at[e.name]
                out.append(
                    (
                        path,
                        f"{e.name} does not exist yet at t={e.time:g} s "
                        f"(spawned by events[{j}] at t={t:g} s)",
                    )
                )
            else:
                out.append(
                    (
                        path,
                        f"unknown robot {e.name}: neither an initial agent nor spawned by an earlier event",
                    )
                )
        elif e.name in left:
            out.append((path, f"{e.name} already left ({left[e.name]})"))
        else:
            left[e.name] = f"{e.type} events[{e.index}] at t={e.time:g} s"
    return out


def check_identities_raw(data: object) -> list[Problem]:
    """The id checks of a scenario (duplicate initial ids, the event timeline) on its raw data,
    before or despite field errors, so that one round of errors shows them all.

    Entries whose fields are not what they should be (a missing name, a time that is not a
    number, an unknown event type) are skipped here: the field validation reports them.
    """
    if not isinstance(data, dict):
        return []
    out: list[Problem] = []
    agents = data.get("agents")
    names: list[str] = []
    where_initial = None
    if isinstance(agents, list):
        first: dict[str, int] = {}
        for k, agent in enumerate(agents):
            name = agent.get("name") if isinstance(agent, dict) else None
            if not isinstance(name, str):
                continue
            if name in first:
                out.append((f"agents[{k}].name", f"duplicate id {name} (also agents[{first[name]}])"))
            else:
                first[name] = k
            names.append(name)
    elif isinstance(agents, dict) and "lattice" in agents:
        return out  # generated ids (nexus_1..n): the validated config checks the timeline
    events = data.get("events")
    if not isinstance(events, list):
        return out
    timeline = []
    for k, e in enumerate(events):
        if not isinstance(e, dict):
            continue
        kind, name, time = e.get("type", "spawn"), e.get("name"), e.get("time")
        if kind not in ("spawn", "despawn", "exit") or not isinstance(name, str):
            continue
        if isinstance(time, bool) or not isinstance(time, (int, float)) or not math.isfinite(time):
            continue
        timeline.append(TimelineEntry(k, kind, name, float(time)))
    timeline.sort(key=lambda e: e.time)
    return out + check_timeline(names, timeline, where_initial)


def obstacles_in_sensing_range(
    names: list[str], positions: np.ndarray, obstacles: list, neighbor_range: float
) -> list[str]:
    """Warnings (not errors) for robots that start with an obstacle within ``neighbor_range``
    (m) of their centre: the LIDAR sees the obstacle like a neighbour's mast, so a formation
    controller counts it as one (the formation may never settle, and a scripted exit may steer
    into it). ``positions`` (n, 2) m, world frame."""
    out = []
    for name, p in zip(names, np.asarray(positions, dtype=float), strict=True):
        for k, obstacle in enumerate(obstacles):
            reading = obstacle_clearance(p, obstacle)
            if reading <= neighbor_range:
                out.append(
                    f"{name} starts {reading:.2f} m from world.obstacles[{k}] ({describe_obstacle(obstacle)}), "
                    f"within formation.neighbor_range ({neighbor_range:g} m): its LIDAR will see the obstacle "
                    "as a neighbour"
                )
    return out


def check_spawns_at_start(
    events: list[Event],
    initial_names: list[str],
    initial_positions: np.ndarray,
    robot: RobotSpec,
    *,
    jitter: float = 0.0,
) -> list[Problem]:
    """Spawns at ``time: 0`` whose body overlaps a robot present at that moment.

    A spawn due later waits for its spot to clear (up to its ``max_wait``); one due at the
    start cannot, so an overlap there is a config error, like an overlap of initial robots.
    The events at t = 0 are walked in timeline order: the initial robots, then each spawn
    adds its robot and each despawn removes one.

    Args:
        events: the ``events`` section.
        initial_names: the initial ids, in config order.
        initial_positions: their nominal centres, shape (n, 2), m.
        robot: the robot spec (body radius, m).
        jitter: the lattice's start perturbation (m, 0 for a list): an initial robot may sit
            up to ``sqrt(2) * jitter`` from its nominal centre.
    """
    margin = math.sqrt(2.0) * jitter
    where_initial = (lambda k: "agents.lattice") if jitter > 0 else (lambda k: f"agents[{k}]")
    #: id -> (centre m, where it comes from, position uncertainty m)
    present = {
        name: (np.asarray(initial_positions[k], dtype=float), where_initial(k), margin)
        for k, name in enumerate(initial_names)
    }
    index = {id(e): k for k, e in enumerate(events)}
    reach = 2 * robot.body_radius
    out: list[Problem] = []
    for e in scripted_events(events):
        if e.time > 0:
            break
        k = index[id(e)]
        if isinstance(e, DespawnEvent):
            present.pop(e.name, None)
        if not isinstance(e, SpawnEvent):
            continue
        centre = np.asarray(e.position, dtype=float)
        for other, (position, where, slack) in present.items():
            dist = float(np.hypot(*(centre - position)))
            if dist < reach:
                out.append(
                    (
                        f"events[{k}].position",
                        f"{e.name} overlaps {other} ({where}) at t = 0: centre distance {dist:.3g} m "
                        f"< 2 * robot.body_radius = {reach:g} m (a spawn at t = 0 cannot wait for space)",
                    )
                )
            elif dist < reach + slack:
                out.append(
                    (
                        f"events[{k}].position",
                        f"{e.name} can overlap {other} ({where}) at t = 0: centre distance {dist:.3g} m "
                        f"< 2 * robot.body_radius + sqrt(2) * agents.lattice.jitter = {reach + slack:.3g} m",
                    )
                )
        present.setdefault(e.name, (centre, f"events[{k}]", 0.0))
    return out
