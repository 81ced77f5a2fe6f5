"""Per-task rewards: one reward function per ``task.name``, in :data:`REWARDS`.

Every reward function receives a :class:`StepContext` (ground truth of the step just taken)
and the :class:`formation_env.config.TaskConfig`, and returns the rewards of the agents it
is given as a float64 array aligned with ``ctx.agents`` (the env turns it into its reward dict;
the vector env passes the agents of many worlds at once, so a reward must depend on each
agent's own row only). Adding a task takes two edits:

1. here, a reward function decorated with ``@register_task("name")``;
2. in :mod:`formation_env.config.sections`, ``"name"`` added to the ``TaskName`` Literal, so
   that configs may select it (plus any weights it needs as ``TaskConfig`` fields).

The two name sets must be equal (a test checks it): a name only in ``TaskName`` would pass
config validation and then fail in the env, a name only here could never be selected.

``formation`` (default)::

    r_i = - error_weight * sum_j e_ij^2  - error_root_weight * sqrt(sum_j e_ij^2)
          - effort_weight * |a_i|^2  - effort_root_weight * |a_i|
          - collision_weight * collision_i
          - isolation_weight * max(0, min_neighbors - n_i)

over robot i's true neighbours j (the sensing graph of ``formation.neighbor_range``), with
``e_ij = |p_i - p_j| - mast_radius - d_i`` in m, ``a_i`` the clipped body-frame action in m/s
``collision_i`` 1 when i's body touches anything and ``n_i`` i's number of true neighbours.
The isolation term (off by default) stops a learner from escaping the error term by leaving
its neighbours: a robot with no neighbour has no edge error to pay. The root term (off by
default) is linear in the error: an edge 1 cm off costs ``1e-4 * error_weight`` through the
square but ``1e-2 * error_root_weight`` through the root, so precision is not drowned by
the isolation (0.1 per missing neighbour) and collision (1) terms.

The speed term (off by default) is linear in the command for the same reason: no edge term sees
the whole formation moving together, and the square makes a steady 0.02 m/s drift cost
``4e-4 * effort_weight``, nothing; through ``|a_i|`` it costs ``0.02 * effort_root_weight``,
as much as a 2 cm edge error under the root term. Like an L1 penalty, it also favours commands
that are exactly zero, as the thesis controller's are most of the time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from formation_env.config import TaskConfig

__all__ = ["REWARDS", "StepContext", "register_task"]


@dataclass(frozen=True)
class StepContext:
    """Ground truth of one env step, for reward functions; arrays are aligned with ``agents``.

    Attributes:
        agents: ids to reward (the agents that acted or joined this step), length n; empty
            when the vector env passes the robots of many worlds at once.
        actions: (n, 2) clipped body-frame velocity commands, m/s (zero for a robot that
            joined this step).
        squared_error: (n,) sum of ``e_ij^2`` over each agent's true neighbours, m^2.
        neighbor_count: (n,) number of true neighbours.
        collisions: (n,) bool, the body touches anything.
        time: simulated time after the step, s.
    """

    agents: list[str]
    actions: np.ndarray
    squared_error: np.ndarray
    neighbor_count: np.ndarray
    collisions: np.ndarray
    time: float


RewardFn = Callable[[StepContext, TaskConfig], np.ndarray]
REWARDS: dict[str, RewardFn] = {}


def register_task(name: str) -> Callable[[RewardFn], RewardFn]:
    """Decorator registering a reward function under task ``name``."""

    def wrap(fn: RewardFn) -> RewardFn:
        REWARDS[name] = fn
        return fn

    return wrap


@register_task("formation")
def formation_reward(ctx: StepContext, task: TaskConfig) -> np.ndarray:
    """Keep every true edge at its desired length with little effort and no contact: (n,) float64."""
    return (
        -task.error_weight * ctx.squared_error
        - task.error_root_weight * np.sqrt(ctx.squared_error)
        - task.effort_weight * (ctx.actions * ctx.actions).sum(axis=1)
        - task.effort_root_weight * np.hypot(ctx.actions[:, 0], ctx.actions[:, 1])
        - task.collision_weight * ctx.collisions
        - task.isolation_weight * np.maximum(task.min_neighbors - ctx.neighbor_count, 0)
    )
