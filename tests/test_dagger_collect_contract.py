"""DAgger's data collection (``baselines.learned.imitation.Dagger.collect``) on a scripted
vector env and labeller: which rows are stored, which actions are executed in a round whose
expert share ``beta ** round`` is below one, and the cap on the data set (the newest
``max_samples`` rows are kept).

Truth: the imitation module's docstring (every visited active row is stored with its label;
the executed action of a row is the expert's with probability ``beta ** round``, else the
policy's own; the data set keeps the newest ``max_samples`` rows) and hand-made rows: row
``i`` of step ``t`` holds ``t + i / 10`` everywhere, its label ``(t / 10, -i / 10)``."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium
import numpy as np
from gymnasium import spaces
from stable_baselines3 import PPO

from baselines.learned.imitation import Dagger

ROWS, SIZE = 3, 4


class _Spaces(gymnasium.Env):
    observation_space = spaces.Box(-10.0, 10.0, (SIZE,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)


class _Scripted:
    """Three rows a step; step ``t``'s rows are ``t + i / 10``; records the actions sent."""

    def __init__(self) -> None:
        self.t, self.sent = 0, []

    def _obs(self) -> np.ndarray:
        return np.array([[self.t + i / 10] * SIZE for i in range(ROWS)], np.float32)

    def reset(self) -> np.ndarray:
        self.t = 0
        return self._obs()

    def step(self, actions):
        self.sent.append(np.array(actions))
        self.t += 1
        return self._obs(), np.zeros(ROWS), np.zeros(ROWS, bool), [{} for _ in range(ROWS)]


class _Labeller:
    """Labels ``(t / 10, -i / 10)``; row 1 idle on odd steps."""

    def __init__(self, venv: _Scripted) -> None:
        self.venv = venv

    def __call__(self):
        t = self.venv.t
        labels = np.array([[t / 10, -i / 10] for i in range(ROWS)], np.float32)
        active = np.array([True, t % 2 == 0, True])
        return labels, active


def _dagger(round_index: int = 0, **spec) -> tuple[Dagger, _Scripted]:
    model = PPO(
        "MlpPolicy", _Spaces(), policy_kwargs={"net_arch": [8]}, n_steps=16, batch_size=16, device="cpu"
    )
    fields = {"beta": 0.5, "samples_per_round": 7, "max_samples": 100, "learning_rate": 1e-3}
    venv = _Scripted()
    return Dagger(model, venv, _Labeller(venv), SimpleNamespace(**{**fields, **spec}), 0, round_index), venv


def test_round_zero_stores_every_active_row_with_its_label_and_executes_the_labels() -> None:
    dagger, venv = _dagger()
    # active rows: 3 (t=0), 2 (t=1), 3 (t=2) = 8 >= 7
    assert dagger.collect() == 8
    assert [len(o) for o in dagger.observations] == [3, 2, 3]
    np.testing.assert_array_equal(dagger.observations[1][:, 0], np.float32([1.0, 1.2]))
    np.testing.assert_array_equal(dagger.labels[1], np.float32([[0.1, 0.0], [0.1, -0.2]]))
    for t, sent in enumerate(venv.sent):
        np.testing.assert_array_equal(sent, np.float32([[t / 10, -i / 10] for i in range(ROWS)]))


def test_a_later_round_with_an_expert_share_just_below_one_still_executes_the_labels() -> None:
    # beta ** 1 = 0.999999: the expert acts on every row but with probability 1e-6
    dagger, venv = _dagger(round_index=1, beta=0.999999)
    dagger.collect()
    own = dagger.model.predict(np.float32([[0.0] * SIZE, [0.1] * SIZE, [0.2] * SIZE]), deterministic=True)[0]
    assert not np.allclose(own, venv.sent[0])  # the policy's own actions differ from the labels
    for t, sent in enumerate(venv.sent):
        np.testing.assert_array_equal(sent, np.float32([[t / 10, -i / 10] for i in range(ROWS)]))


def test_a_later_round_without_the_expert_executes_the_policys_own_actions() -> None:
    dagger, venv = _dagger(round_index=1, beta=0.0)
    dagger.collect()
    rows = np.float32([[0.0] * SIZE, [0.1] * SIZE, [0.2] * SIZE])
    own = np.clip(dagger.model.predict(rows, deterministic=True)[0], -1.0, 1.0)
    np.testing.assert_allclose(venv.sent[0], own, rtol=1e-6)
    np.testing.assert_array_equal(dagger.labels[0][:, 0], np.float32([0.0, 0.0, 0.0]))  # still the labels


def test_the_data_set_keeps_the_newest_rows_up_to_its_cap() -> None:
    dagger, _ = _dagger(samples_per_round=7, max_samples=5)
    dagger.collect()  # 3 + 2 + 3 rows: the oldest step goes, then the next (5 > 5 is false)
    assert [len(o) for o in dagger.observations] == [2, 3]
    np.testing.assert_array_equal(dagger.observations[0][:, 0], np.float32([1.0, 1.2]))
    np.testing.assert_array_equal(dagger.labels[0], np.float32([[0.1, 0.0], [0.1, -0.2]]))
    assert len(dagger.labels) == len(dagger.observations)
