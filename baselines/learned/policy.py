"""A trained model as a multi-agent policy: :class:`SB3Policy`, registered as ``learned``.

Every agent gets the observation vector the model was trained on
(:class:`formation_env.wrappers.ObservationHistory`, built as ``SingleAgentEnv`` builds it):
on its first scan since :meth:`~SB3Policy.reset` the history is filled with that scan and a
zero last action; on every later scan the scan is pushed with the normalised action the
policy sent that agent in the previous call. An agent missing from an ``act`` call is
forgotten (its history restarts if it ever comes back, which ids never do within an episode).

All agents of one ``act`` call go through the network in one batch, in the order of the
observation dict. Batched float32 matrix products may differ from one-at-a-time ones in the
last bits, so an agent's action can depend on the batch it is in at the 1e-7 level; the same
observations in the same order always give the same actions.

Actions are float32 ``(2,)``, body-frame (vx, vy) in m/s: the model's normalised action in
``[-1, 1]`` times ``max_speed``. That is the env's ``max_speed`` when an env is given (so a
model trained at 0.6 m/s keeps commanding "full speed" as full speed on a robot with another
limit; the env clips to its bound anyway), else the manifest's ``action.max_speed``. A model
whose manifest has ``action.scale`` was trained with that fixed scale (m/s per unit) and acts
with it on any robot. A **residual** model (``action.residual: thesis``) is a correction: its
scaled action is added to the command of a thesis controller built for the same env (and
reset with the policy), so an untrained residual model acts as the controller exactly. A model
whose manifest has ``action.dead_zone`` (m/s) sends command components below it as 0, each
summed first with the agent's last ``action.dead_zone_memory`` outputs
(:mod:`baselines.learned.dead_zone`; the memory restarts with :meth:`~SB3Policy.reset`).

The registry entry ``learned`` (``sb3_factory``) is what
:func:`formation_env.policies.make_policy` calls for a model path: ``make_policy("runs/x/model.zip",
env)`` or ``formation-env run CONFIG --policy runs/x/model.zip``.

Bad input: a model that cannot be loaded, or whose scans have another number of rays than
the env's LIDAR, raises :class:`~baselines.learned.model_io.ModelLoadError` naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.base import PerAgentPolicy
from baselines.learned.dead_zone import OutputDeadZone
from baselines.learned.model_io import LoadedModel, ModelLoadError, load_model
from baselines.thesis import ThesisController
from formation_env.wrappers.observation import ObservationHistory, encode_frames

__all__ = ["SB3Policy", "sb3_factory"]


@dataclass
class LearnedAgentState:
    """One agent's observation history and the normalised action it was last sent."""

    history: ObservationHistory
    started: bool = False
    last_action: np.ndarray = field(default_factory=lambda: np.zeros(2, np.float32))
    #: The observation vector of the last ``act`` (float32 ``(size,)``), for inspection.
    observation: np.ndarray | None = None


def _env_rays(env: Any) -> int | None:
    """Readings per scan of ``env``'s agents (None: the env does not say)."""
    agents = list(getattr(env, "possible_agents", []) or [])
    if agents and callable(getattr(env, "observation_space", None)):
        return int(env.observation_space(agents[0]).shape[0])
    spec = getattr(env, "lidar_spec", None)
    return None if spec is None else int(spec.rays)


