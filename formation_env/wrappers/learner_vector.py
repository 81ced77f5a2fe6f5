"""M learner episodes in one call: the join/leave tasks of :class:`SingleAgentEnv`, batched.

===================== =============================================================
Import                ``from formation_env.wrappers.learner_vector import LearnerVectorEnv``
Construct             ``LearnerVectorEnv("join_near", num_worlds=16, seed=0)``
Tasks                 ``join_near``, ``join_far``, ``leave``, ``leave_interior`` (or any
                      task config, as for :class:`SingleAgentEnv`)
Actions               ``(M, 2)``: each world's learner command, ``[-1, 1]`` in units of
                      ``robot.max_speed``, body frame (as ``SingleAgentEnv``'s)
Observations          ``(M, obs_size)`` float32: each learner's observation vector
                      (:mod:`.observation`, ``observation_space`` is one row's Box)
Rewards               ``(M,)`` float64; terminated, truncated ``(M,)`` bool
Infos                 a list of M dicts with ``SingleAgentEnv``'s keys
Autoreset             same-step: a world whose episode ended returns its next episode's
                      first observation; its info has ``final_observation`` (the ended
                      episode's last observation) and ``reset_info``
===================== =============================================================

Equivalence (the tests check it over whole episodes of every shipped task, autoresets
included): world m, seeded ``s``, returns bit for bit the observations, rewards, flags and
infos of ``SingleAgentEnv(task).reset(seed=s)`` stepped with the same actions, and its later
episodes those of that env's ``reset()`` (each world keeps its own generator, drawing one
episode seed per reset as ``SingleAgentEnv`` does).

Seeding. ``seed`` (constructor or :meth:`reset`) is an int (one seed per world derived with a
``SeedSequence``, :attr:`world_seeds`), a list of M ints (world m gets ``seed[m]``, as
Gymnasium's vector envs and the training ranks do; a ``None`` entry continues that world) or
None (fresh entropy at the first reset); ``reset()`` without a seed after the first
continues every world's generator, as ``SingleAgentEnv.reset()`` does.

One call. Every world is one :class:`~formation_env.env.FormationParallelEnv`, built once and
switched to each new episode's scenario with :meth:`~FormationParallelEnv.reconfigure` (no env
is rebuilt per reset). A step is: the incumbents of all worlds acted on in one call, commands
and physics per world, one compiled LIDAR cast over all worlds (each world keeps its drawn
sensor noise), then the ground-truth measures of all learners at once
(:class:`~formation_env.scenario.tasks.learner_batch.BatchMeasures`), and each learner's
reward and observation.

Incumbents (``others``). ``None``: the task's ``others`` policy through the registry
(:func:`formation_env.policies.make_policy`). A policy with ``act_batch(scans (M, K, rays),
active (M, K), agent_id (M, K))`` (the thesis controller) is one object for every world,
acting on all incumbents of all worlds at once: ``K`` slots per world (the task's most
incumbents), each episode's robots getting ids no earlier episode used, so that per-slot
state starts afresh; desired distances go in as ``desired (M, K)`` m when ``act_batch`` takes
them. A policy without ``act_batch`` (``zero``, ``random``, a user's) runs per world through
its dict ``act``, one instance per world (built once, reset with the episode seed each
episode, as ``SingleAgentEnv`` resets its own). ``others`` may also be a policy object (copied
per world when it has no ``act_batch``) or a factory ``(parallel_env) -> policy`` called per
episode.

Bad input: actions of another shape, a dtype that is not real (``bool``, complex, string,
object: :mod:`formation_env.util.actions`; float and integer ones are taken), or a non-finite
value (the message names the world) raise ``ValueError`` before any world is stepped.
"""

from __future__ import annotations

import copy
import inspect
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from formation_env.config import ConfigError
from formation_env.config.learner import LearnerTaskConfig
from formation_env.env import FormationParallelEnv
from formation_env.policies import make_policy
from formation_env.scenario.tasks import EpisodePlan, draw_episode, learner_reward
from formation_env.scenario.tasks.learner_batch import BatchMeasures
from formation_env.sensors.lidar import cast_many, to_readings
from formation_env.sim.ids import agent_index
from formation_env.util.actions import real_array
from formation_env.wrappers.observation import ObservationHistory, encode_frames
from formation_env.wrappers.single_agent import SingleAgentEnv, end_flags, step_info

__all__ = ["LearnerVectorEnv"]

