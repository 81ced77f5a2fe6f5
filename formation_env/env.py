"""Formation: LIDAR-only Nexus robots keeping a distance-based formation while robots join and leave.

This environment is a PettingZoo ``ParallelEnv``: ``formation_env.parallel_env(...)``, or
``formation_env.env(...)`` for the AEC version (``parallel_to_aec`` with PettingZoo's order
enforcing wrapper).

===================== =============================================================
Import                ``import formation_env; env = formation_env.parallel_env("basic_4")``
Agents                ``nexus_1, nexus_2, ...``; the number varies within an episode
Possible agents       initial robots + scripted spawns + ``random.max_joins`` ids
Action space          ``Box(-max_speed, max_speed, (2,), float32)``: body-frame (vx, vy), m/s
Observation space     ``Box(min(0, no_return), range_max, (rays,), float32)``: own scan, m
State space           ``Box(-inf, inf, (5 * len(possible_agents),), float32)``
Parallel API          yes
Manual control        no
Render modes          ``human`` (pygame window), ``rgb_array`` (H x W x 3 uint8)
===================== =============================================================

World. Holonomic Nexus robots in a pymunk 2-D world (:mod:`formation_env.sim.world`), each a
colliding body circle (0.2 m) with a LIDAR-visible mast (0.05 m); velocities are tracked with a
bounded force. Optional arena walls and static obstacles.

Observation. Each agent observes only its own scan (:mod:`formation_env.sensors.lidar`): ray ``i`` at
bearing ``-pi + i * 2 pi / rays`` in the robot frame (index 0 straight back), reading the
distance in m to the first surface, ``no_return`` (0) when nothing is in
``[range_min, range_max]``. The sensor model (noise, dropout, quantisation, bearing jitter) is
set in the ``lidar`` section; its defaults are ideal.

Action. Commanded planar velocity ``(vx, vy)`` in m/s in the robot frame. ``step`` takes a
dict ``{agent: (vx, vy)}`` (any mapping); anything else, ``None`` or a list included, raises
``ValueError``. An action is a pair of real numbers, float or integer (``(1, 0)`` is 1 m/s
along x, then clipped); out-of-box actions are clipped; a non-finite action, an action of the
wrong shape or of a dtype that is not real (``bool``, complex, text:
:mod:`formation_env.util.actions`), or an action for an id outside ``possible_agents`` raises
``ValueError`` naming the agent. An agent missing from the dict commands zero (an empty dict: every agent does). Actions for ids that are possible but not currently agents (an agent that
has just left, as the usual ``{a: policy(obs[a]) for a in obs}`` loop sends, or a robot that
has not joined yet) are ignored.

Step. One step = one command and one scan, ``world.control_dt`` (0.1 s) of simulated time in
``world.physics_substeps`` pymunk steps. Order: commands, physics, due events, scans, scripted
hand-overs, rewards.

Joining and leaving (:mod:`formation_env.scenario.events`). A robot that joins is in ``agents`` and in
all five returned dicts in the step it appears. A robot that leaves (despawn, or the hand-over
to the exit script) is in all five dicts with ``terminated=True`` that step and gone from
``agents`` afterwards; one that joins and leaves in the same step is reported in that step
only, with ``terminated=True`` and a zero observation (it was never scanned). Robots under scripted control (approaching, exiting) are not agents but
are in the world and in every scan. An id is never reused within an episode.

Reward (``task`` section, :mod:`formation_env.scenario.tasks`). Task ``formation``:
``r_i = -w_e sum_j e_ij^2 - w_u |a_i|^2 - w_c collision_i - w_n max(0, min_neighbors - n_i)``
over i's ``n_i`` true neighbours (``w_n = isolation_weight``, 0 by default).

Termination and truncation. An agent terminates when it leaves; every agent is truncated when
simulated time reaches ``world.max_time``.

Infos (ground truth, for metrics and tests; policies never read them). ``infos[agent]`` has
``position`` and ``velocity`` (world frame, m and m/s), ``neighbors``:
``{id: {"distance": centre distance m, "error": e}}`` over the true sensing graph (pairs whose
ideal reading ``|p_i - p_j| - mast_radius`` is within ``formation.neighbor_range``), with
``e = |p_i - p_j| - mast_radius - d_i``, ``collision`` (bool), ``time`` (s) and ``events`` (the
event records of this step, the same list for every agent). A robot that had to wait for
its spot to clear has ``spawn_delay`` (s after its due time) in the step it joins.
``lean_infos=True`` keeps only ``collision`` (for training). Each ``infos[agent]`` is a dict
(:class:`~formation_env.sim.truth.AgentInfo`) whose ``position``, ``velocity`` and
``neighbors`` are built from the step's arrays on first read, so infos nobody reads cost
little; ``==``, ``repr``, ``json``, ``copy`` and ``pickle`` see the plain dict.

Events that do not happen. A spawn whose spot is occupied is retried every step for up to its
``max_wait`` (s, default 5), then given up; at ``t = 0`` such an overlap is a config error.
Every scheduled event ends in one record of ``env.event_log`` (and of that step's
``infos[agent]["events"]``): what happened, or ``spawn_failed`` / ``skipped`` with ``due``,
``reason`` and, for spawns, ``waited`` and ``blocked_by``. When the episode ends (truncation,
or no agent left) everything still queued is reported that way in the last step
(:mod:`formation_env.scenario.events`).

State. ``state()`` is, for every possible agent in order, ``[present, x, y, vx, vy]`` (world
frame), zeros for robots not in the world; for centralised critics.

Arguments. ``parallel_env(config="basic_4", render_mode=None, lean_infos=False,
lidar_backend="auto", render_rays_of=None, num_threads=None, **sections)``; ``render_rays_of``
names a robot of ``possible_agents`` whose rays and hits the renderer draws (drawn while it is
in the world); ``lidar_backend`` picks the scan kernel (``"auto"``: compiled with numba when
installed, else ``"numpy"``; ``"numba"``, ``"numpy"``; ``"pymunk"``: one pymunk ray query per
ray, the slow reference the benchmarks compare against); any other value of either raises
``ValueError`` at construction, naming the argument and listing the accepted values;
``num_threads`` is how many threads the compiled scan of a big world (64 robots or more) may
run on: an integer ``k`` up to ``k``; ``None`` (default) threads only where they pay: one
thread below ``lidar.AUTO_MIN_ROBOTS`` robots, above it all cores or one, whichever the scan's
own timings show faster on this machine now (:mod:`formation_env.sensors.lidar`); observations
are the same bit for bit for any count (anything
but ``None`` or an integer >= 1 raises ``ValueError``; the numpy kernel, on one thread, checks
and ignores it, the pymunk reference ignores it):
``config`` is a path, a shipped config name, a dict or a config object; each keyword is a
top-level config section deep-merged over it, e.g. ``parallel_env("basic_4",
lidar={"noise_std": 0.01})``. Bad configs raise :class:`formation_env.ConfigError`.

Determinism. The same config and seed give the same episode bit for bit, noise and events
included: ``reset(seed)`` derives independent generators for the layout, the sensor and the
event timeline from one ``SeedSequence``. ``reset(seed=None)`` uses the config's ``seed`` on
the first reset and continues the generator afterwards.

Scope: this module is the env's reference page (above) and its step loop; it runs a little
over ~500 lines because the docstring is the documentation users read with ``help()``.

Version history
* v0: initial release.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv

from formation_env.config import ScenarioConfig, load_config
from formation_env.scenario.events import Changes, EventEngine
from formation_env.scenario.tasks import REWARDS, StepContext
from formation_env.sensors.lidar import Lidar, pymunk_cast, to_readings
from formation_env.sim.graph import sensing_graph
from formation_env.sim.specs import LidarSpec
from formation_env.sim.truth import AgentInfo, StepTruth
from formation_env.sim.world import World, WorldGeometry
from formation_env.util.actions import all_real, is_real, non_real_dtype

__all__ = ["FormationParallelEnv"]

#: Accepted values of ``lidar_backend``: the scan kernels, plus the per-ray pymunk reference.
_LIDAR_BACKENDS: tuple[str, ...] = ("auto", "numba", "numpy", "pymunk")


@dataclass(frozen=True)
class _Truth:
    """Ground-truth sensing graph of one step (directed edges grouped by source row)."""

    names: list[str]
    positions: np.ndarray
    row: dict[str, int]
    bounds: np.ndarray
    neighbor: np.ndarray
    distance: np.ndarray
    error: np.ndarray
    squared_error: np.ndarray
    neighbor_count: np.ndarray

    def pair_errors(self) -> list[tuple[str, str, float]]:
        """Each neighbouring pair once: ``(name_i, name_j, e_ij m)`` with row i < row j."""
        source = np.repeat(np.arange(len(self.names)), np.diff(self.bounds))
        return [
            (self.names[i], self.names[j], float(e))
            for i, j, e in zip(source.tolist(), self.neighbor.tolist(), self.error, strict=True)
            if i < j
        ]


class FormationParallelEnv(ParallelEnv, EzPickle):
    """The formation environment (see the module docstring for the reference)."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "formation_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        config: Any = None,
        render_mode: str | None = None,
        lean_infos: bool = False,
        lidar_backend: str = "auto",
        render_rays_of: str | None = None,
        num_threads: int | None = None,
        **sections: Any,
    ) -> None:
        EzPickle.__init__(
            self, config, render_mode, lean_infos, lidar_backend, render_rays_of, num_threads, **sections
        )
        self.config: ScenarioConfig = load_config(config, **sections)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.render_rays_of = render_rays_of
        self.lean_infos = bool(lean_infos)
        cfg = self.config
        self.metadata = dict(self.metadata, render_fps=round(1.0 / cfg.world.control_dt))
        self.possible_agents = cfg.possible_agents()
        self._possible = set(self.possible_agents)
        if render_rays_of is not None and render_rays_of not in self._possible:
            raise ValueError(
                f"render_rays_of: {render_rays_of!r} is not a robot of this scenario "
                f"(possible agents: {', '.join(self.possible_agents)})"
            )
        if lidar_backend not in _LIDAR_BACKENDS:
            raise ValueError(
                f"lidar_backend: {lidar_backend!r} is not one of {', '.join(map(repr, _LIDAR_BACKENDS))}"
            )
        if lidar_backend == "pymunk":
            if cfg.lidar.bearing_std > 0:
                raise ValueError("lidar_backend 'pymunk' (the reference) does not model bearing jitter")
            self.lidar = None  # one Space.segment_query_first per ray: the slow reference
        else:
            self.lidar = Lidar(cfg.lidar, backend=lidar_backend, threads=num_threads)
        low = min(0.0, cfg.lidar.no_return)
        high = max(cfg.lidar.range_max, cfg.lidar.no_return)
        self.observation_spaces = {
            a: spaces.Box(low, high, (cfg.lidar.rays,), np.float32) for a in self.possible_agents
        }
        speed = cfg.robot.max_speed
        self.action_spaces = {a: spaces.Box(-speed, speed, (2,), np.float32) for a in self.possible_agents}
        self.state_space = spaces.Box(-np.inf, np.inf, (5 * len(self.possible_agents),), np.float32)
        self._reward_fn = REWARDS[cfg.task.name]
        self._seed_sequence: np.random.SeedSequence | None = None
        self.agents: list[str] = []
        self.world: World | None = None
        self.events = EventEngine(cfg)
        self.event_log: list[dict] = []
        self._renderer = None
        self._last_obs: dict[str, np.ndarray] = {}
        self._scan_rows = np.zeros((0, cfg.lidar.rays), np.float32)
        self._scan_names: list[str] = []
        self._scans_by_name: dict[str, np.ndarray] | None = {}
        #: The true sensing graph of the last reset/step (what ``render`` draws as edges).
        self._last_truth: _Truth | None = None
        self._steps = 0
        #: Whether each robot in the world touched anything at the end of the last reset/step.
        self.collisions: dict[str, bool] = {}
        self._agent_row: dict[str, int] = {}
        self._positions = np.zeros((0, 2))
        self._desired_cache: tuple[tuple[str, ...], np.ndarray] = ((), np.zeros(0))
        self._rows_cache: tuple[list[str], list[str], dict[str, int], np.ndarray, np.ndarray] | None = None
        self._commanded: tuple[list[str], np.ndarray, dict[str, np.ndarray]] = ([], np.zeros((0, 2)), {})

    def reconfigure(self, config: Any) -> None:
        """Switch this env to another scenario without building a new one.

        Afterwards the env is what ``FormationParallelEnv(config, ...)`` with this env's other
        constructor arguments is before its first reset: ``reset(seed=s)`` gives the same
        episode bit for bit (the learner envs start every episode of a task this way). Only
        what the config changes is rebuilt: the sensor when its spec differs, the spaces of
        agents that are new or whose bounds differ (kept ones are reseeded at reset, as fresh
        ones are), the event engine and the reward function. The episode in progress ends
        (call :meth:`reset`); an open render window stays open.

        Args:
            config: a path, shipped name, dict or :class:`ScenarioConfig` (no section keywords).

        Raises:
            ConfigError: a bad config; ValueError: ``render_rays_of`` is not a robot of the new
                scenario, or the pymunk reference backend with bearing jitter.
        """
        cfg = config if isinstance(config, ScenarioConfig) else load_config(config)
        possible = cfg.possible_agents()
        if self.render_rays_of is not None and self.render_rays_of not in possible:
            raise ValueError(
                f"render_rays_of: {self.render_rays_of!r} is not a robot of this scenario "
                f"(possible agents: {', '.join(possible)})"
            )
        if self.lidar is None and cfg.lidar.bearing_std > 0:
            raise ValueError("lidar_backend 'pymunk' (the reference) does not model bearing jitter")
        args = self._ezpickle_args  # the constructor's (config, render_mode, lean_infos, backend, ...)
        if self.lidar is not None and self.lidar.spec != cfg.lidar:
            self.lidar = Lidar(cfg.lidar, backend=args[3], threads=args[5])
        self._ezpickle_args = (cfg, *args[1:])
        self._ezpickle_kwargs = {}
        low, high = min(0.0, cfg.lidar.no_return), max(cfg.lidar.range_max, cfg.lidar.no_return)
        speed = cfg.robot.max_speed
        obs_spaces, act_spaces = {}, {}
        for a in possible:
            box = self.observation_spaces.get(a)
            fits = box is not None and box.shape == (cfg.lidar.rays,)
            fits = fits and box.low[0] == np.float32(low) and box.high[0] == np.float32(high)
            obs_spaces[a] = box if fits else spaces.Box(low, high, (cfg.lidar.rays,), np.float32)
            box = self.action_spaces.get(a)
            fits = box is not None and box.high[0] == np.float32(speed)
            act_spaces[a] = box if fits else spaces.Box(-speed, speed, (2,), np.float32)
        self.observation_spaces, self.action_spaces = obs_spaces, act_spaces
        if self.state_space.shape != (5 * len(possible),):
            self.state_space = spaces.Box(-np.inf, np.inf, (5 * len(possible),), np.float32)
        self.config = cfg
        self.metadata = dict(self.metadata, render_fps=round(1.0 / cfg.world.control_dt))
        self.possible_agents, self._possible = possible, set(possible)
        self._reward_fn = REWARDS[cfg.task.name]
        self.events = EventEngine(cfg)
        self._seed_sequence = None
        self.agents, self.world, self.event_log = [], None, []
        self._last_obs, self._last_truth, self._steps = {}, None, 0
        self._scan_rows = np.zeros((0, cfg.lidar.rays), np.float32)
        self._scan_names, self._scans_by_name = [], {}
        self.collisions, self._agent_row, self._positions = {}, {}, np.zeros((0, 2))
        self._desired_cache = ((), np.zeros(0))
        self._commanded = ([], np.zeros((0, 2)), {})

    # ------------------------------------------------------------------ PettingZoo API
    def observation_space(self, agent: str) -> spaces.Box:
        """Own scan: ``(rays,)`` float32 in m (see module docstring)."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """Body-frame velocity command ``(vx, vy)`` in m/s."""
        return self.action_spaces[agent]

    # Properties a policy may read (the sensor spec and its own goal, never positions).
    @property
    def lidar_spec(self) -> LidarSpec:
        """The sensor every robot carries."""
        return self.config.lidar

    @property
    def control_dt(self) -> float:
        """Control period, s."""
        return self.config.world.control_dt

    @property
    def max_speed(self) -> float:
        """Action box bound, m/s."""
        return self.config.robot.max_speed

    @property
    def mast_radius(self) -> float:
        """Radius of the masts every robot's LIDAR sees, m."""
        return self.config.robot.mast_radius

    def desired_distance(self, agent: str) -> float:
        """Robot ``agent``'s own desired LIDAR reading to a neighbour's mast, m."""
        return self.config.desired_distance(agent)

    @property
    def headings(self) -> dict[str, float]:
        """Fixed heading (rad, world frame) of every possible agent, from the config
        (:meth:`ScenarioConfig.headings`), never from the world; robots never turn."""
        return self.config.headings()

    @property
    def last_commands(self) -> dict[str, np.ndarray]:
        """World-frame velocity (m/s) each robot (agents and scripted) was commanded last step."""
        agents, commands, scripted = self._commanded
        return dict(zip(agents, commands, strict=True)) | scripted

    @property
    def time(self) -> float:
        """Simulated time of the episode, s."""
        return 0.0 if self.world is None else self.world.time

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; returns ``(observations, infos)``."""
        cfg = self.config
        if seed is not None:
            self._seed_sequence = np.random.SeedSequence(seed)
        elif self._seed_sequence is None:
            self._seed_sequence = np.random.SeedSequence(cfg.seed)
        layout_seq, sensor_seq, events_seq, spaces_seq, self._seed_sequence = self._seed_sequence.spawn(5)
        self._sensor_rng = np.random.default_rng(sensor_seq)
        space_seeds = spaces_seq.generate_state(2 * len(self.possible_agents))
        for k, agent in enumerate(self.possible_agents):
            self.observation_spaces[agent].seed(int(space_seeds[2 * k]))
            self.action_spaces[agent].seed(int(space_seeds[2 * k + 1]))

        self.world = World(
            cfg.robot,
            control_dt=cfg.world.control_dt,
            physics_substeps=cfg.world.physics_substeps,
            arena=cfg.world.arena,
            obstacles=cfg.world.obstacles,
        )
        self.events.reset(np.random.default_rng(events_seq))
        self.event_log = []
        for agent in cfg.initial_agents(np.random.default_rng(layout_seq)):
            self.world.add_robot(agent.name, agent.position, agent.heading)
            self.events.desired[agent.name] = agent.distance
        self.agents = cfg.initial_names()
        self._steps = 0
        changes = self.events.apply_due(self.world, 0.0, self.agents)
        self._scan()
        changes.extend(self.events.update_scripted(self.world, 0.0, self._scans))
        if changes.removed:
            self._scan()
        left = set(changes.left)  # a robot that joined and left at t = 0 is never an agent
        self.agents = [a for a in self.agents if a not in left] + [a for a in changes.joined if a not in left]
        if not self.agents:
            changes.log.extend(self.events.finish(0.0))
        self.event_log += changes.log
        self._agent_row = {a: k for k, a in enumerate(self.agents)}
        observations = {a: self._scans[a] for a in self.agents}
        self._last_obs = dict(observations)
        collisions = self._collisions()
        self._last_truth = self._truth(self.agents)
        infos = self._infos(self.agents, collisions, changes, self._last_truth)
        if self._renderer is not None:
            self._renderer.reset_view()
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def step(self, actions: Mapping[str, Any]):
        """Apply body-frame velocity commands and advance one control period.

        Args:
            actions: ``{agent: (vx, vy)}`` in m/s, robot frame (real numbers, float or
                integer; clipped to ``robot.max_speed``). An agent missing from the dict
                commands zero velocity this step, silently (an empty dict: every agent
                does; the module docstring's action contract); ids that are possible but not
                current agents (just left, not joined yet) are ignored.

        Returns ``(observations, rewards, terminations, truncations, infos)``.

        Raises:
            ValueError: ``actions`` is not a mapping, or an action is invalid (see
                :meth:`_check_actions`).
        """
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        commands = self._check_actions(actions)
        acting, changes = self._advance(commands)
        self._scan()
        stepped, left, truncate = self._settle(acting, changes)
        observations = {}
        scans = self._scans
        for agent in stepped:
            obs = scans.get(agent)
            if obs is None:  # left the world this step: its last scan (none if it joined now)
                obs = self._last_obs.get(agent)
                if obs is None:
                    obs = np.zeros(self.config.lidar.rays, np.float32)
            observations[agent] = obs
        self._last_obs.update(observations)
        collisions = self._collisions()
        truth = self._last_truth = self._truth(stepped)
        infos = self._infos(stepped, collisions, changes, truth)
        acted = np.zeros((len(stepped), 2))
        acted[: len(acting)] = commands
        context = StepContext(
            agents=stepped,
            actions=acted,
            squared_error=truth.squared_error,
            neighbor_count=truth.neighbor_count,
            collisions=np.array([collisions.get(a, False) for a in stepped], dtype=bool),
            time=self.world.time,
        )
        rewards = dict(zip(stepped, self._reward_fn(context, self.config.task).tolist(), strict=True))
        terminations = {a: a in left for a in stepped}
        truncations = {a: truncate for a in stepped}
        self.agents = [] if truncate else [a for a in stepped if a not in left]
        self._agent_row = {a: k for k, a in enumerate(self.agents)}
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    # ------------------------------------------------------------------ step phases
    # ``step`` is three phases around the scan, so that the vector env
    # (:mod:`formation_env.vector`) can run the scans of many worlds in one batched call
    # between them and stay bit-identical to this env.
    def _advance(self, commands: np.ndarray) -> tuple[list[str], Changes]:
        """Commands and physics of one control period, then the events now due.

        Args:
            commands: (len(agents), 2) float64 clipped body-frame velocities, m/s, in
                :attr:`agents` order (from :meth:`_check_actions`).

        Returns ``(acting, changes)``: the agents that acted and what the due events changed.
        """
        world = self.world
        world_commands = self._to_world(commands)
        world.set_commands(self.agents, world_commands)
        scripted = self.events.scripted_commands(world, self._scans) if self.events.scripted else {}
        for name, velocity in scripted.items():
            world.set_command(name, velocity)
        self._commanded = (self.agents, world_commands, scripted)
        world.step()
        self._steps += 1
        acting = list(self.agents)
        return acting, self.events.apply_due(world, world.time, acting)

    def _settle(self, acting: list[str], changes: Changes) -> tuple[list[str], set[str], bool]:
        """After the scan: scripted hand-overs (re-scanning after removals) and the episode end.

        Returns ``(stepped, left, truncate)``: the agents reported this step (those that acted,
        then those that joined), the ids that left, and whether time ran out.
        """
        world, time = self.world, self.world.time
        if self.events.scripted:
            changes.extend(self.events.update_scripted(world, time, self._scans))
        if changes.removed:
            self._scan()
        stepped = acting + [a for a in changes.joined if a not in acting]
        left = set(changes.left)
        truncate = self._steps >= self.config.world.max_steps
        if truncate or all(a in left for a in stepped):  # the episode ends with this step
            changes.log.extend(self.events.finish(time))
        self.event_log += changes.log
        return stepped, left, truncate

    def render(self):
        """Draw the world (``rgb_array``: returns an H x W x 3 uint8 frame)."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self.world is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            from formation_env.viz.render import Renderer

            self._renderer = Renderer(self.render_mode, fps=self.metadata["render_fps"])
        scans = np.stack([self._scans[n] for n in self.world.names]) if self.world.names else None
        recent = [e for e in self.event_log if e["time"] > self.world.time - 3.0]
        # Robots not driven by an event script are agents; not set(self.agents), which
        # truncation empties while the robots stay under the policy in the last frame.
        controlled = {n for n in self.world.names if n not in self.events.scripted}
        return self._renderer.draw(
            self.world,
            edges=self._last_truth.pair_errors() if self._last_truth is not None else (),
            scans=scans,
            scan_agent=self.render_rays_of if self.render_rays_of in self.world else None,
            controlled=controlled,
            time=self.world.time,
            events=recent[-4:],
            title=self.config.name,
        )

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def state(self) -> np.ndarray:
        """Global state ``[present, x, y, vx, vy]`` per possible agent, float32."""
        state = np.zeros((len(self.possible_agents), 5), dtype=np.float32)
        if self.world is not None and len(self.world):
            index = {a: k for k, a in enumerate(self.possible_agents)}
            rows = [index[n] for n in self.world.names]
            state[rows, 0] = 1.0
            state[rows, 1:3] = self.world.positions()
            state[rows, 3:5] = self.world.velocities()
        return state.ravel()

    # ------------------------------------------------------------------ internals
    def _check_actions(self, actions: Mapping[str, Any]) -> np.ndarray:
        """Validate and clip; returns (len(agents), 2) float64 body-frame commands, m/s.

        Raises ``ValueError`` when ``actions`` is not a mapping, and naming the agent for an
        unknown id, a wrong shape or a non-finite value. Ids that are possible but not current
        agents are ignored.
        """
        if not isinstance(actions, (dict, Mapping)):  # dict first: the common case, no ABC check
            raise ValueError(
                "actions must be a dict {agent: (vx, vy)} of body-frame velocities in m/s "
                f"(an empty dict commands zero for every agent), got {type(actions).__name__}"
            )
        commands = np.zeros((len(self.agents), 2))
        if not actions:
            return commands
        row = self._agent_row
        rows, values = [], []
        for agent, action in actions.items():
            k = row.get(agent)
            if k is None:
                if agent not in self._possible:  # the per-agent pass raises the first fault in order
                    self._fill_commands(actions, commands)
                continue  # just left, or not joined yet: ignored
            rows.append(k)
            values.append(action)
        try:  # every action a pair of real numbers: one conversion for all
            block = np.array(values) if values else np.zeros((0, 2))
        except (TypeError, ValueError):
            block = None
        if block is not None and block.shape == (len(values), 2) and is_real(block) and all_real(values):
            commands[rows] = block
        else:  # something is malformed: the per-agent pass below names it
            self._fill_commands(actions, commands)
        finite = np.isfinite(commands).all(axis=1)
        if not finite.all():
            agent = self.agents[int(np.flatnonzero(~finite)[0])]
            raise ValueError(f"action for {agent!r} is not finite: {commands[~finite][0].tolist()}")
        bound = self.config.robot.max_speed
        np.minimum(commands, bound, out=commands)
        np.maximum(commands, -bound, out=commands)
        return commands

    def _fill_commands(self, actions: Mapping[str, Any], commands: np.ndarray) -> None:
        """Write each current agent's action into its row of ``commands``, one by one,
        raising ``ValueError`` naming the first agent whose action is not a pair of numbers."""
        row = self._agent_row
        for agent, action in actions.items():
            k = row.get(agent)
            if k is None:
                if agent not in self._possible:
                    raise ValueError(
                        f"action for unknown agent {agent!r} (possible agents: {self.possible_agents})"
                    )
                continue  # just left, or not joined yet: ignored
            try:
                arr = action if isinstance(action, np.ndarray) else np.asarray(action)
            except (TypeError, ValueError):
                raise ValueError(f"action for {agent!r} is not a pair of numbers: {action!r}") from None
            dtype = non_real_dtype(action, arr)  # util.actions: bool, complex, text, objects refused
            if dtype is not None:
                raise ValueError(
                    f"action for {agent!r} is not a pair of numbers: {action!r} (dtype {dtype}, not a real dtype)"
                )
            if arr.shape != (2,):
                raise ValueError(
                    f"action for {agent!r}: expected shape (2,) (vx, vy) in m/s, got {arr.shape}"
                )
            try:
                commands[k] = arr
            except (TypeError, ValueError):
                raise ValueError(f"action for {agent!r} is not a pair of numbers: {action!r}") from None

    def _to_world(self, body_velocities: np.ndarray) -> np.ndarray:
        """Rotate (n, 2) body-frame velocities of the current agents into the world frame."""
        if not self.world.geometry_rotated:
            return body_velocities
        headings = np.array([self.world.robot(a).heading for a in self.agents])
        c, s = np.cos(headings), np.sin(headings)
        vx, vy = body_velocities[:, 0], body_velocities[:, 1]
        return np.stack([c * vx - s * vy, s * vx + c * vy], axis=1)

    def _scan(self) -> None:
        world = self.world
        geometry = world.geometry()
        if self.lidar is None:
            distances = pymunk_cast(world, self.config.lidar)
            rows = to_readings(distances, self.config.lidar, self._sensor_rng, backend="numpy")
        else:
            rows = self.lidar.scan(geometry, self._sensor_rng)
        self._store_scan(geometry, rows)

    def _store_scan(self, geometry: WorldGeometry, rows: np.ndarray) -> None:
        """Keep a scan of the world now: readings (n, rays) float32 in ``world.names`` order
        (also what the vector env hands over after scanning many worlds at once)."""
        self._scan_rows = rows
        self._scan_names = self.world.names
        self._scans_by_name = None  # built on first use (see _scans)
        self._positions = geometry.origins

    def _store_rows(self, rows: np.ndarray, positions: np.ndarray) -> None:
        """:meth:`_store_scan` from the readings (n, rays) and the robot centres (n, 2) m the
        scan was cast from (``world.names`` order), without a geometry."""
        self._scan_rows = rows
        self._scan_names = self.world.names
        self._scans_by_name = None
        self._positions = positions

    @property
    def _scans(self) -> dict[str, np.ndarray]:
        """The last scan by robot name (built on first use: the vector env rarely needs it)."""
        if self._scans_by_name is None:
            self._scans_by_name = dict(zip(self._scan_names, self._scan_rows, strict=True))
        return self._scans_by_name

    def _collisions(self) -> dict[str, bool]:
        """Contacts of every robot in the world now; kept as :attr:`collisions`."""
        self.collisions = self.world.in_contact()
        return self.collisions

    def _truth(self, agents: list[str]) -> _Truth:
        """The true sensing graph now (:mod:`formation_env.sim.graph`) over every robot in the
        world, and per-agent sums over it (rows follow ``agents``)."""
        names = self.world.names
        positions = self._positions  # from this step's scan (re-scanned after removals)
        graph = sensing_graph(
            positions,
            self._desired_array(names),
            self.config.robot.mast_radius,
            self.config.formation.neighbor_range,
        )
        row, agent_rows, present = self._rows_of(names, agents)
        if names == agents:  # every robot is an agent, in world order: rows as they are
            squared, count = graph.squared_error, graph.neighbor_count
        elif len(names):
            squared = np.where(present, graph.squared_error[agent_rows], 0.0)
            count = np.where(present, graph.neighbor_count[agent_rows], 0)
        else:
            squared, count = np.zeros(len(agents)), np.zeros(len(agents), np.int64)
        return _Truth(
            names=names,
            positions=positions,
            row=row,
            bounds=graph.bounds,
            neighbor=graph.target,
            distance=graph.distance,
            error=graph.error,
            squared_error=squared,
            neighbor_count=count,
        )

    def _rows_of(self, names: list[str], agents: list[str]) -> tuple[dict[str, int], np.ndarray, np.ndarray]:
        """``({name: world row}, agent rows (-1: not in the world), present)``, cached while
        the world's robots and the agents stay the same (read-only arrays)."""
        cached = self._rows_cache
        if cached is not None and cached[0] == names and cached[1] == agents:
            return cached[2], cached[3], cached[4]
        row = {n: k for k, n in enumerate(names)}
        agent_rows = np.array([row.get(a, -1) for a in agents], dtype=np.intp)
        present = agent_rows >= 0
        agent_rows.flags.writeable = False
        present.flags.writeable = False
        self._rows_cache = (list(names), list(agents), row, agent_rows, present)
        return row, agent_rows, present

    def _desired_array(self, names: list[str]) -> np.ndarray:
        """Desired distances d_i (m) of the robots in ``names`` order, cached per layout."""
        key = tuple(names)
        if self._desired_cache[0] != key:
            self._desired_cache = (key, np.array([self.events.desired[n] for n in names]))
        return self._desired_cache[1]

    def _infos(
        self, agents: list[str], collisions: dict[str, bool], changes: Changes, truth: _Truth
    ) -> dict[str, dict]:
        """Each agent's infos (module docstring): plain dicts with ``lean_infos``, else
        :class:`~formation_env.sim.truth.AgentInfo` dicts whose ground truth is built on first read."""
        if self.lean_infos:
            return {a: {"collision": collisions.get(a, False)} for a in agents}
        step_events = changes.log
        delays = {e["agent"]: e["delay"] for e in step_events if e["type"] == "spawn" and "blocked_by" in e}
        time = self.world.time
        shared = StepTruth(
            truth.names,
            truth.positions,
            self.world.velocities(),
            truth.bounds,
            truth.neighbor,
            truth.distance,
            truth.error,
        )
        row = truth.row
        infos: dict[str, dict] = {}
        for agent in agents:
            k = row.get(agent)
            if k is None:  # despawned this step: last known ground truth is gone with it
                infos[agent] = {"collision": False, "neighbors": {}, "time": time, "events": step_events}
                continue
            if agent in delays:
                info = AgentInfo(
                    collision=collisions.get(agent, False),
                    time=time,
                    events=step_events,
                    spawn_delay=delays[agent],
                )
            else:
                info = AgentInfo(collision=collisions.get(agent, False), time=time, events=step_events)
            infos[agent] = info.attach(shared, k)
        return infos
