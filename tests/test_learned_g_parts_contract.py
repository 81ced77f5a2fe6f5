"""Small parts of the learned baselines, worked by hand: the budget's rounding for rollouts of
two steps, the normaliser's clip on both sides, and the DAgger labeller's clip of the
controller's commands to ``[-1, 1]`` on both sides.

Truth: the module docstrings (``budget.py``: a run trains to the first rollout boundary at or
past ``total_timesteps``, rollouts of at most one step meet the budget exactly;
``normalizer.py``: ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)``;
``imitation.RowsLabeller``: ``command / scale`` clipped to ``[-1, 1]``, float32).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from baselines.learned.budget import budget_lines, planned_steps
from baselines.learned.imitation import RowsLabeller
from baselines.learned.normalizer import ObservationNormalizer


def test_rollouts_of_two_steps_round_an_odd_budget_up_by_one_step() -> None:
    assert planned_steps(0, 77, 2) == 78
    assert planned_steps(3, 10, 2) == 11  # 7 steps to go: 4 rollouts of 2 from step 3
    assert planned_steps(0, 78, 2) == 78
    assert budget_lines(0, 77, (2, "n_steps 1 x 2 envs")) == [
        "training 78 steps: 77 rounded up to whole rollouts of 2 (n_steps 1 x 2 envs)"
    ]


def test_normalised_values_are_clipped_on_both_sides() -> None:
    norm = ObservationNormalizer(np.zeros(3), np.ones(3), count=1.0, clip_obs=2.0, epsilon=0.0)
    out = norm.normalize(np.array([5.0, -5.0, 1.5]))
    np.testing.assert_array_equal(out, np.float32([2.0, -2.0, 1.5]))
    assert out.dtype == np.float32


class _Rows:
    """What :class:`RowsLabeller` reads of the training rows: the controller's commands and
    the rows that hold a robot."""

    def __init__(self, commands: np.ndarray, active: np.ndarray) -> None:
        self.commands, self.venv = commands, SimpleNamespace(active=active)
        self.asked: list[object] = []

    def commands_of(self, controller: object) -> np.ndarray:
        self.asked.append(controller)
        return self.commands


def test_labels_are_the_commands_over_the_scale_clipped_to_minus_one_one() -> None:
    commands = np.float32([[-0.9, 0.1], [0.5, -0.02], [0.0, 0.3]])  # m/s
    active = np.array([True, False, True])
    expert = object()
    rows = _Rows(commands, active)
    labels, got_active = RowsLabeller(rows, expert, scale=0.2)()
    # -0.9 / 0.2 = -4.5 -> -1; 0.1 / 0.2 = 0.5; 0.5 / 0.2 = 2.5 -> 1; -0.02 / 0.2 = -0.1; 0.3 / 0.2 -> 1
    np.testing.assert_allclose(labels, np.float32([[-1.0, 0.5], [1.0, -0.1], [0.0, 1.0]]), rtol=1e-6)
    assert labels.dtype == np.float32 and labels.min() == -1.0 and labels.max() == 1.0
    np.testing.assert_array_equal(got_active, active)
    assert rows.asked == [expert]
    got_active[0] = False  # a copy: the env's mask is left alone
    assert rows.venv.active[0]