#: Stride of the per-episode incumbent ids handed to ``act_batch`` (episode e's nexus_n is
#: ``n + e * _ID_STRIDE``), so a slot's owner changes at every new episode.
_ID_STRIDE = 1 << 20


class _PolicyView:
    """What a policy reads of an env (``ThesisController.from_env``), for every episode of a
    task: sensor spec, control period (s), speed bound (m/s), mast radius (m), desired
    distance (m) and headings (rad). Worlds' episodes differ in layout and sensor noise only,
    which no policy reads."""

    def __init__(self, env: FormationParallelEnv, task: LearnerTaskConfig) -> None:
        cfg = env.config
        self.lidar_spec = cfg.lidar
        self.control_dt = float(cfg.world.control_dt)
        self.max_speed = float(cfg.robot.max_speed)
        self.mast_radius = float(cfg.robot.mast_radius)
        self._distance = float(cfg.formation.distance)
        ids = [task.learner] + [f"nexus_{k}" for k in range(1, task.incumbents[1] + 2)]
        self.headings = {name: float(cfg.world.heading) for name in sorted(set(ids), key=agent_index)}

    def desired_distance(self, agent: str) -> float:
        """The formation's desired reading, m (learner tasks set no per-robot distances)."""
        return self._distance


class _World:
    """One world's episode state."""

    __slots__ = (
        "desired",
        "env",
        "episode",
        "history",
        "incumbent_ids",
        "incumbent_rows",
        "learner_row",
        "plan",
        "policy",
        "rng",
        "success_time",
    )

    def __init__(self, history: ObservationHistory) -> None:
        self.env: FormationParallelEnv | None = None
        self.rng: np.random.Generator | None = None
        self.plan: EpisodePlan | None = None
        self.history = history
        self.success_time: float | None = None
        self.policy: Any = None
        self.episode = 0
        self.learner_row = 0
        self.incumbent_rows = np.zeros(0, np.intp)
        self.incumbent_ids = np.zeros(0, np.int64)
        self.desired = np.zeros(0)


def _scan_worlds(envs: list[FormationParallelEnv]) -> None:
    """Scan every world now, in one compiled cast over all of them, each with its own sensor
    noise; bit for bit each env's own ``_scan()`` (same draws from each world's generator:
    bearing jitter, then range noise and dropout), whose rows each env keeps."""
    lidars = [env.lidar for env in envs]
    first = lidars[0]
    same = first is not None and all(
        lid is not None
        and lid.spec.rays == first.spec.rays
        and lid.spec.range_max == first.spec.range_max
        and not lid._fused(len(env.world))
        for lid, env in zip(lidars, envs, strict=True)
    )
    if len(envs) < 2 or not same:
        for env in envs:
            env._scan()
        return
    geometries = [env.world.geometry() for env in envs]
    jitters = [lid._jitter(g, env._sensor_rng) for lid, g, env in zip(lidars, geometries, envs, strict=True)]
    robots = sum(len(g.origins) for g in geometries)  # the Lidar picks the thread count for them
    distances = first._run(robots, lambda t: cast_many(geometries, first.spec, jitters, first.backend, t))
    for env, lid, g, d in zip(envs, lidars, geometries, distances, strict=True):
        env._store_scan(g, to_readings(d, lid.spec, env._sensor_rng, lid.backend))


