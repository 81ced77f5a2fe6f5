"""Many formations in one call: M worlds of one scenario, arrays in and arrays out.

``FormationVectorEnv`` runs ``num_worlds`` independent episodes of one scenario side by side
and steps them together. It has the semantics of :class:`~formation_env.env.FormationParallelEnv`
(the same physics, sensor, events and rewards, bit for bit) but speaks in arrays over fixed
**slots** instead of dicts over agent ids, and pays the per-step bookkeeping once per call
instead of once per world: the scans of all worlds are one batched kernel call, the rewards
one vectorised computation.

===================== =============================================================
Import                ``from formation_env.vector import FormationVectorEnv``
Construct             ``FormationVectorEnv("random_churn", num_worlds=64, seed=0)``
Slots                 ``K = num_slots``: default ``len(possible_agents)``
Observations          ``(M, K, rays)`` float32, m: each slot's own scan, zeros when idle
Actions               ``(M, K, 2)`` float: body-frame ``(vx, vy)``, m/s, clipped
Rewards               ``(M, K)`` float64, 0 for idle slots
Terminated            ``(M, K)`` bool: the slot's robot left this step
Truncated             ``(M, K)`` bool: the world's time ran out this step
``info["active"]``    ``(M, K)`` bool: the slot holds a robot in the returned observation
``info["agent_id"]``  ``(M, K)`` int64: the n of ``nexus_n`` in the slot, 0 when idle
``info["collision"]`` ``(M, K)`` bool: the slot's body touches anything
``info["position"]``  ``(M, K, 2)`` float64, world frame m (only with ``info_positions=True``)
``info["time"]``      ``(M,)`` float64 simulated time of each world, s
``info["events"]``    tuple of M lists: each world's event records of this step
Autoreset             ``"next-step"`` (default, as Gymnasium) or ``"same-step"``
===================== =============================================================

Beside the ParallelEnv. What the ParallelEnv returns as ``{agent: value}`` for the agents of
one step, this env returns in row ``[m, slot]`` of world m:

================================ =================================================
ParallelEnv (one world)          FormationVectorEnv (M worlds)
================================ =================================================
``observations[a]`` (rays,)      ``obs[m, s]`` where ``agent_id[m, s]`` is a's n
``rewards[a]``                   ``rewards[m, s]``
``terminations[a]``              ``terminated[m, s]``
``truncations[a]``               ``truncated[m, s]``
``infos[a]["collision"]``        ``info["collision"][m, s]``
``infos[a]["position"]``         ``info["position"][m, s]`` (``info_positions=True``)
agents not in the dicts          idle slots: ``active`` False, zeros
``reset(seed=s)``                world seeds ``env.world_seeds``; ``reset(seed=[...])``
================================ =================================================

Slots. A robot that joins (a spawn, or the hand-over after an approach) takes the lowest free
slot of its world and is active in the step it joins. A robot that leaves (a despawn, or the
hand-over to an exit script) reports ``terminated=True`` with its final observation in its
slot that step; then the slot is idle (zero observation, zero reward, ``active`` False,
``agent_id`` 0) until a later joiner takes it. At reset the initial robots fill slots
``0..n-1`` in config order. ``num_slots`` defaults to the most robots a scenario can have under
policy control at once, bounded from its initial robots and its event bounds (every scripted
spawn and every random join alive together, i.e. ``len(possible_agents)``); an explicit
``slots`` below that bound is a :class:`~formation_env.ConfigError`, and more leaves slots idle.

Actions. ``step(actions)`` takes an ``(M, K, 2)`` array of body-frame velocities in m/s of any
real dtype, float or integer (``int64`` ones are the whole m/s they hold); they are clipped to
``max_speed`` like the ParallelEnv's. Rows of idle slots are ignored (they may hold anything).
A wrong shape, a ``bool``, complex, string or object dtype (the message names it;
:mod:`formation_env.util.actions`), or a non-finite action in an active slot (the message
names world, slot and robot) raises ``ValueError`` before any world is stepped.

Episodes and autoreset. World m's episode ends when its time runs out (every active slot
truncated) or when no robot is left under policy control. With ``autoreset_mode="next-step"``
(Gymnasium's default) the step that ends it returns its final observation; in the next call
the world ignores its actions and starts a new episode: the returned row is that episode's
first observation, rewards 0, terminated and truncated False, ``info["reset"][m]`` True (an
episode over at its first observation, every robot gone at t = 0, thus restarts at every
call, in either mode). With
``"same-step"`` (what stable-baselines3 expects) the ending step returns the new episode's
first observation at once (``info["reset"][m]`` True); in a call where some world ended,
``info["final_obs"]`` (M, K, rays) holds the final observations, ``info["_final_obs"]`` (M,)
marks the worlds that ended, and ``info["final_info"]`` holds the final step's ``active``,
``agent_id``, ``collision``, ``time``, ``events`` (and ``position``); rewards, terminated and
truncated are the final step's. Like Gymnasium's, these keys are absent when no world ended.

Arrays. Every call returns fresh arrays; the env keeps a reference to the observation array
it returned (a robot that despawns reports its slot's last observation), so modify a copy.

Seeding. ``reset(seed=int)`` derives one seed per world from one ``SeedSequence``
(``env.world_seeds``); ``reset(seed=[s_0, ..., s_{M-1}])`` gives world m the seed ``s_m``
(as Gymnasium's vector envs do); ``reset()`` first uses the constructor's ``seed`` (else the
config's), later continues every world's own generator. Later episodes of a world (autoreset)
continue that world's generator. Equivalence, which the test suite checks on the thesis
configs and a churn config, events and noise included: world m gives bit-identical
observations, rewards, flags and positions to ``parallel_env(config).reset(seed=world_seeds[m])``
stepped with the same actions, and its later episodes to that env's ``reset()``.

Arguments. ``FormationVectorEnv(config=None, num_worlds=1, slots=None, seed=None,
autoreset_mode="next-step", info_positions=False, lidar_backend="auto", num_threads=None,
**sections)``: ``config`` and ``sections`` as for ``parallel_env``; ``num_threads`` is the scan
kernel's thread count (None: threads only where measured to win, as for ``parallel_env``;
results do not depend on it).

Cost. A world in which nothing but motion can happen this step (no robot scripted, no event
due, not its last step, robot frames parallel to the world frame) is *quiet*: the quiet worlds
are stepped together (:class:`~formation_env.sim.batch.WorldBatch`: one Chipmunk call per
world to write the commands, its ``world.physics_substeps`` ``cpSpaceStep`` calls, one read
of every body's position for all worlds, one pass over the contacts of all worlds) and, with
an ideal sensor and 4 worlds or more, scanned in one packed kernel call
(:class:`~formation_env.sensors.lidar.PackedScan`); rewards are one batched computation.
Other worlds run their env's own step phases. ``make bench`` measures the step against the
ParallelEnv and against Chipmunk's own ``cpSpaceStep`` of the same worlds (README,
"Performance").

Version history
* v0: initial release.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from formation_env.config import ConfigError, ScenarioConfig, load_config
from formation_env.env import FormationParallelEnv
from formation_env.scenario.tasks import REWARDS, StepContext
from formation_env.sensors.lidar import PackedScan
from formation_env.sim.batch import AVAILABLE as _BATCH_AVAILABLE
from formation_env.sim.batch import WorldBatch
from formation_env.sim.graph import neighbor_sums_flat
from formation_env.sim.ids import agent_index
from formation_env.util.actions import real_array

__all__ = ["AUTORESET_MODES", "FormationVectorEnv"]

#: From this many worlds stepping at once their scans are one batched kernel call; below it
#: one call per world is cheaper (the batched call packs the worlds' arrays first).
_BATCH_SCAN_MIN = 4

#: Accepted values of ``autoreset_mode``.
AUTORESET_MODES: tuple[str, ...] = ("next-step", "same-step")


def _positive_int(value: Any, name: str) -> int:
    """``value`` as an int >= 1, else ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")
    return int(value)


