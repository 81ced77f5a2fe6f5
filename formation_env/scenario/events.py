"""The timeline of robots joining and leaving an episode, and the scripted drivers.

Event kinds (configured in the scenario's ``events`` list, times in simulated seconds):

======== ===============================================================================
spawn    a robot appears at ``position``. Without ``approach`` it is under policy control
         at once. With ``approach`` it is *scripted*: driven at ``approach.speed`` towards
         ``approach.toward`` (or the centroid of what its own scan sees) until its own scan
         shows two objects (robots, walls, obstacles) within ``formation.neighbor_range``;
         then the policy takes over.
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

Blocked spawns. An item is carried out at the first control step at or after its due time.
A spawn (or random join) whose spot is occupied by a robot's body (or, for a join, that finds
no free slot) is retried at every step until it succeeds or its ``max_wait`` (s, default 5)
has passed since it was due; at the first step still blocked with ``t - due >= max_wait`` it
gives up. A spawn at ``t = 0`` cannot wait: overlapping a robot then is a config error.

Outcomes. Every scheduled item ends in exactly one record of the event log (:class:`Changes`):
``spawn`` / ``approach`` / ``despawn`` / ``exit`` when it was carried out (followed later by
``join`` / ``exit_done``), or one that says it was **not executed**:

* ``spawn_failed``: a spawn or random join that gave up after ``max_wait``, or that was still
  waiting (or not yet due) when the episode ended (:meth:`EventEngine.finish`);
* ``skipped``: a despawn or exit whose robot is not in the world (e.g. its spawn failed), an
  exit of a robot that is already scripted (a despawn removes a scripted robot at once, an
  approaching one included), a random leave with no robot under policy control, or a leave not
  yet due when the episode ended.

Scripted robots are in the world and in everyone's scans, but not in the env's ``agents``.
They read their scans with :mod:`formation_env.sensors.scan` (objects = hit clusters).
:class:`EventEngine` owns the queue and the scripted robots; the env calls it once per step
and turns the :class:`Changes` it reports into PettingZoo's join/leave semantics.
Everything random is drawn from the generator passed to :meth:`EventEngine.reset`, so the same
seed gives the same timeline.
"""

from __future__ import annotations

import math
import sys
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
from formation_env.sensors.scan import away_from_seen, count_objects, object_offsets
from formation_env.sim.clock import elapsed, grid_time
from formation_env.sim.geometry import check_placement
from formation_env.sim.lattice import free_boundary_slots
from formation_env.sim.world import World

__all__ = ["NOT_EXECUTED", "Changes", "EventEngine", "ScriptedRobot"]