class _Incumbents:
    """Acts for the incumbents of every world (module docstring, "Incumbents")."""

    def __init__(self, task: LearnerTaskConfig, others: Any, num_worlds: int, slots: int) -> None:
        self.task, self.others, self.slots = task, others, slots
        self.num_worlds = num_worlds
        self.shared: Any = None  # one policy with act_batch for all worlds
        self._takes_desired = False
        self._resolved = False

    def _from_registry(self, env: Any) -> Any:
        spec = self.task.others
        try:
            return make_policy(spec.name, env, **spec.options)
        except (TypeError, ValueError) as exc:
            raise ConfigError([("others", str(exc))], kind="task config") from None

    def _resolve(self, first: FormationParallelEnv) -> None:
        """Decide batched or per world, with the first world's first episode built."""
        self._resolved = True
        others = self.others
        if others is None:
            candidate = self._from_registry(_PolicyView(first, self.task))
        elif hasattr(others, "act") and hasattr(others, "reset"):
            candidate = others
        elif callable(others):
            return  # a factory: one policy per world and episode
        else:
            raise TypeError(f"others: expected a policy, a factory or None, got {type(others).__name__}")
        if callable(getattr(candidate, "act_batch", None)):
            self.shared = candidate
            self.shared.reset(seed=None)
            params = inspect.signature(candidate.act_batch).parameters
            self._takes_desired = "desired" in params or any(
                p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()
            )

    def start(self, world: _World, episode_seed: int) -> None:
        """A new episode of ``world`` (its env reset): the per-world policy, if any, resets."""
        if not self._resolved:
            self._resolve(world.env)
        if self.shared is not None:
            return
        others = self.others
        if others is None:
            if world.policy is None:
                world.policy = self._from_registry(world.env)
        elif hasattr(others, "act") and hasattr(others, "reset"):
            if world.policy is None:
                world.policy = others if self.num_worlds == 1 else copy.deepcopy(others)
        else:
            world.policy = others(world.env)
        world.policy.reset(seed=episode_seed)

    def act(self, worlds: list[_World]) -> list[np.ndarray]:
        """Commands (n_m, 2) m/s of each world's incumbents, in their row order (float64 from a
        per-world dict ``act``, as the ParallelEnv converts them; ``act_batch``'s own dtype)."""
        if self.shared is None:
            out = []
            for w in worlds:
                rows = w.env._scan_rows
                names = w.plan.incumbents
                if not names:
                    out.append(np.zeros((0, 2), np.float32))
                    continue
                actions = w.policy.act(
                    {n: rows[r] for n, r in zip(names, w.incumbent_rows.tolist(), strict=True)}
                )
                out.append(np.array([np.asarray(actions[n], dtype=np.float64) for n in names]))
            return out
        m, k = len(worlds), self.slots
        rays = worlds[0].env._scan_rows.shape[1]
        scans = np.zeros((m, k, rays), np.float32)
        active = np.zeros((m, k), dtype=bool)
        ids = np.zeros((m, k), np.int64)
        desired = np.zeros((m, k))
        for i, w in enumerate(worlds):
            n = len(w.incumbent_rows)
            scans[i, :n] = w.env._scan_rows[w.incumbent_rows]
            active[i, :n] = True
            ids[i, :n] = w.incumbent_ids
            desired[i, :n] = w.desired
        if self._takes_desired:
            commands = self.shared.act_batch(scans, active, ids, desired=desired)
        else:
            commands = self.shared.act_batch(scans, active, ids)
        commands = np.asarray(commands)
        return [commands[i, : len(w.incumbent_rows)] for i, w in enumerate(worlds)]


