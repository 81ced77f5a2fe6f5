"""DAgger's collection behind an observation normaliser (``baselines.learned.imitation.Dagger``
on a ``VecNormalize``-like env): the data set holds the *raw* observations (the env's
``get_original_obs``, not the normalised ones it returns), the policy's own actions are
predicted on the *normalised* rows (the env's ``normalize_obs`` of the raw ones), and the
held-out fit is measured on normalised rows too.

Truth: the imitation module's docstring (raw observations are stored so the fit normalises
them with the statistics of its time; the policy acts as it would in the env, on normalised
observations) and a scripted env: step ``t``'s raw rows hold ``t + i / 10``, what it returns
(the normalised rows) is ``raw - 100``, and ``normalize_obs(raw) = raw - 100``.
"""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium
import numpy as np
from gymnasium import spaces
from stable_baselines3 import PPO

from baselines.learned.imitation import Dagger

ROWS, SIZE, SHIFT = 3, 4, 100.0


class _Spaces(gymnasium.Env):
    observation_space = spaces.Box(-200.0, 200.0, (SIZE,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


class _Normalised:
    """Returns normalised rows (``raw - SHIFT``); ``get_original_obs`` gives the raw ones."""

    def __init__(self) -> None:
        self.t, self.sent, self.normalised = 0, [], []

    def _raw(self) -> np.ndarray:
        return np.array([[self.t + i / 10] * SIZE for i in range(ROWS)], np.float32)

    def get_original_obs(self) -> np.ndarray:
        return self._raw()

    def normalize_obs(self, raw: np.ndarray) -> np.ndarray:
        self.normalised.append(np.array(raw))
        return (np.asarray(raw, np.float32) - SHIFT).astype(np.float32)

    def reset(self) -> np.ndarray:
        self.t = 0
        return self._raw() - SHIFT

    def step(self, actions):
        self.sent.append(np.array(actions))
        self.t += 1
        return self._raw() - SHIFT, np.zeros(ROWS), np.zeros(ROWS, bool), [{} for _ in range(ROWS)]


class _Labeller:
    def __init__(self, venv: _Normalised) -> None:
        self.venv = venv

    def __call__(self):
        t = self.venv.t
        return np.array([[t / 10, -i / 10] for i in range(ROWS)], np.float32), np.ones(ROWS, bool)


def _dagger(round_index: int, beta: float) -> tuple[Dagger, _Normalised]:
    model = PPO(
        "MlpPolicy",
        _Spaces(),
        policy_kwargs={"net_arch": [8]},
        n_steps=16,
        batch_size=16,
        device="cpu",
        seed=0,
    )
    spec = SimpleNamespace(beta=beta, samples_per_round=6, max_samples=100, learning_rate=1e-3)
    venv = _Normalised()
    return Dagger(model, venv, _Labeller(venv), spec, 0, round_index), venv


def test_the_data_set_holds_the_raw_observations_not_the_normalised_ones() -> None:
    dagger, _ = _dagger(0, 0.5)
    assert dagger.collect() == 6
    assert len(dagger.observations) == 2
    for t, rows in enumerate(dagger.observations):
        np.testing.assert_allclose(rows[:, 0], np.float32([t, t + 0.1, t + 0.2]), rtol=1e-6)


def test_the_policys_own_actions_are_predicted_on_normalised_rows() -> None:
    dagger, venv = _dagger(1, 0.0)  # beta ** 1 = 0: the policy acts on every row
    dagger.collect()
    for t, sent in enumerate(venv.sent):
        raw = np.array([[t + i / 10] * SIZE for i in range(ROWS)], np.float32)
        want = np.clip(dagger.model.predict(raw - SHIFT, deterministic=True)[0], -1.0, 1.0)
        np.testing.assert_allclose(sent, want, rtol=1e-6)
        np.testing.assert_allclose(venv.normalised[t], raw, rtol=1e-6)  # what it normalised: raw rows


def test_the_held_out_fit_is_measured_on_normalised_rows() -> None:
    import torch

    from baselines.learned.imitation import mean_actions

    dagger, venv = _dagger(0, 1.0)
    raw = np.float32([[0.5] * SIZE, [1.5] * SIZE, [-2.0] * SIZE])
    with torch.no_grad():
        pred = mean_actions(dagger.model.policy, torch.as_tensor(raw - SHIFT)).numpy()
    labels = pred + np.float32([[0.1, 0.0], [0.0, -0.1], [0.0, 0.0]])
    spread = float(((labels - labels.mean(axis=0)) ** 2).sum())
    assert np.isclose(dagger.held_out_r2(raw, labels), 1.0 - 0.02 / spread, rtol=1e-4)
    np.testing.assert_allclose(venv.normalised[-1], raw)
