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
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from formation_env.analysis.recording import Recording, RecordingBuilder
from formation_env.env import FormationParallelEnv

__all__ = ["PolicyLike", "run_episode"]


class PolicyLike(Protocol):
    """What :func:`run_episode` needs of a policy."""

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]: ...


@dataclass
class _State:
    """Every robot in the world at one instant (``active``: those under policy control), in
    world row order; commands are filled in after the step."""

    time: float
    names: list[str]
    positions: np.ndarray
    velocities: np.ndarray
    controlled: np.ndarray
    collisions: np.ndarray
    desired: np.ndarray
    headings: np.ndarray
    perceived_error: list[np.ndarray] | None
    perceived_bearing: list[np.ndarray] | None


def _state(
    env: FormationParallelEnv, policy: Any, perceived: bool, active: set[str], desired: dict[str, float]
) -> _State:
    """The world's state now; ``desired`` caches each robot's d (m) over the episode."""
    world = env.world
    names = world.names
    collisions = env.collisions  # computed by the env for this very state
    for name in names:
        if name not in desired:
            desired[name] = env.desired_distance(name)
    errors, bearings = None, None
    if perceived:
        last_errors = getattr(policy, "last_errors", {})
        perception = getattr(policy, "last_perception", {}) if last_errors else {}
        errors, bearings = [], []
        for name in names:
            e = last_errors.get(name) if name in active else None
            b = getattr(perception.get(name), "bearing", None) if e is not None else None
            errors.append(_EMPTY if e is None else np.asarray(e, dtype=float))
            bearings.append(_EMPTY if b is None else np.asarray(b, dtype=float))
    return _State(
        time=env.time,
        names=names,
        positions=world.positions(),
        velocities=world.velocities(),
        controlled=np.array([name in active for name in names], dtype=bool),
        collisions=np.array([collisions[name] for name in names], dtype=bool),
        desired=np.array([desired[name] for name in names]),
        headings=np.array(world.headings(), dtype=float),
        perceived_error=errors,
        perceived_bearing=bearings,
    )


def _append(builder: RecordingBuilder, state: _State, commands: np.ndarray) -> None:
    builder.append_arrays(
        state.time,
        state.names,
        state.positions,
        state.velocities,
        commands,
        state.controlled,
        state.collisions,
        state.desired,
        state.headings,
        state.perceived_error,
        state.perceived_bearing,
    )


_EMPTY = np.zeros(0)
_NOT_COMMANDED = (np.nan, np.nan)


def run_episode(
    env: FormationParallelEnv,
    policy: PolicyLike,
    seed: int | None = None,
    *,
    meta: dict[str, Any] | None = None,
    on_step: Callable[[float], None] | None = None,
    perception: bool = True,
) -> Recording:
    """Run ``policy`` in ``env`` from ``reset(seed)`` until every agent is done.

    Args:
        env: the environment (any render mode; nothing is rendered here).
        policy: acts on observations only.
        seed: episode seed (None: the config's seed).
        meta: extra entries for ``Recording.meta``.
        on_step: called with the simulated time after every step (progress bars).
        perception: record what each robot perceived (the policy's ``last_errors`` and
            ``last_perception``); False leaves the perceived fields empty (a benchmark cell
            needs none of them, and a policy then builds no perception record).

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
    desired: dict[str, float] = {}
    while env.agents:
        actions = policy.act(obs)
        state = _state(env, policy, perception, set(env.agents), desired)
        obs, _, terminations, _, _ = env.step(actions)
        # Under control at the end of the step: truncation empties env.agents, leaving does not count.
        still = {a for a in terminations if not terminations[a]}
        applied = env.last_commands  # the command the world applied from that state on
        commands = np.array([applied.get(name, _NOT_COMMANDED) for name in state.names], dtype=float)
        _append(builder, state, commands.reshape(len(state.names), 2))
        if on_step is not None:
            on_step(env.time)
    final = _state(env, policy, False, still, desired)
    _append(builder, final, np.full((len(final.names), 2), np.nan))
    for event in env.event_log:
        extra = {k: v for k, v in event.items() if k not in ("time", "type", "agent")}
        builder.add_event(event["time"], event["type"], event["agent"], **extra)
    return builder.build()
