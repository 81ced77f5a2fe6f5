"""Run one episode of a policy in the env and record it as a :class:`Recording`.

Row ``k`` of the recording is the state at simulated time ``t_k`` (every robot in the world,
scripted ones included), the velocity commanded from that state (world frame) and what each
agent's own perception reported at that time, when the policy exposes it. The last row is the
final state, with no command.

A policy exposes its perception by having ``last_perception`` (``{agent: neighbors}`` with
``bearing`` arrays, rad) and ``last_errors`` (``{agent: (k,) e = distance - d, m}``) after
``act``; :class:`baselines.ThesisController` does. Others simply leave the perceived fields NaN.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any, Protocol

import numpy as np

from formation_env.analysis.recording import AgentRow, Recording, RecordingBuilder
from formation_env.env import FormationParallelEnv

__all__ = ["PolicyLike", "run_episode"]


class PolicyLike(Protocol):
    """What :func:`run_episode` needs of a policy."""

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]: ...


def _rows(env: FormationParallelEnv, policy: Any, perceived: bool, active: set[str]) -> dict[str, AgentRow]:
    """State of every robot in the world now (``active``: those under policy control);
    commands are filled in after the step."""
    world = env.world
    errors = getattr(policy, "last_errors", {}) if perceived else {}
    perception = getattr(policy, "last_perception", {}) if perceived else {}
    collisions = env.collisions  # computed by the env for this very state
    positions, velocities, headings = world.positions(), world.velocities(), world.headings()
    rows = {}
    for k, name in enumerate(world.names):
        e = errors.get(name) if name in active else None
        bearing = getattr(perception.get(name), "bearing", None) if e is not None else None
        rows[name] = AgentRow(
            position=positions[k],
            velocity=velocities[k],
            controlled=name in active,
            collision=collisions[name],
            desired=env.desired_distance(name),
            perceived_error=() if e is None else np.asarray(e, dtype=float),
            perceived_bearing=() if bearing is None else np.asarray(bearing, dtype=float),
            heading=float(headings[k]),
        )
    return rows


def run_episode(
    env: FormationParallelEnv,
    policy: PolicyLike,
    seed: int | None = None,
    *,
    meta: dict[str, Any] | None = None,
    on_step: Callable[[float], None] | None = None,
) -> Recording:
    """Run ``policy`` in ``env`` from ``reset(seed)`` until every agent is done.

    Args:
        env: the environment (any render mode; nothing is rendered here).
        policy: acts on observations only.
        seed: episode seed (None: the config's seed).
        meta: extra entries for ``Recording.meta``.
        on_step: called with the simulated time after every step (progress bars).

    Returns:
        The recording, with ``env.event_log`` as its events.
    """
    cfg = env.config
    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    builder = RecordingBuilder(
        meta={
            "config": cfg.name,
            "seed": seed if seed is not None else cfg.seed,
            "mast_radius": cfg.robot.mast_radius,
            "body_radius": cfg.robot.body_radius,
            "neighbor_range": cfg.formation.neighbor_range,
            "control_dt": cfg.world.control_dt,
            "max_time": cfg.world.max_time,
            **(meta or {}),
        },
        arena=env.world.arena,
        obstacles=env.world.obstacles,
    )
    still: set[str] = set(env.agents)
    while env.agents:
        actions = policy.act(obs)
        time, rows = env.time, _rows(env, policy, perceived=True, active=set(env.agents))
        obs, _, terminations, _, _ = env.step(actions)
        # Under control at the end of the step: truncation empties env.agents, leaving does not count.
        still = {a for a in terminations if not terminations[a]}
        for name, row in rows.items():  # the command the world applied from this state on
            rows[name] = replace(row, command=env.last_commands.get(name, (np.nan, np.nan)))
        builder.append(time, rows)
        if on_step is not None:
            on_step(env.time)
    builder.append(env.time, _rows(env, policy, perceived=False, active=still))
    for event in env.event_log:
        extra = {k: v for k, v in event.items() if k not in ("time", "type", "agent")}
        builder.add_event(event["time"], event["type"], event["agent"], **extra)
    return builder.build()
