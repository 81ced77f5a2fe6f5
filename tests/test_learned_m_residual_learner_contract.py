"""A residual learner (``baselines.learned.residual.ResidualLearner``) on a learner task: the
action it passes to the task env is the thesis controller's command on the learner's own latest
scan plus ``scale`` m/s per unit of the correction, in units of the robot's ``max_speed`` and
clipped to ``[-1, 1]``; with a zero correction it is the controller's command exactly.

Truth: the module docstring (``thesis(scan) + S * action`` m/s, clipped to the speed bound,
``thesis(scan)`` the registered ``thesis`` policy's command for the learner on its own latest
scan, built per episode and reset with it) and a twin ``thesis`` policy built on the same
episode's env, asked about the same scans in lockstep."""

from __future__ import annotations

import numpy as np

from baselines.learned.residual import ResidualLearner
from formation_env.policies import make_policy
from formation_env.wrappers import SingleAgentEnv


def _drive(corrections: list[np.ndarray], scale: float = 0.25, seed: int = 3):
    env = SingleAgentEnv("join_near")
    residual = ResidualLearner(env, scale)
    sent = []
    inner = env.step

    def keep(action):
        sent.append(np.array(action, copy=True))
        return inner(action)

    env.step = keep
    residual.reset(seed=seed)
    twin = make_policy("thesis", env.parallel_env)
    twin.reset(seed)
    wanted = []
    for correction in corrections:
        base = np.asarray(twin.act({env.learner: env.learner_scan})[env.learner], np.float32)
        total = base + np.clip(correction, -1.0, 1.0).astype(np.float32) * np.float32(scale)
        wanted.append(np.clip(total / env.max_speed, -1.0, 1.0).astype(np.float32))
        residual.step(correction)
    env.close()
    return sent, wanted


def test_a_zero_correction_passes_the_thesis_command_in_units_of_max_speed() -> None:
    sent, wanted = _drive([np.zeros(2, np.float32)] * 6)
    assert len(sent) == 6
    for got, want in zip(sent, wanted, strict=True):
        assert got.dtype == np.float32 and got.shape == (2,)
        np.testing.assert_array_equal(got, want)
    assert any(np.any(w != 0) for w in wanted)  # the controller does command something


def test_a_correction_is_added_at_scale_m_per_s_and_clipped() -> None:
    corrections = [np.array(c, np.float32) for c in ([0.5, -0.5], [3.0, -3.0], [-1.0, 0.2], [0.0, 1.0])]
    sent, wanted = _drive(corrections)
    for got, want in zip(sent, wanted, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)
        assert np.all(np.abs(got) <= 1.0)
