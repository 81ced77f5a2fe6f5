"""Judging a model during and after training, beside the scripted controllers, per task kind.

Every backend hands the pipeline a ``predict`` function: float32 ``(B, size)`` encoded
observations (unnormalised) to deterministic normalised actions ``(B, 2)`` in ``[-1, 1]``.
An evaluator turns it into the drivers of its task kind:

- :class:`LearnerEvaluator` (learner tasks): ``learned`` drives the learner of a
  :class:`~formation_env.wrappers.SingleAgentEnv` through
  :func:`formation_env.experiments.learner_eval.evaluate`; the comparisons are
  :func:`~formation_env.experiments.learner_eval.comparison_drivers` (``thesis``,
  ``scripted-exit`` for leave tasks, and the privileged ``slot-teacher`` / ``gap-teacher`` of
  a run cloned from it) on the same seeds. Curve rows: :mod:`baselines.learned.curve`.
- :class:`FormationEvaluator` (task ``formation``): ``learned`` drives every robot of the
  churn episodes (each scan encoded as in training), against the thesis controller; the test
  adds one episode of each of ``evaluation.scenarios``. Curve rows: steady RMS edge error,
  collision steps, re-settled fraction, mean robot-life return.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from baselines.learned.config import scenario_source
from baselines.learned.curve import curve_row, plot_learning_curve
from baselines.learned.dead_zone import OutputDeadZone
from baselines.learned.imitation import gradient_law_parameters, scan_gradient_law
from baselines.learned.residual import ResidualDriver
from formation_env import parallel_env
from formation_env.analysis.metrics import compute_metrics
from formation_env.experiments.learner_eval import TeacherDriver, comparison_drivers, evaluate, summarize
from formation_env.experiments.rollout import run_episode
from formation_env.policies import make_policy
from formation_env.wrappers import SingleAgentEnv
from formation_env.wrappers.observation import ObservationHistory

__all__ = ["LEARNED", "FormationEvaluator", "LearnerEvaluator", "Predict", "json_ready"]

#: Name of the trained policy among the drivers.
LEARNED = "learned"
#: ``(B, size)`` observations -> ``(B, 2)`` normalised actions.
Predict = Callable[[np.ndarray], np.ndarray]


def json_ready(value: Any) -> Any:
    """``value`` with NaN and infinities as None and tuples as lists (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.generic):
        return json_ready(value.item())
    return value


def _describe(name: str, s: dict[str, Any]) -> str:
    return (
        f"{name} success {s['success_rate']:.2f}, peak displacement "
        f"{s['peak_displacement_mean']:.3f} m, return {s['return_mean']:.1f}"
    )


class _PredictDriver:
    """A learner-task driver from a ``predict`` function."""

    def __init__(self, predict: Predict) -> None:
        self.predict = predict

    def begin(self, env: SingleAgentEnv, seed: int) -> None:
        """Feed-forward: the history is in the observation."""

    def action(self, env: SingleAgentEnv, observation: np.ndarray) -> np.ndarray:
        return self.predict(np.asarray(observation, np.float32)[None])[0]