class _Slots:
    """Which robot holds which slot in one world (``None``: idle)."""

    __slots__ = ("occupant", "of")

    def __init__(self, size: int) -> None:
        self.occupant: list[str | None] = [None] * size
        self.of: dict[str, int] = {}

    def fill(self, names: Sequence[str]) -> None:
        """Start afresh with ``names`` in slots ``0..len(names)-1``."""
        self.occupant = [None] * len(self.occupant)
        self.of = {}
        for name in names:
            self.take(name)

    def take(self, name: str) -> int:
        """Put ``name`` in the lowest free slot; returns it."""
        slot = self.occupant.index(None)
        self.occupant[slot] = name
        self.of[name] = slot
        return slot

    def free(self, name: str) -> None:
        """Make ``name``'s slot idle."""
        self.occupant[self.of.pop(name)] = None


@dataclass(frozen=True)
class _Layout:
    """Slots and world rows of some of one world's robots (``acting`` of them acted)."""

    names: list[str]
    acting: int
    occupant: list[str | None]
    batch_rows: Any  # the world's row table this was computed from (identity = still valid)
    slots: np.ndarray
    where: np.ndarray  # row in the world, -1 when the robot is no longer in it
    ids: np.ndarray
    world_size: int


@dataclass(frozen=True)
class _Gather:
    """Flat indices over the reported robots of the stepped worlds, in world order."""

    worlds: list[int]
    layouts: list[_Layout]
    starts: np.ndarray  # (W + 1,) offsets of each world's robots in the concatenated scan
    flat_slot: np.ndarray  # world * K + slot
    flat_row: np.ndarray  # row in the concatenated scan (0 when absent)
    present: np.ndarray
    all_present: bool
    acting: np.ndarray
    ids: np.ndarray
    desired: np.ndarray  # (N,) desired distances of the worlds' robots, m
    identity: bool  # slot j of the flat (M * K) rows holds scan row j: the scan is the answer


