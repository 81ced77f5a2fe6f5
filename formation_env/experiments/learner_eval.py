"""Evaluate a learner-task driver on seeds: success, time to success, disturbance, collisions.

A **driver** decides the learner's normalised action in a
:class:`~formation_env.wrappers.SingleAgentEnv`; everything else (draws, incumbents, measures,
time limit) is the env's, so a learned policy and the scripted comparisons are judged by the
same rules on the same episodes:

- :class:`ScanPolicyDriver` runs a registered scan policy on the learner's own scan
  (``"thesis"``: the gradient controller; ``"scripted-exit"``: the exit script), built through
  the registry for each episode's env;
- any object with ``begin(env, seed)`` and ``action(env, observation) -> (2,)`` in ``[-1, 1]``
  (a trained model's driver, in ``baselines.learned``).

:func:`evaluate` returns one :class:`EpisodeResult` per seed; :func:`summarize` aggregates
them: success rate with its 95 % Wilson interval, median time to success over the successes,
mean and median of the peak incumbent displacement and edge error, the fraction of episodes
with a collision. Seeds are episode seeds of ``SingleAgentEnv.reset``; evaluation seeds
must be disjoint from those a model was trained or tuned on (``baselines.learned`` keeps
them apart).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np

from formation_env.experiments.benchmark.stats import wilson_interval
from formation_env.policies import make_policy
from formation_env.wrappers.single_agent import SingleAgentEnv

__all__ = [
    "TEACHER_DRIVERS",
    "Driver",
    "EpisodeResult",
    "ScanPolicyDriver",
    "TeacherDriver",
    "comparison_drivers",
    "evaluate",
    "evaluate_policy",
    "run_episode",
    "summarize",
    "wilson_interval",
]


class Driver(Protocol):
    """Chooses the learner's normalised action."""

    def begin(self, env: SingleAgentEnv, seed: int) -> None:
        """Called after each ``env.reset(seed=seed)``."""
        ...

    def action(self, env: SingleAgentEnv, observation: np.ndarray) -> np.ndarray:
        """``(2,)`` in ``[-1, 1]`` (units of ``env.max_speed``)."""
        ...


class ScanPolicyDriver:
    """A registered scan policy (``thesis``, ``scripted-exit``, ``zero`` ...) driving the learner
    from its own scan; built per episode with ``make_policy(name, env.parallel_env, **options)``."""

    def __init__(self, name: str, **options: Any) -> None:
        self.name, self.options = name, options
        self._policy: Any = None

    def begin(self, env: SingleAgentEnv, seed: int) -> None:
        self._policy = make_policy(self.name, env.parallel_env, **self.options)
        self._policy.reset(seed)

    def action(self, env: SingleAgentEnv, observation: np.ndarray) -> np.ndarray:
        command = self._policy.act({env.learner: env.learner_scan})[env.learner]
        return np.clip(np.asarray(command, dtype=np.float32) / env.max_speed, -1.0, 1.0)


class TeacherDriver:
    """A privileged teacher driving the learner
    (:meth:`~formation_env.wrappers.SingleAgentEnv.teacher_action`, ``slot`` or ``gap``): what
    a scan-only student cloned from it could reach at best; a reference, not a policy a robot
    can run."""

    def __init__(self, teacher: str = "slot", gain: float | None = None, speed: float | None = None) -> None:
        self.teacher, self.gain, self.speed = teacher, gain, speed

    def begin(self, env: SingleAgentEnv, seed: int) -> None:
        """The env keeps the teacher's per-episode choice (the gap) itself."""

    def action(self, env: SingleAgentEnv, observation: np.ndarray) -> np.ndarray:
        return env.teacher_action(self.teacher, self.gain, self.speed)


#: The comparison name of each privileged teacher, and the task kind it teaches.
TEACHER_DRIVERS = {"slot": ("slot-teacher", "join"), "gap": ("gap-teacher", "leave")}


