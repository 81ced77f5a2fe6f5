"""One robot as a Gymnasium env: the learner joins or leaves a formation the others keep.

===================== =============================================================
Import                ``gymnasium.make("formation_env:formation_env/JoinNear-v0")``
                      or ``SingleAgentEnv("join_near")``
Ids                   ``formation_env/JoinNear-v0``, ``JoinFar-v0``, ``Leave-v0``,
                      ``LeaveInterior-v0`` (tasks ``configs/train/tasks/*.yaml``)
Action space          ``Box(-1, 1, (2,), float32)``: body-frame (vx, vy) in units of
                      ``robot.max_speed`` (0.6 m/s by default)
Observation space     ``Box`` of ``history * frame (+ 2)`` float32: the learner's last scans
                      (raw readings in m, or its nearest objects), oldest first, then its
                      last action (:mod:`.observation`)
Reward                :mod:`formation_env.scenario.tasks.learner`, term by term
Termination           success (after ``success.settle`` s more), or a collision when
                      ``end_on_collision``
Truncation            ``max_time`` of simulated time
Render modes          ``rgb_array``, ``human``
===================== =============================================================

Each reset draws an episode of the task (:func:`~formation_env.scenario.tasks.draw_episode`:
formation size, slot or start, LIDAR noise) from the env's generator and builds a
:class:`~formation_env.env.FormationParallelEnv` for it. The learner is the robot
``task.learner``; every other robot (an incumbent) is run by ``others``: a policy object with
``reset(seed)`` and ``act(observations) -> actions`` (the thesis controller, typically), a
factory ``others(parallel_env) -> policy`` called once per episode, or ``None`` for the task's
``others`` policy built through the registry (:func:`formation_env.policies.make_policy`), so
this package never imports ``baselines``. The learner observes only its own scan; ground
truth goes into rewards and infos only.

Infos, every step: ``is_success`` (bool), ``time`` (s), ``time_to_success`` (s or None),
``peak_displacement`` and ``peak_edge_error`` (m, the incumbents' disturbance so far),
``collision_steps``, ``collision`` (the learner touches something now), ``incumbents`` (their
number), ``noise_level`` (drawn, 0 ideal .. 1 lab) and ``reward_terms`` (dict of floats).

Determinism: ``reset(seed=s)`` gives the same episode bit for bit for the same task and
``others``; ``reset()`` continues the generator.

Bad input: an action that is not shape ``(2,)`` or not finite raises ``ValueError``; an
unknown task, a bad task file or bad overrides raise :class:`formation_env.ConfigError`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from formation_env.config import ConfigError
from formation_env.config.learner import LearnerTaskConfig
from formation_env.config.loader import load_yaml_model
from formation_env.env import FormationParallelEnv
from formation_env.policies import make_policy  # the registry: this package never imports baselines
from formation_env.scenario.tasks import (
    EpisodePlan,
    LearnerMeasures,
    MeasuresSnapshot,
    draw_episode,
    learner_reward,
)
from formation_env.scenario.tasks.teacher import (
    DEFAULT_GAIN,
    DEFAULT_GAP_GAIN,
    DEFAULT_GAP_SPEED,
    choose_exit_gap,
    gap_teacher_command,
    slot_teacher_command,
)
from formation_env.util.actions import non_real_dtype
from formation_env.wrappers.observation import ObservationHistory, observation_space

__all__ = ["TASK_FOLDER", "TEACHERS", "SingleAgentEnv", "end_flags", "load_task", "step_info"]

#: Experts :meth:`SingleAgentEnv.teacher_action` can ask: the thesis controller on the
#: learner's own scan, or the privileged slot teacher (joins) and gap teacher (leaves).
TEACHERS = ("thesis", "slot", "gap")

#: Where shipped learner tasks live, under ``configs/``.
TASK_FOLDER = "train/tasks"


def load_task(
    task: str | Path | dict | LearnerTaskConfig, overrides: Sequence[str] = ()
) -> LearnerTaskConfig:
    """A learner task from a shipped name (``"join_near"``), a YAML path, a dict or a config;
    ``overrides`` are dotted ``key=value`` (``"max_time=30"``). The scenario sections are
    validated by drawing one episode.

    Raises:
        ConfigError: unknown name, unreadable file, unknown keys, bad values.
    """
    config = load_yaml_model(
        LearnerTaskConfig, task, overrides=overrides, folder=TASK_FOLDER, kind="task config"
    )
    draw_episode(config, np.random.default_rng(0))
    return config


class SingleAgentEnv(gymnasium.Env):
    """The learner's view of a join or leave episode (module docstring for the reference).

    Args:
        task: a task name, path, dict or :class:`LearnerTaskConfig`.
        others: the incumbents' policy, a factory ``(parallel_env) -> policy``, or None (the
            task's ``others``, through the registry).
        render_mode: ``"rgb_array"`` or ``"human"``.
        lidar_backend: passed to :class:`FormationParallelEnv`.
        overrides: dotted ``key=value`` overrides of the task.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(
        self,
        task: str | Path | dict | LearnerTaskConfig = "join_near",
        others: Any = None,
        render_mode: str | None = None,
        lidar_backend: str = "auto",
        overrides: Sequence[str] = (),
    ) -> None:
        self.task = load_task(task, overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._lidar_backend = lidar_backend
        self._others_arg = others
        probe = draw_episode(self.task, np.random.default_rng(0)).config
        lidar = probe.lidar
        self.max_speed = float(probe.robot.max_speed)
        self.metadata = dict(self.metadata, render_fps=round(1.0 / probe.world.control_dt))
        obs = self.task.observation
        self._history = ObservationHistory(
            lidar.rays, obs.history, obs.last_action, obs.encoding, obs.objects, lidar.no_return
        )
        self._scan_bounds = (min(0.0, lidar.no_return), max(lidar.range_max, lidar.no_return))
        self.observation_space = observation_space(
            lidar.rays,
            obs.history,
            obs.last_action,
            min(0.0, lidar.no_return),
            max(lidar.range_max, lidar.no_return),
            obs.encoding,
            obs.objects,
        )
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.parallel_env: FormationParallelEnv | None = None
        self.plan: EpisodePlan | None = None
        self.measures: LearnerMeasures | None = None
        self._others: Any = None
        self._teacher_policy: Any = None
        self._teacher_gap: tuple[str, str] | None = None
        self._scans: dict[str, np.ndarray] = {}
        self._success_time: float | None = None

    # ------------------------------------------------------------------ properties
    @property
    def learner(self) -> str:
        """The learner's agent id."""
        return self.task.learner

    def observation_layout(self) -> dict[str, Any]:
        """How observations are built (the ``observation`` of a trained model's manifest):
        ``rays``, ``history``, ``last_action``, ``encoding``, ``objects``, ``no_return``, the
        vector's ``size`` and the scan bounds ``low``/``high`` (m)."""
        h = self._history
        return {
            "rays": h.rays,
            "history": h.history,
            "last_action": h.last_action,
            "encoding": h.encoding,
            "objects": h.objects,
            "no_return": h.no_return,
            "size": h.size,
            "low": float(self._scan_bounds[0]),
            "high": float(self._scan_bounds[1]),
        }

    @property
    def learner_scan(self) -> np.ndarray:
        """The learner's latest scan (m, ``(rays,)``): what a scan-based policy (the thesis
        controller as a comparison) would act on."""
        return self._scans[self.learner]

    def teacher_action(
        self, teacher: str = "slot", gain: float | None = None, speed: float | None = None
    ) -> np.ndarray:
        """What an expert would send now, as a normalised action ``(2,)`` float32 in ``[-1, 1]``
        (units of ``max_speed``, robot frame), for imitation (DAgger labels).

        Args:
            teacher: ``thesis`` (the gradient controller on the learner's latest scan),
                ``slot`` (:func:`~formation_env.scenario.tasks.teacher.slot_teacher_command`,
                join tasks) or ``gap`` (:func:`~formation_env.scenario.tasks.teacher.gap_teacher_command`
                through the gap chosen at the episode's first call, leave tasks). ``slot`` and
                ``gap`` are privileged: they read the true positions of the world's robots.
            gain: the teacher's gain, 1/s (None: the module's default for that teacher).
            speed: the gap teacher's speed along the gap's normal, m/s (None: its default).

        Raises:
            ValueError: an unknown ``teacher``; ``slot`` on a leave task, ``gap`` on a join.
            RuntimeError: before ``reset()``.
        """
        if teacher not in TEACHERS:
            raise ValueError(f"teacher must be one of {', '.join(TEACHERS)}, got {teacher!r}")
        if self.parallel_env is None:
            raise RuntimeError("call reset() before teacher_action()")
        world = self.parallel_env.world
        if teacher == "thesis":
            if self._teacher_policy is None:
                self._teacher_policy = make_policy("thesis", self.parallel_env)
                self._teacher_policy.reset(0)
            command = np.asarray(self._teacher_policy.act({self.learner: self.learner_scan})[self.learner])
        elif teacher == "slot":
            command = slot_teacher_command(
                self.plan, world.names, world.positions(), world.headings(), self.max_speed,
                DEFAULT_GAIN if gain is None else gain,
            )  # fmt: skip
        else:
            if self.task.kind != "leave":
                raise ValueError(
                    f"the gap teacher needs a leave task; task {self.task.name!r} is a {self.task.kind}"
                )
            if self._teacher_gap is None:
                self._teacher_gap = choose_exit_gap(self.learner, world.names, world.positions())
            command = gap_teacher_command(
                self._teacher_gap, self.plan.start, self.learner, world.names, world.positions(),
                world.headings(), self.max_speed,
                DEFAULT_GAP_SPEED if speed is None else speed, DEFAULT_GAP_GAIN if gain is None else gain,
            )  # fmt: skip
        return np.clip(command / self.max_speed, -1.0, 1.0).astype(np.float32)

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Draw and start an episode; returns ``(observation, info)``."""
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(2**63 - 1))
        rng = np.random.default_rng(episode_seed)
        self.plan = draw_episode(self.task, rng)
        if self.parallel_env is not None:
            self.parallel_env.close()
        env = self.parallel_env = FormationParallelEnv(
            self.plan.config, render_mode=self.render_mode, lean_infos=True, lidar_backend=self._lidar_backend
        )
        observations, _ = env.reset(seed=episode_seed)
        self._others = self._make_others(env)
        self._others.reset(seed=episode_seed)
        self._scans = observations
        self._success_time = None
        self._teacher_policy = None
        self._teacher_gap = None
        self.measures = LearnerMeasures(self.plan, self.task)
        world = env.world
        snapshot = self.measures.reset(world.names, world.positions(), env.collisions, env.time)
        observation = self._history.reset(observations[self.learner])
        return observation, self._info(snapshot, {})

    def step(self, action: Any):
        """Send the learner's normalised action, let the others act, advance one control period."""
        if self.parallel_env is None:
            raise RuntimeError("call reset() before step()")
        normalised = self._checked(action)
        env = self.parallel_env
        incumbents = {a: self._scans[a] for a in env.agents if a != self.learner}
        actions = dict(self._others.act(incumbents)) if incumbents else {}
        settling = self._success_time is not None
        command = np.zeros(2) if settling else normalised.astype(np.float64) * self.max_speed
        actions[self.learner] = command
        observations, _, _, truncations, _ = env.step(actions)
        self._scans.update(observations)
        world = env.world
        snapshot = self.measures.update(world.names, world.positions(), env.collisions, env.time)
        reward, terms = learner_reward(self.task, snapshot, normalised)
        terminated, truncated, self._success_time = end_flags(
            self.task, snapshot, self._success_time, bool(truncations.get(self.learner, False))
        )
        observation = self._history.push(observations[self.learner], normalised)
        return observation, reward, terminated, truncated, self._info(snapshot, terms)

    def render(self):
        """Draw the world of the current episode (see :meth:`FormationParallelEnv.render`)."""
        if self.parallel_env is None:
            raise RuntimeError("call reset() before render()")
        return self.parallel_env.render()

    def close(self) -> None:
        """Close the current episode's env (and its render window)."""
        if self.parallel_env is not None:
            self.parallel_env.close()

    # ------------------------------------------------------------------ internals
    def _make_others(self, env: FormationParallelEnv) -> Any:
        others = self._others_arg
        if others is None:
            spec = self.task.others
            try:
                return make_policy(spec.name, env, **spec.options)
            except (TypeError, ValueError) as exc:
                raise ConfigError([("others", str(exc))], kind="task config") from None
        if hasattr(others, "act") and hasattr(others, "reset"):
            return others
        if isinstance(others, Callable):
            return others(env)
        raise TypeError(f"others: expected a policy, a factory or None, got {type(others).__name__}")

    def _checked(self, action: Any) -> np.ndarray:
        try:
            arr = action if isinstance(action, np.ndarray) else np.asarray(action)
        except (TypeError, ValueError):
            arr = np.asarray(None)
        dtype = non_real_dtype(action, arr)  # util.actions: bool, complex, text, objects refused
        if dtype is not None:
            raise ValueError(
                f"action for {self.learner!r} is not a pair of numbers: {action!r} (dtype {dtype})"
            )
        arr = arr.astype(np.float32)
        if arr.shape != (2,):
            raise ValueError(f"action for {self.learner!r}: expected shape (2,), got {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"action for {self.learner!r} is not finite: {arr.tolist()}")
        return np.clip(arr, -1.0, 1.0)

    def _info(self, snapshot: MeasuresSnapshot, terms: dict[str, float]) -> dict[str, Any]:
        return step_info(self.plan, snapshot, terms)


def step_info(plan: EpisodePlan, snapshot: MeasuresSnapshot, terms: dict[str, float]) -> dict[str, Any]:
    """The info of one reset or step of a learner episode (the module docstring's keys)."""
    info: dict[str, Any] = snapshot.summary()
    info.update(
        time=snapshot.time,
        collision=snapshot.collided,
        incumbents=len(plan.incumbents),
        noise_level=plan.noise_level,
        reward_terms=terms,
    )
    return info


def end_flags(
    task: LearnerTaskConfig, snapshot: MeasuresSnapshot, success_time: float | None, time_out: bool
) -> tuple[bool, bool, float | None]:
    """``(terminated, truncated, success_time)`` after a step: success (s, None before) is
    latched, the episode terminates ``success.settle`` s after it or on a collision when
    ``end_on_collision``, and is truncated when the env's time ran out (``time_out``) first."""
    if snapshot.succeeded_now:
        success_time = snapshot.time
    terminated = success_time is not None and (snapshot.time - success_time >= task.success.settle - 1e-9)
    if task.end_on_collision and snapshot.collided and not snapshot.success:
        terminated = True
    return bool(terminated), bool(time_out and not terminated), success_time


def make_learner_env(task: str, **kwargs: Any) -> Callable[[], SingleAgentEnv]:
    """A zero-argument constructor of ``SingleAgentEnv(task, **kwargs)`` (for vector envs)."""

    def build() -> SingleAgentEnv:
        return SingleAgentEnv(task, **kwargs)

    return build