class LearnerVectorEnv:
    """M worlds of one learner task stepped together (module docstring for the reference).

    Args:
        task: a task name, path, dict or :class:`LearnerTaskConfig`.
        num_worlds: M >= 1.
        seed: an int, a list of M ints, or None (see "Seeding").
        others: the incumbents' policy (see "Incumbents").
        lidar_backend: passed to every world's :class:`FormationParallelEnv`.
        num_threads: threads of the compiled LIDAR cast (None: all cores; results do not
            depend on it).
        overrides: dotted ``key=value`` overrides of the task.
    """

    def __init__(
        self,
        task: str | Path | dict | LearnerTaskConfig = "join_near",
        num_worlds: int = 1,
        seed: int | Sequence[int] | None = None,
        others: Any = None,
        *,
        lidar_backend: str = "auto",
        num_threads: int | None = None,
        overrides: Sequence[str] = (),
    ) -> None:
        if isinstance(num_worlds, bool) or not isinstance(num_worlds, (int, np.integer)) or num_worlds < 1:
            raise ValueError(f"num_worlds: must be an integer >= 1, got {num_worlds!r}")
        self.num_worlds = int(num_worlds)
        template = SingleAgentEnv(task, others=None, lidar_backend=lidar_backend, overrides=overrides)
        self.task = template.task
        self.learner = template.learner
        self.max_speed = template.max_speed
        self.observation_space = template.observation_space
        self.action_space = template.action_space
        self.metadata = dict(template.metadata, render_modes=[])
        self.render_mode = None
        self._layout = template.observation_layout()
        self._world_kwargs: dict[str, Any] = {"lean_infos": True, "lidar_backend": lidar_backend}
        if num_threads is not None:
            self._world_kwargs["num_threads"] = num_threads
        self._check_seed(seed)
        self._seed = seed
        layout = self._layout
        self._worlds = [
            _World(
                ObservationHistory(
                    layout["rays"],
                    layout["history"],
                    layout["last_action"],
                    layout["encoding"],
                    layout["objects"],
                    layout["no_return"],
                )
            )
            for _ in range(self.num_worlds)
        ]
        self._measures = BatchMeasures(self.task, self.num_worlds)
        self._incumbents = _Incumbents(self.task, others, self.num_worlds, int(self.task.incumbents[1]))
        self._has_reset = False
        #: The seed each world was last seeded with (None: fresh entropy or not yet reset).
        self.world_seeds: list[int | None] = [None] * self.num_worlds

    # ------------------------------------------------------------------ properties
    def observation_layout(self) -> dict[str, Any]:
        """How observations are built (as :meth:`SingleAgentEnv.observation_layout`)."""
        return dict(self._layout)

    @property
    def batched_incumbents(self) -> bool:
        """Whether the incumbents of all worlds are acted on in one ``act_batch`` call."""
        return self._incumbents.shared is not None

    @property
    def plans(self) -> list[EpisodePlan | None]:
        """The drawn episode of each world now."""
        return [w.plan for w in self._worlds]

    @property
    def parallel_envs(self) -> list[FormationParallelEnv | None]:
        """Each world's ParallelEnv (the same object for every episode)."""
        return [w.env for w in self._worlds]

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | Sequence[int] | None = None, options: dict | None = None):
        """Start an episode in every world; returns ``(obs (M, obs_size), infos)``.

        Args:
            seed: see "Seeding"; None after the first reset continues every world.
            options: unused (Gymnasium signature).
        """
        self._check_seed(seed)
        if seed is None and not self._has_reset:
            seed = self._seed
        seeds = self._world_seeds(seed)
        obs = np.zeros((self.num_worlds, self.observation_space.shape[0]), np.float32)
        infos = []
        for m, (world, s) in enumerate(zip(self._worlds, seeds, strict=True)):
            if s is not None or world.rng is None:
                world.rng, _ = seeding.np_random(s)
                self.world_seeds[m] = s
            obs[m], info = self._start(world, m)
            infos.append(info)
        self._has_reset = True
        return obs, infos

    def step(self, actions: Any):
        """Send every learner's normalised action, let all incumbents act, advance one control
        period; returns ``(obs, rewards, terminated, truncated, infos)`` (module docstring).

        Raises:
            RuntimeError: before :meth:`reset`.
            ValueError: bad actions (the message names the world); nothing is stepped.
        """
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        normalised = self._checked(actions)
        worlds = self._worlds
        incumbent_commands = self._incumbents.act(worlds)
        all_commands = []
        for m, (world, inc) in enumerate(zip(worlds, incumbent_commands, strict=True)):
            env = world.env
            commands = np.zeros((len(env.agents), 2))
            if len(inc):
                commands[world.incumbent_rows] = inc
            if world.success_time is None:
                commands[world.learner_row] = normalised[m].astype(np.float64) * self.max_speed
            if not np.isfinite(commands).all():
                bad = int(np.flatnonzero(~np.isfinite(commands).all(axis=1))[0])
                raise ValueError(
                    f"world {m}: the incumbents' policy sent a non-finite action for "
                    f"{env.agents[bad]!r}: {commands[bad].tolist()}"
                )
            bound = env.config.robot.max_speed
            np.minimum(commands, bound, out=commands)
            np.maximum(commands, -bound, out=commands)
            all_commands.append(commands)
        pending = [w.env._advance(c) for w, c in zip(worlds, all_commands, strict=True)]  # all checked
        _scan_worlds([w.env for w in worlds])
        m_count = self.num_worlds
        obs = np.zeros((m_count, self.observation_space.shape[0]), np.float32)
        rewards = np.zeros(m_count)
        terminated = np.zeros(m_count, dtype=bool)
        truncated = np.zeros(m_count, dtype=bool)
        infos = []
        time_out = []
        for m, (world, (acting, changes)) in enumerate(zip(worlds, pending, strict=True)):
            env = world.env
            stepped, left, out_of_time = env._settle(acting, changes)
            env.agents = [] if out_of_time else [a for a in stepped if a not in left]
            env._agent_row = {a: k for k, a in enumerate(env.agents)}
            if len(env.world) != len(world.incumbent_rows) + 1:
                raise RuntimeError(f"world {m}: robots joined or left a learner episode")
            time_out.append(out_of_time)
        positions = np.concatenate([w.env._positions for w in worlds])  # the scan's centres: now
        collided = np.array([bool(w.env.world.contact_flags()[w.learner_row]) for w in worlds])
        times = np.array([w.env.time for w in worlds])
        snapshots = self._measures.update(positions, collided, times)
        frames = np.stack([w.env._scan_rows[w.learner_row] for w in worlds])
        if self._layout["encoding"] != "scan":  # one compiled call, bit for bit the per-scan frames
            frames = encode_frames(
                frames, self._layout["encoding"], self._layout["objects"], self._layout["no_return"]
            )
        for m, (world, snapshot) in enumerate(zip(worlds, snapshots, strict=True)):
            reward, terms = learner_reward(self.task, snapshot, normalised[m])
            term, trunc, world.success_time = end_flags(self.task, snapshot, world.success_time, time_out[m])
            observation = world.history.push_frame(frames[m], normalised[m])
            info = step_info(world.plan, snapshot, terms)
            if term or trunc:
                info["final_observation"] = observation
                observation, info["reset_info"] = self._start(world, m)
            obs[m], rewards[m], terminated[m], truncated[m] = observation, reward, term, trunc
            infos.append(info)
        return obs, rewards, terminated, truncated, infos

    def close(self) -> None:
        """Close every world's env."""
        for world in self._worlds:
            if world.env is not None:
                world.env.close()

    # ------------------------------------------------------------------ internals
    def _start(self, world: _World, m: int) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw and start ``world``'s next episode (as ``SingleAgentEnv.reset``)."""
        episode_seed = int(world.rng.integers(2**63 - 1))
        plan = world.plan = draw_episode(self.task, np.random.default_rng(episode_seed))
        if world.env is None:
            world.env = FormationParallelEnv(plan.config, **self._world_kwargs)
        else:
            world.env.reconfigure(plan.config)
        env = world.env
        env.reset(seed=episode_seed)
        world.episode += 1
        names = env.world.names
        row = {n: k for k, n in enumerate(names)}
        world.learner_row = row[self.learner]
        world.incumbent_rows = np.array([row[n] for n in plan.incumbents], np.intp)
        world.incumbent_ids = np.array(
            [agent_index(n) + world.episode * _ID_STRIDE for n in plan.incumbents], np.int64
        )
        world.desired = np.array([plan.config.desired_distance(n) for n in plan.incumbents])
        if list(env.agents) != names or len(row) != len(plan.incumbents) + 1:
            raise RuntimeError("a learner episode must start with the learner and its incumbents only")
        self._incumbents.start(world, episode_seed)
        world.success_time = None
        snapshot = self._measures.start(m, plan, names, env.world.positions(), env.collisions, env.time)
        observation = world.history.reset(env._scan_rows[world.learner_row])
        return observation, step_info(plan, snapshot, {})

    def _checked(self, actions: Any) -> np.ndarray:
        """Validate, cast to float32 and clip to ``[-1, 1]``: (M, 2)."""
        shape = (self.num_worlds, 2)
        arr = real_array(actions, f"actions (an array of shape {shape}, one learner action per world)")
        if arr.shape != shape:
            raise ValueError(
                f"actions: expected shape {shape} (worlds, (vx, vy) in [-1, 1]), got {arr.shape}"
            )
        arr = arr.astype(np.float32)
        finite = np.isfinite(arr).all(axis=1)
        if not finite.all():
            m = int(np.flatnonzero(~finite)[0])
            raise ValueError(
                f"actions: world {m} (learner {self.learner!r}) is not finite: {arr[m].tolist()}"
            )
        return np.clip(arr, -1.0, 1.0)

    def _check_seed(self, seed: Any) -> None:
        if seed is None:
            return
        if isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != self.num_worlds:
                raise ValueError(
                    f"seed: a list of seeds needs one per world ({self.num_worlds}), got {len(seed)}"
                )
            for m, s in enumerate(seed):
                if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0):
                    raise ValueError(f"seed[{m}]: must be a non-negative integer or None, got {s!r}")
            return
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed: must be a non-negative integer, a list of them, or None, got {seed!r}")

    def _world_seeds(self, seed: Any) -> list[int | None]:
        """One seed per world; None for a world: fresh entropy at its first reset, else continue."""
        if seed is None:
            return [None] * self.num_worlds
        if isinstance(seed, (list, tuple, np.ndarray)):
            return [None if s is None else int(s) for s in seed]
        state = np.random.SeedSequence(int(seed)).generate_state(self.num_worlds, dtype=np.uint64)
        return [int(s) for s in state]