class LearnerEvaluator:
    """Validation rows and the test report of a learner task (module docstring)."""

    def __init__(self, config: Any, task: Any) -> None:
        self.config, self.task = config, task
        self.env = SingleAgentEnv(task)
        self.baselines: dict[str, dict[str, Any]] = {}

    def _run(self, drivers: dict[str, Any], seeds: tuple[int, int]) -> dict[str, tuple[list, dict]]:
        out = {}
        for name, driver in drivers.items():
            results = evaluate(self.env, driver, range(*seeds))
            out[name] = (results, summarize(results))
        return out

    def evaluate_baselines(self, kept: dict[str, dict[str, Any]] | None = None) -> list[str]:
        """The comparisons on the validation seeds, once per run; one line each.

        Args:
            kept: their summaries as an earlier session of the run wrote them into its
                checkpoint (a resumed run does not judge them again); None: judge them now.
        """
        drivers = self._comparisons()
        if kept and set(kept) == set(drivers):
            self.baselines = {name: dict(kept[name]) for name in drivers}
        else:
            results = self._run(drivers, self.config.evaluation.validation_seeds)
            self.baselines = {name: s for name, (_, s) in results.items()}
        return [f"validation baseline: {_describe(n, s)}" for n, s in self.baselines.items()]

    def _comparisons(self) -> dict[str, Any]:
        """The scripted comparisons, with the slot teacher when the run is cloned from it."""
        spec = getattr(self.config, "imitation", None)
        teacher = None if spec is None else TeacherDriver(spec.teacher, spec.gain, spec.speed)
        return comparison_drivers(self.task, teacher)

    def _learned(self, predict: Predict) -> Any:
        """The learned policy's driver: ``predict`` alone, or the residual on the controller."""
        if self.config.action.residual == "none":
            return _PredictDriver(predict)
        return ResidualDriver(predict, self.config.action_scale(self.task))

    def validate(
        self, predict: Predict, step: int, wall: float, rollout: dict[str, float]
    ) -> tuple[dict, str]:
        """One learning-curve row and its line."""
        seeds = self.config.evaluation.validation_seeds
        _, summary = self._run({LEARNED: self._learned(predict)}, seeds)[LEARNED]
        return curve_row(step, wall, summary, rollout), f"step {step}: {_describe(LEARNED, summary)}"

    def test(self, predict: Predict) -> dict[str, Any]:
        """``eval.json``'s results on the test seeds: summaries and episodes per driver."""
        drivers = {LEARNED: self._learned(predict), **self._comparisons()}
        test = self._run(drivers, self.config.evaluation.test_seeds)
        return {
            "summaries": {name: summary for name, (_, summary) in test.items()},
            "episodes": {name: [r.to_dict() for r in results] for name, (results, _) in test.items()},
            "validation_baselines": self.baselines,
        }

    def plot(self, path: Any, curve: list[dict[str, float]]) -> None:
        """``learning_curve.png`` (matplotlib needed)."""
        title = f"{self.config.name}: {self.config.algorithm} on task {self.task.name} (validation seeds)"
        plot_learning_curve(path, curve, self.baselines, title)

    def close(self) -> None:
        self.env.close()


def row_encoder(scenario: Any, config: Any) -> ObservationHistory:
    """The one-frame encoder of the shared policy's rows (``config.observation``)."""
    lidar, obs = scenario.lidar, config.observation
    return ObservationHistory(lidar.rays, 1, False, obs.encoding, obs.objects, lidar.no_return)


class RowsPolicy:
    """A ``predict`` function as a multi-agent policy: every robot's scan encoded as in
    training (one frame), actions times the config's action scale (m/s), plus the thesis
    controller's command for a residual config, through the config's ``action.dead_zone``
    (with its ``dead_zone_memory``)."""

    def __init__(self, predict: Predict, env: Any, config: Any) -> None:
        self.predict = predict
        self.max_speed = float(config.action_scale(env.config))
        self.encoder = row_encoder(env.config, config)
        self.controller = make_policy("thesis", env) if config.action.residual == "thesis" else None
        self.dead_zone = OutputDeadZone(config.action.dead_zone, config.action.dead_zone_memory)

    def reset(self, seed: int | None = None) -> None:
        """Feed-forward, but the dead zone's memory and a residual's controller start afresh."""
        self.dead_zone.reset()
        if self.controller is not None:
            self.controller.reset(seed)

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not observations:
            return {}
        names = list(observations)
        rows = np.stack([self.encoder.reset(observations[a]) for a in names]).astype(np.float32)
        actions = np.clip(self.predict(rows), -1.0, 1.0).astype(np.float64) * self.max_speed
        if self.controller is not None:
            base = self.controller.act(observations)
            actions = actions + np.stack([base[a] for a in names])
        return dict(zip(names, self.dead_zone(names, actions.astype(np.float32)), strict=True))


class GradientLawPolicy:
    """The gradient teacher of a formation config as a policy: every robot's scan encoded as
    ``objects_range``, :func:`~baselines.learned.imitation.objects_gradient_law`, then the
    config's ``action.dead_zone`` (m/s, with its ``dead_zone_memory``). The law itself is
    memoryless; a comparison, not a trained model."""

    def __init__(self, env: Any, config: Any) -> None:
        self.law = gradient_law_parameters(config, env.config)
        self.objects = int(config.observation.objects)
        self.no_return = float(env.config.lidar.no_return)
        self.dead_zone = OutputDeadZone(config.action.dead_zone, config.action.dead_zone_memory)

    def reset(self, seed: int | None = None) -> None:
        """The dead zone's memory starts afresh."""
        self.dead_zone.reset()

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not observations:
            return {}
        names = list(observations)
        scans = np.stack([observations[a] for a in names])
        commands = scan_gradient_law(scans, self.objects, self.no_return, **self.law)
        return dict(zip(names, self.dead_zone(names, commands), strict=True))