#: Record types of scheduled items that were not carried out.
NOT_EXECUTED = ("spawn_failed", "skipped")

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
        log: event records ``{"time": s, "type", "agent": id or None, ...}``. ``time`` is the
            world's clock (on the control grid); durations (``delay``, ``waited``, s) are rounded
            to :data:`~formation_env.sim.clock.TIME_DECIMALS`. Carried out:
            ``spawn`` and ``approach`` (``delay``: s after the due time; ``blocked_by``: the
            ids that blocked its spot, only when it had to wait), ``join`` (approach handover,
            ``waited`` s), ``despawn``, ``exit``, ``exit_done`` (``timed_out``). Not executed
            (see :data:`NOT_EXECUTED`): ``spawn_failed`` and ``skipped``, each with ``event``
            (``"spawn"``, ``"random join"``, ``"despawn"``, ``"exit"``, ``"random leave"``),
            ``due`` (s) and ``reason`` (one line of text); ``spawn_failed`` also has
            ``waited`` (s) and ``blocked_by`` (ids; empty when a join found no free slot).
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
    blocked_by: list[str] | None = None  # what blocked the last attempt; None: never blocked

    @property
    def is_spawn(self) -> bool:
        """A spawn or a random join (may wait for space)."""
        return isinstance(self.event, SpawnEvent) or self.random_kind == "join"

    @property
    def agent(self) -> str | None:
        """The id the item concerns (None for a random leave, which picks when due)."""
        return self.event.name if self.event is not None else self.name

    @property
    def kind(self) -> str:
        """``"spawn"``, ``"despawn"``, ``"exit"``, ``"random join"`` or ``"random leave"``."""
        return self.event.type if self.event is not None else f"random {self.random_kind}"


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
        self._failed: set[str] = set()
        self._rng = np.random.default_rng(0)

    # ------------------------------------------------------------------ schedule
    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode: forget the last one's robots (scripted drivers, desired distances)
        and schedule the scripted events and random ones drawn from ``rng``."""
        self._rng = rng
        self.scripted = {}
        self.desired = {}
        self._failed = set()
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
            if done:
                continue
            if time - item.time >= self._max_wait(item) - _TIME_EPS:
                reason = (
                    f"{_blocker_text(item.blocked_by)} for {time - item.time:.1f} s "
                    f"(max_wait {self._max_wait(item):g} s); gave up at {time:.1f} s"
                )
                changes.log.append(self._spawn_failed(item, time, reason))
            else:
                keep.append(item)  # waits for free space; retried next step
        self._queue = keep
        return changes

    def last_idle_step(self, world: World) -> int:
        """The last control step count up to which this engine changes nothing: no robot is
        scripted and no queued item is due at any world time ``grid_time(s)`` with ``s`` at
        most this (-1 while a robot is scripted). ``apply_due`` at such a step returns empty
        changes; the vector env skips the calls then."""
        if self.scripted:
            return -1
        if not self._queue:
            return sys.maxsize
        first = self._queue[0].time  # the queue is kept in due order
        dt, decimals = world.control_dt, world._time_decimals
        s = max(math.floor(first / dt) + 2, 0)
        while s >= 0 and not first > grid_time(s, dt, decimals) + _TIME_EPS:
            s -= 1
        return s

    def finish(self, time: float) -> list[dict]:
        """End of the episode at ``time`` (s): a not-executed record for every item still
        queued (spawns waiting for space, items not yet due); the queue is left empty."""
        log = []
        for item in self._queue:
            if item.time > time + _TIME_EPS:
                reason = f"the episode ended at {time:.1f} s, before it was due"
            else:
                reason = f"{_blocker_text(item.blocked_by)} until the end of the episode"
            log.append(
                self._spawn_failed(item, time, reason) if item.is_spawn else self._skip(item, time, reason)
            )
        self._queue = []
        return log

    def _max_wait(self, item: _Pending) -> float:
        if isinstance(item.event, SpawnEvent):
            return item.event.max_wait
        block = self.config.random_events
        assert block is not None
        return block.max_wait

    def _spawn_failed(self, item: _Pending, time: float, reason: str) -> dict:
        """The ``spawn_failed`` record of a spawn or join given up on at ``time`` (s)."""
        if item.agent is not None:
            self._failed.add(item.agent)
        return {
            "time": time,
            "type": "spawn_failed",
            "agent": item.agent,
            "event": item.kind,
            "due": item.time,
            "waited": max(0.0, elapsed(time, item.time)),
            "blocked_by": list(item.blocked_by or []),
            "reason": reason,
        }

    @staticmethod
    def _skip(item: _Pending, time: float, reason: str) -> dict:
        """The ``skipped`` record of a leave that could not be carried out at ``time`` (s)."""
        return {
            "time": time,
            "type": "skipped",
            "agent": item.agent,
            "event": item.kind,
            "due": item.time,
            "reason": reason,
        }

    def _cannot_leave(self, event: DespawnEvent | ExitEvent, world: World) -> str | None:
        """Why ``event`` cannot be carried out now, or None."""
        name = event.name
        if name not in world:
            cause = " (its spawn was not executed)" if name in self._failed else ""
            return f"{name} is not in the world{cause}"
        bot = self.scripted.get(name)
        if isinstance(event, ExitEvent) and bot is not None:
            return f"{name} is already scripted ({'approaching' if bot.mode == 'approach' else 'exiting'})"
        return None

    def _apply(self, item: _Pending, world: World, time: float, active: list[str], changes: Changes) -> bool:
        event = item.event
        if isinstance(event, SpawnEvent):
            agent = self.config.resolve_spawn(event)
            return self._spawn(item, agent, event.approach, world, time, changes, active)
        if isinstance(event, (DespawnEvent, ExitEvent)):
            problem = self._cannot_leave(event, world)
            if problem is not None:
                changes.log.append(self._skip(item, time, problem))
            elif isinstance(event, DespawnEvent):
                self._despawn(event.name, world, time, changes, active)
            else:
                self._start_exit(event.name, event.speed, event.timeout, world, time, changes, active)
            return True
        block = self.config.random_events
        assert block is not None
        if item.random_kind == "join":
            return self._random_join(item, block, world, time, changes, active)
        if not self._random_leave(block, world, time, changes, active):
            changes.log.append(self._skip(item, time, "no robot under policy control to leave"))
        return True

    def _spawn(
        self,
        item: _Pending,
        agent: ResolvedAgent,
        approach: ApproachConfig | None,
        world: World,
        time: float,
        changes: Changes,
        active: list[str],
    ) -> bool:
        """Place the robot, or note what blocks its spot in ``item`` and return False."""
        blockers = world.blocking(agent.position)
        if blockers:
            item.blocked_by = blockers
            return False
        world.add_robot(agent.name, agent.position, agent.heading)
        self.desired[agent.name] = agent.distance
        record = {"time": time, "type": "spawn", "agent": agent.name, "delay": elapsed(time, item.time)}
        if item.blocked_by is not None:
            record["blocked_by"] = list(item.blocked_by)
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
        """Remove ``name`` (in the world: the callers check) at once."""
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
        """Hand ``name`` (in the world, not scripted: the callers check) to the exit script."""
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
            item.blocked_by = []
            return False
        slot = slots[int(self._rng.integers(len(slots)))]
        heading, d = self.config.world.heading, self.config.formation.distance
        if block.join_mode == "lattice":
            agent = ResolvedAgent(item.name, slot, heading, d)
            return self._spawn(item, agent, None, world, time, changes, active)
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
        return self._spawn(item, agent, approach, world, time, changes, active)

    def _random_leave(
        self, block: RandomEvents, world: World, time: float, changes: Changes, active: list[str]
    ) -> bool:
        """Make a random robot under policy control leave; False if there is none."""
        candidates = [n for n in active if n in world]
        if not candidates:
            return False
        name = candidates[int(self._rng.integers(len(candidates)))]
        if block.leave_mode == "despawn":
            self._despawn(name, world, time, changes, active)
        else:
            self._start_exit(name, block.exit_speed, block.exit_timeout, world, time, changes, active)
        return True

    # ------------------------------------------------------------------ scripted robots
    def scripted_commands(self, world: World, scans: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """World-frame velocity commands (m/s) of the scripted robots, from their own scans."""
        no_return = self.config.lidar.no_return
        commands = {}
        for name, bot in self.scripted.items():
            robot = world.robot(name)
            scan = scans.get(name)
            if bot.mode == "exit":
                bot.direction = away_from_seen(scan, robot.heading, bot.direction, no_return)
                commands[name] = bot.speed * bot.direction
                continue
            seen = object_offsets(scan, robot.heading, no_return) if scan is not None else np.zeros((0, 2))
            if bot.mode == "approach":
                if bot.toward is not None and np.linalg.norm(bot.toward - robot.position) > _ARRIVED:
                    direction = bot.toward - robot.position
                elif len(seen):
                    bot.toward = None
                    direction = seen.mean(axis=0)
                else:
                    direction = bot.direction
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


def _blocker_text(blocked_by: list[str] | None) -> str:
    """``"blocked by nexus_1 and nexus_3"``, or the missing slot of a join (``[]``)."""
    if not blocked_by:
        return "no free lattice slot next to two adjacent robots"
    names = list(dict.fromkeys(blocked_by))
    listed = names[0] if len(names) == 1 else ", ".join(names[:-1]) + f" and {names[-1]}"
    return f"blocked by {listed}"
