"""DAgger's regression step (``baselines.learned.imitation.Dagger.fit``) on a data set that
spans several minibatches: the loss it returns (and appends to ``losses``) is the mean squared
error of the actor's mean action against the labels over *every* row of the last epoch, not
the last minibatch's, and the rows are read through the env's observation normaliser.

Truth: ``fit``'s docstring (the last epoch's mean squared error, normalised units) and SB3's
own action distribution (``policy.get_distribution(obs).distribution.mean``) of an actor that
does not move (learning rate 0), so the error is worked out over the whole data set at once.
"""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO

from baselines.learned.imitation import Dagger

SIZE = 3
SHIFT = 2.0


class _Spaces(gymnasium.Env):
    observation_space = spaces.Box(-10.0, 10.0, (SIZE,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


class _Normaliser:
    """Only what ``fit`` reads of a ``VecNormalize``: ``normalize_obs`` (``raw - SHIFT``)."""

    @staticmethod
    def normalize_obs(raw: np.ndarray) -> np.ndarray:
        return (np.asarray(raw, np.float32) - SHIFT).astype(np.float32)


def _dagger(batch_size: int, epochs: int) -> Dagger:
    model = PPO(
        "MlpPolicy",
        _Spaces(),
        policy_kwargs={"net_arch": [8]},
        n_steps=16,
        batch_size=16,
        device="cpu",
        seed=1,
    )
    spec = SimpleNamespace(
        beta=1.0,
        samples_per_round=10,
        max_samples=100,
        learning_rate=0.0,
        batch_size=batch_size,
        epochs=epochs,
    )
    dagger = Dagger(model, _Normaliser(), lambda: None, spec, 0)
    rng = np.random.default_rng(4)
    # two collected chunks of rows (7 and 3), ten rows in all
    dagger.observations = [
        rng.uniform(-3, 3, (7, SIZE)).astype(np.float32),
        rng.uniform(-3, 3, (3, SIZE)).astype(np.float32),
    ]
    dagger.labels = [
        rng.uniform(-1, 1, (7, 2)).astype(np.float32),
        rng.uniform(-1, 1, (3, 2)).astype(np.float32),
    ]
    return dagger


def _whole_set_error(dagger: Dagger) -> float:
    raw = np.concatenate(dagger.observations)
    labels = np.concatenate(dagger.labels).astype(np.float64)
    with torch.no_grad():
        obs = torch.as_tensor(raw - np.float32(SHIFT))
        mean = dagger.model.policy.get_distribution(obs).distribution.mean.numpy().astype(np.float64)
    return float(((mean - labels) ** 2).mean())


@pytest.mark.parametrize(("batch_size", "epochs"), [(4, 1), (3, 2), (10, 1)])
def test_the_fit_loss_is_the_mean_squared_error_over_every_row(batch_size: int, epochs: int) -> None:
    dagger = _dagger(batch_size, epochs)
    want = _whole_set_error(dagger)
    assert want > 1e-3  # an untrained actor does not already match the labels
    loss = dagger.fit()
    assert loss == pytest.approx(want, rel=1e-5)
    assert dagger.losses == [loss]
    assert _whole_set_error(dagger) == pytest.approx(want, rel=1e-6)  # learning rate 0: unmoved