def _episode_summary(metrics: dict[str, Any]) -> dict[str, Any]:
    steady = metrics.get("steady_state") or {}
    resettle = [e.get("resettling_time") for e in metrics.get("events") or [] if isinstance(e, dict)]
    return {
        "settling_time": metrics.get("settling_time"),
        "steady_rms": steady.get("rms_error"),
        "final_max_abs_error": metrics.get("final_max_abs_error"),
        "collisions": (metrics.get("collisions") or {}).get("total"),
        "events": len(resettle),
        "resettled": sum(r is not None for r in resettle),
        "resettling_times": resettle,
    }


def _aggregate(rows: list[dict[str, Any]]) -> dict[str, Any]:
    def mean(key: str) -> float | None:
        values = [r[key] for r in rows if r.get(key) is not None]
        return float(np.mean(values)) if values else None

    times = [t for r in rows for t in r["resettling_times"] if t is not None]
    return {
        "episodes": len(rows),
        "steady_rms_mean": mean("steady_rms"),
        "settling_time_mean": mean("settling_time"),
        "collision_steps_mean": mean("collisions"),
        "episodes_with_collisions": sum(bool(r["collisions"]) for r in rows),
        "events": sum(r["events"] for r in rows),
        "resettled": sum(r["resettled"] for r in rows),
        "resettling_time_median": float(np.median(times)) if times else None,
    }


class FormationEvaluator:
    """Validation rows and the test report of task ``formation`` (module docstring)."""

    def __init__(self, config: Any, scenario: Any) -> None:
        self.config, self.source = config, scenario_source
        self.baselines: dict[str, dict[str, Any]] = {}

    def _episodes(self, policy_for: Callable[[Any], Any], scenario: Any, seeds: Any) -> list[dict[str, Any]]:
        rows = []
        for seed in seeds:
            env = parallel_env(self.source(scenario))
            record = run_episode(env, policy_for(env), seed)
            rows.append({"seed": seed, **_episode_summary(compute_metrics(record))})
            env.close()
        return rows

    def evaluate_baselines(self, kept: dict[str, dict[str, Any]] | None = None) -> list[str]:
        """Nothing to do: the thesis controller is judged on the test episodes only."""
        return []

    def validate(
        self, predict: Predict, step: int, wall: float, rollout: dict[str, float]
    ) -> tuple[dict, str]:
        ev = self.config.evaluation
        rows = self._episodes(
            lambda env: RowsPolicy(predict, env, self.config), ev.churn, range(*ev.validation_seeds)
        )
        s = _aggregate(rows)
        row = {
            "timesteps": int(step),
            "wall_s": round(wall, 1),
            "steady_rms": s["steady_rms_mean"] if s["steady_rms_mean"] is not None else math.nan,
            "collision_steps": s["collision_steps_mean"] or 0.0,
            "resettled_fraction": s["resettled"] / s["events"] if s["events"] else math.nan,
            "life_return_mean": float(rollout.get("return_mean", math.nan)),
        }
        line = (
            f"step {step}: steady RMS {row['steady_rms']:.4f} m, collision steps "
            f"{row['collision_steps']:.1f}, re-settled {row['resettled_fraction']:.2f}"
        )
        return row, line

    def test(self, predict: Predict) -> dict[str, Any]:
        """``{"results": {learned|thesis|gradient-teacher: {"churn": ..., scenario: ...}}}`` on the
        test seeds (``gradient-teacher``: a run cloned from it)."""
        ev = self.config.evaluation
        factories = {
            LEARNED: lambda env: RowsPolicy(predict, env, self.config),
            "thesis": lambda env: make_policy("thesis", env),
        }
        spec = self.config.imitation
        if spec is not None and spec.teacher == "gradient":
            factories["gradient-teacher"] = lambda env: GradientLawPolicy(env, self.config)
        results: dict[str, Any] = {}
        for name, factory in factories.items():
            churn = self._episodes(factory, ev.churn, range(*ev.test_seeds))
            per: dict[str, Any] = {"churn": {"summary": _aggregate(churn), "episodes": churn}}
            for scenario in ev.scenarios:
                per[scenario] = self._episodes(factory, scenario, [None])[0]
            results[name] = per
        return {"results": results, "summaries": {n: r["churn"]["summary"] for n, r in results.items()}}

    def plot(self, path: Any, curve: list[dict[str, float]]) -> None:
        """No figure for this kind (the curve's CSV has the figures)."""

    def close(self) -> None:
        """Nothing held open."""


def evaluator(config: Any, target: Any) -> LearnerEvaluator | FormationEvaluator:
    """The evaluator of ``config``'s task kind."""
    return (
        FormationEvaluator(config, target) if config.kind == "formation" else LearnerEvaluator(config, target)
    )
