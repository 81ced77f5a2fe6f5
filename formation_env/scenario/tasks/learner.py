"""Learner tasks: the ground-truth measures of an episode and the reward built from them.

Measures (:class:`LearnerMeasures`, updated once per env step from the world's true positions;
ground truth goes into rewards and infos, never into observations):

- **disturbance**: ``peak_displacement``, the largest distance (m) any incumbent has been from
  where it stood at ``t = 0`` (when the learner appeared or started to leave), and
  ``peak_edge_error``, the largest ``|e_ij|`` (m) of an edge between two incumbents in the true
  sensing graph, both running maxima over the episode;
- **collisions**: ``collision_steps``, steps in which the learner's body touched anything;
- **success**, latched once reached. join: the learner holds at least ``min_neighbors`` true
  neighbours with ``|e| < tolerance`` and every incumbent-incumbent edge has ``|e| <
  tolerance``, without a break for ``hold`` s; ``time_to_success`` is when that final hold
  began. leave: the learner has no true neighbour left (its ideal reading to every robot
  exceeds ``neighbor_range``) and has never touched anything; ``time_to_success`` is then.

Reward (:func:`learner_reward`), the sum of these terms each step, weights from
:class:`~formation_env.config.learner.RewardWeights` (``info["reward_terms"]`` has each one):

================ ======================================================================= ===========
term             value                                                                   unit of w
================ ======================================================================= ===========
``progress``     ``+w * delta``; join: decrease of the distance to the target slot,      1/m
                 leave: increase of the clearance ``min_j |p_l - p_j| - mast_radius``
                 (capped at ``neighbor_range + 0.1`` m)
``error``        join only: ``-w * sum_j |e_lj|`` over the learner's true neighbours and 1/m
                 the two incumbents that define the target slot (each once, in range or
                 not: leaving sensing range does not escape it)
``displacement`` ``-w * growth of peak_displacement`` this step (so the episode's        1/m
                 total is ``-w * peak_displacement``)
``edge_peak``    ``-w * growth of peak_edge_error`` this step                            1/m
``collision``    ``-w`` in each step the learner touches anything                        1
``effort``       ``-w * |a|^2``, ``a`` the normalised action in ``[-1, 1]^2``            1
``time``         ``-w`` per step                                                         1
``hold``         ``+w`` in each step the success condition holds                         1
``success``      ``+w`` once, in the step the episode becomes a success                  1
================ ======================================================================= ===========
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formation_env.config.learner import LearnerTaskConfig
from formation_env.scenario.tasks.episodes import EpisodePlan, slot_position
from formation_env.sim.graph import sensing_graph

__all__ = ["LearnerMeasures", "MeasuresSnapshot", "learner_reward"]

#: Clearance beyond the sensing range above which leaving earns no more progress, m.
_CLEARANCE_CAP = 0.1


@dataclass(frozen=True)
class MeasuresSnapshot:
    """What :class:`LearnerMeasures` knows after one step (module docstring for definitions).

    Attributes:
        time: simulated time, s.
        condition: the success condition holds at this step.
        success: the episode has succeeded (latched).
        succeeded_now: success was reached in this step.
        time_to_success: s, or None before success.
        peak_displacement: m (running maximum).
        peak_edge_error: m (running maximum).
        displacement_growth: growth of ``peak_displacement`` in this step, m.
        edge_peak_growth: growth of ``peak_edge_error`` in this step, m.
        learner_neighbors: the learner's true neighbours now.
        learner_within: of those, how many have ``|e| < tolerance``.
        learner_squared_error: ``sum_j e_lj^2`` over them, m^2.
        learner_abs_error: ``sum_j |e_lj|`` over them, m.
        slot_error: join: ``sum |e_lj|`` over the target slot's two incumbents that are not
            true neighbours of the learner (``e = |p_l - p_j| - mast_radius - d``), m; leave: 0.
        collided: the learner touches something now.
        collision_steps: steps so far in which it touched something.
        target: join: distance to the target slot, m; leave: capped clearance, m.
        progress: change of ``target`` in the rewarded direction this step, m.
    """

    time: float
    condition: bool
    success: bool
    succeeded_now: bool
    time_to_success: float | None
    peak_displacement: float
    peak_edge_error: float
    displacement_growth: float
    edge_peak_growth: float
    learner_neighbors: int
    learner_within: int
    learner_squared_error: float
    learner_abs_error: float
    slot_error: float
    collided: bool
    collision_steps: int
    target: float
    progress: float

    def summary(self) -> dict[str, float | bool | int | None]:
        """The per-episode figures (for ``info`` and evaluation): success, time to success (s),
        peak incumbent displacement and edge error (m), collision steps."""
        return {
            "is_success": self.success,
            "time_to_success": self.time_to_success,
            "peak_displacement": self.peak_displacement,
            "peak_edge_error": self.peak_edge_error,
            "collision_steps": self.collision_steps,
        }


class LearnerMeasures:
    """Success, disturbance and shaping quantities of one learner episode.

    Args:
        plan: the drawn episode (learner, incumbents, slot).
        task: the task (success rule).
    """

    def __init__(self, plan: EpisodePlan, task: LearnerTaskConfig) -> None:
        self.plan, self.task = plan, task
        cfg = plan.config
        self._mast = cfg.robot.mast_radius
        self._range = cfg.formation.neighbor_range
        self._d = cfg.formation.distance
        self._reference: dict[str, np.ndarray] = {}
        self.last: MeasuresSnapshot | None = None
        self._hold_start: float | None = None

    def reset(
        self, names: list[str], positions: np.ndarray, collisions: dict[str, bool], time: float
    ) -> MeasuresSnapshot:
        """Start from the robots at ``positions`` ((n, 2) m, rows of ``names``) at ``time``."""
        row = {n: k for k, n in enumerate(names)}
        self._reference = {a: positions[row[a]].copy() for a in self.plan.incumbents if a in row}
        self._hold_start = None
        self.last = None
        self.last = self._measure(names, positions, collisions, time, None)
        return self.last

    def update(
        self, names: list[str], positions: np.ndarray, collisions: dict[str, bool], time: float
    ) -> MeasuresSnapshot:
        """Measure the world after one step (same arguments as :meth:`reset`)."""
        self.last = self._measure(names, positions, collisions, time, self.last)
        return self.last

    def _slot_error(self, row: dict[str, int], positions: np.ndarray, neighbors: set[int]) -> float:
        slot = self.plan.slot
        if self.task.kind != "join" or slot is None:
            return 0.0
        learner = positions[row[self.plan.learner]]
        total = 0.0
        for name in (slot.first, slot.second):
            j = row.get(name)
            if j is not None and j not in neighbors:
                total += abs(float(np.hypot(*(positions[j] - learner))) - self._mast - self._d)
        return total

    def _target(self, row: dict[str, int], positions: np.ndarray) -> float:
        learner = positions[row[self.plan.learner]]
        if self.task.kind == "join":
            slot = self.plan.slot
            if slot is None or slot.first not in row or slot.second not in row:
                return 0.0
            target = slot_position(slot, positions[row[slot.first]], positions[row[slot.second]])
            return float(np.hypot(*(learner - target)))
        others = [positions[row[a]] for a in self.plan.incumbents if a in row]
        if not others:
            return self._range + _CLEARANCE_CAP
        clearance = float(np.min(np.hypot(*(np.asarray(others) - learner).T))) - self._mast
        return min(clearance, self._range + _CLEARANCE_CAP)

    def _measure(
        self,
        names: list[str],
        positions: np.ndarray,
        collisions: dict[str, bool],
        time: float,
        previous: MeasuresSnapshot | None,
    ) -> MeasuresSnapshot:
        task, learner = self.task, self.plan.learner
        row = {n: k for k, n in enumerate(names)}
        graph = sensing_graph(positions, np.full(len(names), self._d), self._mast, self._range)
        is_incumbent = np.array([n in self._reference for n in names], dtype=bool)
        both = is_incumbent[graph.source] & is_incumbent[graph.target]
        edge_peak_now = float(np.max(np.abs(graph.error[both]))) if both.any() else 0.0
        moved = [float(np.hypot(*(positions[row[a]] - p0))) for a, p0 in self._reference.items() if a in row]
        displacement_now = max(moved, default=0.0)
        k = row[learner]
        errors = graph.error[graph.bounds[k] : graph.bounds[k + 1]]
        slot_error = self._slot_error(
            row, positions, set(graph.target[graph.bounds[k] : graph.bounds[k + 1]].tolist())
        )
        tol = task.success.tolerance
        within = int(np.count_nonzero(np.abs(errors) < tol))
        collided = bool(collisions.get(learner, False))
        collision_steps = (previous.collision_steps if previous else 0) + int(
            collided and previous is not None
        )
        if task.kind == "join":
            condition = within >= task.success.min_neighbors and edge_peak_now < tol
        else:
            condition = len(errors) == 0 and collision_steps == 0
        if not condition:
            self._hold_start = None
        elif self._hold_start is None:
            self._hold_start = time
        was = previous.success if previous else False
        success = was
        if not was and condition:
            needed = task.success.hold if task.kind == "join" else 0.0
            success = time - self._hold_start >= needed - 1e-9
        time_to_success = previous.time_to_success if previous else None
        if success and not was:
            time_to_success = self._hold_start
        peak_displacement = max(displacement_now, previous.peak_displacement if previous else 0.0)
        peak_edge = max(edge_peak_now, previous.peak_edge_error if previous else 0.0)
        target = self._target(row, positions)
        if previous is None:
            progress = 0.0
        else:
            progress = previous.target - target if task.kind == "join" else target - previous.target
        return MeasuresSnapshot(
            time=time,
            condition=bool(condition),
            success=bool(success),
            succeeded_now=bool(success and not was),
            time_to_success=time_to_success,
            peak_displacement=peak_displacement,
            peak_edge_error=peak_edge,
            displacement_growth=peak_displacement
            - (previous.peak_displacement if previous else peak_displacement),
            edge_peak_growth=peak_edge - (previous.peak_edge_error if previous else peak_edge),
            learner_neighbors=len(errors),
            learner_within=within,
            learner_squared_error=float(np.sum(errors * errors)),
            learner_abs_error=float(np.sum(np.abs(errors))),
            slot_error=slot_error,
            collided=collided,
            collision_steps=collision_steps,
            target=target,
            progress=float(progress),
        )


def learner_reward(
    task: LearnerTaskConfig, step: MeasuresSnapshot, action: np.ndarray
) -> tuple[float, dict[str, float]]:
    """The reward of one step and its terms (module docstring's table).

    Args:
        task: weights and kind.
        step: this step's measures.
        action: the normalised action ``(2,)`` the learner sent.
    """
    w = task.reward
    terms = {
        "progress": w.progress * step.progress,
        "error": -w.error * (step.learner_abs_error + step.slot_error) if task.kind == "join" else 0.0,
        "displacement": -w.displacement * step.displacement_growth,
        "edge_peak": -w.edge_peak * step.edge_peak_growth,
        "collision": -w.collision * float(step.collided),
        "effort": -w.effort * float(np.dot(action, action)),
        "time": -w.time,
        "hold": w.hold * float(step.condition),
        "success": w.success * float(step.succeeded_now),
    }
    return float(sum(terms.values())), terms