class SB3Policy(PerAgentPolicy[LearnedAgentState]):
    """Acts with a model written by :func:`~baselines.learned.model_io.save_model` (module docstring).

    Args:
        model: the model file, or an already :class:`LoadedModel`.
        env: the env to act in (optional): its scans must have the model's number of rays,
            and its ``max_speed`` (m/s) scales the actions.

    Raises:
        ModelLoadError: the file cannot be loaded, or its rays differ from the env's.
    """

    def __init__(self, model: str | Path | LoadedModel, env: Any = None) -> None:
        super().__init__()
        self.model = model if isinstance(model, LoadedModel) else load_model(model)
        observation = self.model.manifest["observation"]
        self.rays = int(observation["rays"])
        self.history = int(observation["history"])
        self.last_action = bool(observation["last_action"])
        self.encoding = str(observation["encoding"])
        self.objects = int(observation["objects"])
        self.no_return = float(observation["no_return"])
        action = self.model.manifest["action"]
        self.max_speed = self.model.max_speed
        self.fixed_scale = action.get("scale")
        self.residual = action.get("residual")
        self.dead_zone = OutputDeadZone(
            float(action.get("dead_zone", 0.0)), int(action.get("dead_zone_memory", 0))
        )
        self.controller: Any = None
        if self.residual is not None:
            if env is None:
                raise ModelLoadError(self.model.path, "a residual model acts on a controller: give the env")
            self.controller = ThesisController.from_env(env)
        if env is not None:
            rays = _env_rays(env)
            if rays is not None and rays != self.rays:
                scenario = getattr(getattr(env, "config", None), "name", "the env")
                raise ModelLoadError(
                    self.model.path,
                    f"the model observes scans of {self.rays} rays but scenario {scenario} has {rays} rays (lidar.rays)",
                )
            speed = getattr(env, "max_speed", None)
            if speed is not None:
                self.max_speed = float(speed)
        if self.fixed_scale is not None:
            self.max_speed = float(self.fixed_scale)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.dead_zone.reset()
        if self.controller is not None:
            self.controller.reset(seed)

    @classmethod
    def from_env(cls, env: Any, path: str | Path, **options: Any) -> SB3Policy:
        """The policy of the model at ``path`` for ``env`` (no other options)."""
        if options:
            raise TypeError(f"a learned policy takes no options, got {sorted(options)}")
        return cls(path, env)

    def initial_state(self, agent_id: str) -> LearnedAgentState:
        return LearnedAgentState(
            ObservationHistory(
                self.rays, self.history, self.last_action, self.encoding, self.objects, self.no_return
            )
        )

    def _observe(self, state: LearnedAgentState, scan: np.ndarray) -> np.ndarray:
        if state.started:
            vector = state.history.push(scan, state.last_action)
        else:
            vector = state.history.reset(scan)
            state.started = True
        state.observation = vector
        return vector

    def _frames(self, scans: list[np.ndarray]) -> list[np.ndarray]:
        """The observation frame of each scan: the scan itself, or, with the ``objects``
        encoding, every agent's objects in one compiled call (:func:`encode_objects_batch`, bit
        for bit the per-scan encoding)."""
        for scan in scans:
            if np.shape(scan) != (self.rays,):
                raise ValueError(f"scan: expected shape ({self.rays},), got {np.shape(scan)}")
        if self.encoding == "scan":
            return [np.asarray(scan, dtype=np.float32) for scan in scans]
        return list(encode_frames(np.stack(scans), self.encoding, self.objects, self.no_return))

    def _observe_frame(self, state: LearnedAgentState, frame: np.ndarray) -> np.ndarray:
        if state.started:
            vector = state.history.push_frame(frame, state.last_action)
        else:
            vector = state.history.reset_frame(frame)
            state.started = True
        state.observation = vector
        return vector

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Actions (float32 ``(2,)``, m/s) of every agent in ``observations``, one forward pass."""
        for agent_id in [a for a in self._states if a not in observations]:
            del self._states[agent_id]
        if not observations:
            return {}
        states = []
        for agent_id in observations:
            if agent_id not in self._states:
                self._states[agent_id] = self.initial_state(agent_id)
            states.append(self._states[agent_id])
        frames = self._frames(list(observations.values()))
        batch = np.stack([self._observe_frame(s, f) for s, f in zip(states, frames, strict=True)])
        normalised = self.model.predict(batch)
        base = self.controller.act(observations) if self.controller is not None else None
        commands = []
        for agent_id, state, action in zip(observations, states, normalised, strict=True):
            state.last_action = action.copy()
            command = action.astype(np.float64) * self.max_speed
            if base is not None:
                command = command + base[agent_id]
            commands.append(command.astype(np.float32))
        names = list(observations)
        return dict(zip(names, self.dead_zone(names, np.stack(commands)), strict=True))

    def act_agent(self, agent_id: str, observation: np.ndarray, state: LearnedAgentState) -> np.ndarray:
        """One agent's action (m/s); :meth:`act` batches instead of calling this."""
        if self.controller is not None:
            raise TypeError(
                "a residual model acts on every agent at once (its controller's state): call act()"
            )
        vector = self._observe(state, observation)
        action = self.model.predict(vector[None])[0]
        state.last_action = action.copy()
        command = (action.astype(np.float64) * self.max_speed).astype(np.float32)
        return self.dead_zone([agent_id], command[None], forget_others=False)[0]


def sb3_factory(env: Any, path: str | Path, **options: Any) -> SB3Policy:
    """Registered as ``learned``: :meth:`SB3Policy.from_env`."""
    return SB3Policy.from_env(env, path, **options)
