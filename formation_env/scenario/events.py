"""The timeline of robots joining and leaving an episode, and the scripted drivers.

Event kinds (configured in the scenario's ``events`` list, times in simulated seconds):

======== ===============================================================================
spawn    a robot appears at ``position``. Without ``approach`` it is under policy control
         at once. With ``approach`` it is *scripted*: driven at ``approach.speed`` towards
         ``approach.toward`` (or the centroid of what its own scan sees) until its own scan
         shows two objects (robots, walls, obstacles) within ``formation.neighbor_range``;
         then the policy takes over.
         A spawn onto occupied space waits until the space is free; the wait is logged.
despawn  the robot leaves the world at once.
exit     the thesis's extraction: the robot is handed from the policy to a script that
         drives it at ``speed`` away from the centroid of what its own scan sees, until its
         scan shows no object within ``neighbor_range`` (or ``timeout`` passed); then it is
         removed from the world.
random   Poisson joins and leaves (rates per simulated second, bounded counts) drawn from the
         episode RNG. A join takes a free triangular-lattice slot next to two adjacent
         boundary robots (Henneberg insertion), appearing there (``join_mode: lattice``) or
         ``approach_distance`` further out and approaching it (``approach``). A leave picks
         a robot under policy control uniformly and makes it ``exit`` or ``despawn``.
======== ===============================================================================

Scripted robots are in the world and in everyone's scans, but not in the env's ``agents``.
They read their scans with :mod:`formation_env.sensors.scan` (objects = hit clusters).
:class:`EventEngine` owns the queue and the scripted robots; the env calls it once per step
and turns the :class:`Changes` it reports into PettingZoo's join/leave semantics.
Everything random is drawn from the generator passed to :meth:`EventEngine.reset`, so the same
seed gives the same timeline.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from formation_env.config import (
    ApproachConfig,
    DespawnEvent,
    ExitEvent,
    RandomEvents,
    ResolvedAgent,
    ScenarioConfig,
    SpawnEvent,
)
from formation_env.sensors.scan import count_objects, object_offsets
from formation_env.sim.clock import elapsed
from formation_env.sim.geometry import check_placement
from formation_env.sim.lattice import free_boundary_slots
from formation_env.sim.world import World

__all__ = ["Changes", "EventEngine", "ScriptedRobot"]

#: Events whose time is within this of the current time are due (s).
_TIME_EPS = 1e-9
#: Distance at which an approaching robot counts as arrived at its ``toward`` point (m).
_ARRIVED = 0.05


@dataclass
class ScriptedRobot:
    """A robot driven by a script rather than the policy.

    Attributes:
        name: agent id.
        mode: ``"approach"`` (joining) or ``"exit"`` (leaving).
        speed: driving speed, m/s.
        since: simulated time the script took over, s.
        toward: approach target (world, m), or None to head for what the scan sees.
        deadline: exit only: removal at the latest at this time, s.
        direction: last unit direction driven (world frame).
    """

    name: str
    mode: str
    speed: float
    since: float
    toward: np.ndarray | None = None
    deadline: float | None = None
    direction: np.ndarray = field(default_factory=lambda: np.zeros(2))


@dataclass
class Changes:
    """What one call of the engine changed.

    Attributes:
        joined: ids that came under policy control (spawned, or handed over after approaching).
        left: ids that left policy control (despawned, or handed to the exit script).
        removed: ids taken out of the world.
        log: event records ``{"time", "type", "agent", ...}``; types ``spawn``, ``approach``,
            ``join`` (approach handover), ``despawn``, ``exit``, ``exit_done``. ``time`` is the
            world's clock (on the control grid); ``delay`` and ``waited`` (s) are rounded to
            :data:`~formation_env.sim.clock.TIME_DECIMALS`.
    """

    joined: list[str] = field(default_factory=list)
    left: list[str] = field(default_factory=list)
    removed: list[str] = field(default_factory=list)
    log: list[dict] = field(default_factory=list)

    def extend(self, other: Changes) -> None:
        """Append another step's changes to these."""
        self.joined += other.joined
        self.left += other.left
        self.removed += other.removed
        self.log += other.log


@dataclass
class _Pending:
    """A queued item: a scripted event, or one random join/leave."""

    time: float
    order: int
    event: SpawnEvent | DespawnEvent | ExitEvent | None = None
    random_kind: str | None = None  # "join" | "leave"
    name: str | None = None  # random joins: the id it will get


