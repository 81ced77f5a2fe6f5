"""The thesis controller as a policy: perception + gradient law + optional mismatch estimator.

Per agent and per scan (one env step), :class:`ThesisController` runs

1. :mod:`baselines.thesis.perception` on the agent's own scan -> :class:`~baselines.thesis.perception.Neighbors`
   (Algorithms 1-6, Section 5.2.1; ``perception="thesis"`` or ``"robust"``);
2. :mod:`baselines.thesis.gradient`: ``e_k = distance_k - d``, ``u = c * sum_k unit_k * e_k``
   (Algorithm 7, Section 5.2.2; Section 4.4 ``u = -c1 B D_z D_z~ e``);
3. optionally :mod:`baselines.thesis.estimator`: ``u += -c2 * sum_{k estimated} unit_k * mu_hat_k``
   (Section 4.5, Section 5.2.3, Algorithm 8, appendix 12.3), integrated over ``control_dt``;
   it needs every robot to share one heading, so building it for other scenarios raises
   :class:`formation_env.ConfigError`;
4. saturation at ``v_max`` and the anti-shake dead zone ``v_min`` (appendix 12.2/12.3 lines
   "Saturation to reduce agents shaking"), then a clip to the env's action box.

Parameters and where they come from in the thesis
-------------------------------------------------
=================  =========  ===========================================================
parameter          default    thesis
=================  =========  ===========================================================
``d``              per agent  desired distance, ``env.desired_distance(agent)``; 0.8 m in
                              the controller code (12.2), 0.9 m / 1.0 m (robot 4) in the
                              estimator experiment (12.3, Section 6.3.4)
``perception``     thesis     Section 5.2.1, Algorithms 1-6 (``"robust"``: this project)
``min_range``      0.25 m     Algorithm 1 ``min_range`` (code 12.1)
``max_range``      1.2 m      Algorithm 1 ``max_range``: above ``d``, below the distance of
                              a neighbor's neighbor (Section 5.2.1)
``gap``            10 rays    Algorithm 3, the ``>= -10`` index-difference tests
``mast_radius``    0.05 m     robust perception only (not in the thesis)
``c``              0.5 1/s    ``c1`` of Section 4.4 / Algorithm 7 (``self.c``, code 12.2)
``v_max``          0.2 m/s    saturation, code 12.2 ``v_max``
``v_min``          0.02 m/s   anti-shake dead zone, code 12.2 ``v_min`` (0 = off)
``estimator``      None       Section 4.5 / Algorithm 8: ``"appendix"`` or ``"corrected"``
``c2``             2.9 1/s    estimator gain ``c_2`` (Section 4.5, Section 6.3.4: found by
                              trial), ``2.9`` in code 12.3; with ``"corrected"`` use
                              ``c2 = c`` (see :mod:`baselines.thesis.estimator`)
``rate``           2 1/s      ``mu_hat_dot = 2 (e - mu_hat)``, Algorithm 8 lines 5, 9, 14
``control_dt``     env        Algorithm 8's ``Delta T`` (wall time in the thesis; here the
                              env's simulated control period)
=================  =========  ===========================================================

What each robot perceived in the last :meth:`ThesisController.act` call is kept for recorders:
:attr:`ThesisController.last_perception` (``{agent: Neighbors}``),
:attr:`ThesisController.last_errors` (``{agent: e}``, m, shape ``(n,)``) and
:attr:`ThesisController.last_estimates` (``{agent: EstimatorOutput}``, estimator only).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines.base import PerAgentPolicy
from baselines.thesis.estimator import Estimator, EstimatorOutput, check_common_heading, make_estimator
from baselines.thesis.gradient import DeadZoneMemory, GradientLaw
from baselines.thesis.perception import Neighbors, Perception, PerceptionMode

__all__ = ["ThesisAgentState", "ThesisController", "thesis_estimator_factory", "thesis_factory"]


@dataclass
class ThesisAgentState:
    """One robot's controller state: desired distance ``d`` (m), dead-zone and estimator memory."""

    d: float
    memory: DeadZoneMemory = field(default_factory=DeadZoneMemory)
    estimator: Any = None