def comparison_drivers(task: Any, teacher: TeacherDriver | None = None) -> dict[str, Any]:
    """The comparisons of a learner task: ``thesis``, plus ``scripted-exit`` for ``kind: leave``
    tasks, plus ``slot-teacher`` / ``gap-teacher`` (``teacher``, a run cloned from it) when it
    teaches the task's kind."""
    drivers: dict[str, Any] = {"thesis": ScanPolicyDriver("thesis")}
    if task.kind == "leave":
        drivers["scripted-exit"] = ScanPolicyDriver("scripted-exit")
    if teacher is not None and teacher.teacher in TEACHER_DRIVERS:
        name, kind = TEACHER_DRIVERS[teacher.teacher]
        if task.kind == kind:
            drivers[name] = teacher
    return drivers


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluated episode.

    Attributes:
        seed: episode seed.
        success: the task's success rule was met.
        time_to_success: s, None without success.
        peak_displacement: incumbents' largest displacement from their start, m.
        peak_edge_error: largest ``|e|`` of an incumbent-incumbent edge, m.
        collision_steps: steps the learner touched something.
        steps: env steps taken.
        episode_return: sum of rewards.
        incumbents: number of incumbents drawn.
        noise_level: LIDAR noise level drawn (0 ideal, 1 lab).
    """

    seed: int
    success: bool
    time_to_success: float | None
    peak_displacement: float
    peak_edge_error: float
    collision_steps: int
    steps: int
    episode_return: float
    incumbents: int
    noise_level: float

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values."""
        return asdict(self)


def run_episode(env: SingleAgentEnv, driver: Any, seed: int) -> EpisodeResult:
    """One episode of ``env`` from ``reset(seed=seed)`` with ``driver`` choosing the actions."""
    observation, info = env.reset(seed=seed)
    driver.begin(env, seed)
    total, steps, done = 0.0, 0, False
    while not done:
        observation, reward, terminated, truncated, info = env.step(driver.action(env, observation))
        total += float(reward)
        steps += 1
        done = terminated or truncated
    return EpisodeResult(
        seed=int(seed),
        success=bool(info["is_success"]),
        time_to_success=info["time_to_success"],
        peak_displacement=float(info["peak_displacement"]),
        peak_edge_error=float(info["peak_edge_error"]),
        collision_steps=int(info["collision_steps"]),
        steps=steps,
        episode_return=total,
        incumbents=int(info["incumbents"]),
        noise_level=float(info["noise_level"]),
    )


def evaluate(env: SingleAgentEnv, driver: Any, seeds: Iterable[int]) -> list[EpisodeResult]:
    """:func:`run_episode` for each seed, in order."""
    return [run_episode(env, driver, int(seed)) for seed in seeds]


def summarize(results: list[EpisodeResult]) -> dict[str, Any]:
    """Aggregate figures of ``results`` (module docstring); NaN where undefined."""
    n = len(results)
    wins = [r for r in results if r.success]
    low, high = wilson_interval(len(wins), n)

    def stat(values: list[float], fn: Any) -> float:
        return float(fn(values)) if values else float("nan")

    displacement = [r.peak_displacement for r in results]
    edge = [r.peak_edge_error for r in results]
    return {
        "episodes": n,
        "success_rate": len(wins) / n if n else float("nan"),
        "success_ci95": [low, high],
        "time_to_success_median": stat([r.time_to_success for r in wins], np.median),
        "peak_displacement_mean": stat(displacement, np.mean),
        "peak_displacement_median": stat(displacement, np.median),
        "peak_edge_error_mean": stat(edge, np.mean),
        "peak_edge_error_median": stat(edge, np.median),
        "collision_rate": sum(r.collision_steps > 0 for r in results) / n if n else float("nan"),
        "return_mean": stat([r.episode_return for r in results], np.mean),
    }


def evaluate_policy(spec: str, task: Any, seeds: Iterable[int]) -> dict[str, dict[str, Any]]:
    """A policy spec (a model path, ``learned:NAME``, a registered name) driving the learner of
    ``task`` beside the task's comparison controllers, on the same episodes:
    ``{driver: {"summary": ..., "episodes": [...]}}``, the spec's first.

    The spec acts on the learner's own scan, so a model's manifest (not the task's
    ``observation`` section) chooses its observation encoding and history.
    """
    env = SingleAgentEnv(task)
    drivers = {spec: ScanPolicyDriver(spec), **comparison_drivers(env.task)}
    seeds = [int(s) for s in seeds]
    out = {}
    try:
        for name, driver in drivers.items():
            results = evaluate(env, driver, seeds)
            out[name] = {"summary": summarize(results), "episodes": [r.to_dict() for r in results]}
    finally:
        env.close()
    return out