class EventEngine:
    """Runs a scenario's event timeline on a :class:`World`.

    Built once per env; :meth:`reset` starts each episode afresh.

    Args:
        config: the validated scenario.

    Attributes:
        scripted: the robots under a script now, by id.
        desired: desired reading (m) of every robot of the episode, by id: the env enters
            the initial robots after :meth:`reset`, spawns and joins add themselves.
    """

    def __init__(self, config: ScenarioConfig) -> None:
        self.config = config
        self.scripted: dict[str, ScriptedRobot] = {}
        self.desired: dict[str, float] = {}
        self._queue: list[_Pending] = []
        self._rng = np.random.default_rng(0)

    # ------------------------------------------------------------------ schedule
    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode: forget the last one's robots (scripted drivers, desired distances)
        and schedule the scripted events and random ones drawn from ``rng``."""
        self._rng = rng
        self.scripted = {}
        self.desired = {}
        queue = [_Pending(e.time, k, event=e) for k, e in enumerate(self.config.scripted_events)]
        block = self.config.random_events
        if block is not None:
            stop = block.effective_stop(self.config.world.max_time)
            join_names = iter(self.config.random_join_names())
            for kind, rate, limit in (
                ("join", block.join_rate, block.max_joins),
                ("leave", block.leave_rate, block.max_leaves),
            ):
                t, count = block.start, 0
                while rate > 0 and count < limit:
                    t += float(rng.exponential(1.0 / rate))
                    if t > stop:
                        break
                    name = next(join_names) if kind == "join" else None
                    queue.append(_Pending(t, len(queue), random_kind=kind, name=name))
                    count += 1
        queue.sort(key=lambda p: (p.time, p.order))
        self._queue = queue

    # ------------------------------------------------------------------ per step
    def apply_due(self, world: World, time: float, active: list[str]) -> Changes:
        """Carry out every queued item due at ``time`` (s).

        Args:
            world: the world to change.
            time: current simulated time, s.
            active: ids under policy control now (random leaves pick from these).
        """
        changes = Changes()
        active = list(active)
        keep: list[_Pending] = []
        for item in self._queue:
            if item.time > time + _TIME_EPS:
                keep.append(item)
                continue
            done = self._apply(item, world, time, active, changes)
            if not done:
                keep.append(item)  # waits for free space; retried next step
        self._queue = keep
        return changes

    def _apply(self, item: _Pending, world: World, time: float, active: list[str], changes: Changes) -> bool:
        event = item.event
        if isinstance(event, SpawnEvent):
            agent = self.config.resolve_spawn(event)
            return self._spawn(agent, event.approach, world, time, item.time, changes, active)
        if isinstance(event, DespawnEvent):
            self._despawn(event.name, world, time, changes, active)
            return True
        if isinstance(event, ExitEvent):
            self._start_exit(event.name, event.speed, event.timeout, world, time, changes, active)
            return True
        block = self.config.random_events
        assert block is not None
        if item.random_kind == "join":
            return self._random_join(item, block, world, time, changes, active)
        self._random_leave(block, world, time, changes, active)
        return True

    def _spawn(
        self,
        agent: ResolvedAgent,
        approach: ApproachConfig | None,
        world: World,
        time: float,
        scheduled: float,
        changes: Changes,
        active: list[str],
    ) -> bool:
        if world.blocking(agent.position):
            return False
        world.add_robot(agent.name, agent.position, agent.heading)
        self.desired[agent.name] = agent.distance
        record = {"time": time, "type": "spawn", "agent": agent.name, "delay": elapsed(time, scheduled)}
        if approach is None:
            changes.joined.append(agent.name)
            active.append(agent.name)
        else:
            toward = None if approach.toward is None else np.asarray(approach.toward, dtype=float)
            self.scripted[agent.name] = ScriptedRobot(agent.name, "approach", approach.speed, time, toward)
            record["type"] = "approach"
        changes.log.append(record)
        return True

    def _despawn(self, name: str, world: World, time: float, changes: Changes, active: list[str]) -> None:
        if name not in world:
            return
        world.remove_robot(name)
        self.scripted.pop(name, None)
        changes.removed.append(name)
        if name in active:
            active.remove(name)
            changes.left.append(name)
        changes.log.append({"time": time, "type": "despawn", "agent": name})

    def _start_exit(
        self,
        name: str,
        speed: float,
        timeout: float,
        world: World,
        time: float,
        changes: Changes,
        active: list[str],
    ) -> None:
        if name not in world or name in self.scripted:
            return
        self.scripted[name] = ScriptedRobot(name, "exit", speed, time, deadline=time + timeout)
        if name in active:
            active.remove(name)
            changes.left.append(name)
        changes.log.append({"time": time, "type": "exit", "agent": name})

    def _free_slots(self, world: World, active: list[str]) -> list[np.ndarray]:
        names = [n for n in active if n in world]
        if len(names) < 2:
            return []
        positions = np.array([world.robot(n).position for n in names])
        slots = free_boundary_slots(positions, self.config.lattice_spacing)
        radius = self.config.robot.body_radius
        return [
            s
            for s, _ in slots
            if not world.blocking(s)
            and check_placement(s, radius, self.config.world.arena, self.config.world.obstacles) is None
        ]

    def _random_join(
        self,
        item: _Pending,
        block: RandomEvents,
        world: World,
        time: float,
        changes: Changes,
        active: list[str],
    ) -> bool:
        slots = self._free_slots(world, active)
        if not slots:
            return False
        slot = slots[int(self._rng.integers(len(slots)))]
        heading, d = self.config.world.heading, self.config.formation.distance
        if block.join_mode == "lattice":
            agent = ResolvedAgent(item.name, slot, heading, d)
            return self._spawn(agent, None, world, time, item.time, changes, active)
        centroid = np.mean([world.robot(n).position for n in active if n in world], axis=0)
        outward = slot - centroid
        outward /= max(float(np.linalg.norm(outward)), 1e-12)
        start = slot + block.approach_distance * outward
        if (
            check_placement(
                start, self.config.robot.body_radius, self.config.world.arena, self.config.world.obstacles
            )
            is not None
        ):
            start = slot  # no room outside (walls): appear on the slot itself
        agent = ResolvedAgent(item.name, start, heading, d)
        approach = ApproachConfig(speed=block.approach_speed, toward=(float(slot[0]), float(slot[1])))
        return self._spawn(agent, approach, world, time, item.time, changes, active)

    def _random_leave(
        self, block: RandomEvents, world: World, time: float, changes: Changes, active: list[str]
    ) -> None:
        candidates = [n for n in active if n in world]
        if not candidates:
            return
        name = candidates[int(self._rng.integers(len(candidates)))]
        if block.leave_mode == "despawn":
            self._despawn(name, world, time, changes, active)
        else:
            self._start_exit(name, block.exit_speed, block.exit_timeout, world, time, changes, active)

    # ------------------------------------------------------------------ scripted robots
    def scripted_commands(self, world: World, scans: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """World-frame velocity commands (m/s) of the scripted robots, from their own scans."""
        no_return = self.config.lidar.no_return
        commands = {}
        for name, bot in self.scripted.items():
            robot = world.robot(name)
            scan = scans.get(name)
            seen = object_offsets(scan, robot.heading, no_return) if scan is not None else np.zeros((0, 2))
            if bot.mode == "approach":
                if bot.toward is not None and np.linalg.norm(bot.toward - robot.position) > _ARRIVED:
                    direction = bot.toward - robot.position
                elif len(seen):
                    bot.toward = None
                    direction = seen.mean(axis=0)
                else:
                    direction = bot.direction
            else:
                direction = -seen.mean(axis=0) if len(seen) else bot.direction
            norm = float(np.linalg.norm(direction))
            bot.direction = direction / norm if norm > 1e-12 else np.zeros(2)
            commands[name] = bot.speed * bot.direction
        return commands

    def update_scripted(self, world: World, time: float, scans: dict[str, np.ndarray]) -> Changes:
        """Hand approaching robots to the policy and remove exited ones, from their scans."""
        changes = Changes()
        reach = self.config.formation.neighbor_range
        no_return = self.config.lidar.no_return
        for name in list(self.scripted):
            bot = self.scripted[name]
            seen = count_objects(scans[name], reach, no_return)
            if bot.mode == "approach" and seen >= 2:
                del self.scripted[name]
                changes.joined.append(name)
                changes.log.append(
                    {"time": time, "type": "join", "agent": name, "waited": elapsed(time, bot.since)}
                )
            elif bot.mode == "exit" and time > bot.since + _TIME_EPS:
                timed_out = bot.deadline is not None and time >= bot.deadline - _TIME_EPS
                if seen == 0 or timed_out:
                    del self.scripted[name]
                    world.remove_robot(name)
                    changes.removed.append(name)
                    changes.log.append(
                        {"time": time, "type": "exit_done", "agent": name, "timed_out": bool(timed_out)}
                    )
        return changes
