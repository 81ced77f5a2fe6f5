"""The rllib backend's training env: the formation ``MultiAgentEnv`` with a train config's
action and reward rules, as the SB3 rows apply them (:class:`~baselines.learned.envs.EncodedRows`
under ``VecNormalize``).

:class:`FormationMultiAgentEnv` (``formation_env.integrations.rllib``) encodes observations with
the SB3 rows' own code; this subclass adds what lives in ``baselines`` (``formation_env`` never
imports it):

======================  =====================================================================
option                  effect
======================  =====================================================================
``action``              ``{"scale": m/s, "dead_zone": m/s, "dead_zone_memory": steps}``: the
                        action space is ``Box(-1, 1, (2,))``; a robot's command (body-frame
                        ``(vx, vy)``, m/s) is its action clipped to ``[-1, 1]`` times
                        ``scale`` (in float64, then float32, as the deployed
                        :class:`~baselines.learned.policy.SB3Policy`), then
                        :class:`~baselines.learned.dead_zone.OutputDeadZone` over every robot
                        present (a robot missing from the action dict commands zero, and that
                        zero is its output). Robots are keyed by id: ids are never reused
                        within an episode, a robot that left is forgotten, and every reset
                        forgets them all. None: the plain env (actions in m/s).
``reward_scaling``      ``{"gamma", "clip", "epsilon"}``: SB3 ``VecNormalize``'s reward
                        scaling (:class:`ReturnScaler`); None: the task's rewards as they are
======================  =====================================================================

:attr:`RecipeMultiAgentEnv.commands` holds the last step's commands after the rule (m/s),
:attr:`RecipeMultiAgentEnv.raw_rewards` the task's rewards before scaling, for inspection, and
:attr:`RecipeMultiAgentEnv.life_returns` the task returns of the robot lives that ended.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.running_mean_std import RunningMeanStd

from baselines.learned.dead_zone import OutputDeadZone
from formation_env.integrations.rllib import FormationMultiAgentEnv, make_env, register

__all__ = ["RECIPE_ENV_NAME", "RecipeMultiAgentEnv", "ReturnScaler", "make_recipe_env", "register_recipe"]

#: The name :func:`register_recipe` gives :class:`RecipeMultiAgentEnv` in ``ray.tune.registry``.
RECIPE_ENV_NAME = "formation_env_recipe"


class ReturnScaler:
    """SB3 ``VecNormalize``'s reward scaling over the robots of one world.

    SB3 keeps a discounted return per row (one row per slot, ``K`` of them, idle ones
    included): ``G <- gamma * G + r`` each step, a running variance of all ``K`` returns
    (SB3's ``RunningMeanStd``, updated with the ``K`` values of every step), and sends
    ``clip(r / sqrt(var + epsilon), -clip, clip)``; a row's ``G`` restarts at 0 after it is
    done. Here a robot is a row: :meth:`__call__` takes the robots reported in one step
    (rewards float32, as the SB3 rows return them), pads them with ``slots - len`` idle rows
    of return 0, and returns the scaled rewards. A robot that joins in the step has not acted
    yet: its reward counts as 0 in its return, as its SB3 row's does.

    One scaler per env (world): SB3 keeps one over all ``M * K`` rows of its process, so its
    variance pools the worlds' returns; here each world pools its own (the same estimator on
    a share of the data).

    Args:
        slots: rows of a world (``len(possible_agents)``, the SB3 rows' ``K``).
        gamma: the discount of the returns (the run's ``hyperparameters.gamma``).
        clip: scaled rewards are clipped to ``[-clip, clip]`` (SB3's ``clip_reward``, 10).
        epsilon: added to the variance (SB3's ``epsilon``, 1e-8).
    """

    def __init__(self, slots: int, gamma: float = 0.99, clip: float = 10.0, epsilon: float = 1e-8) -> None:
        self.slots, self.gamma, self.clip, self.epsilon = (
            int(slots),
            float(gamma),
            float(clip),
            float(epsilon),
        )
        self.stats = RunningMeanStd(shape=())
        self.returns: dict[str, float] = {}

    def reset(self) -> None:
        """A new episode: every return restarts at 0 (the statistics stay)."""
        self.returns.clear()

    def __call__(
        self,
        rewards: Mapping[str, float],
        done: Mapping[str, bool],
        joined: set[str] | frozenset[str] = frozenset(),
    ) -> dict[str, float]:
        """Scaled rewards of the robots in ``rewards``; ``done[a]``: the robot's row ends here."""
        names = list(rewards)
        if len(names) > self.slots:
            raise ValueError(f"rewards: {len(names)} robots in one step, the scaler has {self.slots} slots")
        own = np.array([0.0 if a in joined else float(np.float32(rewards[a])) for a in names])
        previous = np.array([self.returns.get(a, 0.0) for a in names])
        returns = previous * self.gamma + own
        self.stats.update(np.concatenate([returns, np.zeros(self.slots - len(names))]))
        scale = np.sqrt(self.stats.var + self.epsilon)
        scaled = np.clip(own / scale, -self.clip, self.clip)
        self.returns = {a: float(g) for a, g in zip(names, returns, strict=True) if not done.get(a, False)}
        return {a: float(s) for a, s in zip(names, scaled, strict=True)}

    def state(self) -> dict[str, float]:
        """The running statistics (a checkpoint keeps them; the returns restart, as SB3's do)."""
        return {
            "mean": float(self.stats.mean),
            "var": float(self.stats.var),
            "count": float(self.stats.count),
        }

    def load_state(self, state: Mapping[str, float]) -> None:
        """Restore :meth:`state`."""
        self.stats.mean = np.float64(state["mean"])
        self.stats.var = np.float64(state["var"])
        self.stats.count = float(state["count"])


class RecipeMultiAgentEnv(FormationMultiAgentEnv):
    """:class:`FormationMultiAgentEnv` with a train config's action and reward rules (module docstring).

    Args:
        config: the scenario (as :class:`FormationMultiAgentEnv`).
        action: ``{"scale", "dead_zone", "dead_zone_memory"}`` (m/s, m/s, steps) or None.
        reward_scaling: ``{"gamma", "clip", "epsilon"}`` or None.
        **options: the other arguments of :class:`FormationMultiAgentEnv`.

    Raises:
        ValueError: a scale that is not a speed > 0 m/s, a bad dead zone (named).
    """

    def __init__(
        self,
        config: Any = None,
        *,
        action: Mapping[str, Any] | None = None,
        reward_scaling: Mapping[str, Any] | None = None,
        **options: Any,
    ) -> None:
        super().__init__(config, **options)
        self.scale: float | None = None
        self.dead_zone = OutputDeadZone(0.0)
        if action is not None:
            scale = float(action["scale"])
            if not scale > 0:
                raise ValueError(f"action.scale: expected a speed > 0 m/s, got {scale}")
            self.scale = scale
            self.dead_zone = OutputDeadZone(
                float(action.get("dead_zone", 0.0)), int(action.get("dead_zone_memory", 0))
            )
            box = spaces.Box(-1.0, 1.0, (2,), np.float32)
            self.action_spaces = {a: box for a in self.possible_agents}
        self.scaler = None
        if reward_scaling is not None:
            self.scaler = ReturnScaler(len(self.possible_agents), **dict(reward_scaling))
        #: The last step's commands after the dead zone, ``{agent: (2,) float32}`` m/s.
        self.commands: dict[str, np.ndarray] = {}
        #: The last step's task rewards before scaling.
        self.raw_rewards: dict[str, float] = {}
        #: Task (unscaled) returns of the robot lives that ended (left, or their episode
        #: ended), oldest first, as SB3's rows count them (a joiner's first reward left out);
        #: the rllib backend drains it for its ``return_mean``.
        self.life_returns: list[float] = []
        self._life: dict[str, float] = {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.dead_zone.reset()
        if self.scaler is not None:
            self.scaler.reset()
        self.commands, self.raw_rewards, self._life = {}, {}, {}
        return super().reset(seed=seed, options=options)

    def step(self, action_dict: Mapping[str, Any]):
        before = list(self.agents)
        if self.scale is not None:
            action_dict = self._commands(before, action_dict)
        observations, rewards, terminateds, truncateds, infos = super().step(action_dict)
        self.raw_rewards = dict(rewards)
        acted = set(before)
        done = {a: terminateds[a] or truncateds[a] for a in rewards}
        for agent, reward in rewards.items():
            life = self._life.get(agent, 0.0) + (float(reward) if agent in acted else 0.0)
            if done[agent]:
                self.life_returns.append(life)
                self._life.pop(agent, None)
            else:
                self._life[agent] = life
        if self.scaler is not None:
            rewards = self.scaler(rewards, done, set(rewards) - acted)
        return observations, rewards, terminateds, truncateds, infos

    def _commands(self, agents: list[str], action_dict: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """m/s commands of the robots present: scaled, then the dead zone."""
        if not agents:
            self.commands = {}
            return {}
        actions = []
        for agent in agents:
            value = action_dict.get(agent)
            if value is None:
                actions.append(np.zeros(2))
                continue
            value = np.asarray(value, np.float64).reshape(2)
            if not np.isfinite(value).all():
                raise ValueError(f"action of {agent}: not finite, got {value.tolist()}")
            actions.append(np.clip(value, -1.0, 1.0))
        commands = (np.stack(actions) * self.scale).astype(np.float32)
        out = self.dead_zone(agents, commands)
        self.commands = dict(zip(agents, out, strict=True))
        return dict(self.commands)

    def scaler_state(self) -> dict[str, float] | None:
        """The reward scaler's statistics, or None without one."""
        return None if self.scaler is None else self.scaler.state()

    def load_scaler_state(self, state: Mapping[str, float] | None) -> None:
        """Restore :meth:`scaler_state` (nothing without a scaler or a state)."""
        if self.scaler is not None and state is not None:
            self.scaler.load_state(state)


def make_recipe_env(env_config: Mapping[str, Any] | None = None) -> FormationMultiAgentEnv:
    """The creator :func:`register_recipe` installs: :func:`~formation_env.integrations.rllib.make_env`'s
    ``env_config`` plus ``action`` and ``reward_scaling`` (module docstring)."""
    return make_env(env_config, RecipeMultiAgentEnv)


def register_recipe() -> str:
    """Register :func:`make_recipe_env` as :data:`RECIPE_ENV_NAME` (and the plain env)."""
    register()
    return register(RECIPE_ENV_NAME, make_recipe_env)