class ThesisController(PerAgentPolicy[ThesisAgentState]):
    """The thesis's distributed gradient controller for every agent (module docstring).

    Args:
        desired_distance: each agent's own ``d`` (m): a number, a mapping from agent id, or a
            callable ``agent_id -> d``; read when an agent is first seen.
        rays: rays per scan (observations must have shape ``(rays,)``).
        control_dt: control period, s (the estimator's integration step).
        max_speed: action-box bound, m/s (``None``: no extra clip beyond ``v_max``).
        perception: ``"thesis"``, ``"robust"`` or a :class:`Perception`.
        estimator: ``None``, ``"appendix"``, ``"corrected"`` or an estimator object.
        c, v_max, v_min: gradient gain (1/s), saturation and dead zone (m/s).
        c2: estimator gain (1/s), used when ``estimator`` is a name.
        mast_radius: other robots' mast radius, m (robust perception).
        no_return: the sensor's no-return value, m.
        perception_options: extra :class:`Perception` fields (``min_range``, ``max_range``,
            ``gap``, ``min_cluster_size``, ``outlier_tol``).
        estimator_options: extra estimator fields (``rate``, ``reset_each_scan``,
            ``transpose_bug``, ``line19_bug``, ``match_tol``).
        headings: each robot's fixed heading, rad, by id (config facts). With an estimator
            they must all be one heading (:func:`~baselines.thesis.estimator.check_common_heading`);
            ``None`` checks nothing (:meth:`from_env` always passes the env's).

    Raises:
        formation_env.ConfigError: an estimator with ``headings`` that differ.
    """

    def __init__(
        self,
        desired_distance: float | Mapping[str, float] | Callable[[str], float],
        *,
        rays: int = 360,
        control_dt: float = 0.1,
        max_speed: float | None = None,
        perception: PerceptionMode | Perception = "thesis",
        estimator: str | Estimator | None = None,
        c: float = 0.5,
        v_max: float = 0.2,
        v_min: float = 0.02,
        c2: float = 2.9,
        mast_radius: float = 0.05,
        no_return: float = 0.0,
        perception_options: Mapping[str, Any] | None = None,
        estimator_options: Mapping[str, Any] | None = None,
        headings: Mapping[str, float] | None = None,
    ) -> None:
        super().__init__()
        if not control_dt > 0:
            raise ValueError(f"control_dt must be > 0 s, got {control_dt}")
        self.rays = int(rays)
        self.control_dt = float(control_dt)
        self.max_speed = None if max_speed is None else float(max_speed)
        self._desired_distance = _distance_lookup(desired_distance)
        if isinstance(perception, Perception):
            self.perception = perception
        else:
            self.perception = Perception(
                mode=perception,
                mast_radius=mast_radius,
                no_return=no_return,
                **dict(perception_options or {}),
            )
        if isinstance(estimator, str):
            self.estimator: Estimator | None = make_estimator(
                estimator,  # type: ignore[arg-type]
                c2=c2,
                **dict(estimator_options or {}),
            )
        else:
            self.estimator = estimator
        if self.estimator is not None and headings is not None:
            name = estimator if isinstance(estimator, str) else type(estimator).__name__
            check_common_heading(headings, name)
        self.law = GradientLaw(c=c, v_max=v_max, v_min=v_min)
        self._last_perception: dict[str, Neighbors] = {}
        self._last_errors: dict[str, np.ndarray] = {}
        self._last_estimates: dict[str, EstimatorOutput] = {}

    @classmethod
    def from_env(
        cls,
        env: Any,
        perception: PerceptionMode | Perception = "thesis",
        estimator: str | Estimator | None = None,
        c: float = 0.5,
        v_max: float = 0.2,
        v_min: float = 0.02,
        c2: float = 2.9,
        **kw: Any,
    ) -> ThesisController:
        """Controller for ``env``; reads only what a robot knows.

        Reads ``env.lidar_spec`` (rays, no-return value), ``env.control_dt``,
        ``env.max_speed``, ``env.desired_distance`` (called per agent id when first seen) and
        ``getattr(env, "mast_radius", 0.05)`` (the other robots' mast radius, a robot
        property). With an estimator it also reads ``env.headings`` (every robot's fixed
        heading, from the config), only to refuse mixed headings, which the estimator cannot
        handle. ``kw`` go to the constructor (e.g. ``perception_options``).

        Raises:
            formation_env.ConfigError: an estimator, and robots that do not all share one
                heading (``policy.options.estimator: ...`` naming them).
        """
        spec = env.lidar_spec
        kw.setdefault("mast_radius", float(getattr(env, "mast_radius", 0.05)))
        return cls(
            env.desired_distance,
            rays=spec.rays,
            control_dt=float(env.control_dt),
            max_speed=float(env.max_speed),
            perception=perception,
            estimator=estimator,
            c=c,
            v_max=v_max,
            v_min=v_min,
            c2=c2,
            no_return=spec.no_return,
            headings=env.headings if estimator is not None else None,
            **kw,
        )

    @property
    def last_perception(self) -> dict[str, Neighbors]:
        """Neighbors each agent perceived in the last :meth:`act` call (a copy)."""
        return dict(self._last_perception)

    @property
    def last_errors(self) -> dict[str, np.ndarray]:
        """Errors ``e_k = distance_k - d`` (m, ``(n,)``, scan order) of the last :meth:`act`."""
        return dict(self._last_errors)

    @property
    def last_estimates(self) -> dict[str, EstimatorOutput]:
        """Estimator output per agent in the last :meth:`act` (empty without estimator)."""
        return dict(self._last_estimates)

    def reset(self, seed: int | None = None) -> None:
        """Forget every agent (dead-zone and estimator memories, last perception)."""
        super().reset(seed)
        self._clear_last()

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Commands (float32 ``(2,)``, m/s) for the agents in ``observations``."""
        self._clear_last()
        return super().act(observations)

    def initial_state(self, agent_id: str) -> ThesisAgentState:
        d = float(self._desired_distance(agent_id))
        est = self.estimator.new_state() if self.estimator is not None else None
        return ThesisAgentState(d=d, estimator=est)

    def act_agent(self, agent_id: str, observation: np.ndarray, state: ThesisAgentState) -> np.ndarray:
        scan = np.asarray(observation)
        if scan.shape != (self.rays,):
            raise ValueError(f"observation of {agent_id!r} has shape {scan.shape}, expected ({self.rays},)")
        neighbors = self.perception(scan)
        u, errors = self.law.raw(neighbors, state.d)
        if self.estimator is not None:
            out = self.estimator(neighbors, errors, self.control_dt, state.estimator)
            u = u + out.compensation
            self._last_estimates[agent_id] = out
        u = self.law.limit(u, state.memory)
        if self.max_speed is not None:
            u = np.clip(u, -self.max_speed, self.max_speed)
        self._last_perception[agent_id] = neighbors
        self._last_errors[agent_id] = errors
        return u

    def _clear_last(self) -> None:
        self._last_perception.clear()
        self._last_errors.clear()
        self._last_estimates.clear()


def _distance_lookup(
    desired: float | Mapping[str, float] | Callable[[str], float],
) -> Callable[[str], float]:
    """Normalise the ``desired_distance`` argument to a callable ``agent_id -> d`` (m)."""
    if callable(desired):
        return desired
    if isinstance(desired, Mapping):
        table = dict(desired)
        return lambda agent_id: table[agent_id]
    value = float(desired)
    return lambda agent_id: value


def thesis_factory(env: Any, **options: Any) -> ThesisController:
    """Registered as ``thesis``: :meth:`ThesisController.from_env` without estimator by default."""
    return ThesisController.from_env(env, **options)


def thesis_estimator_factory(env: Any, **options: Any) -> ThesisController:
    """Registered as ``thesis-estimator``: the same with the appendix estimator by default
    (``estimator="corrected"`` for the corrected one).

    Raises:
        ValueError: ``estimator=None`` (that is the ``thesis`` policy).
    """
    options.setdefault("estimator", "appendix")
    if options["estimator"] is None:
        raise ValueError("policy 'thesis-estimator' needs an estimator ('appendix' or 'corrected')")
    return ThesisController.from_env(env, **options)