class FormationVectorEnv:
    """M worlds of one scenario stepped together (see the module docstring for the reference)."""

    metadata: ClassVar[dict[str, Any]] = {"name": "formation_vector_v0", "render_modes": []}

    def __init__(
        self,
        config: Any = None,
        num_worlds: int = 1,
        slots: int | None = None,
        seed: int | None = None,
        *,
        autoreset_mode: str = "next-step",
        info_positions: bool = False,
        lidar_backend: str = "auto",
        num_threads: int | None = None,
        **sections: Any,
    ) -> None:
        self.num_worlds = _positive_int(num_worlds, "num_worlds")
        if autoreset_mode not in AUTORESET_MODES:
            raise ValueError(
                f"autoreset_mode: {autoreset_mode!r} is not one of {', '.join(map(repr, AUTORESET_MODES))}"
            )
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
        ):
            raise ValueError(f"seed: must be a non-negative integer or None, got {seed!r}")
        self.config: ScenarioConfig = load_config(config, **sections)
        cfg = self.config
        self.possible_agents: list[str] = cfg.possible_agents()
        bound = len(self.possible_agents)
        if slots is None:
            self.num_slots = bound
        else:
            self.num_slots = _positive_int(slots, "slots")
            if self.num_slots < bound:
                raise ConfigError(
                    f"slots: {self.num_slots} is too few for scenario {cfg.name!r}: up to {bound} robots "
                    f"can be under policy control at once ({len(cfg.initial_names())} initial, the rest "
                    f"from spawn events and random joins: {', '.join(self.possible_agents)})"
                )
        self.autoreset_mode = autoreset_mode
        self.render_mode = None  # no render modes (worlds render through their ParallelEnvs)
        self.metadata = dict(self.metadata, autoreset_mode=autoreset_mode)
        self.info_positions = bool(info_positions)
        self.num_threads = num_threads
        kwargs: dict[str, Any] = {"lean_infos": True, "lidar_backend": lidar_backend}
        if num_threads is not None:
            kwargs["num_threads"] = num_threads
        self.worlds: list[FormationParallelEnv] = [
            FormationParallelEnv(cfg, **kwargs) for _ in range(self.num_worlds)
        ]
        self._lidar = self.worlds[0].lidar  # shared sensor spec and kernel (None: pymunk scans)
        rays = cfg.lidar.rays
        template = self.worlds[0]
        self.single_observation_space = template.observation_space(self.possible_agents[0])
        self.single_action_space = template.action_space(self.possible_agents[0])
        m, k = self.num_worlds, self.num_slots
        obs = self.single_observation_space
        self.observation_space = spaces.Box(obs.low.min(), obs.high.max(), (m, k, rays), np.float32)
        speed = cfg.robot.max_speed
        self.action_space = spaces.Box(-speed, speed, (m, k, 2), np.float32)
        self._reward_fn = REWARDS[cfg.task.name]
        self._ids = {name: agent_index(name) for name in self.possible_agents}
        self._slots = [_Slots(k) for _ in range(m)]
        self._acting: list[_Layout | None] = [None] * m  # layout of each world's current agents
        self._reported: list[_Layout | None] = [None] * m  # last step's reported robots
        self._gather: _Gather | None = None
        #: Per world, the last step count up to which it is quiet (see _split), and its steps.
        self._quiet_last = np.full(m, -1, dtype=np.int64)
        self._steps_done = np.zeros(m, dtype=np.int64)
        self._quiet_batch: tuple[list[int], list[_Layout], WorldBatch, np.ndarray] | None = None
        self._quiet_packed: tuple[WorldBatch, PackedScan | None] | None = None
        self._quiet_positions = np.zeros((0, 2))
        self._obs = np.zeros((m, k, rays), np.float32)
        self._done = np.zeros(m, dtype=bool)
        self._seed = seed
        self._has_reset = False
        self.world_seeds: list[int | None] = [None] * m

    # ------------------------------------------------------------------ properties
    @property
    def max_speed(self) -> float:
        """Action bound, m/s."""
        return self.config.robot.max_speed

    @property
    def control_dt(self) -> float:
        """Control period, s."""
        return self.config.world.control_dt

    def slot_agents(self, world: int) -> list[str | None]:
        """The robot id in each slot of ``world`` (``None``: idle), after the last call."""
        return list(self._slots[world].occupant)

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Start an episode in every world; returns ``(obs (M, K, rays), info)``.

        Args:
            seed: an int (one seed per world derived from it with a ``SeedSequence``), a list
                of M ints or ``None`` (world m gets ``seed[m]``), or ``None`` (first reset: the
                constructor's ``seed``, else the config's; later: continue each world).
            options: unused (Gymnasium signature).
        """
        seeds = self._world_seeds(seed)
        out = self._blank()
        for w in range(self.num_worlds):
            self._reset_world(w, seeds[w], out)
        self._has_reset = True
        self._obs = out["obs"]
        return self._obs, self._as_info(out, np.ones(self.num_worlds, dtype=bool))

    def step(self, actions: Any):
        """Advance every world one control period.

        Args:
            actions: ``(M, K, 2)`` body-frame velocities, m/s; rows of idle slots are ignored.

        Returns ``(obs, rewards, terminated, truncated, info)`` (see the module docstring).

        Raises:
            RuntimeError: before :meth:`reset`.
            ValueError: ``actions`` has the wrong shape or dtype, or an active slot's action is
                not finite (names world, slot and robot); nothing is stepped.
        """
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        commands = self._check_actions(actions)
        m = self.num_worlds
        next_step = self.autoreset_mode == "next-step"
        resetting = self._done.copy() if next_step else np.zeros(m, dtype=bool)
        stepping = np.flatnonzero(~resetting).tolist()

        quiet, busy = self._split(stepping)
        pending = {}
        for w in busy:
            pending[w] = self.worlds[w]._advance(commands[w, self._acting[w].slots])
        origins = self._advance_quiet(quiet, commands) if quiet else {}
        if quiet and len(quiet) == len(stepping) and self._quiet_scan() is not None:
            readings, positions = self._scan_quiet(quiet)
        else:
            readings, positions = self._scan(stepping, {w: origins[w] for w in quiet} if quiet else None)

        k = self.num_slots
        out = self._blank()
        rewards = np.zeros((m, k))
        terminated = np.zeros((m, k), dtype=bool)
        truncated = np.zeros((m, k), dtype=bool)
        ended = np.zeros(m, dtype=bool)
        layouts = []
        rescanned = False
        for w in stepping:
            if w in origins:  # nothing happened in this world: its layout stands
                layouts.append(self._acting[w])
                continue
            env, slots = self.worlds[w], self._slots[w]
            acting, changes = pending[w]
            stepped, left, truncate = env._settle(acting, changes)
            rescanned |= bool(changes.removed)
            for name in stepped[len(acting) :]:
                slots.take(name)
            layout = self._reported_layout(w, stepped, len(acting))
            layouts.append(layout)
            rows = layout.slots
            if left:
                terminated[w, rows] = [a in left for a in stepped]
            if truncate:
                truncated[w, rows] = True
            out["events"][w] = changes.log
            if truncate or left:
                env.agents = [] if truncate else [a for a in stepped if a not in left]
                env._agent_row = {a: i for i, a in enumerate(env.agents)}
                for name in stepped:
                    if name not in env._agent_row:
                        slots.free(name)
                self._acting[w] = self._make_layout(w, env.agents)
            elif len(stepped) != len(acting):
                env.agents = stepped
                env._agent_row = {a: i for i, a in enumerate(env.agents)}
                self._acting[w] = self._make_layout(w, env.agents)
            else:
                self._acting[w] = layout
            self._note_quiet(w)
            ended[w] = not env.agents
        if stepping:
            if rescanned:  # a robot left the world after the scan: its world was scanned again
                readings = np.concatenate([self.worlds[w]._scan_rows for w in stepping])
                positions = np.concatenate([self.worlds[w]._positions for w in stepping])
            self._write_rows(stepping, layouts, readings, positions, commands, out, rewards)
        if next_step:
            for w in np.flatnonzero(resetting).tolist():
                self._reset_world(w, None, out)
            # a world whose new episode is over at once (every robot gone at t = 0) restarts
            # again in the next call, like one that ended by stepping
            self._done = ended | (resetting & self._done)
            self._obs = out["obs"]
            info = self._as_info(out, resetting)
        else:
            final = None
            if ended.any():
                final = {key: value.copy() for key, value in out.items() if key != "events"}
                final["events"] = tuple(out["events"])
                for w in np.flatnonzero(ended).tolist():
                    self._clear_rows(w, out)
                    self._reset_world(w, None, out)
            self._done[:] = False
            self._obs = out["obs"]
            info = self._as_info(out, ended)
            if final is not None:
                info["final_obs"] = np.where(ended[:, None, None], final.pop("obs"), np.float32(0.0))
                info["_final_obs"] = ended.copy()
                info["final_info"] = final
                info["_final_info"] = ended.copy()
        return self._obs, rewards, terminated, truncated, info

    def close(self) -> None:
        """Release the worlds."""
        for env in self.worlds:
            env.close()

    # ------------------------------------------------------------------ internals
    def _blank(self) -> dict[str, Any]:
        """Zeroed per-slot arrays of one call (``obs``, ``active``, ...; ``events`` per world)."""
        m, k = self.num_worlds, self.num_slots
        out: dict[str, Any] = {
            "obs": np.zeros((m, k, self.config.lidar.rays), np.float32),
            "active": np.zeros((m, k), dtype=bool),
            "agent_id": np.zeros((m, k), dtype=np.int64),
            "collision": np.zeros((m, k), dtype=bool),
            "time": np.zeros(m),
            "events": [[] for _ in range(m)],
        }
        if self.info_positions:
            out["position"] = np.zeros((m, k, 2))
        return out

    def _as_info(self, out: dict[str, Any], reset: np.ndarray) -> dict[str, Any]:
        info = {key: value for key, value in out.items() if key != "obs"}
        info["events"] = tuple(out["events"])
        info["reset"] = reset.copy()
        return info

    def _make_layout(self, w: int, names: list[str], acting: int | None = None) -> _Layout:
        """Where world ``w``'s robots ``names`` sit now: their slots and world rows."""
        world, slots = self.worlds[w].world, self._slots[w]
        batch_rows = world._rows() if len(world) else None
        index = batch_rows.index if batch_rows is not None else {}
        return _Layout(
            names=list(names),
            acting=len(names) if acting is None else acting,
            occupant=list(slots.occupant),
            batch_rows=batch_rows,
            slots=np.array([slots.of[a] for a in names], dtype=np.intp),
            where=np.array([index.get(a, -1) for a in names], dtype=np.intp),
            ids=np.array([self._ids[a] for a in names], dtype=np.int64),
            world_size=len(world),
        )

    def _reported_layout(self, w: int, names: list[str], acting: int) -> _Layout:
        """:meth:`_make_layout` of this step's reported robots, reused while nothing changed."""
        cached = self._reported[w]
        world = self.worlds[w].world
        if (
            cached is not None
            and cached.acting == acting
            and cached.batch_rows is (world._rows() if len(world) else None)
            and cached.names == names
            and cached.occupant == self._slots[w].occupant
        ):
            return cached
        layout = self._reported[w] = self._make_layout(w, names, acting)
        return layout

    def _gather_index(self, worlds: list[int], layouts: list[_Layout]) -> _Gather:
        """Flat indices of the reported robots of ``worlds`` (cached while layouts stay)."""
        cached = self._gather
        if (
            cached is not None
            and cached.worlds == worlds
            and all(a is b for a, b in zip(cached.layouts, layouts, strict=True))
        ):
            return cached
        k = self.num_slots
        sizes = np.array([layout.world_size for layout in layouts], dtype=np.int64)
        starts = np.zeros(len(sizes) + 1, dtype=np.int64)
        np.cumsum(sizes, out=starts[1:])
        flat_slot = np.concatenate([w * k + layout.slots for w, layout in zip(worlds, layouts, strict=True)])
        where = np.concatenate([layout.where for layout in layouts])
        offset = np.repeat(starts[:-1], [len(layout.names) for layout in layouts])
        present = where >= 0
        acting = np.concatenate([np.arange(len(layout.names)) < layout.acting for layout in layouts])
        desired = [self.worlds[w]._desired_array(self.worlds[w].world.names) for w in worlds]
        gather = self._gather = _Gather(
            worlds=list(worlds),
            layouts=list(layouts),
            starts=starts,
            flat_slot=flat_slot,
            flat_row=np.where(present, where + offset, 0),
            present=present,
            all_present=bool(present.all()),
            acting=acting,
            ids=np.concatenate([layout.ids for layout in layouts]),
            desired=np.concatenate(desired) if desired else np.zeros(0),
            identity=len(flat_slot) == self.num_worlds * k
            and int(starts[-1]) == len(flat_slot)
            and bool((flat_slot == np.arange(len(flat_slot))).all())
            and bool((where + offset == np.arange(len(flat_slot))).all()),
        )
        return gather

    def _write_rows(
        self,
        worlds: list[int],
        layouts: list[_Layout],
        readings: np.ndarray,
        positions: np.ndarray,
        commands: np.ndarray | None,
        out: dict[str, Any],
        rewards: np.ndarray | None,
    ) -> None:
        """Observations, infos and rewards of the stepped worlds' reported robots, all at once.

        ``readings`` (N, rays) and ``positions`` (N, 2) are the worlds' robots concatenated in
        ``worlds`` order; ``rewards`` None (a reset): no rewards are computed. A robot no longer in the world (despawned this step) keeps its slot's
        previous observation, as the ParallelEnv reports its last scan.
        """
        g = self._gather_index(worlds, layouts)
        cfg = self.config
        m, k = self.num_worlds, self.num_slots
        slot, row, present = g.flat_slot, g.flat_row, g.present
        batch = self._quiet_batch
        if rewards is not None and batch is not None and batch[0] == worlds and batch[2].valid():
            contact = batch[2].contact_flags()  # every stepped world was quiet: one pass
        else:
            contact = np.concatenate([self.worlds[w].world.contact_flags() for w in worlds])
        if g.identity:  # every slot of every world holds its world's row in order: no gather
            out["obs"] = readings.reshape(m, k, -1)
            collision = contact
        elif g.all_present:
            obs = out["obs"].reshape(m * k, -1)
            obs[slot] = readings[row]
            collision = contact[row] if len(contact) else np.zeros(len(slot), dtype=bool)
        else:
            obs = out["obs"].reshape(m * k, -1)
            obs[slot[present]] = readings[row[present]]
            kept = slot[~present & g.acting]  # left the world: its last observation
            obs[kept] = self._obs.reshape(m * k, -1)[kept]  # (one that joined and left now: zeros)
            collision = (contact[row] if len(contact) else False) & present
        out["collision"].reshape(-1)[slot] = collision
        out["active"].reshape(-1)[slot] = True
        out["agent_id"].reshape(-1)[slot] = g.ids
        if self.info_positions:
            out["position"].reshape(m * k, 2)[slot[present]] = positions[row[present]]
        out["time"][worlds] = [self.worlds[w].world.time for w in worlds]
        if rewards is None:
            return

        squared_all, count_all = neighbor_sums_flat(
            positions, g.desired, g.starts, cfg.robot.mast_radius, cfg.formation.neighbor_range
        )
        if len(squared_all):
            squared = np.where(present, squared_all[row], 0.0)
            count = np.where(present, count_all[row], 0)
        else:
            squared, count = np.zeros(len(slot)), np.zeros(len(slot), np.int64)
        acted = commands.reshape(m * k, 2)[slot]
        if not g.acting.all():
            acted[~g.acting] = 0.0  # a robot that joined this step commanded nothing
        context = StepContext(
            agents=[],
            actions=acted,
            squared_error=squared,
            neighbor_count=count,
            collisions=collision,
            time=float("nan"),
        )
        rewards.reshape(-1)[slot] = self._reward_fn(context, cfg.task)

    def _clear_rows(self, w: int, out: dict[str, Any]) -> None:
        for key, value in out.items():
            if key == "events":
                value[w] = []
            else:
                value[w] = 0

    def _reset_world(self, w: int, seed: int | None, out: dict[str, Any]) -> None:
        """Reset world ``w`` and write its first rows into ``out``."""
        env = self.worlds[w]
        env.reset(seed=seed)
        if seed is not None:
            self.world_seeds[w] = seed
        slots = self._slots[w]
        slots.fill(env.agents)
        layout = self._acting[w] = self._make_layout(w, env.agents)
        self._write_rows(
            [w],
            [layout],
            env._scan_rows,
            env._positions,
            None,
            out,
            None,
        )
        self._gather = None
        self._note_quiet(w)
        out["events"][w] = list(env.event_log)
        self._done[w] = not env.agents

    def _world_seeds(self, seed: Any) -> list[int | None]:
        m = self.num_worlds
        if seed is None:
            if self._has_reset:
                return [None] * m
            root = self._seed if self._seed is not None else self.config.seed
            seed = int(root)
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = list(seed)
            if len(seeds) != m:
                raise ValueError(f"seed: a list of seeds needs one per world ({m}), got {len(seeds)}")
            for w, s in enumerate(seeds):
                if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0):
                    raise ValueError(f"seed[{w}]: must be a non-negative integer or None, got {s!r}")
            return [None if s is None else int(s) for s in seeds]
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed: must be a non-negative integer, a list of them, or None, got {seed!r}")
        state = np.random.SeedSequence(int(seed)).generate_state(m, dtype=np.uint64)
        return [int(s) for s in state]

    def _check_actions(self, actions: Any) -> np.ndarray:
        """Validate and clip: (M, K, 2) float64 body-frame commands, m/s."""
        shape = (self.num_worlds, self.num_slots, 2)
        arr = real_array(actions, f"actions (an array of shape {shape}, (vx, vy) in m/s)")
        if arr.shape != shape:
            raise ValueError(
                f"actions: expected shape {shape} (worlds, slots, (vx, vy)) in m/s, got {arr.shape}"
            )
        commands = arr.astype(np.float64)
        bad = ~np.isfinite(commands).all(axis=2)
        if bad.any():
            for w, s in zip(*np.nonzero(bad), strict=True):
                name = self._slots[w].occupant[s]
                if name is not None and not (self.autoreset_mode == "next-step" and self._done[w]):
                    raise ValueError(
                        f"actions: world {w}, slot {s} (robot {name!r}) is not finite: {commands[w, s].tolist()}"
                    )
            commands[bad] = 0.0
        bound = self.config.robot.max_speed
        np.minimum(commands, bound, out=commands)
        np.maximum(commands, -bound, out=commands)
        return commands

    def _note_quiet(self, w: int) -> None:
        """After world ``w``'s reset or busy step: up to which step count it stays quiet."""
        env = self.worlds[w]
        layout = self._acting[w]
        self._steps_done[w] = env._steps
        if (
            _BATCH_AVAILABLE
            and layout is not None
            and layout.acting == len(layout.names) == layout.world_size > 0
            and layout.batch_rows is env.world._batch_rows
            and not layout.batch_rows.rotated
        ):
            last = min(env.events.last_idle_step(env.world), self.config.world.max_steps - 1)
        else:
            last = -1
        self._quiet_last[w] = last

    def _split(self, stepping: list[int]) -> tuple[list[int], list[int]]:
        """``(quiet, busy)``: the worlds in which this step can change nothing but the robots'
        motion (no robot scripted, no event due, not the last step, robot frames parallel to
        the world's, every robot under policy control: :meth:`_note_quiet`), and the rest.
        Quiet worlds are stepped together (:meth:`_advance_quiet`); busy ones by their env's
        own phases."""
        ok = self._steps_done + 1 <= self._quiet_last
        if len(stepping) != self.num_worlds:
            mask = np.zeros(self.num_worlds, dtype=bool)
            mask[stepping] = True
            ok &= mask
        quiet = np.flatnonzero(ok).tolist()
        if len(quiet) == len(stepping):
            return quiet, []
        busy = sorted(set(stepping) - set(quiet))
        return quiet, busy

    def _advance_quiet(self, worlds: list[int], commands: np.ndarray) -> dict[int, np.ndarray]:
        """Commands and physics of the quiet worlds at once, as each env's ``_advance`` would
        do them (:class:`~formation_env.sim.batch.WorldBatch`); returns their robot centres
        after the step, (n_w, 2) m per world (rows of one fresh array)."""
        layouts = [self._acting[w] for w in worlds]
        cached = self._quiet_batch
        if (
            cached is None
            or cached[0] != worlds
            or not all(a is b for a, b in zip(cached[1], layouts, strict=True))
            or not cached[2].valid()
        ):
            envs = [self.worlds[w] for w in worlds]
            batch = WorldBatch([env.world for env in envs], [layout.names for layout in layouts])
            k = self.num_slots
            flat = np.concatenate([w * k + layout.slots for w, layout in zip(worlds, layouts, strict=True)])
            cached = self._quiet_batch = (list(worlds), layouts, batch, flat)
        _, _, batch, flat = cached
        velocities = commands.reshape(-1, 2)[flat]  # body = world frame here (headings 0)
        batch.set_commands(velocities)
        batch.step()
        starts = batch.starts.tolist()
        for i, w in enumerate(worlds):
            env = self.worlds[w]
            env._commanded = (env.agents, velocities[starts[i] : starts[i + 1]], {})
            env._steps += 1
        self._steps_done[worlds] += 1
        positions = self._quiet_positions = batch.positions()
        return {w: positions[starts[i] : starts[i + 1]] for i, w in enumerate(worlds)}

    def _quiet_scan(self) -> PackedScan | None:
        """The packed scan of the current quiet worlds (built on first use; None when the
        sensor or the worlds do not allow it, or there are too few worlds to batch)."""
        cached = self._quiet_batch
        if cached is None or self._lidar is None or len(cached[0]) < _BATCH_SCAN_MIN:
            return None
        if self._quiet_packed is None or self._quiet_packed[0] is not cached[2]:
            geometries = [self.worlds[w].world.geometry() for w in cached[0]]
            self._quiet_packed = (cached[2], self._lidar.packed(geometries))
        return self._quiet_packed[1]

    def _scan_quiet(self, worlds: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_scan` of quiet worlds only, from the centres :meth:`_advance_quiet` read."""
        positions = self._quiet_positions
        readings = self._quiet_scan().scan(positions)
        starts = self._quiet_batch[2].starts.tolist()
        for i, w in enumerate(worlds):
            lo, hi = starts[i], starts[i + 1]
            self.worlds[w]._store_rows(readings[lo:hi], positions[lo:hi])
        return readings, positions

    def _scan(
        self, worlds: list[int], origins: dict[int, np.ndarray] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Scan the given worlds in one batched kernel call (:meth:`Lidar.scan_many`).

        ``origins``: robot centres (n_w, 2) m already read for some worlds (quiet worlds,
        :meth:`_advance_quiet`). Returns their readings (N, rays) float32 and robot centres
        (N, 2) m, concatenated in ``worlds`` order; each world's env also keeps its own rows,
        as its ``_scan`` would.
        """
        if not worlds:
            return np.zeros((0, self.config.lidar.rays), np.float32), np.zeros((0, 2))
        envs = [self.worlds[w] for w in worlds]
        if self._lidar is None or len(envs) < _BATCH_SCAN_MIN:  # pymunk reference, or few worlds
            for env in envs:
                env._scan()
        else:
            known = origins or {}
            geometries = [env.world.geometry(known.get(w)) for w, env in zip(worlds, envs, strict=True)]
            rows = self._lidar.scan_many(geometries, [env._sensor_rng for env in envs])
            for env, geometry, readings in zip(envs, geometries, rows, strict=True):
                env._store_scan(geometry, readings)
        readings = np.concatenate([env._scan_rows for env in envs])
        positions = np.concatenate([env._positions for env in envs])
        return readings, positions
